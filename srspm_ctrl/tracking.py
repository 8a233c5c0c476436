"""Closed-loop trajectory tracking: a controller, a plant and an integrator.

The plant is the task-space mapped model (exact loop closure), possibly built from
different parameters than the controller's model (model mismatch). Its actuator
sensors are read from the plant state (closed-form IK and the velocity map), with
optional Gaussian noise. Control is either sampled with a zero-order hold (the
plant integrated adaptively between samples) or continuous.
"""

import functools
import time

import casadi as ca
import numpy as np

from .errors import SrspmError
from .integrators import make_integrator
from .results import SimulationResult
from .simulate import task_space_rhs

__all__ = ["simulate_tracking", "plant_functions"]


@functools.lru_cache(maxsize=None)
def plant_functions(model):
    """``rhs(t, y, tau) -> ydot`` and ``sense(y) -> (theta, thetadot)`` of a plant, ``y = (x, xdot)``."""
    tf = model.task_functions
    act = model.mechanism.actuators.tolist()
    y = ca.SX.sym("y", 12)
    rhs = task_space_rhs(model)
    theta = tf["inverse_kinematics"](y[0:6])[act]
    thetad = (tf["velocity_map"](y[0:6]) @ y[6:12])[act]
    sense = ca.Function("sense", [y], [theta, thetad], ["y"], ["theta", "thetadot"])
    return rhs, sense


