"""Scenario files: what to simulate, validated, and the runner that executes them.

A scenario names its ``kind`` (``free_fall``; later kinds register themselves in
:data:`SCENARIO_KINDS`), the model, and the kind's own settings. Unknown keys are
refused; every error names the file and the key.
"""

import sys

import numpy as np
from dataclasses import dataclass
from pathlib import Path

from .errors import SpecError
from .integrators import TABLEAUS, make_integrator
from .checks import CONDITIONING_MEASURES
from .model import load_model
from .spec import Field, find_resource, load_model_spec, load_yaml, model_search_path, scenario_search_path, validate
from .simulate import FK_METHODS, SPACES, simulate_free_fall

__all__ = ["ScenarioSpec", "load_scenario", "run_scenario", "SCENARIO_KINDS", "register_kind", "Progress"]

HEADER = {
    "name": Field("string", "scenario name, used in summaries and output folders"),
    "kind": Field("string", "what the scenario does: free_fall, ..."),
    "description": Field("string", "one line for humans", default=""),
    "model": Field("string", "model name (srspm, rss6) or path to a model YAML (relative to this file)"),
    "model_overrides": Field("mapping", "model parameters to replace, e.g. {platform: {mass: 0.25}}", default={}),
}

INTEGRATOR = {
    "method": Field("choice", "rkf45 (the report's), dopri5 or cvodes", default="rkf45",
                    choices=tuple(TABLEAUS) + ("cvodes",)),
    "rtol": Field("positive", "relative tolerance", default=1e-10),
    "atol": Field("positive", "absolute tolerance", default=1e-12),
    "max_steps": Field("int", "cap on integration steps", default=1_000_000),
}

FREE_FALL = {
    "space": Field("choice", "mapped model that integrates: task or actuator", default="task", choices=SPACES),
    "duration": Field("positive", "simulated time [s]", default=1.0),
    "output_steps": Field("int", "number of equal output intervals", default=100),
    "initial": {
        "x": Field("vector", "initial task pose [m, Gibbs]", length=6),
        "xdot": Field("vector", "initial task rates", default=[0.0] * 6, length=6),
    },
    "integrator": INTEGRATOR,
    "kinematics": {
        "method": Field("choice", "actuator space: newton (report method 3) or first_order (method 2)",
                        default="newton", choices=FK_METHODS),
        "tol": Field("positive", "Newton-Raphson loop-closure tolerance [m]", default=1e-12),
        "max_iter": Field("int", "Newton-Raphson iteration cap", default=25),
    },
    "singularity": {
        "measure": Field("choice", "conditioning measure of the actuator-space J_d", default="rcond",
                         choices=CONDITIONING_MEASURES),
        "threshold": Field("nonnegative", "actuator space: stop when the measure falls below this", default=1e-3),
    },
    "outputs": {"plots": Field("bool", "write PNG figures", default=True)},
}


@dataclass(frozen=True)
class ScenarioSpec:
    """A validated scenario.

    Attributes
    ----------
    name, kind : str
    data : dict
        All settings, validated, defaults filled.
    file : Path or None
    """

    name: str
    kind: str
    data: dict
    file: Path = None

    def model(self):
        """The scenario's model (shipped name or path relative to the scenario file)."""
        search = ([self.file.parent] if self.file else []) + model_search_path()
        try:
            path = find_resource(self.data["model"], search, "model")
        except SpecError as exc:
            raise SpecError(str(exc), file=self.file, key="model") from None
        spec = load_model_spec(path).with_overrides(self.data["model_overrides"], file=self.file,
                                                    key="model_overrides")
        return load_model(spec)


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
        if enabled:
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


def _run_free_fall(spec, model, progress):
    d = spec.data
    integ = make_integrator(**d["integrator"])
    return simulate_free_fall(
        model,
        d["initial"]["x"],
        d["initial"]["xdot"],
        duration=d["duration"],
        output_steps=d["output_steps"],
        space=d["space"],
        integrator=integ,
        fk_method=d["kinematics"]["method"],
        fk_tol=d["kinematics"]["tol"],
        fk_max_iter=d["kinematics"]["max_iter"],
        singularity_measure=d["singularity"]["measure"],
        singularity_threshold=d["singularity"]["threshold"],
        progress=progress,
        name=spec.name,
    )


SCENARIO_KINDS = {"free_fall": (FREE_FALL, _run_free_fall, lambda d: d["duration"])}


def register_kind(kind, schema, runner, duration_of):
    """Register a scenario kind: its schema, ``runner(spec, model, progress)`` and its duration.

    ``duration_of(data)`` gives the simulated time the progress bar counts to, or None for a
    kind that runs in one call and needs no bar.
    """
    SCENARIO_KINDS[kind] = (schema, runner, duration_of)


