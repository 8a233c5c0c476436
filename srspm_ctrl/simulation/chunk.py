"""The compiled closed loop: ``CHUNK`` zero-order-hold control periods as one CasADi Function, and the loop of chunks.

One period senses the plant (noise, encoder quantum, delay), calls the controller's update, steps the
plant's integrator between samples and records the period; :func:`closed_loop_chunk` repeats it
``CHUNK`` times. :func:`compiled_chunk` compiles it once per controller update, plant and integrator
(everything a study varies is an input), and :func:`sampled_loop` runs the chunks, redoing in Python a
period a chunk flags.
"""

import inspect

import casadi as ca
import numpy as np

from ..build.codegen import Recipe, compile_functions, selection_key
from ..control.base import UPDATE_OUTPUTS
from ..core.casadi_tools import BufferedFunction
from ..core.layout import Layout
from ..errors import NumericalError
from .integrators import AdaptiveRK, stepper_layout
from .plant import state_layout
from .sensors import Sensors

__all__ = ["closed_loop_chunk", "control_period_function", "compiled_chunk", "sampled_loop", "record_bytes",
           "state_parts", "CHUNK", "SERIES"]

CHUNK = 100  # control periods per call of the compiled loop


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


def state_parts(plant, y):
    """The records' ``x``, ``xdot`` and ``actuator`` (the rest of the state: drives, works) of a plant state ``y``."""
    layout = plant.layout
    return {"x": layout.get(y, "x"), "xdot": layout.get(y, "xdot"), "actuator": y[layout.slice("xdot").stop:]}


def _loop_layout(plant, controller, delay=0):
    """The compiled loop's state: the plant's stepping state (:func:`stepper_layout`), the controller's memory and
    the ``delay`` last measurements the controller has not seen yet (oldest first)."""
    m = plant.model.n_actuators
    return stepper_layout(plant.n_state, extra=[("memory", controller.n_memory), ("delayed", (2 * m, delay))])


SERIES = ("t", "x", "xdot", "actuator", "x_ref", "tau", "theta", "theta_ref", "measured", "work")
"""The series a tracking run records, in its records' order."""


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
    sensors = Sensors(plant, delay=delay, seen_by=controller.model)
    theta_true = plant.sense(y)[0]
    fresh = sensors.measure(y, noise, quantum)
    seen, delayed_next = sensors.shift(state.get(z, "delayed") if delay else None, fresh)
    out = dict(zip(UPDATE_OUTPUTS, controller.update(t, seen[:m], seen[m:], memory, params)))
    t_out = t + period
    u = ca.vertcat(out["tau"], plant_params)
    y_slice, i_h = state.slice("y"), state.index("h")
    if plant.fold is None:
        z_after = integrator.attempts_expression(plant.rhs, z_rk, t_out, u, guard)
    else:  # the lag's transient folded out of the period (Plant.fold), the state back in the plant's coordinates
        folded, data = plant.fold.enter_function(y, u)
        z_in = ca.vertcat(z_rk[:y_slice.start], folded, z_rk[y_slice.stop:])
        z_after = integrator.attempts_expression(plant.fold.rhs, z_in, t_out, data, guard)
        z_after = ca.vertcat(z_after[:y_slice.start], plant.fold.leave_function(z_after[y_slice], data),
                             z_after[y_slice.stop:])
    if plant.sample is not None:  # the next sample's state (the current loop's lag moves on)
        z_after = ca.vertcat(z_after[:i_h], ca.fmin(z_after[i_h], plant.sample_step), z_after[i_h + 1:y_slice.start],
                             plant.sample(z_after[y_slice], u), z_after[y_slice.stop:])
    records = _record_layout(plant).pack(
        t=t, **state_parts(plant, y), x_ref=out["x_ref"], tau=out["tau"], theta=theta_true,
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




def sampled_loop(chunk, controller, data, plant, p_plant, integrator, period, n_steps, y, noise, sensors, record,
                  rec, progress, health):
    """Zero-order-hold periods ``0 .. n_steps - 1``: compiled chunks, a Python period where a chunk flags one.

    A period is flagged when the controller's update reports ``ok = 0`` (e.g. its FK needs more
    Newton steps than compiled), the plant needed more step attempts than compiled, crossed its
    guard, or a value is not finite; that period is redone by the controller's
    :meth:`~srspm_ctrl.control.base.Controller.step` and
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
        run = plant.integrate_period(integrator, t_k, t_k + period, y, u, h)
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
        for key in SERIES:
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
