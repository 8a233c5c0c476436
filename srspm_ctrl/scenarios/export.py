"""A tracking scenario's controller exported as a C library, built, run in its real-time harness, cross-built.

``srspm-ctrl codegen SCENARIO --out DIR [--controller TYPE] [--precision double|single] [--reference
inside|stream] [--build] [--run-rt SECONDS] [--target host|cortex-m7]`` (and :func:`export_scenario`): the
scenario's controller (or another type, with the settings it shares with the scenario's) is set up for the scenario's model, reference and
rate, and its whole update written as C by :func:`~srspm_ctrl.deploy.library.export_library`. Every refusal
comes before anything is written.

Single precision: the forward kinematics' convergence tolerance is raised to :data:`SINGLE_FK_TOL` (a
``float`` resolves leg lengths of a metre to about 1e-7 m; Newton's residual then stalls near 1e-6), and the
update's validity follows from it; an MPC's plan check to :data:`SINGLE_QP_TOL`.
"""

import dataclasses
import shutil

from ..build.codegen import CodegenOptions
from ..core.output import MARKERS, write_run
from ..deploy.c_code import PRECISIONS, c_identifier
from ..deploy.harness import run_rt
from ..deploy.library import export_library
from ..deploy.targets import CROSS_PACKAGES, TARGETS, build_library, cross_build
from ..deploy.preview import streamed_reference
from ..dynamics.model import load_model
from ..errors import InputError, SpecError
from ..plugins import controllers as controller_registry
from .base import load_scenario

__all__ = ["export_scenario", "default_prefix", "SINGLE_FK_TOL", "SINGLE_QP_TOL", "SINGLE_TOLERANCES", "REFERENCES"]

REFERENCES = ("inside", "stream")
"""Where an export's reference comes from: generated inside the library, or streamed in as a preview window."""

DEFAULT_SPACING = 1e-3
"""The preview's spacing [s] for a continuous-time controller (one without a period)."""

SINGLE_FK_TOL = 1e-5
"""The forward kinematics' tolerance [m or rad] of a single-precision export."""

SINGLE_QP_TOL = 1e-3
"""The relative optimality residual a single-precision export's QP plan is accepted at. A ``float`` QP solution,
and the residual ``H z + g`` recomputed in ``float``, carry errors of 1e-6 to a few 1e-4 of the gradient's size
(the largest on the 6-RSS, whose Hessian spans more decades): at the double default, 1e-6, most plans would be
refused for the computed-torque fallback, and at 1e-4 the 6-RSS's circle still refused 28 of 1,001."""

SINGLE_TOLERANCES = {"fk_tol": SINGLE_FK_TOL, "qp_tol": SINGLE_QP_TOL}
"""The settings a single-precision export raises to at least these values (those its controller has)."""


def default_prefix(model, scenario):
    """An export's C prefix: ``MODEL_SCENARIO`` made an identifier (the scenario alone when it already starts with
    the model's name): ``srspm_circle``, ``rss6_circle_rss6``, ``hexsim_heave``."""
    stem = scenario if c_identifier(scenario).startswith(c_identifier(model) + "_") else f"{model}_{scenario}"
    return c_identifier(stem)


def _with_controller(spec, controller):
    """The scenario with its controller exported as type ``controller``: the scenario's own settings when it is
    the same type; else the new type with the settings of the same name it also takes (the rate among them).

    Returns
    -------
    spec : ScenarioSpec
    dropped : list of str
        The scenario's controller keys the new type has no setting for (empty when the type is the same).
    """
    section = dict(spec.data.get("controller") or {})
    current = section.pop("type", "computed_torque")
    if controller is None or controller == current:
        return spec, []
    cls = controller_registry.for_file(controller, key="controller.type", label="controller type")
    accepted = {f.name for f in dataclasses.fields(cls.Settings)}
    kept = {key: value for key, value in section.items() if key in accepted}
    kept.setdefault("rate", spec.parts["controller_settings"].rate)
    return spec.with_changes({"controller": {"type": controller, **kept}}), sorted(set(section) - accepted)


