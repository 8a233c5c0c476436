"""The simulated manipulator as a system from functions (python-control ``nlsys`` style).

A :class:`Plant` is built from a model's task-space mapping: the state ``y = (x, xdot)``, the
right-hand side ``ydot = rhs(t, y, u)`` with ``u = (tau, p)`` (the actuator efforts and the
model's runtime parameters, none for a numeric model), the actuator sensors
``(theta, thetadot) = sense(y)`` and a :class:`~srspm_ctrl.simulation.integrators.Guard` that stops a
run when the pose leaves the model's reach or crosses a joint limit. The plant's model may differ
from a controller's (model mismatch); a parametric plant
(:class:`~srspm_ctrl.dynamics.model.Model` with ``parameters``) is one compiled plant for every
value of its masses, inertias and COMs.
"""

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..core.layout import Layout
from ..errors import KinematicsError, LimitError
from .integrators import Guard

__all__ = ["Plant", "PeriodFold", "plant_of", "second_order_rhs", "pose_guard", "state_layout", "produced_effort",
           "clipped_command", "FOLDED_FIRST_STEP"]


def second_order_rhs(name, forward_dynamics):
    """``(t, y, tau) -> ydot`` with ``y = (s, sdot)`` of a forward-dynamics Function ``(s, sdot, tau) -> sddot``."""
    n = forward_dynamics.size1_in(0)
    t = ca.SX.sym("t")
    y = ca.SX.sym("y", 2 * n)
    tau = ca.SX.sym("tau", forward_dynamics.size1_in(2))
    return ca.Function(name, [t, y, tau], [ca.vertcat(y[n:], forward_dynamics(y[:n], y[n:], tau))],
                       ["t", "y", "tau"], ["ydot"])


def pose_guard(model, width=None):
    """A guard on the pose ``y[:n_task]``: the smallest pose margin (reach and joint limits).

    Its error names what was crossed, the value and the bound, at the time of the step.

    Parameters
    ----------
    model : Model
    width : int, optional
        Length of the state the guard takes (default ``2 n_task``).
    """
    n = model.n_task
    y = ca.SX.sym("y", width or 2 * n)
    margins = model.pose_margins_expression(y[:n])
    fn = ca.Function(f"pose_guard_{model.spec.name}", [y], [ca.mmin(margins)], ["y"], ["margin"])

    def error(t, state):
        pose = np.asarray(state[:n], dtype=float)
        problem = model.pose_problems(pose[None, :])
        if problem is None:  # at the boundary to round-off: report the smallest margin
            return KinematicsError("the pose reached the edge of the model's reach or limits", time=t, pose=pose)
        _, index, message = problem
        what, side = model.margin_names[index]
        if what == "reach":
            return KinematicsError(message, time=t, pose=pose)
        name, lower, upper, _ = model.limit_table[what]
        value = float(np.asarray(model.task_functions["limits"](pose)).ravel()[what])
        return LimitError(message, limit=name, value=value, bound=lower if side == "lower" else upper, time=t,
                          pose=pose)

    return Guard(fn, error)


