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

import copy
import functools
import inspect
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..build.codegen import Recipe, build_seconds, compile_functions, selection_key
from ..control.base import UPDATE_OUTPUTS, Controller
from ..core.casadi_tools import BufferedFunction
from ..core.layout import Layout
from ..core.geometry import orientation_error
from ..core.inputs import as_points
from ..errors import InputError, InputTypeError, InstabilityError, NumericalError, SrspmError, WallTimeError, short
from ..spec.schema import REQUIRED, Settings, setting
from .integrators import AdaptiveRK, SteppingIntegratorSettings, stepper_layout
from .plant import plant_of, state_layout
from .limits import actuator_rates, limits_status, watch_limits
from .results import SimulationResult, finite_summary, stop_record
from .sensors import Sensors, encoder_quantum

__all__ = ["simulate_tracking", "ClosedLoopSettings", "closed_loop_chunk", "check_loop", "CHUNK", "MAX_PERIODS",
           "CONTINUOUS_OUTPUT_PERIOD", "record_bytes", "LoopHealth", "stability_growth_rate", "stability_verdict"]

CHUNK = 100  # control periods per call of the compiled loop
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


_ERROR_FLOOR = 0.01  # m: the error growth is measured from at least 1 cm (a start on the reference has none)
_EFFORT_FLOOR = 1.0  # N or N m: the effort bound's statics are at least this (a weightless model has a bound too)


class LoopHealth:
    """A closed loop's watch on itself: efforts, error growth, integration work and the wall clock.

    A loop that has gone unstable shows it long before it ends: its efforts leave every physical
    scale, its error grows by orders of magnitude, or its plant needs thousands of integration
    steps per control period (and the run grinds). Each check raises the named error that stops
    the run as failed, keeping what it computed, with the cause in words.

    Parameters
    ----------
    settings : ClosedLoopSettings
    model : Model
        The plant (its statics at home set the effort scale).
    parameters : (n_params,) array
        The plant's runtime parameters (empty for a numeric model).
    error0 : float
        Position error at the start [m].
    wall0 : float
        ``time.perf_counter()`` at the start of the run.
    """

    def __init__(self, settings, model, parameters, error0, wall0):
        self._model, self._parameters = model, np.asarray(parameters, float)
        self._statics = None
        self.unit = model.mechanism.actuator_unit
        self.error0 = float(error0)
        self.error_bound = settings.error_growth * max(self.error0, _ERROR_FLOOR)
        self.settings = settings
        self.deadline = wall0 + settings.max_wall_s
        self.peak_effort = 0.0

    @property
    def statics(self):
        """The largest effort that holds the plant still at its home pose [N or N m] (built on first use)."""
        if self._statics is None:
            self._statics = float(np.max(np.abs(_statics_at_home(self._model)(self._parameters))))
        return self._statics

    @property
    def effort_bound(self):
        """``effort_factor`` times the statics at home, at least ``effort_factor`` times 1 N (or N m)."""
        return self.settings.effort_factor * max(self.statics, _EFFORT_FLOOR)

    def check(self, t, tau, error):
        """Check recorded samples: times (k,), efforts (k, n_actuators), position errors (k,)."""
        if not len(t):
            return
        peaks = np.max(np.abs(tau), axis=1)
        self.peak_effort = max(self.peak_effort, float(np.max(peaks)))
        # below effort_factor x 1 N no bound can be crossed: the statics are not even built (a sane run's case)
        over_floor = self.peak_effort > self.settings.effort_factor * _EFFORT_FLOOR
        bad_effort = np.flatnonzero(peaks > self.effort_bound) if over_floor else np.zeros(0, dtype=int)
        bad_error = np.flatnonzero(error > self.error_bound)
        first = min([b[0] for b in (bad_effort, bad_error) if b.size], default=None)
        if first is None:
            return
        cause = "effort" if bad_effort.size and bad_effort[0] == first else "error"
        what = (f"efforts reached {peaks[first]:.3g} {self.unit}, more than {self.settings.effort_factor:g} times "
                f"the largest static effort at home ({self.statics:.3g} {self.unit})") if cause == "effort" else \
            f"efforts reached {peaks[first]:.3g} {self.unit}"
        raise InstabilityError(f"closed loop unstable: error grew from {self.error0:.2g} m to {error[first]:.2g} m "
                               f"in {t[first]:.3g} s; {what}", time=float(t[first]), cause=cause)

    def check_steps(self, t, steps):
        """A Python-integrated control period that needed ``steps`` (accepted and rejected) integration steps."""
        if steps >= self.settings.max_steps_per_period:
            raise InstabilityError(f"closed loop unstable or too stiff for its control rate: the plant needed more "
                                   f"than {self.settings.max_steps_per_period} integration steps in the control "
                                   f"period at t = {t:.4g} s (efforts reached {self.peak_effort:.3g} {self.unit})",
                                   time=float(t), cause="steps")

    def check_wall(self, t):
        if time.perf_counter() > self.deadline:
            raise WallTimeError(f"stopped after max_wall_s = {self.settings.max_wall_s:g} s of wall time, at "
                                f"t = {t:.4g} s of {self.settings.duration:g} s", time=float(t),
                                budget=self.settings.max_wall_s)

    def period_integrator(self, integrator):
        """A copy of ``integrator`` that gives up after the step budget of one control period."""
        capped = copy.copy(integrator)
        capped.max_steps = min(integrator.max_steps, self.settings.max_steps_per_period)
        return capped