def simulate_tracking(controller, plant, x0, xdot0=None, duration=1.0, control_rate=1000.0, integrator=None,
                      noise_std=0.0, noise_seed=0, settle_time=0.2, progress=None, name="tracking"):
    """Run a computed-torque closed loop.

    Parameters
    ----------
    controller : ComputedTorque
        ``tau = controller(t, theta, thetadot)``.
    plant : Model
        The simulated manipulator (task-space model).
    x0, xdot0 : (6,) array
        Initial plant pose and rates (rest by default).
    duration : float
        [s].
    control_rate : float or None
        Control frequency [Hz] with zero-order hold; ``None`` or 0 for continuous control
        (the controller evaluated inside every right-hand side, output every 1 ms).
    integrator : AdaptiveRK, optional
        Default RKF45, ``rtol = 1e-9``, ``atol = 1e-11``.
    noise_std : float
        Standard deviation of additive noise on the measured actuator positions and rates.
    noise_seed : int
    settle_time : float
        ``max_error_after_settle_m`` is taken over ``t >= settle_time`` [s].
    progress : callable, optional
        ``progress(t)`` from time to time.

    Returns
    -------
    SimulationResult
        Series ``x, xdot, x_ref, tau, theta, theta_ref, error_m, error_theta, fk_iterations``;
        a run stopped by an error keeps everything up to the last completed sample.
    """
    integrator = integrator or make_integrator("rkf45", rtol=1e-9, atol=1e-11)
    rhs, sense = plant_functions(plant)
    rng = np.random.default_rng(noise_seed)
    y = np.concatenate([np.asarray(x0, float), np.zeros(6) if xdot0 is None else np.asarray(xdot0, float)])
    controller.reset(plant.inverse_kinematics(y[:6]))
    continuous = not control_rate
    period = 1e-3 if continuous else 1.0 / control_rate
    n_steps = int(round(duration / period))
    rec = {k: [] for k in ("t", "x", "xdot", "x_ref", "tau", "theta", "theta_ref", "fk_iterations")}

    def measure(state):
        th, thd = (np.asarray(v).ravel() for v in sense(state))
        if noise_std:
            th = th + rng.normal(scale=noise_std, size=th.shape)
            thd = thd + rng.normal(scale=noise_std, size=thd.shape)
        return th, thd

    def record(t, state, tau):
        x_ref, theta_ref = controller.last_reference
        rec["t"].append(t)
        rec["x"].append(state[:6].copy())
        rec["xdot"].append(state[6:].copy())
        rec["x_ref"].append(x_ref)
        rec["tau"].append(tau)
        rec["theta"].append(np.asarray(sense(state)[0]).ravel())
        rec["theta_ref"].append(theta_ref)
        rec["fk_iterations"].append(controller.fk_iterations[-1])

    failure = None
    h = None
    wall0 = time.perf_counter()
    t = 0.0
    try:
        if continuous:
            def closed_loop(ti, yi):
                tau_i = controller(ti, *measure(yi))
                return np.asarray(rhs(ti, yi, tau_i)).ravel()

            tau = controller(0.0, *measure(y))
            record(0.0, y, tau)
            for k in range(n_steps):
                t0, t1 = k * period, (k + 1) * period
                run = integrator.integrate(closed_loop, [t0, t1], y, h0=h)
                if run.failure is not None:
                    raise run.failure
                y, h, t = run.y[-1], run.h_next, t1
                tau = controller(t1, *measure(y))
                record(t1, y, tau)
                if progress is not None and k % 50 == 0:
                    progress(t1)
        else:
            for k in range(n_steps + 1):
                t = k * period
                tau = controller(t, *measure(y))
                record(t, y, tau)
                if k == n_steps:
                    break
                run = integrator.integrate(rhs, [t, t + period], y, params=tau, h0=h)
                if run.failure is not None:
                    raise run.failure
                y, h = run.y[-1], run.h_next
                if progress is not None and k % 50 == 0:
                    progress(t)
    except SrspmError as exc:
        failure = exc
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(duration)

    series = {k: np.asarray(v) for k, v in rec.items() if k != "t"}
    tt = np.asarray(rec["t"])
    if len(tt):
        series["error_m"] = np.linalg.norm(series["x_ref"][:, :3] - series["x"][:, :3], axis=1)
        series["error_theta"] = series["theta_ref"] - series["theta"]
    else:
        series["error_m"] = np.zeros(0)
        series["error_theta"] = np.zeros((0, 6))
    err = series["error_m"]
    after = err[tt >= settle_time] if len(tt) else err
    gains_report = controller.gains.report()
    summary = {
        "scenario": name,
        "model": controller.model.spec.name,
        "plant_model": plant.spec.name,
        "plant_overrides": list(plant.spec.overrides),
        "kind": "tracking",
        "trajectory": controller.trajectory.name,
        "controller_space": controller.space,
        "control_rate_hz": None if continuous else float(control_rate),
        "duration_s": float(duration),
        "simulated_s": float(tt[-1]) if len(tt) else 0.0,
        "wall_time_s": wall,
        "realtime_factor": float(tt[-1] / wall) if len(tt) and wall > 0 else None,
        "max_error_m": float(np.max(err)) if len(err) else None,
        "rms_error_m": float(np.sqrt(np.mean(err**2))) if len(err) else None,
        "settle_time_s": float(settle_time),
        "max_error_after_settle_m": float(np.max(after)) if len(after) else None,
        "final_error_m": float(err[-1]) if len(err) else None,
        "controller": {
            "kp": gains_report["kp"],
            "kd": gains_report["kd"],
            "poles": [list(p) for p in gains_report["poles"]],
            "damping": min(a["damping"] for a in gains_report["axes"]),
            "settling_time_s": gains_report["settling_time_s"],
        },
        "tau_limit": None if controller.tau_limit is None else controller.tau_limit.tolist(),
        "clip_count": controller.clip_count,
        "peak_tau": float(np.max(np.abs(series["tau"]))) if len(tt) else None,
        "fk_iterations_mean": float(np.mean(controller.fk_iterations)) if controller.fk_iterations else None,
        "fk_iterations_max": int(np.max(controller.fk_iterations)) if controller.fk_iterations else None,
        "controller_update_us": 1e6 * controller.update_time_s / max(controller.updates, 1),
        "noise_std": float(noise_std),
    }
    status, message = "completed", ""
    if failure is not None:
        status, message = "failed", str(failure)
        summary["stop"] = {"reason": type(failure).__name__, "detected_at_s": getattr(failure, "time", None),
                           "last_sample_s": summary["simulated_s"],
                           "residual": getattr(failure, "residual", None)}
    return SimulationResult("tracking", tt, series, summary, status=status, message=message,
                            meta={"model": controller.model, "plant": plant})
