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

from ..errors import KinematicsError, LimitError
from .integrators import Guard

__all__ = ["Plant", "plant_of", "second_order_rhs", "pose_guard"]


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
        ``(t, y (2 n_task,), u (n_actuators + n_params,)) -> ydot`` with ``u = (tau, p)``.
    sense : casadi.Function
        ``y -> (theta, thetadot)``: the actuator sensors (closed-form IK and the velocity map).
    guard : Guard
        Pose margins of the state; negative past the model's reach or a joint limit.
    """

    model: object
    rhs: ca.Function
    sense: ca.Function
    guard: Guard

    @property
    def n_state(self):
        return 2 * self.model.n_task

    @property
    def defaults(self):
        """The runtime parameters' default values (n_params,): the model's own (empty for a numeric model)."""
        return self.model.parameter_defaults

    def inputs(self, tau, parameters=None):
        """The held input ``u = (tau, p)`` of ``rhs`` (``parameters`` default: :attr:`defaults`)."""
        p = self.defaults if parameters is None else np.asarray(parameters, dtype=float)
        return np.concatenate([np.asarray(tau, dtype=float), p])


@functools.lru_cache(maxsize=None)
def plant_of(model):
    """The :class:`Plant` of a model (built once per model and process)."""
    tf = model.task_functions
    n, m = model.n_task, model.n_actuators
    act = model.mechanism.actuators.tolist()
    t, y = ca.SX.sym("t"), ca.SX.sym("y", 2 * n)
    u = ca.SX.sym("u", m + model.parameters.numel())
    ydot = ca.vertcat(y[n:], tf["forward_dynamics"](y[:n], y[n:], u[:m]))
    if model.parameters.numel():  # the model's free parameter symbols become the input's tail
        ydot = ca.substitute(ydot, model.parameters, u[m:])
    rhs = ca.Function("task_rhs", [t, y, u], [ydot], ["t", "y", "u"], ["ydot"])
    y = ca.SX.sym("y", 2 * n)
    theta = tf["inverse_kinematics"](y[0:n])[act]
    thetad = (tf["velocity_map"](y[0:n]) @ y[n:2 * n])[act]
    sense = ca.Function("sense", [y], [theta, thetad], ["y"], ["theta", "thetadot"])
    return Plant(model, rhs, sense, pose_guard(model))
