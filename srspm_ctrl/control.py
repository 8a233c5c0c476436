"""Computed-torque control: feedback linearisation plus PD (report chapter 7).

A controller is an object with one step signature, ``tau = ctrl(t, theta, thetadot)``,
taking the *measured actuator* positions and rates. Two variants share it:

- ``space="actuator"`` (the report's): ``theta_d`` from IK of ``x_d``, ``thetadot_d`` and
  ``thetaddot_d`` from the exact IK derivatives; the dynamics from the extended model mapped
  to actuator space, its passive and task coordinates from Newton-Raphson FK of the measured
  actuators, warm-started from the previous update;
- ``space="task"`` (operational space): the same FK gives ``x``; ``xdot`` solves
  ``S_a xdot = thetadot``; PD on the task error, mapped to efforts by the task-space model.

With an exact model the closed loop obeys ``e'' + K_d e' + K_p e = 0`` in the chosen space.
"""

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .casadi_tools import named_function

__all__ = ["Gains", "ComputedTorque", "CONTROL_SPACES"]

CONTROL_SPACES = ("actuator", "task")


@dataclass(frozen=True)
class Gains:
    """Diagonal PD gains of the linearised error dynamics ``e'' + K_d e' + K_p e = 0``.

    Attributes
    ----------
    kp : (6,) ndarray
        Stiffness [1/s^2].
    kd : (6,) ndarray
        Damping [1/s].
    """

    kp: np.ndarray
    kd: np.ndarray

    @classmethod
    def from_values(cls, kp=2000.0, kd=None, natural_frequency=None, damping=None, n=6):
        """Gains from ``kp, kd`` (scalar or per axis) or from ``natural_frequency`` [rad/s] and ``damping``.

        The default is the report's ``K_p = 2000``, ``K_d = 2 sqrt(2000)`` (critically damped).
        """
        if natural_frequency is not None:
            zeta = 1.0 if damping is None else damping
            wn = np.broadcast_to(np.asarray(natural_frequency, float), (n,))
            zeta = np.broadcast_to(np.asarray(zeta, float), (n,))
            return cls(kp=wn**2, kd=2 * zeta * wn)
        kp = np.broadcast_to(np.asarray(kp, float), (n,)).copy()
        kd = 2 * np.sqrt(kp) if kd is None else np.broadcast_to(np.asarray(kd, float), (n,)).copy()
        return cls(kp=kp, kd=kd)

    def error_system(self):
        """The error dynamics as a python-control ``StateSpace``, state ``(e, e')`` (12,)."""
        import control

        n = self.kp.size
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(self.kp), -np.diag(self.kd)]])
        return control.ss(a, np.zeros((2 * n, 1)), np.hstack([np.eye(n), np.zeros((n, n))]), np.zeros((n, 1)))

    def report(self):
        """Poles, damping ratios, natural frequencies and 2 % settling time of each axis (python-control)."""
        import control

        out = {"kp": self.kp.tolist(), "kd": self.kd.tolist(), "axes": []}
        for kp, kd in zip(self.kp, self.kd):
            sys = control.tf([kp], [1.0, kd, kp])
            wn, zeta, poles = control.damp(sys, doprint=False)
            info = control.step_info(sys, SettlingTimeThreshold=0.02)
            out["axes"].append({
                "poles": [complex(p) for p in poles],
                "damping": float(np.min(zeta)),
                "natural_frequency": float(np.min(wn)),
                "settling_time_s": float(info["SettlingTime"]),
            })
        out["settling_time_s"] = max(a["settling_time_s"] for a in out["axes"])
        out["poles"] = sorted({(round(p.real, 9), round(p.imag, 9)) for a in out["axes"] for p in a["poles"]})
        return out


