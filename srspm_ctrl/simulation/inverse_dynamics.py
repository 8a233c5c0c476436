"""Inverse dynamics along a reference motion: the actuator efforts that make it happen.

Report section 6.3 (Figs. 6.7, 6.8): the six crank torques of the 6-RSS for a rest-to-rest
heave. The computation is one mapped CasADi call over all samples (reach margins, IK,
``tau = ID(x, xdot, xddot)`` and the check ``FD(x, xdot, tau) = xddot``), so it is exact to
machine precision and costs no Python loop.
"""

import time
from functools import lru_cache

import casadi as ca
import numpy as np

from ..errors import InputError, KinematicsError, LimitError, NumericalError
from .limits import limits_status, watch_limits
from .results import SimulationResult, finite_summary

__all__ = ["inverse_dynamics_along", "peak_linear_acceleration", "MAX_SAMPLES"]

MAX_SAMPLES = 1_000_000  # samples of one motion (about 1 GB of series)


def peak_linear_acceleration(trajectory, duration, samples=2001):
    """Largest ``|p_ddot_d|`` [m/s^2] of a trajectory's position on ``[0, duration]``.

    Parameters
    ----------
    trajectory : Trajectory
    duration : float
        Horizon [s].
    samples : int
        Sample count of the search (the profiles here peak at interior points; 2001 samples
        resolve the quintic's peak to better than 1e-6 relative).

    Returns
    -------
    peak : float
        [m/s^2]
    t_peak : float
        [s]
    """
    times = np.linspace(0.0, duration, samples)
    acc = np.linalg.norm(trajectory.sample(times)[2][:, 0:3], axis=1)
    k = int(np.argmax(acc))
    return float(acc[k]), float(times[k])


@lru_cache(maxsize=None)
def _batch_function(model):
    """``(x, xdot, xddot) -> (q_e, tau, xddot_fd, qdot_e)`` for one sample, to be mapped."""
    fns = model.task_functions
    x, xd, xdd = (ca.SX.sym(n, model.n_task) for n in ("x", "xdot", "xddot"))
    tau = fns["inverse_dynamics"](x, xd, xdd)
    qdot_e, _ = fns["extended_rates"](x, xd, xdd)
    outs = [fns["inverse_kinematics"](x), tau, fns["forward_dynamics"](x, xd, tau), qdot_e]
    return ca.Function("inverse_dynamics_batch", [x, xd, xdd], outs, ["x", "xdot", "xddot"],
                       ["q_e", "tau", "xddot_fd", "qdot_e"])


def _drive_efforts(model, series):
    """What the drives must give with real actuators: series ``friction``, ``tau_drive`` (the efforts plus the
    friction at the actuator rates and the passive joints' damping) and, with motors, ``motor_torque`` [N m] and ``current`` [A]; their peaks.

    ``tau`` already holds the rotor inertia (it is in the model's mass matrix).
    """
    actuation = model.actuation
    if not actuation.present or not len(series["tau"]):
        return {}
    friction = model.resisting_efforts(series["x"], series["xdot"], series["thetadot"]).reshape(series["tau"].shape)
    series["friction"], series["tau_drive"] = friction, series["tau"] + friction
    out = {"peak_tau_drive": float(np.max(np.abs(series["tau_drive"]))),
           "peak_friction": float(np.max(np.abs(friction))),
           "motor_speed_peak_rad_s": float(actuation.gain * np.max(np.abs(series["thetadot"])))}
    if actuation.has_motor:
        series["motor_torque"] = series["tau_drive"] / actuation.gain
        series["current"] = series["motor_torque"] / actuation.torque_constant
        out.update(motor_torque_peak_Nm=float(np.max(np.abs(series["motor_torque"]))),
                   current_peak_A=float(np.max(np.abs(series["current"]))),
                   current_limit_A=actuation.current_limit)
    return out


