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

from .casadi_tools import BufferedFunction
from .codegen import compile_functions
from .errors import SrspmError
from .integrators import AdaptiveRK, make_integrator
from .results import SimulationResult
from .simulate import task_space_rhs

__all__ = ["simulate_tracking", "plant_functions", "closed_loop_chunk"]

CHUNK = 100  # control periods per call of the compiled loop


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


_SERIES = ("t", "x", "xdot", "x_ref", "tau", "theta", "theta_ref", "fk_iterations")  # recorded per sample
# rows of the compiled loop's records: the series, then the flags a period is checked by
_RECORD = tuple(zip(_SERIES, (1, 6, 6, 6, 6, 6, 6, 1))) + (("clipped", 1), ("fk_residual", 1), ("finished", 1),
                                                          ("status", 1))


def closed_loop_chunk(controller, plant, integrator, period, periods=CHUNK):
    """``CHUNK`` zero-order-hold control periods as one compiled CasADi loop.

    Each period: sense the plant's actuators (plus the given noise), run the controller's
    compiled update (FK + law + clipping), and integrate the plant over the period with the
    integrator's guarded step attempts, all without returning to Python.

    Parameters
    ----------
    controller : ComputedTorque
    plant : Model
    integrator : AdaptiveRK
    period : float
        Control period [s].
    periods : int
        Periods per call.

    Returns
    -------
    casadi.Function
        ``(z, t, noise) -> (z_next, records)`` with ``z = [rk state (5 + 12), x_guess (6)]``,
        ``t`` (1, periods) the period start times, ``noise`` (12, periods), ``records``
        (r, periods) with the rows of ``_RECORD``.
    """
    rhs, sense = plant_functions(plant)
    n_rk = integrator.attempt_function(rhs).size1_in(0)
    z = ca.MX.sym("z", n_rk + 6)
    t = ca.MX.sym("t")
    noise = ca.MX.sym("noise", 12)
    z_rk, x_guess = z[:n_rk], z[n_rk:]
    y = z_rk[5:]
    theta_true, thetadot_true = sense(y)
    tau, x_fk, residual, iterations, clipped, x_d, theta_d = controller.update_function(
        t, theta_true + noise[:6], thetadot_true + noise[6:], x_guess)
    t_out = t + period
    z_after = integrator.attempts_expression(rhs, z_rk, t_out, tau)
    records = ca.vertcat(t, y, x_d, tau, theta_true, theta_d, iterations, clipped, residual,
                         z_after[0] >= t_out, z_after[4])
    one = ca.Function("control_period", [z, t, noise], [ca.vertcat(z_after, x_fk), records],
                      ["z", "t", "noise"], ["z_next", "record"])
    loop = one.mapaccum("control_periods", periods)
    z0, ts, ns = ca.MX.sym("z", z.numel()), ca.MX.sym("t", 1, periods), ca.MX.sym("noise", 12, periods)
    z_all, rec = loop(z0, ts, ns)
    return ca.Function(f"closed_loop_{controller.law.name()}_{plant.spec.name}", [z0, ts, ns], [z_all, rec],
                       ["z", "t", "noise"], ["z_all", "records"])


def _sampled_loop(controller, plant, integrator, period, n_steps, y, noise, measure, record, rec, progress):
    """Zero-order-hold periods ``0 .. n_steps - 1``: compiled chunks, a Python period where a chunk flags one.

    A period is flagged when the compiled FK did not converge within its steps, the plant
    needed more step attempts than compiled, or a value is not finite; that period is redone
    by the Python controller (which continues the Newton iteration) and integrator, so the
    result is the same, and a genuine failure raises with its time.

    Returns
    -------
    y, h, t
        Plant state, next step size and time after the last period.
    steps, rejected : int
        Plant integration steps accepted and rejected.
    """
    rhs, _ = plant_functions(plant)
    chunk = _compiled_chunk(controller, plant, integrator, period)
    n_rk = 5 + y.size  # the RK attempt state: t, h, steps, rejected, status, y
    z = np.concatenate([[0.0, period * 1e-2, 0.0, 0.0, AdaptiveRK.STATUS_OK], y, controller.pose_estimate])
    widths = [w for _, w in _RECORD]
    offsets = np.cumsum([0] + widths)
    col = {name: slice(offsets[i], offsets[i + 1]) for i, (name, _) in enumerate(_RECORD)}
    k = steps = rejected = 0
    while k < n_steps:
        m = min(CHUNK, n_steps - k)
        idx = np.minimum(np.arange(k, k + CHUNK), n_steps)
        z_all, records = chunk(z, (k + np.arange(CHUNK)) * period, noise[idx].T)
        z_all = z_all.reshape(-1, CHUNK, order="F")
        r = records.reshape(-1, CHUNK, order="F").T[:m]
        ok = ((r[:, col["finished"]][:, 0] == 1) & (r[:, col["status"]][:, 0] == AdaptiveRK.STATUS_OK)
              & (r[:, col["fk_residual"]][:, 0] <= controller.tracker.tol) & np.all(np.isfinite(r), axis=1))
        bad = int(np.argmin(ok)) if not ok.all() else m
        for key in _SERIES:
            rec[key].append(r[:bad, col[key]].copy())
        controller.clip_count += int(r[:bad, col["clipped"]].sum())
        controller.updates += bad
        controller.fk_iterations.extend(r[:bad, col["fk_iterations"]].ravel().astype(int).tolist())
        if bad:
            z = z_all[:, bad - 1].copy()
        k += bad
        if bad < m:  # redo period k in Python from the state at its start
            t_k = k * period
            y, h = z[5:n_rk], z[1]
            controller.pose_estimate = z[n_rk:]
            tau = controller(t_k, *measure(y, k))
            record(t_k, y, tau)
            run = integrator.integrate(rhs, [t_k, t_k + period], y, params=tau, h0=h)
            if run.failure is not None:
                raise run.failure
            steps += int(z[2]) + run.steps
            rejected += int(z[3]) + run.rejected
            z = np.concatenate([[t_k + period, run.h_next, 0.0, 0.0, AdaptiveRK.STATUS_OK], run.y[-1],
                                controller.pose_estimate])
            k += 1
        if progress is not None:
            progress(k * period)
    controller.pose_estimate = z[n_rk:]
    return z[5:n_rk].copy(), z[1], n_steps * period, steps + int(z[2]), rejected + int(z[3])