class ComputedTorque:
    """Computed-torque PD controller on a model (which may differ from the plant).

    Parameters
    ----------
    model : Model
        The controller's model.
    trajectory : Trajectory
        Reference ``x_d(t)`` with exact derivatives.
    gains : Gains
    space : {"actuator", "task"}
        Where the PD acts (see the module docstring).
    fk_tol, fk_max_iter : float, int
        Newton-Raphson FK settings; failure raises :class:`~srspm_ctrl.errors.KinematicsError`.
    tau_limit : float or (6,) array, optional
        Symmetric actuator limits [N or N m]; efforts beyond are clipped and counted.

    Attributes
    ----------
    clip_count : int
        Number of (update, actuator) pairs that were clipped.
    updates : int
    fk_iterations : list of int
        Newton iterations of each update.
    update_time_s : float
        Total wall time spent in updates (FK + law).
    last_q : (n,) ndarray
        Extended coordinates the last update used.
    last_reference : tuple of (6,) ndarray
        ``(x_d, theta_d)`` of the last update.
    """

    def __init__(self, model, trajectory, gains=None, space="actuator", fk_tol=1e-12, fk_max_iter=25,
                 tau_limit=None):
        if space not in CONTROL_SPACES:
            raise ValueError(f"space must be one of {CONTROL_SPACES}, got {space!r}")
        self.model = model
        self.trajectory = trajectory
        self.gains = gains or Gains.from_values()
        self.space = space
        self.tau_limit = None if tau_limit is None else np.broadcast_to(np.asarray(tau_limit, float), (6,))
        self.tracker = model.tracker(fk_tol, fk_max_iter)
        self.law = self._build_law()
        self.reset()

    def reset(self, q_guess=None):
        """Forget the warm start and the statistics; ``q_guess`` (n,) seeds the FK (default: IK of x_d(0))."""
        if q_guess is None:
            q_guess = self.model.inverse_kinematics(self.trajectory(0.0)[0])
        self._d = np.asarray(q_guess, float)[self.model.actuator.dependent]
        self.clip_count = 0
        self.updates = 0
        self.fk_iterations = []
        self.update_time_s = 0.0
        self.last_q = None

    def _build_law(self):
        model = self.model
        mech = model.mechanism
        act, task = mech.actuators.tolist(), mech.task.tolist()
        tf, af = model.task_functions, model.actuator.functions
        t = ca.SX.sym("t")
        q = ca.SX.sym("q_e", model.system.n)
        thd = ca.SX.sym("thetadot", len(act))
        x_d, xd_d, xdd_d = self.trajectory.function(t)
        kp, kd = ca.DM(self.gains.kp), ca.DM(self.gains.kd)
        qd_ref, qdd_ref = tf["extended_rates"](x_d, xd_d, xdd_d)
        th_d = tf["inverse_kinematics"](x_d)[act]
        if self.space == "actuator":
            th = q[act]
            v = qdd_ref[act] + kd * (qd_ref[act] - thd) + kp * (th_d - th)
            tau = af["inverse_dynamics"](q, thd, v)
        else:
            x = q[task]
            xd = ca.solve(tf["velocity_map"](x)[act, :], thd)
            v = xdd_d + kd * (xd_d - xd) + kp * (x_d - x)
            tau = tf["inverse_dynamics"](x, xd, v)
        return named_function(
            f"computed_torque_{self.space}", [t, q, thd], ["t", "q_e", "thetadot"],
            [tau, x_d, th_d], ["tau", "x_d", "theta_d"],
        )

    def __call__(self, t, theta, thetadot):
        """Actuator efforts at time ``t`` [s] from measured ``theta``, ``thetadot`` (6,) each.

        Raises
        ------
        KinematicsError
            The FK root tracker did not converge (names the time and the actuators).
        """
        start = time.perf_counter()
        self._d = self.tracker.solve(theta, self._d, time=t)
        q = self.model.actuator.assemble(theta, self._d)
        tau, x_d, theta_d = (np.asarray(v).ravel() for v in self.law(t, q, thetadot))
        self.last_reference = (x_d, theta_d)
        if self.tau_limit is not None:
            over = np.abs(tau) > self.tau_limit
            self.clip_count += int(np.count_nonzero(over))
            tau = np.clip(tau, -self.tau_limit, self.tau_limit)
        self.update_time_s += time.perf_counter() - start
        self.updates += 1
        self.fk_iterations.append(self.tracker.iterations)
        self.last_q = q
        return tau