@functools.lru_cache(maxsize=32)
def _statics_at_home(model):
    """``p -> tau`` holding the model still at its home pose, for any values of its runtime parameters."""
    x = ca.SX.sym("x", model.n_task)
    zero = ca.DM.zeros(model.n_task)
    params = model.parameters if model.parameter_keys else ca.SX.sym("p", 0)
    statics = ca.Function("statics", [x, params], [model.task_functions["inverse_dynamics"](x, zero, zero)])
    home = model.mechanism.home
    return lambda values: np.asarray(statics(home, values), dtype=float).ravel()


def stability_growth_rate(t, error, windows=8):
    """The error envelope's growth rate [1/s]: the slope of log(max error per window) against time.

    Negative for a loop whose error decays, about zero for a steady tracking error, positive for one
    that grows. None for fewer than three windows with samples.

    Parameters
    ----------
    t : (N,) array
        Sample times [s].
    error : (N,) array
        Position error [m].
    """
    t, error = np.asarray(t, float), np.asarray(error, float)
    if len(t) < 3 or not t[-1] > t[0]:
        return None
    edges = np.linspace(t[0], t[-1], windows + 1)
    centres, peaks = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (t >= lo) & (t <= hi)
        if inside.any() and np.all(np.isfinite(error[inside])):
            centres.append((lo + hi) / 2)
            peaks.append(np.log(max(float(np.max(error[inside])), 1e-15)))
    if len(centres) < 3:
        return None
    return float(np.polyfit(centres, peaks, 1)[0])


