"""Scenario files: the kind contract, the validated spec, loading and running.

A scenario names its ``kind`` (a registered :class:`ScenarioKind`: ``free_fall``, ``tracking``,
``inverse_dynamics`` or a plug-in's), the model and the kind's own settings. Loading validates the
whole file -- every key, the model and its overrides (built, so that the model's own checks run),
the trajectory, the controller, the integrator's fit with the kind, the start pose and the size of
what the run would record -- so ``srspm-ctrl validate`` refuses exactly what ``run`` would.
"""

import copy
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

from ..dynamics.model import load_model
from ..errors import InputError, InputTypeError, SpecError, short
from ..plugins import scenario_kinds as registry
from ..spec.files import find_resource, load_yaml, model_search_path, scenario_search_path
from ..spec.keys import ChangeError, apply_changes, blocking_value, get_key
from ..spec.actuators import DISTRIBUTION_RULES
from ..spec.model_spec import ANGULAR_VELOCITY_FORMULATIONS, load_model_spec
from ..spec.schema import Field, refuse_misnamed, validate

__all__ = [
    "ScenarioKind",
    "ScenarioSpec",
    "PreparedRuns",
    "HEADER",
    "load_scenario",
    "scenario_from_dict",
    "run_scenario",
    "Progress",
    "merge_schemas",
    "settings_from",
    "check_pose",
    "model_parameter",
    "reference_margins",
]

HEADER = {
    "name": Field("string", "scenario name, used in summaries and output folders"),
    "kind": Field("string", "what the scenario does: a registered kind (free_fall, tracking, inverse_dynamics)"),
    "description": Field("text", "one line for humans", default=""),
    "model": Field("string", "model name (srspm, rss6, pus6) or path to a model YAML (relative to this file)"),
    "model_overrides": Field("mapping", "model parameters to replace, e.g. {platform: {mass: 0.25}}", default={}),
    "angular_velocity": Field("choice", "how the model forms angular velocities: rotation_derivative (R' R_dot) or "
                                        "three_point_velocities (Angeles, from three points); default: the model "
                                        "file's", default=None, choices=ANGULAR_VELOCITY_FORMULATIONS),
    "distribution": {
        "rule": Field("choice", "a redundantly actuated model: how the efforts a motion needs are shared among its "
                                "actuators (minimum_norm, weighted_norm, preload or minimum_peak; default: the model "
                                "file's)",
                      default=None, choices=DISTRIBUTION_RULES),
        "weights": Field("per_actuator", "the norm's weights, > 0 (one for all, or one per actuator)", default=None,
                         maximum=1e9),
        "preload": Field("per_actuator", "rule preload: the efforts the distribution stays nearest to [N or N m]",
                         default=None, minimum=-1e7, maximum=1e7),
    },
}


def merge_schemas(*schemas):
    """One schema from several (sections merged key by key; a later leaf wins)."""
    out = {}
    for schema in schemas:
        for key, sub in schema.items():
            if isinstance(sub, dict) and isinstance(out.get(key), dict):
                out[key] = merge_schemas(out[key], sub)
            else:
                out[key] = copy.copy(sub) if isinstance(sub, dict) else sub
    return out


def _pick(data, schema):
    """The part of validated ``data`` that ``schema`` describes."""
    out = {}
    for key, sub in schema.items():
        if key in data:
            out[key] = _pick(data[key], sub) if isinstance(sub, dict) else data[key]
    return out


def settings_from(settings_class, data, *, file=None, prefix=""):
    """A :class:`~srspm_ctrl.spec.schema.Settings` object from the part of validated ``data`` its schema describes."""
    return settings_class.from_dict(_pick(data, settings_class.schema()), file=file, prefix=prefix)


def check_pose(model, pose, *, file=None, key="initial.x"):
    """Refuse a start pose out of the model's reach or limits, naming the key (an input error, not a failed run)."""
    problem = model.pose_problems(pose[None, :])
    if problem is not None:
        raise SpecError(f"the start pose {short([round(float(v), 6) for v in pose])} is not valid: {problem[2]}",
                        file=file, key=key)


