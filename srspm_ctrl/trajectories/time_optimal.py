"""The ``time_optimal`` trajectory type: any path, timed as fast as the model's limits allow.

``{type: time_optimal, path: {type: circle, ...}, limits: {tau: 1000}, grid: 400}``: the inner
trajectory gives the geometry (``x(s) = path(s T)`` over its natural length ``T``; its own timing is
ignored), :func:`~srspm_ctrl.planning.topp.plan_time_optimal` the timing ``s(t)``, and the result is an
ordinary reference with exact derivatives: ``s`` is piecewise quadratic in time (the plan's path
acceleration is constant on each grid segment), ``x_d(t) = path(s(t) T)``, its rates by AD.
"""

import casadi as ca
import numpy as np

from ..errors import InputError, SpecError
from ..planning.topp import MIN_GRID, PathLimits, plan_time_optimal
from ..spec.schema import Field
from .base import TrajectoryType, make_trajectory, trajectory_from_dict

__all__ = ["TimeOptimalType", "TIME_OPTIMAL", "time_optimal", "path_of"]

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


def time_optimal(model, path, limits, grid=400, start_speed=0.0, end_speed=0.0):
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

    Returns
    -------
    Trajectory
        With ``info``: the plan's summary (``topp_duration_s``, ``topp_max_violation_pct``, ...) and
        ``plan`` (:class:`~srspm_ctrl.planning.topp.TimeOptimalPlan`).
    """
    if not path.duration > 0:
        raise InputError("the path has no natural length to take its geometry over", argument="path")
    length = float(path.duration)
    plan = plan_time_optimal(model, path_of(path), limits, grid, start_speed / length, end_speed / length)
    return _timed(path, plan, extends=end_speed == 0)


def _timed(path, plan, extends):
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
                             "plan": plan})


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
        path = trajectory_from_dict(inner, file=file, prefix=f"{prefix}.path", base=base)
        if not path.duration > 0:
            raise SpecError("this path has no natural length to take its geometry over", file=file,
                            key=f"{prefix}.path")
        limits = PathLimits(**params["limits"])
        if not limits.any():
            raise SpecError("give at least one limit (tau, current, actuator_speed, actuator_acceleration, "
                            "effort_rate)", file=file, key=f"{prefix}.limits")
        try:
            return time_optimal(model, path, limits, params["grid"], params["start_speed"], params["end_speed"])
        except InputError as exc:
            key = {"grid": "grid", "start_speed": "start_speed", "end_speed": "end_speed"}.get(exc.argument)
            raise SpecError(exc.reason, file=file,
                            key=f"{prefix}.{key}" if key else f"{prefix}.limits.{exc.argument}"
                            if exc.argument in limits.__dataclass_fields__ else f"{prefix}.limits") from None
        except SpecError as exc:
            raise SpecError(exc.reason, file=file, key=f"{prefix}.{exc.key or 'limits'}") from None


TIME_OPTIMAL = TimeOptimalType()