def export_scenario(scenario, out_dir, controller=None, precision="double", build=False, run_rt_s=None,
                    target="host", name=None, reference="inside"):
    """Export a tracking scenario's controller as C; optionally build it, run its harness, cross-build it.

    Parameters
    ----------
    scenario : ScenarioSpec or str
    out_dir : str or Path
    controller : str, optional
        Another registered controller type: the scenario's controller settings that type also takes (the
        rate among them), its defaults for the rest; the scenario's keys it has no setting for are listed in
        ``dropped_settings``. The scenario's own type keeps every setting.
    precision : {"double", "single"}
    build : bool
        ``make`` the host libraries and the harness.
    run_rt_s : float, optional
        Run the harness this long [s] (needs ``build``): ``DIR/latency.json``.
    target : {"host", "cortex-m7"}
        ``cortex-m7`` compiles and links the single-precision library with ``arm-none-eabi-gcc``:
        ``DIR/sizes.json``.
    name : str, optional
        The C prefix (default :func:`default_prefix`: ``MODEL_SCENARIO``, made an identifier).
    reference : {"inside", "stream"}
        ``inside``: the library generates the scenario's trajectory itself (``NAME_step(t, theta, thetadot,
        tau)``); ``stream``: it takes a preview window of samples every step (``NAME_step(t, theta, thetadot,
        reference_preview, tau)``, :mod:`~srspm_ctrl.deploy.preview`), one per control period, as many as
        the controller looks ahead.

    Returns
    -------
    dict
        ``files`` (list of Path), ``latency`` (dict or None), ``sizes`` (dict or None), ``library`` (Path or None),
        ``dropped_settings`` (list of str).
    """
    spec = scenario if hasattr(scenario, "parts") else load_scenario(scenario)
    if spec.kind != "tracking":
        raise SpecError(f"a {spec.kind} scenario has no controller to export: give a tracking scenario",
                        file=spec.file, key="kind")
    if precision not in PRECISIONS:
        raise InputError(f"expected one of {PRECISIONS}, got {precision!r}", argument="--precision")
    if reference not in REFERENCES:
        raise InputError(f"expected one of {REFERENCES}, got {reference!r}", argument="--reference")
    if target not in TARGETS:
        raise InputError(f"expected one of {TARGETS}, got {target!r}", argument="--target")
    if run_rt_s is not None and not build:
        raise InputError("the harness runs what --build builds: add --build", argument="--run-rt")
    if run_rt_s is not None and not (0 < run_rt_s <= 3600):
        raise InputError(f"expected 0 to 3600 s, got {run_rt_s}", argument="--run-rt")
    if target == "cortex-m7":
        if precision != "single":
            raise InputError("a Cortex-M7 build takes single precision: add --precision single", argument="--target")
        if shutil.which("arm-none-eabi-gcc") is None:
            raise InputError(f"needs the cross compiler arm-none-eabi-gcc: apt-get install {CROSS_PACKAGES}",
                             argument="--target")
    spec, dropped = _with_controller(spec, controller)
    parts = spec.parts
    cls, settings = parts["controller_class"], parts["controller_settings"]
    if precision == "single":
        relaxed = {key: max(getattr(settings, key), value) for key, value in SINGLE_TOLERANCES.items()
                   if hasattr(settings, key)}
        settings = dataclasses.replace(settings, **relaxed)
    model, trajectory = spec.model(), parts["trajectory"]
    prefix = name or default_prefix(model.spec.name, spec.name)
    if not (prefix.isidentifier() and prefix.isascii()):
        raise InputError(f"expected a C identifier (letters, digits, underscores), got {prefix!r}", argument="--name")
    if reference == "stream":
        # the update reads its reference from the preview window's C; built, not compiled, in Python
        trajectory = streamed_reference(trajectory, prefix, model.n_task, settings.period or DEFAULT_SPACING)
        ctrl = cls(settings).setup(model, trajectory, codegen=CodegenOptions(mode="off"))
    else:
        ctrl = cls(settings).setup(model, trajectory)
    if ctrl.update is None and ctrl.qp_parts() is None:
        raise InputError(f"controller {ctrl.name!r} has no CasADi update to generate", argument="--controller")
    out = {"latency": None, "sizes": None, "library": None, "dropped_settings": dropped}

    def write(folder):
        files = export_library(ctrl, folder, prefix, precision, plant_model=load_model(parts["plant_spec"]))
        if build:
            files.append(build_library(folder))
        if run_rt_s is not None:
            out["latency"] = run_rt(folder, run_rt_s)
            files.append(folder / "latency.json")
        if target == "cortex-m7":
            out["sizes"] = cross_build(folder)
            files.append(folder / "sizes.json")
        return files

    # written in a staging folder and moved into place whole: a failed build or cross-build leaves nothing
    out["files"] = write_run(out_dir, write, marker=MARKERS["codegen"])
    if build:
        out["library"] = next(p for p in out["files"] if p.suffix == ".so")
    return out
