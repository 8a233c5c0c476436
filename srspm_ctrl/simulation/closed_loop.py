"""Closed-loop trajectory tracking: any controller of the protocol, a plant and an integrator.

The plant is a task-space mapped model (exact loop closure), possibly built from different
parameters than the controller's model (model mismatch). Its actuator sensors are read from the
plant state (closed-form IK and the velocity map), with optional Gaussian noise. Control is either
sampled with a zero-order hold (the plant integrated adaptively between samples) or continuous.

With a zero-order hold and a controller that offers a compiled update
(``update`` of the controller), periods run in compiled chunks of
``CHUNK`` (sense, noise, the update, the plant's step attempts, its limits guard) without
returning to Python; a period the chunk flags is redone through the controller's Python
:meth:`~srspm_ctrl.control.base.Controller.step` from the same state, so the result is the same and
a genuine failure raises with its time.
"""

import time
from dataclasses import dataclass

import numpy as np

from ..build.codegen import build_seconds
from ..control.base import Controller
from ..core.inputs import as_points
from ..errors import InputError, InputTypeError, NumericalError, SrspmError, short
from ..spec.schema import REQUIRED, Settings, setting
from .integrators import AdaptiveRK, SteppingIntegratorSettings
from .plant import plant_of, state_layout
from .limits import actuator_rates, limits_status, watch_limits
from .results import SimulationResult, finite_summary, stop_record
from .sensors import Sensors, encoder_quantum
from .chunk import SERIES, sampled_loop, state_parts, compiled_chunk, record_bytes
from .loop_health import LoopHealth, stability_growth_rate, stability_verdict

__all__ = ["simulate_tracking", "ClosedLoopSettings", "check_loop", "MAX_PERIODS", "CONTINUOUS_OUTPUT_PERIOD"]

MAX_PERIODS = 20_000_000  # control periods of one run (records of about 7 GB)
CONTINUOUS_OUTPUT_PERIOD = 1e-3
"""Continuous control (rate 0) records its samples this far apart [s]."""


@dataclass(frozen=True)
class ClosedLoopSettings(Settings):
    """Settings of a closed-loop run (YAML: keys of a tracking scenario, nested as ``key`` says)."""

    duration: float = setting(REQUIRED, "positive", "simulated time [s]", maximum=1e6, unit="s")
    settle_time: float = setting(0.2, "nonnegative", "max_error_after_settle_m is taken after this time [s]",
                                 maximum=1e6, unit="s")
    noise_std: float = setting(0.0, "nonnegative", "std of noise on measured actuator positions and rates "
                                                   "[m or rad, per s]", key="plant.noise_std", maximum=1e3)
    noise_seed: int = setting(1, "int", "seed of the measurement noise", key="plant.noise_seed", minimum=0,
                              maximum=2**63 - 1)
    encoder_counts: int = setting(None, "int", "counts per motor revolution of the encoder on each motor shaft: the "
                                               "controller sees the actuator positions quantised to 2 pi / (G "
                                               "counts), G the plant's transmission gain (default: not quantised)",
                                  key="sensors.encoder_counts_per_rev", minimum=1, maximum=2**40)
    delay_periods: int = setting(0, "int", "the controller sees the measurements this many control periods late",
                                 key="sensors.delay_periods", minimum=0, maximum=1000)
    max_wall_s: float = setting(600.0, "positive", "wall-clock budget of the run [s]: past it the run stops as "
                                                   "failed, keeping what it computed (a sane run never meets it)",
                                maximum=1e7, unit="s")
    effort_factor: float = setting(1e4, "positive", "the loop is unstable when an effort exceeds this multiple "
                                                       "of the largest static effort at the model's home",
                                   key="health.effort_factor", minimum=1.0, maximum=1e12)
    error_growth: float = setting(100.0, "positive", "the loop is unstable when the position error exceeds this "
                                                     "multiple of its start (at least 1 cm)",
                                  key="health.error_growth", minimum=1.0, maximum=1e12)
    max_steps_per_period: int = setting(2000, "int", "the loop is unstable (or too stiff for its rate) when the "
                                                     "plant needs more integration steps in one control period",
                                        key="health.max_steps_per_period", minimum=10, maximum=100_000_000)