@functools.lru_cache(maxsize=32)
def _compiled_chunk(controller, plant, integrator, period):
    loop = closed_loop_chunk(controller, plant, integrator, period)
    compiled = compile_functions([loop], loop.name(), controller.codegen,
                                 spec_digest=controller.model.spec.digest() + plant.spec.digest())
    fn = compiled[loop.name()]

    def call(z, t, noise):
        z_all, records = buffered(z, t, noise)
        return z_all.copy(), records.copy()

    buffered = BufferedFunction(fn)
    return call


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
    if not isinstance(integrator, AdaptiveRK):
        raise ValueError("tracking integrates between control samples with an AdaptiveRK (rkf45 or dopri5)")
    rhs, sense = plant_functions(plant)
    rng = np.random.default_rng(noise_seed)
    y = np.concatenate([np.asarray(x0, float), np.zeros(6) if xdot0 is None else np.asarray(xdot0, float)])
    controller.reset(plant.inverse_kinematics(y[:6]))
    continuous = not control_rate
    period = 1e-3 if continuous else 1.0 / control_rate
    n_steps = int(round(duration / period))
    rec = {k: [] for k in _SERIES}  # lists of (rows, width) blocks
    # sampled control: one draw per control sample, drawn up front for the compiled loop
    noise = (rng.normal(scale=noise_std, size=(n_steps + 1, 12)) if noise_std and not continuous
             else np.zeros((n_steps + 1, 12)))

    def measure(state, k=None):
        """Sensed actuators; ``k`` the control sample, None for a fresh draw (continuous control)."""
        th, thd = (np.asarray(v).ravel() for v in sense(state))
        if k is None:
            k_noise = rng.normal(scale=noise_std, size=12) if noise_std else noise[0]
        else:
            k_noise = noise[k]
        return th + k_noise[:6], thd + k_noise[6:]

    def record(t, state, tau):
        x_ref, theta_ref = controller.last_reference
        row = {"t": [t], "x": state[:6], "xdot": state[6:], "x_ref": x_ref, "tau": tau,
               "theta": np.asarray(sense(state)[0]).ravel(), "theta_ref": theta_ref,
               "fk_iterations": [controller.fk_iterations[-1]]}
        for key in _SERIES:
            rec[key].append(np.atleast_2d(np.asarray(row[key], dtype=float)))

    failure = None
    h = None
    compiled_update_us = None
    plant_steps = (None, None)
    build0 = time.perf_counter()
    if not continuous:
        _compiled_chunk(controller, plant, integrator, period)  # build or load before the clock starts
    build = time.perf_counter() - build0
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
            y, h, t, *plant_steps = _sampled_loop(controller, plant, integrator, period, n_steps, y, noise, measure,
                                                  record, rec, progress)
            tau = controller(t, *measure(y, n_steps))
            record(t, y, tau)
    except SrspmError as exc:
        failure = exc
    wall = time.perf_counter() - wall0
    if not continuous:  # timed apart: the compiled loop never calls the update from Python
        compiled_update_us = controller.time_update(t, *measure(y, min(int(round(t / period)), n_steps)))
    if progress is not None:
        progress(duration)

    rec = {k: np.vstack(v) if v else np.zeros((0, 1)) for k, v in rec.items()}
    rec["t"] = rec["t"].ravel()
    rec["fk_iterations"] = rec["fk_iterations"].ravel().astype(int)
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
        "fk_iterations_mean": float(np.mean(series["fk_iterations"])) if len(tt) else None,
        "fk_iterations_max": int(np.max(series["fk_iterations"])) if len(tt) else None,
        "controller_update_us": (compiled_update_us if compiled_update_us is not None
                                 else 1e6 * controller.update_time_s / max(controller.updates, 1)),
        "compiled_loop": not continuous,
        "build_s": build,
        "plant_steps": plant_steps[0],
        "plant_rejected_steps": plant_steps[1],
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