def stability_verdict(summary, failure, initial_error):
    """One verdict on a run's stability, with its evidence beside it (summary keys ``stability_verdict`` and
    ``stability_evidence``).

    The run decides, the linearised prediction informs: ``unstable`` when the loop's health stopped it as
    unstable, or when its position error ends above both its start and 1 cm while its envelope
    grows; ``stable`` when the error ends within its start (or the floor); ``undecided`` otherwise (a run cut
    short by something else, or no samples). A positive ``stability_growth_rate`` beside a bounded error is a
    steady tracking error settling from a smaller one, not a divergence; ``predicted_stable`` is the sampled
    loop linearised about the reference with the controller's own model, exact only where the plant is.
    """
    growth, final = summary.get("stability_growth_rate"), summary.get("final_error_m")
    bound = max(initial_error or 0.0, _ERROR_FLOOR)
    if isinstance(failure, InstabilityError):
        verdict = "unstable"
    elif final is None or (failure is not None and not isinstance(failure, InstabilityError)):
        verdict = "undecided"
    elif final <= bound:
        verdict = "stable"
    else:
        verdict = "unstable" if growth is not None and growth > 0 else "undecided"
    parts = []
    if final is not None:
        parts.append(f"the position error ends at {final:.3g} m (it started at {initial_error or 0.0:.3g} m; bounded "
                     f"means within {bound:.3g} m)")
    if growth is not None:
        parts.append(f"its envelope's growth rate is {growth:+.3g}/s" + (
            " (from a smaller error to a steady tracking error, not a divergence)"
            if growth > 0 and verdict == "stable" else ""))
    if summary.get("predicted_stable") is not None:
        parts.append(f"the linearised sampled loop predicts {'stable' if summary['predicted_stable'] else 'unstable'} "
                     f"(spectral radius {summary['predicted_spectral_radius']:.4g}; exact model, no delay)")
    if failure is not None:
        parts.append(f"the run stopped: {type(failure).__name__}")
    return {"stability_verdict": verdict, "stability_evidence": "; ".join(parts)}


def record_bytes(model):
    """Bytes recorded per control period of a run on ``model`` (its series)."""
    n, m = model.n_task, model.n_actuators
    return 8 * (1 + 2 * n + n + 3 * m + 1 + 4 + 2 * m + (state_layout(model).size - 2 * n))


def _record_layout(plant):
    """Rows of the compiled loop's records: the series, then the flags a period is checked by."""
    n, m = plant.model.n_task, plant.model.n_actuators
    return Layout([("t", 1), ("x", n), ("xdot", n), ("actuator", plant.n_state - 2 * n), ("x_ref", n), ("tau", m),
                   ("theta", m), ("theta_ref", m), ("measured", 2 * m), ("work", 1), ("clipped", 1), ("ok", 1),
                   ("finished", 1), ("status", 1)])


def _state_parts(plant, y):
    """The records' ``x``, ``xdot`` and ``actuator`` (the rest of the state: drives, works) of a plant state ``y``."""
    layout = plant.layout
    return {"x": layout.get(y, "x"), "xdot": layout.get(y, "xdot"), "actuator": y[layout.slice("xdot").stop:]}


def _loop_layout(plant, controller, delay=0):
    """The compiled loop's state: the plant's stepping state (:func:`stepper_layout`), the controller's memory and
    the ``delay`` last measurements the controller has not seen yet (oldest first)."""
    m = plant.model.n_actuators
    return stepper_layout(plant.n_state, extra=[("memory", controller.n_memory), ("delayed", (2 * m, delay))])


_SERIES = ("t", "x", "xdot", "actuator", "x_ref", "tau", "theta", "theta_ref", "measured", "work")


def closed_loop_chunk(controller, plant, integrator, periods=CHUNK, delay=0):
    """``periods`` zero-order-hold control periods as one CasADi loop (to be compiled).

    Parameters
    ----------
    controller : Controller
        Set up, with a compiled ``update`` of the controller.
    plant : Plant
    integrator : AdaptiveRK
    periods : int
        Periods per call.
    delay : int
        Control periods by which the controller's measurements are late (a buffer in the loop state).

    Returns
    -------
    casadi.Function
        ``(z, t, noise, params, period, plant_params, quantum) -> (z_all, records)`` with
        ``z = [rk state (5 + n_state), memory, delayed measurements]``, ``t`` (1, periods) the period
        start times, ``noise`` (2 n_actuators, periods), ``params`` the controller's parameters,
        ``period`` the control period [s], ``plant_params`` the plant's runtime parameters,
        ``quantum`` the encoder's resolution of the actuator positions [m or rad] (0: none),
        ``records`` (r, periods) with the rows of the record layout. Everything a study varies is an
        input: one compiled loop serves every gain, limit, rate, noise level, encoder and plant mass.
    """
    return _periods_loop(control_period_function(controller, plant, integrator, delay),
                         _chunk_name(controller, plant, delay), periods)