def check_loop(settings, rate, plant):
    """The rules a closed loop obeys, checked before it runs; the number of samples it records.

    Parameters
    ----------
    settings : ClosedLoopSettings
    rate : float
        The controller's rate [Hz] (0: continuous control).
    plant : Model
        The simulated machine (its transmission and current loop).

    Returns
    -------
    int
        Control periods of the run (continuous control: samples every :data:`CONTINUOUS_OUTPUT_PERIOD`).

    Raises
    ------
    InputError
        Naming the setting at fault (``rate``, ``duration``, ``encoder_counts``, ``delay_periods``): a
        control period longer than the run, records that would not fit in memory, an encoder without a
        transmission to put it on, a delay or a lagging current loop under continuous control.
    """
    period = 1.0 / rate if rate else CONTINUOUS_OUTPUT_PERIOD
    periods = int(round(settings.duration / period))
    if rate and periods < 1:
        raise InputError(f"a control period of {period:.6g} s is longer than the run ({settings.duration:g} s): no "
                         f"control update would happen; raise the rate above {1.0 / settings.duration:.6g} Hz or "
                         "lengthen the run", argument="rate")
    if periods > MAX_PERIODS:
        raise InputError(f"{settings.duration:g} s at {1.0 / period:g} Hz is {periods} control periods; their records "
                         f"would need {periods * record_bytes(plant) / 1e9:.1f} GB (the limit is {MAX_PERIODS} "
                         "periods)", argument="duration")
    encoder_quantum(plant, settings.encoder_counts)  # an encoder needs the plant's transmission
    if not rate and settings.delay_periods:
        raise InputError("a measurement delay counts control periods: continuous control (rate 0) has none",
                         argument="delay_periods")
    if not rate and plant.actuation.current_lag:
        raise InputError("the plant's current loop lags its command: its exact solution needs a command held "
                         "between control samples (a controller rate above 0)", argument="rate")
    return periods


def simulate_tracking(controller, plant, x0, xdot0=None, settings=None, *, integrator=None, progress=None,
                      name="tracking", info=None, plant_parameters=None, **options):
    """Run a closed loop of any controller of the protocol on a plant.

    Parameters
    ----------
    controller : Controller
        Set up (:meth:`~srspm_ctrl.control.base.Controller.setup`) for the controller's model, the
        reference and the control period (None: continuous control, the law evaluated inside every
        right-hand side, output every 1 ms).
    plant : Model
        The simulated manipulator (task-space model); may differ from the controller's model.
    x0, xdot0 : (n_task,) array
        Initial plant pose and rates (rest by default).
    settings : ClosedLoopSettings, optional
        ``**options`` override single fields: ``duration`` (required), ``settle_time``,
        ``noise_std``, ``noise_seed``.
    integrator : AdaptiveRK or SteppingIntegratorSettings, optional
        Default RKF45, ``rtol = 1e-9``, ``atol = 1e-11``.
    progress : callable, optional
        ``progress(t)`` from time to time.
    name : str
        Scenario name for the summary.
    info : dict, optional
        More summary entries.
    plant_parameters : (n_params,) array, optional
        Values of a parametric plant's runtime parameters (default: the plant model's own).

    Returns
    -------
    SimulationResult
        Series ``x, xdot, x_ref, tau, theta, theta_ref, error_m, orientation_error_rad, error_theta,
        work``; a run stopped by an error keeps everything up to the last completed sample.
    """
    s = ClosedLoopSettings.from_options(settings, **options)
    integrator, plant_sys, p_plant = _checked_parts(controller, plant, integrator, plant_parameters)
    n, m = plant.n_task, plant.n_actuators
    rng = np.random.default_rng(s.noise_seed)
    x0 = as_points(x0, n, "x0", batch=False)[0][0]
    xdot0 = np.zeros(n) if xdot0 is None else as_points(xdot0, n, "xdot0", batch=False)[0][0]
    plant.check_poses(x0[None, :], argument="x0")  # reach and limits: geometry, never a runtime parameter
    y = plant_sys.initial_state(x0, xdot0, p_plant)
    data = controller.create_data(x0)
    continuous = controller.period is None
    period = CONTINUOUS_OUTPUT_PERIOD if continuous else controller.period
    n_steps = check_loop(s, 0.0 if continuous else 1.0 / period, plant)
    rec = {k: [] for k in SERIES}  # lists of (rows, width) blocks
    # sampled control: one draw per control sample, drawn up front for the compiled loop
    noise = (rng.normal(scale=s.noise_std, size=(n_steps + 1, 2 * m)) if s.noise_std and not continuous
             else np.zeros((n_steps + 1, 2 * m)))
    sensors = Sensors(plant_sys, encoder_quantum(plant, s.encoder_counts), s.delay_periods, noise,
                      (lambda: rng.normal(scale=s.noise_std, size=2 * m)) if s.noise_std else None,
                      seen_by=controller.model)
    measure = sensors.seen
    watch = {}  # the loop's health, made when the clock starts
    record = _recorder(rec, data, plant_sys, sensors, watch)
    failure = None
    plant_steps = (None, None)
    compiled_loop = not continuous and controller.loop_update is not None
    build0 = time.perf_counter()
    if compiled_loop:  # build or load before the clock starts
        chunk = compiled_chunk(controller, plant_sys, integrator, s.delay_periods)
    build = time.perf_counter() - build0
    built0 = build_seconds()
    wall0 = time.perf_counter()
    reference0 = np.asarray(controller.reference(0.0)[0], dtype=float).ravel()
    health = watch["health"] = LoopHealth(s, plant, p_plant, np.linalg.norm(reference0[:3] - x0[:3]), wall0)
    period_integrator = health.period_integrator(integrator)
    t = 0.0
    try:
        if continuous or not compiled_loop:
            y, _, t = _python_loop(controller, data, plant_sys, p_plant, period_integrator, period, n_steps, y,
                                   continuous, measure, record, progress, health)
        else:
            y, _, t, *plant_steps = sampled_loop(chunk, controller, data, plant_sys, p_plant, period_integrator,
                                                  period, n_steps, y, noise, sensors, record, rec, progress, health)
            tau = controller.step(data, t, *measure(y, n_steps))
            record(t, y, tau, n_steps)
    except SrspmError as exc:
        failure = exc
    compiled_in_loop = build_seconds() - built0  # libraries the loop compiled on first use: build, not loop time
    wall = time.perf_counter() - wall0 - compiled_in_loop
    build += compiled_in_loop
    update_us = None
    if compiled_loop and failure is None:  # timed apart: the compiled loop never calls the update from Python
        update_us = controller.time_update(data, t, *sensors.fresh(y, min(int(round(t / period)), n_steps)),
                                           repeats=60)
    elif data.updates:
        update_us = 1e6 * data.update_time_s / data.updates
    if progress is not None:
        progress(s.duration)
    chunk_compiled = compiled_loop and chunk.compiled
    return _result(controller, data, plant, rec, s, failure, wall, build, update_us, compiled_loop, chunk_compiled,
                   plant_steps, continuous, period, name, info, p_plant)


