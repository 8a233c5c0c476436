"""The ``time_optimal`` trajectory type: any path, timed as fast as the model's limits allow.

``{type: time_optimal, path: {type: circle, ...}, limits: {tau: 1000}, grid: 400}``: the inner
trajectory gives the geometry (``x(s) = path(s T)`` over its natural length ``T``; its own timing is
ignored), :func:`~srspm_ctrl.planning.topp.plan_time_optimal` the timing ``s(t)``, and the result is an
ordinary reference with exact derivatives: ``s`` is piecewise quadratic in time (the plan's path
acceleration is constant on each grid segment), ``x_d(t) = path(s(t) T)``, its rates by AD.
"""

from dataclasses import dataclass, fields, replace
from pathlib import Path

import casadi as ca
import numpy as np

from ..notices import long_step
from ..core.json_values import jsonable
from ..errors import InputError, SpecError, short
from ..planning.topp import MIN_GRID, PathLimits, TimeOptimalPlan, plan_time_optimal
from ..spec.files import load_yaml
from ..spec.schema import Field
from .base import TrajectoryType, make_trajectory, trajectory_from_dict

__all__ = ["TimeOptimalType", "TIME_OPTIMAL", "time_optimal", "path_of", "PlannedType", "PLANNED", "PlanSource",
           "plan_document", "PLAN_FORMAT", "MAX_VIOLATION_PCT", "MIN_DURATION_S", "MAX_HEADROOM"]

MAX_HEADROOM = 0.5
"""The largest share of its limits a plan may leave to the feedback [-]."""

_LIMIT_DOC = "{what}: one value or one per actuator, > 0 (none by default)"
SCHEMA = {
    "path": Field("mapping", "the path's geometry: any trajectory section ({type: circle | lissajous | rectangle | "
                             "sinusoid | waypoints | fourier | rest_to_rest, ...}); its own timing is ignored"),
    "limits": {
        "tau": Field("gain", _LIMIT_DOC.format(what="actuator effort [N or N m]"), default=None, length=0),
        "current": Field("gain", _LIMIT_DOC.format(what="motor current [A] (the model's motors)"), default=None,
                         length=0),
        "actuator_speed": Field("gain", _LIMIT_DOC.format(what="actuator rate [m/s or rad/s]"), default=None,
                                length=0),
        "actuator_acceleration": Field("gain", _LIMIT_DOC.format(what="actuator acceleration [m/s^2 or rad/s^2]"),
                                       default=None, length=0),
        "effort_rate": Field("gain", _LIMIT_DOC.format(what="how fast an effort changes [N/s or N m/s]"),
                             default=None, length=0),
    },
    "plan_model": Field("string", "the model the timing is planned on: a shipped name or a model file (relative "
                                  "to the scenario); default the scenario's own model. Give it to compare "
                                  "controllers or models on one reference", default=None),
    "headroom": Field("nonnegative", "the share of every limit left to the feedback (0 to 0.5): the timing is "
                                     "planned within (1 - headroom) of each, and the runs that follow it are "
                                     "watched against the limits themselves", default=0.0, maximum=MAX_HEADROOM),
    "grid": Field("int", "grid points along the path (at least 10)", default=400, minimum=MIN_GRID, maximum=100000),
    "start_speed": Field("nonnegative", "path speed at the start, as a fraction of the inner trajectory's own "
                                        "(0: at rest)", default=0.0, maximum=1e3),
    "end_speed": Field("nonnegative", "path speed at the end, likewise (0: at rest, then held there)", default=0.0,
                       maximum=1e3),
}


def path_of(trajectory):
    """``s -> (x, x', x'')`` of a trajectory's geometry over its natural length, ``s`` in ``[0, 1]``."""
    s = ca.SX.sym("s")
    length = float(trajectory.duration)
    x, xd, xdd = trajectory.function(s * length)
    return ca.Function(f"{trajectory.name}_path", [s], [x, length * xd, length ** 2 * xdd], ["s"],
                       ["x", "x_s", "x_ss"])