def control_period_function(controller, plant, integrator, delay=0):
    """One zero-order-hold control period of :func:`closed_loop_chunk`: ``(z, t, noise, params, period,
    plant_params, quantum) -> (z_next, record)`` (MX), ``t`` the period's start time [s]."""
    model = plant.model
    m = model.n_actuators
    guard = plant.guard
    state = _loop_layout(plant, controller, delay)
    n_rk = state.slice("memory").start
    z = ca.MX.sym("z", state.size)
    t = ca.MX.sym("t")
    noise = ca.MX.sym("noise", 2 * m)
    params = ca.MX.sym("params", controller.parameters.size)
    period = ca.MX.sym("period")
    plant_params = ca.MX.sym("plant_params", model.parameters.numel())
    quantum = ca.MX.sym("quantum")
    z_rk, memory, y = z[:n_rk], state.get(z, "memory"), state.get(z, "y")
    sensors = Sensors(plant, delay=delay)
    theta_true = plant.sense(y)[0]
    fresh = sensors.measure(y, noise, quantum)
    seen, delayed_next = sensors.shift(state.get(z, "delayed") if delay else None, fresh)
    out = dict(zip(UPDATE_OUTPUTS, controller.update(t, seen[:m], seen[m:], memory, params)))
    t_out = t + period
    u = ca.vertcat(out["tau"], plant_params)
    z_after = integrator.attempts_expression(plant.rhs, z_rk, t_out, u, guard)
    if plant.sample is not None:  # the next sample's state (the current loop's lag moves on)
        y_slice, i_h = state.slice("y"), state.index("h")
        z_after = ca.vertcat(z_after[:i_h], ca.fmin(z_after[i_h], plant.sample_step), z_after[i_h + 1:y_slice.start],
                             plant.sample(z_after[y_slice], u), z_after[y_slice.stop:])
    records = _record_layout(plant).pack(
        t=t, **_state_parts(plant, y), x_ref=out["x_ref"], tau=out["tau"], theta=theta_true,
        theta_ref=out["theta_ref"], measured=fresh, work=out["work"], clipped=out["clipped"], ok=out["ok"],
        finished=state.get(z_after, "t") >= t_out, status=state.get(z_after, "status"))
    one = ca.Function("control_period", [z, t, noise, params, period, plant_params, quantum],
                      [ca.vertcat(z_after, out["memory_next"], delayed_next), records], list(_CHUNK_INPUTS),
                      ["z_next", "record"])
    return one


_CHUNK_INPUTS = ("z", "t", "noise", "params", "period", "plant_params", "quantum")


def _chunk_name(controller, plant, delay):
    model = plant.model
    tag = ("" if not model.parameter_keys else "_parametric") + (f"_delay{delay}" if delay else "")
    return f"closed_loop_{controller.update.name()}_{model.spec.name}{tag}"


def _periods_loop(one, name, periods):
    """``periods`` calls of one period's Function ``one`` in a row: the inputs that do not change along the
    chunk (the parameters, the period, the plant's parameters, the encoder's quantum) given once."""
    loop = one.mapaccum("control_periods", periods, [0], [0])
    z0, ts = ca.MX.sym("z", one.size1_in(0)), ca.MX.sym("t", 1, periods)
    ns, ps = ca.MX.sym("noise", one.size1_in(2), periods), ca.MX.sym("params", one.size1_in(3))
    dt, pp = ca.MX.sym("period"), ca.MX.sym("plant_params", one.size1_in(5))
    qq = ca.MX.sym("quantum")
    z_all, rec = loop(z0, ts, ns, ca.repmat(ps, 1, periods), ca.repmat(dt, 1, periods), ca.repmat(pp, 1, periods),
                      ca.repmat(qq, 1, periods))
    return ca.Function(name, [z0, ts, ns, ps, dt, pp, qq], [z_all, rec], list(_CHUNK_INPUTS), ["z_all", "records"])