@dataclass(frozen=True)
class ScenarioSpec:
    """A validated scenario.

    Attributes
    ----------
    name, kind : str
    data : dict
        All settings, validated, defaults filled.
    file : Path or None
    parts : Mapping
        What the kind built while validating (settings objects, the trajectory, model specs),
        read-only.
    source : dict
        The mapping as written (what :meth:`with_changes` edits).
    """

    name: str
    kind: str
    data: dict
    file: Path = None
    parts: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    source: dict = None

    def with_changes(self, changes):
        """This scenario with dotted keys changed, validated whole again (the way a study's ``set:`` does).

        Parameters
        ----------
        changes : dict
            Dotted key -> value, e.g. ``{"controller.type": "mpc", "controller.tau_limit": 1000.0,
            "duration": 1.0}``; ``None`` removes a key (back to its default). A new ``type`` of a
            section (``controller.type``, ``trajectory.type``) starts that section afresh: the old
            type's keys go, the changes give the new type's.

        Returns
        -------
        ScenarioSpec
            A new scenario; this one is unchanged. Relative paths still resolve from its file.

        Raises
        ------
        InputTypeError
            ``changes`` is not a mapping of dotted keys.
        InputError
            A key that is no path into the scenario (it passes through a value).
        SpecError
            The changed scenario is invalid, naming the key (as a file would be refused).
        """
        if not isinstance(changes, dict) or not all(isinstance(k, str) and k for k in changes):
            raise InputTypeError(f"expected a mapping of dotted keys to values, got {short(changes)}",
                                 argument="changes")
        data = copy.deepcopy(self.source if self.source is not None else self.data)
        try:
            apply_changes(data, changes, self.data)
        except ChangeError as exc:
            raise InputError(f"{exc.key!r} is no path into the scenario (it passes through "
                             f"{short(blocking_value(data, exc.key))})", argument="changes") from None
        return scenario_from_dict(data, file=self.file)

    @property
    def base(self):
        """Folder that relative paths in the file are relative to (None without a file)."""
        return None if self.file is None else Path(self.file).parent

    def model(self):
        """The scenario's model (built once per content, shared)."""
        return load_model(self.parts["model_spec"])

    def kind_object(self):
        """The registered :class:`ScenarioKind` (a SpecError naming ``kind`` when there is none)."""
        return _kind(self.kind, self.file)


class ScenarioKind:
    """Base class of scenario kinds: extend it, then register an instance.

    Notes
    -----
    A plug-in provides:

    name : str
        The registry key, the value of a scenario's ``kind``.
    schema : dict
        Its keys beyond the common header (``name``, ``kind``, ``description``, ``model``,
        ``model_overrides``), as :class:`~srspm_ctrl.spec.schema.Field` objects and sub-schemas.
    table_columns : tuple of str
        Summary keys ``srspm-ctrl run`` prints in its table.
    validate(self, data, model, file) -> dict
        Complete validation beyond the schema, once the model is built: everything a run would
        refuse for the file's content (raise :class:`~srspm_ctrl.errors.SpecError` naming the
        key). Returns the parts the run uses (settings objects, the trajectory, ...).
    run(self, spec, model, progress) -> SimulationResult
        The finished result, its summary complete but for the one entry every kind with a reference
        shares, ``limit_margins`` (:func:`reference_margins`), which :func:`run_scenario` adds.
    plot(self, result, out_dir=None, show=False) -> list of Path
        The kind's figures.

    It may override:

    misnamed : dict of str -> str
        Dotted keys a user may reach for by habit (an old name) and what to give instead: refused
        with that explanation rather than as merely unknown.

    duration(self, spec) -> float or None
        Simulated time the progress bar counts to (None: no bar).
    metrics : tuple of str
        Summary keys a study tabulates when its file names none (default: ``table_columns``
        without the timings).
    seed_key : str or None
        Dotted key a study sets to each point's own seed unless the study varies it (e.g.
        ``plant.noise_seed``).
    runtime_keys(self, spec, keys) -> set of str
        The keys among ``keys`` (dotted) whose values change nothing that is built or compiled:
        a study groups its points by the other keys and calls ``prepare`` once per group.
        Default: none (every point is validated and run whole).
    prepare(self, spec, keys) -> PreparedRuns
        Everything built once for points that differ from ``spec`` only in the runtime ``keys``.
    extra_metrics(self, spec) -> tuple of str
        Summary keys a study tabulates beside its own metrics for runs of ``spec`` (default none).
    """

    name = ""
    schema = {}
    misnamed = {}
    table_columns = ()
    seed_key = None

    @property
    def metrics(self):
        return tuple(c for c in self.table_columns if c not in _TIMINGS)

    def runtime_keys(self, spec, keys):
        return set()

    def extra_metrics(self, spec):
        """Summary keys worth a column of a study of ``spec`` beyond its metrics (e.g. a controller's prediction)."""
        return ()

    def base_value(self, spec, key):
        """The value of dotted ``key`` in the validated scenario ``spec`` (a study's relative draws scale it).

        ``model_overrides.*`` keys read the model's parameters; kinds with more models extend this.

        Raises
        ------
        KeyError
            The scenario has no value there.
        """
        prefix = "model_overrides."
        if key.startswith(prefix):
            return model_parameter(spec.parts["model_spec"], key[len(prefix):])
        value = get_key(spec.data, key)
        if value is None:
            raise KeyError(key)
        return value

    def prepare(self, spec, keys):
        return PreparedRuns(spec)

    def validate(self, data, model, file):  # pragma: no cover - the contract
        raise NotImplementedError

    def run(self, spec, model, progress):  # pragma: no cover - the contract
        raise NotImplementedError

    def plot(self, result, out_dir=None, show=False):
        return []

    def duration(self, spec):
        return None

    def reference(self, spec):
        """``(trajectory, duration [s])`` of the reference the scenario follows, or None (default: none).

        A kind with one gets the smallest margin to every limit along it in its summary and in
        ``validate`` (:func:`reference_margins`).
        """
        return None

    def __repr__(self):
        return f"<scenario kind {self.name!r}>"