@dataclass(frozen=True)
class Plant:
    """A manipulator simulated in task space.

    Attributes
    ----------
    model : Model
    rhs : casadi.Function
        ``(t, y (n_state,), u (n_actuators + n_params,)) -> ydot`` with ``u = (tau, p)``: ``tau`` the
        commanded actuator efforts.
    sense : casadi.Function
        ``y -> (theta, thetadot)``: the actuator sensors (closed-form IK and the velocity map).
    guard : Guard
        Pose margins of the state; negative past the model's reach or a joint limit.
    layout : Layout
        The state's parts: ``x``, ``xdot`` and, for a model whose actuators have friction or drives
        (:attr:`~srspm_ctrl.mechanisms.actuation.Actuation.in_plant`), ``motor_work`` and ``friction_work`` [J]
        (the integrals of ``theta_dot' tau_produced`` and ``theta_dot' f(theta_dot)``, for the power
        balance) and, when the current loop lags, ``effort`` (the produced efforts at the last
        control sample) and ``clock`` (the time since it [s]).
    sample : casadi.Function or None
        ``(y, u) -> y`` at a control sample of a lagging current loop: the produced efforts move on to
        their value now and the clock restarts (None: nothing to do). Under a zero-order hold the
        command ``c`` is constant between samples, so the lag has the exact solution
        ``tau(t) = c + (tau_k - c) exp(-2 pi f_c (t - t_k))``, which the right-hand side evaluates.
    fold : PeriodFold or None
        A lagging current loop's transient folded out of the period's state (see :class:`PeriodFold`): what the
        closed loops integrate each control period instead of ``rhs``, so that the integrator takes the steps
        the mechanics needs rather than resolving the lag's time constant.
    initial : casadi.Function or None
        ``(x, xdot, p) -> y0`` of a plant with real actuators: the produced efforts start at what holds
        the start state (inverse dynamics plus friction), the works at zero. None: ``y0 = (x, xdot)``.
    monitor : casadi.Function or None
        ``(y, p) -> (E, thetadot, friction)`` of a plant with real actuators: the mechanical energy
        (rotors included) [J], the actuator rates and the efforts lost to friction and damping
        (:meth:`~srspm_ctrl.dynamics.model.Model.resisting_efforts_expression`), for the power balance.
    """

    model: object
    rhs: ca.Function
    sense: ca.Function
    guard: Guard
    layout: object = None
    initial: ca.Function = None
    monitor: ca.Function = None
    sample: ca.Function = None
    fold: "PeriodFold" = None

    @property
    def sample_step(self):
        """The first trial step after a control sample of a lagging current loop [s]: the lag's time constant
        times :data:`FOLDED_FIRST_STEP` where the transient is folded out, else the time constant itself.

        The command changes at the sample and what is left of the lag's transient starts again; a step carried
        over from the end of the last period (where the transient had died out) would be rejected.
        """
        constant = 1.0 / (2 * np.pi * self.model.actuation.current_bandwidth)
        return constant * (FOLDED_FIRST_STEP if self.fold is not None else 1.0)

    def integrate_period(self, integrator, t0, t1, y, u, h0=None):
        """One zero-order-hold control period ``[t0, t1]`` from ``y`` under the held ``u``, through the fold when
        there is one; returns the :class:`~srspm_ctrl.simulation.integrators.IntegrationResult` with its states
        (``y``, ``y_last``) in the plant's own coordinates."""
        if self.fold is None:
            return integrator.integrate(self.rhs, [t0, t1], y, params=u, h0=h0, guard=self.guard)
        folded, data = self.fold.enter(y, u)
        run = integrator.integrate(self.fold.rhs, [t0, t1], folded, params=data, h0=h0, guard=self.guard)
        run.y = np.array([self.fold.leave(row, data) for row in np.atleast_2d(run.y)])
        if run.y_last is not None:
            run.y_last = self.fold.leave(run.y_last, data)
        return run

    def at_sample(self, y, u):
        """The state after a control sample (see ``sample``); unchanged without a lagging current loop."""
        if self.sample is None:
            return y
        return np.asarray(self.sample(y, u), dtype=float).ravel()

    @property
    def n_state(self):
        return self.layout.size

    def initial_state(self, x0, xdot0, parameters=None, hold=True):
        """The state ``y0`` (n_state,) at pose ``x0`` and rates ``xdot0``; ``hold=False`` starts the efforts at zero."""
        base = np.concatenate([np.asarray(x0, float), np.asarray(xdot0, float)])
        if self.initial is None:
            return base
        p = self.defaults if parameters is None else np.asarray(parameters, dtype=float)
        y0 = np.asarray(self.initial(x0, xdot0, p), dtype=float).ravel()
        if not hold and "effort" in self.layout.names:
            y0[self.layout.slice("effort")] = 0.0
        return y0

    @property
    def defaults(self):
        """The runtime parameters' default values (n_params,): the model's own (empty for a numeric model)."""
        return self.model.parameter_defaults

    def inputs(self, tau, parameters=None):
        """The held input ``u = (tau, p)`` of ``rhs`` (``parameters`` default: :attr:`defaults`)."""
        p = self.defaults if parameters is None else np.asarray(parameters, dtype=float)
        return np.concatenate([np.asarray(tau, dtype=float), p])


FOLDED_FIRST_STEP = 3.0
"""The first trial step after a sample of a folded lag, in lag time constants (3: the fewest step attempts on the
electric SRSPM's circle, 3,760, against 3,778 at 4, 4,589 at 5 and 5,932 at 6)."""