_CHUNKS = {}


def compiled_chunk(controller, plant, integrator, delay=0):
    """The compiled loop of :func:`closed_loop_chunk`, built once per controller update, plant and integrator.

    Keyed on the controller's update Function (shared by :meth:`~srspm_ctrl.control.base.Controller.with_settings`
    copies), the plant, the integrator's method and tolerances and the compiler selection: a new
    gain, limit, rate, noise level or plant parameter value reuses it.
    """
    key = (id(controller.update), id(plant), integrator.method, integrator.rtol, integrator.atol, integrator.attempts,
           selection_key(controller.codegen), int(delay))
    if key not in _CHUNKS:
        # the chunk is its period's Function repeated: keyed by that Function and the repeating code, it is
        # loaded from the cache without building the repetition (60 ms of the 100 periods' calls)
        one = control_period_function(controller, plant, integrator, delay=int(delay))
        name = _chunk_name(controller, plant, int(delay))
        definition = "\0".join([one.serialize(), str(CHUNK), str(_CHUNK_INPUTS), inspect.getsource(_periods_loop)])
        recipe = Recipe((name,), definition, lambda: [_periods_loop(one, name, CHUNK)])
        compiled = compile_functions(recipe, name, controller.codegen,
                                     spec_digest=controller.model.spec.digest() + plant.model.spec.digest())
        buffered = BufferedFunction(compiled[name])

        def call(z, t, noise, params, period, plant_params, quantum):
            z_all, records = buffered(z, t, noise, params, period, plant_params, quantum)
            return z_all.copy(), records.copy()

        call.compiled = compiled.compiled
        _CHUNKS[key] = (controller.update, plant, call)  # holds the update and the plant: their ids stay unique
    return _CHUNKS[key][2]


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
    n, m = plant.n_task, plant.n_actuators
    if controller.model.n_actuators != m or controller.model.n_task != n:
        raise InputError("the controller's model and the plant have different sizes", argument="plant")
    rng = np.random.default_rng(s.noise_seed)
    x0 = as_points(x0, n, "x0", batch=False)[0][0]
    xdot0 = np.zeros(n) if xdot0 is None else as_points(xdot0, n, "xdot0", batch=False)[0][0]
    plant.check_poses(x0[None, :], argument="x0")  # reach and limits: geometry, never a runtime parameter
    y = plant_sys.initial_state(x0, xdot0, p_plant)
    data = controller.create_data(x0)
    continuous = controller.period is None
    period = CONTINUOUS_OUTPUT_PERIOD if continuous else controller.period
    n_steps = check_loop(s, 0.0 if continuous else 1.0 / period, plant)
    rec = {k: [] for k in _SERIES}  # lists of (rows, width) blocks
    # sampled control: one draw per control sample, drawn up front for the compiled loop
    noise = (rng.normal(scale=s.noise_std, size=(n_steps + 1, 2 * m)) if s.noise_std and not continuous
             else np.zeros((n_steps + 1, 2 * m)))
    sense = plant_sys.sense
    sensors = Sensors(plant_sys, encoder_quantum(plant, s.encoder_counts), s.delay_periods, noise,
                      (lambda: rng.normal(scale=s.noise_std, size=2 * m)) if s.noise_std else None)
    measure = sensors.seen

    def record(t, state, tau, k=None):
        if not np.all(np.isfinite(tau)):
            raise NumericalError(f"the controller gave non-finite efforts {short(tau.tolist())}", quantity="tau",
                                 time=t)
        x_ref, theta_ref = data.last_reference
        row = {"t": [t], **_state_parts(plant_sys, state), "x_ref": x_ref,
               "tau": tau, "theta": np.asarray(sense(state)[0]).ravel(), "theta_ref": theta_ref,
               "measured": sensors.last if k is None else sensors.history[k], "work": [data.work[-1]]}
        for key in _SERIES:
            rec[key].append(np.atleast_2d(np.asarray(row[key], dtype=float)))
        health.check(np.array([t]), np.atleast_2d(tau), np.array([np.linalg.norm(np.asarray(x_ref)[:3] - state[:3])]))
        health.check_wall(t)

    failure = None
    h = None
    plant_steps = (None, None)
    compiled_loop = not continuous and controller.loop_update is not None
    build0 = time.perf_counter()
    if compiled_loop:  # build or load before the clock starts
        chunk = compiled_chunk(controller, plant_sys, integrator, s.delay_periods)
    build = time.perf_counter() - build0
    built0 = build_seconds()
    wall0 = time.perf_counter()
    reference0 = np.asarray(controller.reference(0.0)[0], dtype=float).ravel()
    health = LoopHealth(s, plant, p_plant, np.linalg.norm(reference0[:3] - x0[:3]), wall0)
    period_integrator = health.period_integrator(integrator)
    t = 0.0
    try:
        if continuous or not compiled_loop:
            def closed_loop(ti, yi):
                tau_i = controller.step(data, ti, *measure(yi))
                return np.asarray(plant_sys.rhs(ti, yi, plant_sys.inputs(tau_i, p_plant))).ravel()

            tau = controller.step(data, 0.0, *measure(y, None if continuous else 0))
            record(0.0, y, tau, None if continuous else 0)
            for k in range(n_steps):
                t0, t1 = k * period, (k + 1) * period
                if continuous:
                    run = period_integrator.integrate(closed_loop, [t0, t1], y, h0=h, guard=plant_sys.guard)
                else:
                    run = period_integrator.integrate(plant_sys.rhs, [t0, t1], y,
                                                      params=plant_sys.inputs(tau, p_plant), h0=h,
                                                      guard=plant_sys.guard)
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
        else:
            y, h, t, *plant_steps = _sampled_loop(chunk, controller, data, plant_sys, p_plant, period_integrator,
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
        series["error_m"] = np.linalg.norm(series["x_ref"][:, :3] - series["x"][:, :3], axis=1)
        series["orientation_error_rad"] = orientation_error(series["x_ref"][:, 3:n], series["x"][:, 3:n])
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


def _sampled_loop(chunk, controller, data, plant, p_plant, integrator, period, n_steps, y, noise, sensors, record,
                  rec, progress, health):
    """Zero-order-hold periods ``0 .. n_steps - 1``: compiled chunks, a Python period where a chunk flags one.

    A period is flagged when the controller's update reports ``ok = 0`` (e.g. its FK needs more
    Newton steps than compiled), the plant needed more step attempts than compiled, crossed its
    guard, or a value is not finite; that period is redone by the controller's :meth:`step` and
    the integrator from the state at its start.

    Returns
    -------
    y, h, t
        Plant state, next step size and time after the last period.
    steps, rejected : int
        Plant integration steps accepted and rejected.
    """
    layout = _record_layout(plant)
    state = _loop_layout(plant, controller, sensors.delay)

    def start(t, h, y, k):
        return state.pack(t=t, h=h, steps=0.0, rejected=0.0, status=AdaptiveRK.STATUS_OK, y=y, memory=data.memory,
                          delayed=sensors.buffer(k))

    sensors.fresh(y, 0)  # what the first periods' controller sees while its measurements are late
    z = start(0.0, period * 1e-2, y, 0)
    col = {name: layout.slice(name) for name in layout.names}
    i_h, i_steps, i_rejected = state.index("h"), state.index("steps"), state.index("rejected")

    def _python_period(k, z):
        """Period ``k`` by the controller's step and the integrator, from the loop state ``z`` at its start;
        returns the next loop state and the plant steps accepted and rejected (with those ``z`` counted)."""
        t_k = k * period
        y, h = state.get(z, "y"), z[i_h]
        tau = controller.step(data, t_k, *sensors.seen(y, k))
        record(t_k, y, tau, k)
        u = plant.inputs(tau, p_plant)
        run = integrator.integrate(plant.rhs, [t_k, t_k + period], y, params=u, h0=h, guard=plant.guard)
        health.check_steps(t_k, run.steps + run.rejected)  # the period's integrator gives up at that budget
        if run.failure is not None:
            raise run.failure
        if not np.all(np.isfinite(run.y[-1])):
            raise NumericalError("the plant state is not finite", quantity="y", time=t_k + period)
        h_next = run.h_next if plant.sample is None else min(run.h_next, plant.sample_step)
        return (start(t_k + period, h_next, plant.at_sample(run.y[-1], u), k + 1), int(z[i_steps]) + run.steps,
                int(z[i_rejected]) + run.rejected)
    k = steps = rejected = 0
    python_periods = 0  # periods to run one by one in Python before the next compiled chunk
    streak = 0  # consecutive chunks that gave up within their first tenth
    while k < n_steps:
        if python_periods:  # a stretch the compiled chunks keep flagging: one period at a time, no wasted chunk
            z, s_k, r_k = _python_period(k, z)
            steps, rejected, k, python_periods = steps + s_k, rejected + r_k, k + 1, python_periods - 1
            health.check_wall(k * period)
            continue
        count = min(CHUNK, n_steps - k)
        idx = np.minimum(np.arange(k, k + CHUNK), n_steps)
        z_all, records = chunk(z, (k + np.arange(CHUNK)) * period, noise[idx].T, controller.parameters, period, p_plant,
                               sensors.quantum)
        z_all = z_all.reshape(-1, CHUNK, order="F")
        r = records.reshape(-1, CHUNK, order="F").T[:count]
        ok = ((r[:, col["finished"]][:, 0] == 1) & (r[:, col["status"]][:, 0] == AdaptiveRK.STATUS_OK)
              & (r[:, col["ok"]][:, 0] == 1) & np.all(np.isfinite(r), axis=1))
        bad = int(np.argmin(ok)) if not ok.all() else count
        for key in _SERIES:
            rec[key].append(r[:bad, col[key]].copy())
        sensors.store(k, r[:bad, col["measured"]])
        health.check(r[:bad, col["t"]][:, 0], r[:bad, col["tau"]],
                     np.linalg.norm(r[:bad, col["x_ref"]][:, :3] - r[:bad, col["x"]][:, :3], axis=1))
        work = np.concatenate([[z[i_steps] + z[i_rejected]], z_all[i_steps, :bad] + z_all[i_rejected, :bad]])
        if bad:
            health.check_steps(float(r[int(np.argmax(np.diff(work))), col["t"]][0]), float(np.max(np.diff(work))))
            z = z_all[:, bad - 1].copy()
            controller.absorb(data, state.get(z, "memory"), r[:bad, col["clipped"]][:, 0], r[:bad, col["work"]][:, 0],
                              (r[bad - 1, col["x_ref"]], r[bad - 1, col["theta_ref"]]))
        k += bad
        if bad < count:  # redo period k in Python from the state at its start
            z, s_k, r_k = _python_period(k, z)
            steps, rejected, k = steps + s_k, rejected + r_k, k + 1
            streak = streak + 1 if bad < CHUNK // 10 else 0
            if streak >= 2:  # chunk after chunk gives up at once: step the next stretch in Python
                python_periods, streak = CHUNK, 0
        health.check_wall(k * period)
        if progress is not None:
            progress(k * period)
    return state.get(z, "y").copy(), z[i_h], n_steps * period, steps + int(z[i_steps]), rejected + int(z[i_rejected])