def time_optimal(model, path, limits, grid=400, start_speed=0.0, end_speed=0.0, headroom=0.0):
    """A trajectory: the geometry of ``path`` (a Trajectory) timed as fast as ``limits`` allow on ``model``.

    Parameters
    ----------
    model : Model
    path : Trajectory
        Its geometry over its natural length (> 0).
    limits : PathLimits or dict
        ``tau``, ``current``, ``actuator_speed``, ``actuator_acceleration``, ``effort_rate``.
    grid : int
    start_speed, end_speed : float
        Path speeds at the ends as fractions of ``path``'s own (0: at rest).
    headroom : float
        The share of every limit left to the feedback, 0 to :data:`MAX_HEADROOM` [-]: the timing is planned
        within ``(1 - headroom)`` of each limit (a controller that tracks it has that much effort left to
        correct errors), and ``info["limits"]`` stays the limits themselves.

    Returns
    -------
    Trajectory
        With ``info``: the plan's summary (``topp_duration_s``, ``topp_max_violation_pct``, ...),
        ``plan`` (:class:`~srspm_ctrl.planning.topp.TimeOptimalPlan`) and ``limits`` (the
        :class:`~srspm_ctrl.planning.topp.PathLimits`, which the runs following it are watched against).
    """
    if not path.duration > 0:
        raise InputError("the path has no natural length to take its geometry over", argument="path")
    if not 0.0 <= headroom <= MAX_HEADROOM:
        raise InputError(f"the headroom is a share of the limits from 0 to {MAX_HEADROOM:g}, got {headroom!r}",
                         argument="headroom")
    limits = limits if isinstance(limits, PathLimits) else PathLimits(**limits)
    length = float(path.duration)
    result = {}
    with long_step(f"planning the time-optimal timing of {path.name} on {model.spec.name} (grid {grid})",
                   done=lambda: f"{result['plan'].duration:.4g} s planned"):
        result["plan"] = plan_time_optimal(model, path_of(path), limits.scaled(1.0 - headroom), grid,
                                           start_speed / length, end_speed / length)
    plan = result["plan"]
    _check_plan(plan)
    plan.summary["topp_headroom"] = float(headroom)
    return _timed(path, plan, extends=end_speed == 0, limits=limits)


MAX_VIOLATION_PCT = 10.0
"""A plan whose dense check finds a limit exceeded by more than this [%] is refused, not followed."""

MIN_DURATION_S = 1e-6
"""A plan shorter than this [s] is refused: no limit binds (limits in the wrong units?)."""


def _check_plan(plan):
    """Refuse a plan the planner's own checks call absurd (InputError naming ``limits``)."""
    if not plan.duration >= MIN_DURATION_S:
        raise InputError(f"the limits allow a timing of {plan.duration:.3g} s: none of them binds (are they in the "
                         "units of the model's actuators?)", argument="limits")
    violation = plan.summary.get("topp_max_violation_pct")
    if violation is not None and not violation <= MAX_VIOLATION_PCT:
        worst = max(plan.summary.get("violation_pct", {}).items(), key=lambda kv: kv[1], default=("a limit", 0))[0]
        raise InputError(f"the plan exceeds {worst} by {violation:.3g} % between its grid points (more than "
                         f"{MAX_VIOLATION_PCT:g} %): refine the grid or loosen the limits", argument="limits")


def _timed(path, plan, extends, limits):
    """The reference ``path(s(t) T)`` of a plan, ``s(t)`` piecewise quadratic (zero-length joins dropped)."""
    keep = np.flatnonzero(np.diff(plan.t) > 0)
    t0, s0 = plan.t[keep], plan.s[keep]
    rate0, accel = np.sqrt(np.maximum(plan.v[keep], 0.0)), plan.u[keep]
    duration = float(plan.t[-1])
    end_rate = float(np.sqrt(max(plan.v[-1], 0.0)))
    t = ca.SX.sym("t")
    breaks = list(t0[1:]) + [duration]
    segment = {name: ca.pw_const(t, ca.DM(breaks), ca.DM(list(values) + [last]))
               for name, values, last in (("t", t0, duration), ("s", s0, 1.0), ("rate", rate0, end_rate),
                                          ("accel", accel, 0.0))}
    tau = t - segment["t"]
    s = segment["s"] + segment["rate"] * tau + 0.5 * segment["accel"] * tau ** 2
    x = path.function(s * path.duration)[0]
    timed = make_trajectory(f"time_optimal_{path.name}", x, t, duration, extends=extends)
    summary = dict(plan.summary)
    return type(timed)(timed.name, timed.function, timed.duration, timed.extends,
                       info={"topp": summary, "topp_duration_s": summary["topp_duration_s"],
                             "topp_max_violation_pct": summary.get("topp_max_violation_pct"),
                             "plan": plan, "limits": limits})