@dataclass(frozen=True)
class PeriodFold:
    """A lagging current loop's transient folded out of one control period's state (an exponential change of
    variables).

    Over a period the produced effort is ``c + D exp(-s/T)`` (``c`` the clipped command, ``D`` the produced
    effort at the sample less ``c``, ``s`` the time since the sample, ``T`` the lag's time constant), and the
    task-space forward dynamics is affine in the effort: ``x_ddot = f(x, x_dot) + B(x) tau``. The state is
    integrated in the variables ``w = x_dot + (v T - k T^2) exp(-s/T)`` and ``W = W_motor + m T exp(-s/T)``,
    with ``v = B(x_k) D``, ``m = theta_dot_k' D`` and ``k = (d x_ddot / d x_dot)_k v`` fixed at the sample: their
    rates are the plant's less ``(v - k T) exp(-s/T)`` and ``m exp(-s/T)``. That cancels the transient's fast
    part at the sample, and to first order the velocity-dependent forces' (Coriolis, friction) response to the
    velocity's own transient; what is left, ``(B(x) - B(x_k)) D exp(-s/T)`` and the second order, is smaller by
    the motion over a time constant. The pose and every other part of the state are the plant's own, so its
    guard holds as it is. The lag itself is still exact: it is the same state, written differently.

    Attributes
    ----------
    rhs : casadi.Function
        ``(t, y_folded, data) -> ydot_folded``.
    enter_function : casadi.Function
        ``(y, u) -> (y_folded, data)`` at a sample (``data = (u, v, m, k)``: the held input and the fold's numbers).
    leave_function : casadi.Function
        ``(y_folded, data) -> y``: the plant's state at the folded state's time (its clock).
    """

    rhs: ca.Function
    enter_function: ca.Function
    leave_function: ca.Function

    def enter(self, y, u):
        """``enter_function`` on numbers: ``(y_folded (n_state,), data)``."""
        folded, data = self.enter_function(y, u)
        return np.asarray(folded, dtype=float).ravel(), np.asarray(data, dtype=float).ravel()

    def leave(self, y, data):
        """``leave_function`` on numbers: the plant's state (n_state,)."""
        return np.asarray(self.leave_function(y, data), dtype=float).ravel()


def _period_fold(model, layout, rhs, n_inputs):
    """The :class:`PeriodFold` of a lagging plant (``rhs`` its right-hand side, ``n_inputs`` the size of ``u``)."""
    tf = model.task_functions
    n, m = model.n_task, model.n_actuators
    constant = 1.0 / (2 * np.pi * model.actuation.current_bandwidth)
    y, u = ca.SX.sym("y", layout.size), ca.SX.sym("u", n_inputs)
    now = layout.unpack(y)
    x, xd = now["x"], now["xdot"]
    transient = now["effort"] - clipped_command(model.actuation, u[:m])
    # B(x) D: the forward dynamics is affine in the effort, so the difference of two calls is its effort term
    v = tf["forward_dynamics"](x, xd, transient) - tf["forward_dynamics"](x, xd, ca.DM.zeros(m))
    work = ca.dot(tf["actuator_jacobian"](x) @ xd, transient)
    if model.parameters.numel():
        v, work = (ca.substitute(e, model.parameters, u[m:]) for e in (v, work))
    # the velocity-dependent forces' (Coriolis, friction) response to the velocity's own transient, -v T exp(-s/T),
    # to first order: k = d(x_ddot)/d(x_dot) v at the sample
    k = ca.jtimes(layout.unpack(rhs(0, y, u))["xdot"], xd, v)
    data = ca.vertcat(u, v, work, k)
    # at the sample the clock is zero: exp(-s/T) = 1
    folded = layout.pack(**dict(now, xdot=xd + v * constant - k * constant**2,
                                motor_work=now["motor_work"] + work * constant))
    enter = ca.Function("lag_fold_enter", [y, u], [folded, data], ["y", "u"], ["y_folded", "data"])
    yf, d = ca.SX.sym("y_folded", layout.size), ca.SX.sym("data", data.numel())
    parts = layout.unpack(yf)
    v, work, k = d[n_inputs:n_inputs + n], d[n_inputs + n], d[n_inputs + n + 1:]
    decay = ca.exp(-parts["clock"] / constant)
    plant_state = layout.pack(**dict(parts, xdot=parts["xdot"] - (v * constant - k * constant**2) * decay,
                                     motor_work=parts["motor_work"] - work * constant * decay))
    leave = ca.Function("lag_fold_leave", [yf, d], [plant_state], ["y_folded", "data"], ["y"])
    t = ca.SX.sym("t")
    rates = layout.unpack(rhs(t, plant_state, d[:n_inputs]))
    folded_rates = layout.pack(**dict(rates, xdot=rates["xdot"] - (v - k * constant) * decay,
                                      motor_work=rates["motor_work"] - work * decay))
    fold_rhs = ca.Function("task_rhs_folded", [t, yf, d], [folded_rates], ["t", "y", "u"], ["ydot"])
    return PeriodFold(fold_rhs, enter, leave)


def state_layout(model):
    """The plant state's :class:`~srspm_ctrl.core.layout.Layout` for ``model`` (see :class:`Plant`)."""
    n, m = model.n_task, model.n_actuators
    parts = [("x", n), ("xdot", n)]
    actuation = model.actuation
    if actuation.in_plant:
        parts += [("motor_work", 1), ("friction_work", 1)]
        if actuation.current_lag:
            parts += [("effort", m), ("clock", 1)]
    return Layout(parts)