def model_parameter(model_spec, key):
    """A model parameter by dotted key (KeyError when the model has none)."""
    try:
        return model_spec.value(*key.split("."))
    except (KeyError, TypeError):
        raise KeyError(key) from None


_TIMINGS = ("wall_time_s", "realtime_factor", "controller_update_us", "build_s")


class PreparedRuns:
    """What a kind builds once for many runs of one scenario structure (a study's group of points).

    The base validates and runs every point whole (:func:`scenario_from_dict`, :func:`run_scenario`);
    kinds with runtime keys (``ScenarioKind.runtime_keys``) return a subclass that checks only
    what a point may change and reuses the built models, controllers and compiled code.

    Parameters
    ----------
    spec : ScenarioSpec
        The group's validated representative.
    """

    def __init__(self, spec):
        self.spec = spec

    def check(self, data, file=None):
        """Validate one point's whole scenario mapping; returns what :meth:`run` takes (SpecError naming the key)."""
        return scenario_from_dict(data, file=file)

    def run(self, checked, progress=None):
        """Run a point checked by :meth:`check`; returns its SimulationResult."""
        return run_scenario(checked, progress=False)


def _kind(name, file):
    if not isinstance(name, str):
        raise SpecError(f"expected a scenario kind name, got {short(name)}", file=file, key="kind")
    return registry.for_file(name, file=file, key="kind")


def resolve_model_spec(reference, overrides, *, file=None, key="model", overrides_key="model_overrides"):
    """The model spec a scenario names: a shipped name or a path relative to the scenario file, with overrides."""
    base = None if file is None else Path(file).parent
    try:
        path = find_resource(reference, model_search_path(), "model", base=base)
    except SpecError as exc:
        raise SpecError(exc.reason, file=file, key=key) from None
    try:
        spec = load_model_spec(path)
    except SpecError as exc:
        # the model file's own error, said from the scenario that names it
        raise SpecError(f"model file {short(str(path), 120)}: {exc.reason}"
                        + (f" (key '{exc.key}')" if exc.key else ""), file=file, key=key) from None
    return spec.with_overrides(overrides, file=file, key=overrides_key)


def scenario_from_dict(data, file=None):
    """Validate a parsed scenario mapping, completely (see the module docstring).

    Raises
    ------
    SpecError
        Naming ``file`` and the key.
    """
    if not isinstance(data, dict):
        raise SpecError(f"a scenario must be a mapping, got {short(data)}", file=file)
    if "kind" not in data:
        raise SpecError("missing required key", file=file, key="kind")
    kind = _kind(data["kind"], file)
    def misnamed(key, reason):
        raise SpecError(reason, file=file, key=key)

    refuse_misnamed(data, kind.misnamed, misnamed)
    checked = validate(data, merge_schemas(HEADER, kind.schema), file=file)
    model_spec = resolve_model_spec(checked["model"], checked["model_overrides"], file=file)
    if checked["angular_velocity"] is not None:
        model_spec = model_spec.with_overrides({"angular_velocity": checked["angular_velocity"]}, file=file,
                                               key="angular_velocity")
    distribution = {k: v for k, v in checked["distribution"].items() if v is not None}
    if distribution:  # the scenario's choice replaces the model file's section as a whole
        model_spec = model_spec.with_overrides({"distribution": {"rule": "minimum_norm", "weights": None,
                                                                 "preload": None, **distribution}}, file=file,
                                               key="distribution")
    try:
        model = load_model(model_spec)
    except SpecError as exc:  # the model's own checks after the overrides (e.g. home out of reach)
        try:  # the inner key when the overrides set it (a limit they lowered), else the overrides as a whole
            overridden = exc.key is not None and get_key(checked["model_overrides"], exc.key) is not None
        except KeyError:
            overridden = False
        key = ((f"model_overrides.{exc.key}" if overridden else "model_overrides") if checked["model_overrides"] else
               exc.key if distribution and str(exc.key).startswith("distribution") else
               "angular_velocity" if checked["angular_velocity"] is not None else "model")
        raise SpecError(exc.reason, file=file, key=key) from None
    parts = dict(kind.validate(checked, model, file))
    parts["model_spec"] = model_spec
    return ScenarioSpec(name=checked["name"], kind=kind.name, data=checked,
                        file=None if file is None else Path(file), parts=MappingProxyType(parts),
                        source=copy.deepcopy(data))