def _checked_parts(controller, plant, integrator, plant_parameters):
    """The integrator (built from its settings), the plant's system and its runtime parameters' values, refused by
    argument when the controller is not set up or the parts do not fit together."""
    if not isinstance(controller, Controller):
        raise InputTypeError(f"expected a Controller, got {short(controller)}", argument="controller")
    controller.require_setup()
    if integrator is None or isinstance(integrator, SteppingIntegratorSettings):
        integrator = (integrator or SteppingIntegratorSettings()).build()
    if not isinstance(integrator, AdaptiveRK):
        raise InputError("tracking integrates between control samples with an AdaptiveRK (rkf45 or dopri5)",
                         argument="integrator")
    plant_sys = plant_of(plant)
    p_plant = plant_sys.defaults if plant_parameters is None else np.asarray(plant_parameters, dtype=float)
    if p_plant.shape != plant_sys.defaults.shape:
        raise InputError(f"expected {plant_sys.defaults.size} values for {list(plant.parameter_keys)}",
                         argument="plant_parameters")
    if controller.model.n_actuators != plant.n_actuators or controller.model.n_task != plant.n_task:
        raise InputError("the controller's model and the plant have different sizes", argument="plant")
    return integrator, plant_sys, p_plant


def _recorder(rec, data, plant_sys, sensors, watch):
    """``record(t, state, tau, k=None)``: one sample's series appended to ``rec`` (lists of blocks), checked by
    ``watch["health"]``; non-finite efforts refused with their time."""
    sense = plant_sys.sense
    positions = np.flatnonzero(plant_sys.model.mechanism.pose_indices < 3)  # the task's position coordinates

    def record(t, state, tau, k=None):
        if not np.all(np.isfinite(tau)):
            raise NumericalError(f"the controller gave non-finite efforts {short(tau.tolist())}", quantity="tau",
                                 time=t)
        x_ref, theta_ref = data.last_reference
        row = {"t": [t], **state_parts(plant_sys, state), "x_ref": x_ref,
               "tau": tau, "theta": np.asarray(sense(state)[0]).ravel(), "theta_ref": theta_ref,
               "measured": sensors.last if k is None else sensors.history[k], "work": [data.work[-1]]}
        for key in SERIES:
            rec[key].append(np.atleast_2d(np.asarray(row[key], dtype=float)))
        health = watch["health"]
        error = np.linalg.norm(np.asarray(x_ref)[positions] - state[positions])
        health.check(np.array([t]), np.atleast_2d(tau), np.array([error]))
        health.check_wall(t)

    return record