class TimeOptimalType(TrajectoryType):
    """``time_optimal``: the fastest timing of a path within the model's limits (needs the scenario's model)."""

    name = "time_optimal"
    schema = SCHEMA
    needs_model = True

    def build(self, params, *, file=None, prefix="trajectory", base=None, model=None):
        inner = params["path"]
        if isinstance(inner, dict) and inner.get("type") == self.name:
            raise SpecError("a time_optimal path cannot itself be time_optimal: give its geometry (circle, "
                            "rectangle, ...)", file=file, key=f"{prefix}.path.type")
        model = _plan_model(params["plan_model"], model, file, f"{prefix}.plan_model", base)
        # in the model's task coordinates (a lower-mobility model's subset of the pose)
        path = trajectory_from_dict(inner, file=file, prefix=f"{prefix}.path", base=base, model=model)
        if not path.duration > 0:
            raise SpecError("this path has no natural length to take its geometry over", file=file,
                            key=f"{prefix}.path")
        limits = PathLimits(**params["limits"])
        if not limits.any():
            raise SpecError("give at least one limit (tau, current, actuator_speed, actuator_acceleration, "
                            "effort_rate)", file=file, key=f"{prefix}.limits")
        try:
            timed = time_optimal(model, path, limits, params["grid"], params["start_speed"], params["end_speed"],
                                 params["headroom"])
        except InputError as exc:
            key = {"grid": "grid", "start_speed": "start_speed", "end_speed": "end_speed",
                   "headroom": "headroom"}.get(exc.argument)
            raise SpecError(exc.reason, file=file,
                            key=f"{prefix}.{key}" if key else f"{prefix}.limits.{exc.argument}"
                            if exc.argument in limits.__dataclass_fields__ else f"{prefix}.limits") from None
        except SpecError as exc:
            raise SpecError(exc.reason, file=file, key=f"{prefix}.{exc.key or 'limits'}") from None
        source = PlanSource(path=inner, base=None if base is None else str(Path(base).resolve()),
                            plan_model=_model_label(model), extends=timed.extends)
        return replace(timed, info={**timed.info, "plan_model": source.plan_model, "source": source})


def _model_label(model):
    """How a plan names its model: a shipped model by its name, a user's by its file."""
    from ..spec.files import model_search_path

    file = getattr(model.spec, "file", None)
    if file is None or (Path(file).stem == model.spec.name
                        and Path(file).resolve().parent in [Path(p).resolve() for p in model_search_path()]):
        return model.spec.name
    return str(file)


def _plan_model(name, model, file, key, base):
    """The model a plan is made on: ``plan_model`` (a shipped name or a file relative to ``base``), else ``model``."""
    if name is None:
        return model
    from ..dynamics.model import load_model

    candidate = Path(name) if base is None or Path(name).is_absolute() else Path(base) / name
    try:
        return load_model(str(candidate) if candidate.is_file() else name)
    except SpecError as exc:
        raise SpecError(f"cannot load the plan's model {name!r}: {exc}", file=file, key=key) from None


@dataclass(frozen=True)
class PlanSource:
    """What a plan is made of, for writing it to a file (:func:`plan_document`).

    Attributes
    ----------
    path : dict
        The path's trajectory section (its geometry).
    base : str or None
        The folder its file paths are relative to.
    plan_model : str
        The model the timing is planned on (a shipped name or a model file).
    extends : bool
        Whether the reference holds its end beyond the plan.
    """

    path: dict
    base: str
    plan_model: str
    extends: bool


PLAN_FORMAT = "srspm_ctrl plan 1"
"""The ``format`` of a plan file (``srspm-ctrl plan`` writes :func:`plan_document` as YAML)."""