def scenario_from_dict(data, file=None):
    """Validate a parsed scenario mapping."""
    kind = data.get("kind")
    if kind is None:
        raise SpecError("missing required key", file=file, key="kind")
    if kind not in SCENARIO_KINDS:
        raise SpecError(f"unknown scenario kind {kind!r}; known: {sorted(SCENARIO_KINDS)}", file=file, key="kind")
    schema = {**HEADER, **SCENARIO_KINDS[kind][0]}
    checked = validate(data, schema, file=file)
    return ScenarioSpec(name=checked["name"], kind=kind, data=checked, file=None if file is None else Path(file))


def load_scenario(name_or_path):
    """Load and validate a scenario by path or shipped name (``freefall``)."""
    path = find_resource(name_or_path, scenario_search_path(), "scenario")
    return scenario_from_dict(load_yaml(path), file=path)


def run_scenario(spec, progress=True):
    """Run a scenario and return its :class:`~srspm_ctrl.results.SimulationResult`.

    Parameters
    ----------
    spec : ScenarioSpec, str or Path
    progress : bool
        Show a progress bar on runs that last more than a second.
    """
    if not isinstance(spec, ScenarioSpec):
        spec = load_scenario(spec)
    _, runner, duration_of = SCENARIO_KINDS[spec.kind]
    model = spec.model()
    total = duration_of(spec.data)
    bar = Progress(total or 0.0, spec.name, enabled=progress and bool(total))
    try:
        result = runner(spec, model, bar)
    finally:
        bar.close()
    result.summary.setdefault("scenario", spec.name)
    result.summary["scenario_file"] = str(spec.file) if spec.file else None
    result.meta["scenario"] = spec
    return result


# -- tracking -----------------------------------------------------------------
TRACKING = {
    "duration": Field("positive", "simulated time [s]"),
    "settle_time": Field("nonnegative", "max_error_after_settle_m is taken after this time [s]", default=0.2),
    "trajectory": Field("mapping", "reference path: {type: circle | lissajous | rectangle | rest_to_rest | hold, ...}"),
    "initial": {
        "offset": Field("vector", "initial pose minus the reference's initial pose [m, Gibbs]",
                        default=[0.02, 0.02, 0.02, 0.0, 0.0, 0.0], length=6),
        "xdot": Field("vector", "initial task rates (rest by default)", default=[0.0] * 6, length=6),
    },
    "controller": {
        "space": Field("choice", "actuator (report) or task (operational space)", default="actuator",
                       choices=("actuator", "task")),
        "kp": Field("gain", "stiffness K_p [1/s^2], scalar or 6 values", default=2000.0, length=6),
        "kd": Field("gain", "damping K_d [1/s], scalar or 6 values; default 2 sqrt(K_p)", default=None, length=6),
        "natural_frequency": Field("gain", "alternative to kp/kd: omega_n [rad/s]", default=None, length=6),
        "damping": Field("gain", "with natural_frequency: damping ratio zeta", default=None, length=6),
        "rate": Field("nonnegative", "control rate [Hz] with zero-order hold; 0 = continuous", default=1000.0),
        "tau_limit": Field("gain", "symmetric actuator limits [N or N m], scalar or 6 values", default=None, length=6),
        "fk_tol": Field("positive", "Newton-Raphson FK tolerance on the actuator coordinates [m or rad]",
                        default=1e-12),
        "fk_max_iter": Field("int", "Newton-Raphson FK iteration cap", default=25),
    },
    "plant": {
        "model_overrides": Field("mapping", "plant parameters that differ from the controller's model",
                                 default={}),
        "noise_std": Field("nonnegative", "std of noise on measured actuator positions and rates", default=0.0),
        "noise_seed": Field("int", "seed of the measurement noise", default=1),
    },
    "integrator": {**INTEGRATOR, "rtol": Field("positive", "relative tolerance", default=1e-9),
                   "atol": Field("positive", "absolute tolerance", default=1e-11)},
    "outputs": {"plots": Field("bool", "write PNG figures", default=True)},
}