def _python_loop(controller, data, plant_sys, p_plant, integrator, period, n_steps, y, continuous, measure, record,
                 progress, health):
    """The loop in Python: the controller's step every period (or inside every right-hand side when continuous),
    the plant integrated between; returns the last state, step size and time."""
    def closed_loop(ti, yi):
        tau_i = controller.step(data, ti, *measure(yi))
        return np.asarray(plant_sys.rhs(ti, yi, plant_sys.inputs(tau_i, p_plant))).ravel()

    h, t = None, 0.0
    tau = controller.step(data, 0.0, *measure(y, None if continuous else 0))
    record(0.0, y, tau, None if continuous else 0)
    for k in range(n_steps):
        t0, t1 = k * period, (k + 1) * period
        if continuous:
            run = integrator.integrate(closed_loop, [t0, t1], y, h0=h, guard=plant_sys.guard)
        else:
            run = plant_sys.integrate_period(integrator, t0, t1, y, plant_sys.inputs(tau, p_plant), h)
        health.check_steps(t0, run.steps + run.rejected)  # the period's integrator gives up at that budget
        if run.failure is not None:
            raise run.failure
        y, h, t = run.y[-1], run.h_next, t1
        if not continuous and plant_sys.sample is not None:
            y, h = plant_sys.at_sample(y, plant_sys.inputs(tau, p_plant)), min(h, plant_sys.sample_step)
        tau = controller.step(data, t1, *measure(y, None if continuous else k + 1))
        record(t1, y, tau, None if continuous else k + 1)
        if progress is not None and k % 50 == 0:
            progress(t1)
    return y, h, t


def _machine_summary(plant, series, p_plant):
    """The real machine's summary entries, and its series ``current``, ``thetadot`` and ``friction`` (added to ``series``).

    ``energy_dissipated_J``: the friction's work; ``power_balance_residual`` [J]: the largest
    ``|E(t) - E(0) - (W_motor(t) - W_friction(t))|`` over the samples (zero but for the integration
    error: the energy the plant gains is what the motors put in less what friction takes);
    ``current_peak_A``: of the commanded efforts over ``G K_t``; ``motor_speed_peak_rad_s``:
    ``G max |theta_dot|``. Ideal actuators: no dissipation, the rest None.
    """
    out = {"energy_dissipated_J": 0.0, "power_balance_residual": None, "motor_work_J": None, "current_peak_A": None,
           "motor_speed_peak_rad_s": None}
    actuation = plant.actuation
    if not actuation.in_plant or not len(series["x"]):
        return out
    system = plant_of(plant)
    states = np.hstack([series["x"], series["xdot"], series["actuator"]])
    energy, thetadot, friction = (np.asarray(v, dtype=float) for v in system.monitor.map(len(states))(
        states.T, np.tile(np.asarray(p_plant, float).reshape(-1, 1), (1, len(states)))))
    energy, thetadot, friction = energy.ravel(), thetadot.T, friction.T
    layout = system.layout
    motor = series["actuator"][:, layout.index("motor_work") - 2 * plant.n_task]
    lost = series["actuator"][:, layout.index("friction_work") - 2 * plant.n_task]
    series["thetadot"], series["friction"] = thetadot, friction
    series["energy_J"], series["motor_work_J"], series["friction_work_J"] = energy, motor, lost
    out.update(energy_dissipated_J=float(lost[-1]), motor_work_J=float(motor[-1]),
               power_balance_residual=float(np.max(np.abs(energy - energy[0] - (motor - lost)))),
               motor_speed_peak_rad_s=float(actuation.gain * np.max(np.abs(thetadot))))
    if actuation.has_motor:
        series["current"] = series["tau"] / actuation.effort_per_amp
        out["current_peak_A"] = float(np.max(np.abs(series["current"])))
        out["current_limit_A"] = actuation.current_limit
    return out