def load_scenario(name_or_path):
    """Load and validate a scenario by path or shipped name (``freefall``).

    Raises
    ------
    SpecError
        No such scenario, or an invalid file (naming the file and key).
    InputTypeError
        ``name_or_path`` is not a string or path.
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise InputTypeError(f"expected a scenario name or a path, got {short(name_or_path)}", argument="spec")
    path = find_resource(name_or_path, scenario_search_path(), "scenario", argument="spec")
    return scenario_from_dict(load_yaml(path), file=path)


class Progress:
    """A progress bar (tqdm) for long runs: it appears only on a terminal and after a second of simulation.

    The bar is made up front (so that the timed run does not pay for importing and starting
    tqdm, about 40 ms) and its timer restarted at the first report, so building or compiling
    before the run does not count towards its delay; updates go through tqdm's rate limit.
    """

    def __init__(self, total, label, enabled=True):
        self._total = round(total, 6)
        self._bar = None
        self._started = False
        if enabled and sys.stderr is not None and sys.stderr.isatty():  # tqdm would stay silent anyway
            from tqdm import tqdm

            self._bar = tqdm(total=self._total, desc=label, unit="sim-s", delay=1.0, file=sys.stderr,
                             leave=False, disable=None, mininterval=0.2,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.3f}/{total:.3f} s [{elapsed}]")

    def __call__(self, t):
        if self._bar is None:
            return
        if not self._started:
            self._bar.unpause()  # the timer (and so the delay) restarts at the first report
            self._started = True
        step = round(min(t, self._total), 6) - self._bar.n
        if step > 0:
            self._bar.update(step)

    def close(self):
        if self._bar is not None:
            self._bar.close()


def run_scenario(spec, progress=True):
    """Run a scenario and return its :class:`~srspm_ctrl.simulation.results.SimulationResult`.

    Parameters
    ----------
    spec : ScenarioSpec, str or Path
        A validated scenario, or a shipped name or path to load.
    progress : bool
        Show a progress bar on runs that last more than a second (on a terminal).

    Raises
    ------
    SpecError, InputTypeError
        An invalid scenario (nothing runs).
    """
    if not isinstance(spec, ScenarioSpec):
        spec = load_scenario(spec)
    elif "model_spec" not in spec.parts:  # made by hand, not by scenario_from_dict: validate it first
        spec = scenario_from_dict({**spec.data, "name": spec.name, "kind": spec.kind}, file=spec.file)
    kind = spec.kind_object()
    start = time.perf_counter()
    model = spec.model()
    total = kind.duration(spec)
    bar = Progress(total or 0.0, spec.name, enabled=bool(progress) and bool(total))
    try:
        result = kind.run(spec, model, bar)
    finally:
        bar.close()
    margins = reference_margins(spec, model)
    if margins is not None:
        result.summary["limit_margins"] = margins
    _split_timing(result.summary, time.perf_counter() - start)
    return result


def _split_timing(summary, elapsed):
    """``build_s``: everything a run did besides its loop (planning its reference when the file was read,
    building the model and the controller, compiling); ``loop_s``: the loop alone (``wall_time_s``)."""
    loop = summary.get("loop_s", summary.get("wall_time_s"))
    if loop is None:
        return
    planned = (summary.get("topp") or {}).get("plan_s") or 0.0
    summary["loop_s"] = loop
    summary["build_s"] = max(elapsed - loop, 0.0) + planned


def reference_margins(spec, model=None):
    """The smallest margin to every limit along a scenario's reference, or None for a kind without one.

    See :func:`~srspm_ctrl.analysis.margins.limit_margins`; ``model`` defaults to the scenario's.
    """
    reference = spec.kind_object().reference(spec)
    if reference is None:
        return None
    from ..analysis.margins import limit_margins

    return limit_margins(model or spec.model(), *reference)


def scenario_info(spec):
    """Summary entries every kind records: the scenario file and the description."""
    return {"scenario_file": None if spec.file is None else str(spec.file), "description": spec.data["description"]}
