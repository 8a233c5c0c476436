"""The limits a run must respect, watched on every run kind: each one's peak against its limit, never silence.

A run reports, for every limit that applies to it, the ratio of the peak it reached to the limit
(``*_limit_ratio`` in its summary, None when the limit does not apply). A ratio above one is a limit
exceeded: the summary lists it under ``exceeded_limits`` (one sentence each, the numbers in it), and a
run that otherwise completed ends with status ``limits_exceeded`` instead of ``completed``; it still
ran its full length and everything it computed is kept.

The limits come from three places:

- the machine's drives (the model's ``actuators.motor``): ``speed_limit`` [rad/s at the motor] against
  ``G |theta_dot|``, and ``current_limit`` [A] against the commanded current ``|tau| / (G K_t)`` (in a
  closed loop the current loop clips the command at the limit; a ratio above one says the controller
  asked for more than the drives give);
- the controller's ``tau_limit`` [N or N m] against the efforts it commanded;
- a planned reference's limits (a ``time_optimal`` trajectory's ``tau``, ``current`` and
  ``actuator_speed``), against what the run reached while following it.
"""

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["WatchedLimit", "LIMIT_RATIO_KEYS", "RATIO_TOLERANCE", "watch_limits", "actuator_rates",
           "limits_status"]

LIMIT_RATIO_KEYS = ("motor_speed_limit_ratio", "current_limit_ratio", "effort_limit_ratio",
                    "actuator_speed_limit_ratio")
"""Summary keys of the watched limits, in the order they are reported."""

RATIO_TOLERANCE = 1e-9
"""A ratio counts as exceeded above ``1 + RATIO_TOLERANCE`` (a command clipped at its limit sits at one)."""


@dataclass(frozen=True)
class WatchedLimit:
    """One limit, the peak a run reached against it.

    Attributes
    ----------
    key : str
        The summary key of its ratio (one of :data:`LIMIT_RATIO_KEYS`).
    label : str
        What is limited and by what, e.g. ``"motor speed (the drives' speed_limit)"``.
    peak : float
        The largest value reached [``unit``].
    limit : float
        The limit at the actuator where the ratio peaks [``unit``].
    ratio : float
        The largest ``|value| / limit`` over samples and actuators.
    actuator : int
        Where the ratio peaks (1-based).
    time_s : float or None
        When it peaks [s].
    unit : str
    """

    key: str
    label: str
    peak: float
    limit: float
    ratio: float
    actuator: int
    time_s: float
    unit: str

    @property
    def exceeded(self):
        return self.ratio > 1.0 + RATIO_TOLERANCE

    def sentence(self):
        """``"motor speed (...) 1.49x its limit: 468 rad/s against 314 rad/s (actuator 3 at t = 0.52 s)"``."""
        when = "" if self.time_s is None else f" at t = {self.time_s:.4g} s"
        return (f"{self.label} {self.ratio:.4g}x its limit: {self.peak:.4g} {self.unit} against {self.limit:.4g} "
                f"{self.unit} (actuator {self.actuator}{when})")


def _peak(key, label, values, limit, unit, times):
    """The :class:`WatchedLimit` of ``|values|`` (N, n) against ``limit`` (scalar or (n,)), None when it does not apply."""
    if limit is None or values is None:
        return None
    values = np.abs(np.asarray(values, dtype=float))
    if values.ndim != 2 or not values.size:
        return None
    limits = np.broadcast_to(np.asarray(limit, dtype=float).ravel(), values.shape[1:])
    ratios = values / limits
    ratios = np.where(np.isfinite(ratios), ratios, -np.inf)
    k, j = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
    return WatchedLimit(key, label, float(values[k, j]), float(limits[j]), float(max(ratios[k, j], 0.0)), int(j) + 1,
                        None if times is None or not len(times) else float(times[k]), unit)


@functools.lru_cache(maxsize=None)
def _rates_function(model):
    """``(x, xdot) -> theta_dot`` of a model, built once per model and process."""
    xs, xds = ca.SX.sym("x", model.n_task), ca.SX.sym("xdot", model.n_task)
    rows = model.mechanism.actuators.tolist()
    return ca.Function("actuator_rates", [xs, xds], [ca.mtimes(model.task_functions["velocity_map"](xs)[rows, :], xds)])