def inverse_dynamics_along(model, trajectory, duration, samples=301, name="inverse_dynamics",
                           acceleration_limit=None, info=None, meta=None):
    """Actuator efforts along ``trajectory`` on ``[0, duration]``, with their consistency check.

    Parameters
    ----------
    model : Model
    trajectory : Trajectory
        Reference ``x_d(t)`` with exact derivatives.
    duration : float
        Horizon [s].
    samples : int
        Number of equally spaced samples, both ends included.
    name : str
        Scenario name for the summary.
    acceleration_limit : float, optional
        The scenario's bound on the peak linear acceleration [m/s^2], reported next to the
        peak reached.
    info : dict, optional
        More summary entries (e.g. how the duration was chosen).
    meta : dict, optional
        Drawing options for the figures (e.g. ``configurations``).

    Returns
    -------
    SimulationResult
        Kind ``inverse_dynamics``; series ``x``, ``xdot``, ``xddot`` (N, 6), ``tau`` (N, 6)
        [N or N m], ``theta``, ``thetadot`` (N, 6), ``q_e`` (N, n), ``power`` (N,) [W]
        (actuator power ``tau . thetadot``) and ``fd_residual`` (N,) ``|FD(ID) - xddot|``.
        ``summary["wall_time_s"]`` is the computation along the motion; building the
        model's batch Function once per model is ``build_time_s``.
        If a sample is out of reach or outside a joint limit the result stops before it (status
        ``failed``) and the message names the time and the leg or joint; non-finite efforts
        likewise.
    """
    samples = int(samples)
    if not 2 <= samples <= MAX_SAMPLES:
        raise InputError(f"expected 2 to {MAX_SAMPLES} samples, got {samples}", argument="samples")
    start = time.perf_counter()
    batch = _batch_function(model)
    build = time.perf_counter() - start
    start = time.perf_counter()
    times = np.linspace(0.0, float(duration), int(samples))
    x, xd, xdd = trajectory.sample(times)
    q_e, tau, xdd_fd, qdot_e = (np.asarray(v).T for v in batch.map(len(times))(
        x.T, xd.T, xdd.T))
    status, message, failure = "completed", "", None
    problem = model.pose_problems(x)
    bad_tau = np.flatnonzero(~np.all(np.isfinite(tau), axis=1))
    k = None
    if problem is not None:
        k, index, why = problem
        what, side = model.margin_names[index]
        failure = (KinematicsError if what == "reach" else LimitError)(why, time=times[k], pose=x[k])
    if bad_tau.size and (k is None or bad_tau[0] < k):
        k = int(bad_tau[0])
        failure = NumericalError("the inverse dynamics gave non-finite efforts (an acceleration too large?)",
                                 quantity="tau", time=times[k])
    if failure is not None:
        status, message = "failed", str(failure)
        times, x, xd, xdd, q_e, tau, xdd_fd, qdot_e = (
            a[:k] for a in (times, x, xd, xdd, q_e, tau, xdd_fd, qdot_e))
    act = model.mechanism.actuators
    theta, thetadot = q_e[:, act], qdot_e[:, act]
    residual = np.abs(xdd_fd - xdd).max(axis=1) if len(times) else np.zeros(0)
    wall = time.perf_counter() - start
    series = {"x": x, "xdot": xd, "xddot": xdd, "tau": tau, "theta": theta, "thetadot": thetadot,
              "q_e": q_e, "power": np.einsum("ij,ij->i", tau, thetadot), "fd_residual": residual}
    summary = {**(info or {}), "scenario": name, "model": model.spec.name, "mechanism": model.spec.mechanism,
               "kind": "inverse_dynamics",
               "trajectory": trajectory.name, "duration_s": float(duration), "samples": int(len(times)),
               "actuator_unit": model.mechanism.actuator_unit, "wall_time_s": wall,
               "build_time_s": build, "build_s": build, "loop_s": wall}
    if len(times):
        absmax = np.abs(tau).max(axis=1)
        k_peak = int(np.argmax(absmax))
        acc = np.linalg.norm(xdd[:, 0:3], axis=1)
        summary.update({
            "peak_tau": float(absmax[k_peak]),
            "peak_tau_time_s": float(times[k_peak]),
            "peak_tau_per_actuator": np.abs(tau).max(axis=0),
            "tau_start": tau[0], "tau_peak": tau[k_peak], "tau_end": tau[-1],
            "tau_spread_max": float((tau.max(axis=1) - tau.min(axis=1)).max()),
            "peak_acceleration_m_s2": float(acc.max()),
            "acceleration_limit_m_s2": acceleration_limit,
            "fd_id_residual_max": float(residual.max()),
        })
    summary.update(_drive_efforts(model, series))
    watched = watch_limits(model, times, tau=tau, thetadot=thetadot, drive_tau=series.get("tau_drive"),
                           plan_limits=(trajectory.info or {}).get("limits"))
    summary, status, message = limits_status(summary, status, message, watched)
    summary, status, message = finite_summary(summary, status, message)
    return SimulationResult("inverse_dynamics", times, series, summary, status=status, message=message,
                            meta={"model": model, **(meta or {})})