def plan_document(trajectory, scenario=None):
    """The plan file's mapping of a planned trajectory: its path, its timing ``s(t)`` and what it was planned on.

    Parameters
    ----------
    trajectory : Trajectory
        A ``time_optimal`` trajectory built from a file section (its ``info`` holds the plan and its source).
    scenario : str, optional
        The scenario it was planned for, recorded.

    Returns
    -------
    dict
        ``format``, ``scenario``, ``plan_model``, ``duration_s``, ``path``, ``path_base``, ``extends``,
        ``limits``, ``timing`` (``t``, ``s``, ``v``, ``u`` of :class:`~srspm_ctrl.planning.topp.TimeOptimalPlan`)
        and the plan's ``summary``; floats written in full (a plan file replays bit for bit).

    Raises
    ------
    InputError
        The trajectory is not a planned one.
    """
    info = trajectory.info or {}
    plan, source = info.get("plan"), info.get("source")
    if plan is None or source is None:
        raise InputError(f"the trajectory {trajectory.name!r} is not planned on a model (it is already a fixed "
                         "reference: track it as it is)", argument="trajectory")
    limits = info["limits"]
    return jsonable({
        "format": PLAN_FORMAT, "scenario": scenario, "plan_model": source.plan_model,
        "duration_s": plan.duration, "path": source.path, "path_base": source.base, "extends": source.extends,
        "limits": {f.name: getattr(limits, f.name) for f in fields(limits) if getattr(limits, f.name) is not None},
        "timing": {"t": plan.t, "s": plan.s, "v": plan.v, "u": plan.u},
        "summary": trajectory.summary().get("topp", {}),
    })


TIME_OPTIMAL = TimeOptimalType()


PLANNED_SCHEMA = {
    "file": Field("string", "a plan file written by srspm-ctrl plan (relative to the scenario): the timed reference "
                            "replayed exactly, whatever model the scenario runs"),
}


class PlannedType(TrajectoryType):
    """``planned``: a reference planned once (``srspm-ctrl plan``) and replayed from its file, bit for bit."""

    name = "planned"
    schema = PLANNED_SCHEMA

    def build(self, params, *, file=None, prefix="trajectory", base=None):
        path = Path(params["file"])
        if not path.is_absolute() and base is not None:
            path = Path(base) / path
        key = f"{prefix}.file"
        if not path.is_file():
            raise SpecError(f"no plan file {path} (srspm-ctrl plan SCENARIO --out FILE writes one)", file=file,
                            key=key)
        document = load_yaml(path)
        if not isinstance(document, dict) or document.get("format") != PLAN_FORMAT:
            raise SpecError(f"{path} is not a plan file (srspm-ctrl plan writes "
                            f"{PLAN_FORMAT!r})", file=file, key=key)
        try:
            timing = {name: np.asarray(document["timing"][name], dtype=float) for name in ("t", "s", "v", "u")}
            geometry = trajectory_from_dict(document["path"], file=path, prefix="path",
                                            base=document.get("path_base"))
            limits = PathLimits(**document.get("limits", {}))
            summary = dict(document.get("summary") or {})
            summary.setdefault("topp_duration_s", float(timing["t"][-1]))
        except (KeyError, TypeError, ValueError) as exc:
            raise SpecError(f"{path}: damaged plan file ({short(str(exc), 120)})", file=file, key=key) from None
        if not (timing["t"].ndim == 1 and len(timing["t"]) >= 2 and len(timing["u"]) == len(timing["t"]) - 1
                and np.all(np.diff(timing["t"]) >= 0) and np.all(np.isfinite(timing["t"]))):
            raise SpecError(f"{path}: damaged plan file (its timing arrays do not fit together)", file=file, key=key)
        plan = TimeOptimalPlan(s=timing["s"], v=timing["v"], u=timing["u"], t=timing["t"],
                               binding=np.array([], dtype=object), summary=summary)
        timed = _timed(geometry, plan, extends=bool(document.get("extends", True)), limits=limits)
        return replace(timed, info={**timed.info, "plan_model": document.get("plan_model"),
                                    "plan_file": str(path)})


PLANNED = PlannedType()