def _run_tracking(spec, model, progress):
    from .control import ComputedTorque, Gains
    from .tracking import simulate_tracking
    from .trajectories import trajectory_from_dict

    d = spec.data
    c = d["controller"]
    traj = trajectory_from_dict(d["trajectory"], file=spec.file)
    plant = load_model(model.spec.with_overrides(d["plant"]["model_overrides"], file=spec.file,
                                                 key="plant.model_overrides"))
    gains = Gains.from_values(kp=c["kp"], kd=c["kd"], natural_frequency=c["natural_frequency"], damping=c["damping"])
    if d["integrator"]["method"] == "cvodes":
        raise SpecError("tracking integrates between control samples with rkf45 or dopri5", file=spec.file,
                        key="integrator.method")
    ctrl = ComputedTorque(model, traj, gains, space=c["space"], fk_tol=c["fk_tol"], fk_max_iter=c["fk_max_iter"],
                          tau_limit=c["tau_limit"])
    x0 = traj(0.0)[0] + d["initial"]["offset"]
    return simulate_tracking(
        ctrl, plant, x0, d["initial"]["xdot"], duration=d["duration"], control_rate=c["rate"] or None,
        integrator=make_integrator(**d["integrator"]), noise_std=d["plant"]["noise_std"],
        noise_seed=d["plant"]["noise_seed"], settle_time=d["settle_time"], progress=progress, name=spec.name,
    )


register_kind("tracking", TRACKING, _run_tracking, lambda d: d["duration"])


# -- inverse dynamics ---------------------------------------------------------
G0 = 9.80665  # standard gravity [m/s^2], the unit of accelerations given in g

INVERSE_DYNAMICS = {
    "trajectory": Field("mapping", "reference motion {type: ..., ...}; a rest_to_rest without 'duration' "
                                   "takes the shortest that keeps within max_acceleration_g"),
    "max_acceleration_g": Field("positive", "limit on the peak linear acceleration of the platform [g]",
                                default=None),
    "duration": Field("positive", "horizon [s]; default the trajectory's own duration", default=None),
    "samples": Field("int", "number of equally spaced samples, both ends included", default=301),
    "outputs": {
        "plots": Field("bool", "write PNG figures", default=True),
        "configurations": Field("int", "manipulator configurations drawn along the motion", default=4),
    },
}


def _rest_to_rest_shortest(traj_data, limit, file):
    """Fill in the duration of a rest-to-rest move: the shortest within ``limit`` [m/s^2]."""
    from .trajectories import rest_to_rest_min_duration

    if limit is None:
        raise SpecError("give the trajectory a duration, or max_acceleration_g to pick the shortest",
                        file=file, key="trajectory.duration")
    for key in ("start", "end"):
        if key not in traj_data:
            raise SpecError("missing required key", file=file, key=f"trajectory.{key}")
    try:
        distance = float(np.linalg.norm(np.subtract(traj_data["end"], traj_data["start"], dtype=float)[0:3]))
    except (TypeError, ValueError):
        raise SpecError("start and end must be lists of 6 numbers", file=file, key="trajectory.start") from None
    if distance == 0.0:
        raise SpecError("the acceleration limit bounds translation; this move has none: give a duration",
                        file=file, key="trajectory.duration")
    return rest_to_rest_min_duration(distance, limit, traj_data.get("profile", "quintic"))


def _run_inverse_dynamics(spec, model, progress):
    from .inverse_dynamics import inverse_dynamics_along, peak_linear_acceleration
    from .trajectories import trajectory_from_dict

    d = spec.data
    traj_data = dict(d["trajectory"])
    limit = None if d["max_acceleration_g"] is None else d["max_acceleration_g"] * G0
    chosen = traj_data.get("type") == "rest_to_rest" and "duration" not in traj_data
    if chosen:
        traj_data["duration"] = _rest_to_rest_shortest(traj_data, limit, spec.file)
    traj = trajectory_from_dict(traj_data, file=spec.file)
    horizon = d["duration"] or traj.duration
    if horizon <= 0:
        raise SpecError("this trajectory has no natural length: give a duration", file=spec.file, key="duration")
    if limit is not None:
        peak, t_peak = peak_linear_acceleration(traj, horizon)
        if peak > limit * (1 + 1e-6):
            raise SpecError(f"the motion peaks at {peak:.4g} m/s^2 ({peak / G0:.3f} g) at t = {t_peak:.4g} s, "
                            f"above the limit of {d['max_acceleration_g']} g: lengthen the duration",
                            file=spec.file, key="trajectory.duration")
    result = inverse_dynamics_along(model, traj, horizon, samples=d["samples"], name=spec.name,
                                    acceleration_limit=limit)
    progress(horizon)
    result.summary.update({
        "motion_duration_s": float(traj_data.get("duration", horizon)),
        "duration_chosen": "shortest within max_acceleration_g" if chosen else "given",
        "max_acceleration_g": d["max_acceleration_g"],
        "profile": traj_data.get("profile"),
    })
    result.meta["configurations"] = d["outputs"]["configurations"]
    return result


register_kind("inverse_dynamics", INVERSE_DYNAMICS, _run_inverse_dynamics, lambda d: None)  # one batch call: no bar