def actuator_rates(model, x, xdot):
    """The actuator rates ``theta_dot`` (N, n_actuators) [m/s or rad/s] at sampled task states ``x, xdot`` (N, n_task)."""
    x, xdot = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (x, xdot))
    if not len(x):
        return np.zeros((0, model.n_actuators))
    return np.asarray(_rates_function(model).map(len(x))(x.T, xdot.T), dtype=float).T


def watch_limits(model, times, *, tau=None, thetadot=None, drive_tau=None, effort_limit=None, plan_limits=None):
    """Every limit that applies to a run, with the peak reached against it.

    Parameters
    ----------
    model : Model
        The machine (its ``actuation`` gives the drives' limits).
    times : (N,) array
        Sample times [s].
    tau : (N, n_actuators) array, optional
        The efforts commanded [N or N m] (against the controller's and the plan's effort limits).
    thetadot : (N, n_actuators) array, optional
        Actuator rates [m/s or rad/s].
    drive_tau : (N, n_actuators) array, optional
        What the drives give, friction included, when it differs from ``tau`` (inverse dynamics with
        friction): the motor current is measured on it. Default ``tau``.
    effort_limit : float or (n_actuators,) array, optional
        The controller's ``tau_limit``.
    plan_limits : PathLimits, optional
        The limits the reference was planned under.

    Returns
    -------
    dict of str -> WatchedLimit
        Keyed by :data:`LIMIT_RATIO_KEYS` entries; a limit that does not apply is absent. Where two
        sources limit one quantity (the drives' current limit and the plan's), the one with the larger
        ratio is kept.
    """
    actuation = model.actuation
    unit = model.mechanism.actuator_unit
    rate_unit = "m/s" if unit == "N" else "rad/s"
    drive_tau = tau if drive_tau is None else drive_tau
    n = model.n_actuators
    current = None
    if actuation.has_motor and drive_tau is not None:
        current = np.asarray(drive_tau, dtype=float) / actuation.effort_per_amp
    plan = {}
    if plan_limits is not None:
        plan = {name: plan_limits.vector(name, n) for name in ("tau", "current", "actuator_speed")}
    candidates = [
        _peak("motor_speed_limit_ratio", "motor speed (the drives' speed_limit)",
              None if thetadot is None else actuation.gain * np.asarray(thetadot, dtype=float), actuation.speed_limit,
              "rad/s", times),
        _peak("current_limit_ratio", "motor current (the drives' current_limit)", current, actuation.current_limit,
              "A", times),
        _peak("current_limit_ratio", "motor current (the plan's current limit)", current, plan.get("current"), "A",
              times),
        _peak("effort_limit_ratio", "actuator effort (the controller's tau_limit)", tau, effort_limit, unit, times),
        _peak("effort_limit_ratio", "actuator effort (the plan's tau limit)", tau, plan.get("tau"), unit, times),
        _peak("actuator_speed_limit_ratio", "actuator rate (the plan's actuator_speed limit)", thetadot,
              plan.get("actuator_speed"), rate_unit, times),
    ]
    out = {}
    for watched in candidates:
        if watched is not None and (watched.key not in out or watched.ratio > out[watched.key].ratio):
            out[watched.key] = watched
    return out


def limits_status(summary, status, message, watched):
    """Write the watched limits into a summary; a completed run that exceeded one becomes ``limits_exceeded``.

    Parameters
    ----------
    summary : dict
        Gets every key of :data:`LIMIT_RATIO_KEYS` (None where the limit does not apply) and
        ``exceeded_limits`` (a list of sentences, empty when none was exceeded).
    status, message : str
        The run's status and message so far.
    watched : dict of str -> WatchedLimit
        From :func:`watch_limits`.

    Returns
    -------
    summary, status, message
    """
    summary = dict(summary)
    for key in LIMIT_RATIO_KEYS:
        summary[key] = watched[key].ratio if key in watched else None
    exceeded = [w.sentence() for w in watched.values() if w.exceeded]
    summary["exceeded_limits"] = exceeded
    if exceeded and status == "completed":
        status = "limits_exceeded"
        message = "limits exceeded: " + "; ".join(exceeded)
    return summary, status, message