def _watched(controller, plant, times, series):
    """The limits the run must respect (:func:`~srspm_ctrl.simulation.limits.watch_limits`): the plant's drives,
    the controller's ``tau_limit`` and the limits its reference was planned under."""
    plan_limits = (controller.reference.info or {}).get("limits")
    rates = series.get("thetadot")
    if rates is None and len(times) and (plant.actuation.speed_limit is not None or plan_limits is not None):
        rates = actuator_rates(plant, series["x"], series["xdot"])
    return watch_limits(plant, times, tau=series["tau"], thetadot=rates,
                        effort_limit=getattr(controller, "tau_limit", None), plan_limits=plan_limits)


def _result(controller, data, plant, rec, s, failure, wall, build, update_us, compiled_loop, chunk_compiled,
            plant_steps, continuous, period, name, info, p_plant):
    n = plant.n_task
    rec = {k: np.vstack(v) if v else np.zeros((0, 1)) for k, v in rec.items()}
    tt = rec.pop("t").ravel()
    series = dict(rec)
    series["work"] = series["work"].ravel().astype(int)
    if len(tt):
        series["error_m"], series["orientation_error_rad"] = plant.task_errors(series["x_ref"], series["x"])
        series["error_theta"] = series["theta_ref"] - series["theta"]
    else:
        for key, width in (("x", n), ("xdot", n), ("x_ref", n), ("tau", plant.n_actuators),
                           ("theta", plant.n_actuators), ("theta_ref", plant.n_actuators),
                           ("actuator", state_layout(plant).size - 2 * n), ("measured", 2 * plant.n_actuators)):
            series[key] = np.zeros((0, width))
        series["error_m"] = np.zeros(0)
        series["orientation_error_rad"] = np.zeros(0)
        series["error_theta"] = np.zeros((0, plant.n_actuators))
    err = series["error_m"]
    after = err[tt >= s.settle_time] if len(tt) else err
    ang = series["orientation_error_rad"]
    ang_after = ang[tt >= s.settle_time] if len(tt) else ang
    summary = {
        **(info or {}),
        "scenario": name,
        "model": controller.model.spec.name,
        "mechanism": plant.spec.mechanism,
        "plant_model": plant.spec.name,
        "plant_overrides": list(plant.spec.overrides),
        "kind": "tracking",
        "trajectory": controller.reference.name,
        "control_rate_hz": None if continuous else float(1.0 / period),
        "duration_s": float(s.duration),
        "simulated_s": float(tt[-1]) if len(tt) else 0.0,
        "wall_time_s": wall,
        "realtime_factor": float(tt[-1] / wall) if len(tt) and wall > 0 else None,
        "max_error_m": float(np.max(err)) if len(err) else None,
        "rms_error_m": float(np.sqrt(np.mean(err**2))) if len(err) else None,
        "settle_time_s": float(s.settle_time),
        "max_error_after_settle_m": float(np.max(after)) if len(after) else None,
        "final_error_m": float(err[-1]) if len(err) else None,
        "max_orientation_error_rad": float(np.max(ang)) if len(ang) else None,
        "max_orientation_error_after_settle_rad": float(np.max(ang_after)) if len(ang_after) else None,
        "stability_growth_rate": stability_growth_rate(tt, err),
        "max_wall_s": float(s.max_wall_s),
        **controller.summary(data),
        "peak_tau": float(np.max(np.abs(series["tau"]))) if len(tt) else None,
        **_machine_summary(plant, series, p_plant),
        "actuator_unit": plant.mechanism.actuator_unit,
        "controller_update_us": update_us,
        "compiled_loop": compiled_loop,
        "compiled_code": bool(compiled_loop and chunk_compiled),
        "build_s": build,
        "loop_s": wall,
        "plant_steps": plant_steps[0],
        "plant_rejected_steps": plant_steps[1],
        "noise_std": float(s.noise_std),
        "noise_seed": int(s.noise_seed),
        "plant_parameters": dict(zip(plant.parameter_keys, p_plant.tolist())) if plant.parameter_keys else None,
    }
    summary.update(stability_verdict(summary, failure, float(err[0]) if len(err) else None))
    if s.settle_time > s.duration:
        summary["notes"] = [f"the run ({s.duration:g} s) ends before its settle_time ({s.settle_time:g} s): the "
                            "after-settle metrics are null (no sample comes after settling)"]
    status, message = "completed", ""
    if failure is not None:
        status, message = "failed", str(failure)
        summary["stop"] = stop_record(failure, summary["simulated_s"])
    summary, status, message = limits_status(summary, status, message, _watched(controller, plant, tt, series))
    summary, status, message = finite_summary(summary, status, message)
    return SimulationResult("tracking", tt, series, summary, status=status, message=message,
                            meta={"model": controller.model, "plant": plant})