@functools.lru_cache(maxsize=None)
def plant_of(model):
    """The :class:`Plant` of a model (built once per model and process).

    With real actuators the command is clipped at the current limit's effort, the produced effort
    follows it through the current loop's lag, and friction opposes the actuator rates
    (:mod:`~srspm_ctrl.mechanisms.actuation`); the rotor inertia is in the model's mass matrix.
    """
    tf = model.task_functions
    n, m = model.n_task, model.n_actuators
    act = model.mechanism.actuators.tolist()
    layout = state_layout(model)
    actuation = model.actuation
    t, y = ca.SX.sym("t"), ca.SX.sym("y", layout.size)
    u = ca.SX.sym("u", m + model.parameters.numel())
    parts = layout.unpack(y)
    x, xd, command = parts["x"], parts["xdot"], u[:m]
    if not actuation.in_plant:
        ydot = ca.vertcat(xd, tf["forward_dynamics"](x, xd, command))
    else:
        thetad = tf["actuator_jacobian"](x) @ xd
        produced = produced_effort(actuation, parts, command)
        friction = model.resisting_efforts_expression(x, xd, thetad)
        rates = {"x": xd, "xdot": tf["forward_dynamics"](x, xd, produced - friction),
                 "motor_work": ca.dot(thetad, produced), "friction_work": ca.dot(thetad, friction)}
        if actuation.current_lag:
            rates.update(effort=ca.DM.zeros(m), clock=1)
        ydot = layout.pack(**rates)
    if model.parameters.numel():  # the model's free parameter symbols become the input's tail
        ydot = ca.substitute(ydot, model.parameters, u[m:])
    rhs = ca.Function("task_rhs", [t, y, u], [ydot], ["t", "y", "u"], ["ydot"])
    y = ca.SX.sym("y", layout.size)
    pose, rates = layout.get(y, "x"), layout.get(y, "xdot")
    theta = tf["inverse_kinematics"](pose)[act]
    thetad = (tf["velocity_map"](pose) @ rates)[act]
    sense = ca.Function("sense", [y], [theta, thetad], ["y"], ["theta", "thetadot"])
    initial = None
    if actuation.in_plant:
        x0, xd0 = ca.SX.sym("x", n), ca.SX.sym("xdot", n)
        p = ca.SX.sym("p", model.parameters.numel())
        hold = tf["inverse_dynamics"](x0, xd0, ca.DM.zeros(n)) + model.resisting_efforts_expression(
            x0, xd0, tf["actuator_jacobian"](x0) @ xd0)
        start = {"x": x0, "xdot": xd0, "motor_work": 0, "friction_work": 0}
        if actuation.current_lag:
            start.update(effort=hold, clock=0)
        y0 = layout.pack(**start)
        if model.parameters.numel():
            y0 = ca.substitute(y0, model.parameters, p)
        initial = ca.Function("initial_state", [x0, xd0, p], [y0], ["x", "xdot", "p"], ["y0"])
        ys = ca.SX.sym("y", layout.size)
        xs, xds = layout.get(ys, "x"), layout.get(ys, "xdot")
        rates = tf["actuator_jacobian"](xs) @ xds
        watched = [tf["energy"](xs, xds), rates, model.resisting_efforts_expression(xs, xds, rates)]
        if model.parameters.numel():
            watched = [ca.substitute(w, model.parameters, p) for w in watched]
        monitor = ca.Function("machine_monitor", [ys, p], watched, ["y", "p"], ["E", "thetadot", "friction"])
    sample = None
    if actuation.current_lag:
        ys, us = ca.SX.sym("y", layout.size), ca.SX.sym("u", m + model.parameters.numel())
        now = layout.unpack(ys)
        moved = dict(now, effort=produced_effort(actuation, now, us[:m]), clock=0)
        sample = ca.Function("current_loop_sample", [ys, us], [layout.pack(**moved)], ["y", "u"], ["y_next"])
    fold = _period_fold(model, layout, rhs, m + model.parameters.numel()) if actuation.current_lag else None
    return Plant(model, rhs, sense, pose_guard(model, layout.size), layout, initial,
                 monitor if actuation.in_plant else None, sample, fold)


def clipped_command(actuation, command):
    """The command (SX) clipped at the current limit's effort: what a lagging drive's effort settles to."""
    limit = actuation.effort_limit
    return command if limit is None else ca.fmin(ca.fmax(command, -limit), limit)


def produced_effort(actuation, parts, command):
    """The effort the drives produce (SX): the command clipped at the current limit's effort, through the lag.

    Parameters
    ----------
    actuation : Actuation
    parts : dict
        ``effort`` (n_actuators,) the produced effort at the command's start and ``clock`` the time since [s]
        (read only with a current lag).
    command : (n_actuators,) SX
        The commanded effort [N or N m], held.
    """
    clipped = clipped_command(actuation, command)
    if not actuation.current_lag:
        return clipped
    decay = ca.exp(-2 * np.pi * actuation.current_bandwidth * parts["clock"])
    return clipped + (parts["effort"] - clipped) * decay
