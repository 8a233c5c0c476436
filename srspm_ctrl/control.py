"""Computed-torque control: feedback linearisation plus PD (report chapter 7).

A controller is an object with one step signature, ``tau = ctrl(t, theta, thetadot)``,
taking the *measured actuator* positions and rates. Two variants share it:

- ``space="actuator"`` (the report's): PD on the actuator error, ``theta_d`` from IK of
  ``x_d``, ``thetadot_d`` and ``thetaddot_d`` from the exact IK derivatives;
- ``space="task"`` (operational space): PD on the task error.

Both find the pose by Newton-Raphson FK of the measured actuators on the closed-form IK
(:class:`~srspm_ctrl.kinematics.PoseNewton`), warm-started from the previous update, get
``xdot`` from ``J xdot = thetadot`` and the efforts from the extended model mapped to task
space (the same efforts the actuator-space mapping gives: the mappings are exact). The
whole update (FK + law + clipping) is one compiled Function.

With an exact model the closed loop obeys ``e'' + K_d e' + K_p e = 0`` in the chosen space.
"""

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .casadi_tools import BufferedFunction, named_function
from .codegen import compile_functions
from .kinematics import PoseNewton

__all__ = ["Gains", "ComputedTorque", "CONTROL_SPACES", "computed_torque_law", "law_function", "embedded_update"]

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


def computed_torque_law(model, space, reference, kp, kd, x, theta, thetadot):
    """Computed-torque efforts as SX expressions (feedback linearisation plus PD).

    Both spaces use the task-space inverse dynamics; actuator rates and accelerations map
    through the closed-form IK: ``thetadot = J xdot``, ``thetaddot = J xddot + Jdot xdot``,
    with ``J`` solved by the model's static-pivot LU (:meth:`~srspm_ctrl.model.Model.actuator_solver`).

    Parameters
    ----------
    model : Model
    space : {"actuator", "task"}
        Where the PD acts.
    reference : tuple of (6,) SX
        ``(x_d, xdot_d, xddot_d)``.
    kp, kd : (6,) SX or DM
        Gains [1/s^2], [1/s].
    x : (6,) SX
        Pose from the FK of the measured actuators.
    theta, thetadot : (6,) SX
        Measured actuator positions and rates.

    Returns
    -------
    tau : (6,) SX
        [N or N m].
    theta_d : (6,) SX
        Desired actuator positions.
    """
    tf = model.task_functions
    x_d, xd_d, xdd_d = reference
    solver = model.actuator_solver(tf["actuator_jacobian"](x))
    xd = solver.solve(thetadot)
    th_d = tf["actuator_coordinates"](x_d)
    if space == "actuator":
        jac_d = tf["actuator_jacobian"](x_d)
        v = (jac_d @ xdd_d + tf["actuator_bias"](x_d, xd_d)) + kd * (jac_d @ xd_d - thetadot) + kp * (th_d - theta)
        xdd = solver.solve(v - tf["actuator_bias"](x, xd))
    else:
        xdd = xdd_d + kd * (xd_d - xd) + kp * (x_d - x)
    return tf["inverse_dynamics"](x, xd, xdd), th_d


_LAW_INPUTS = ("x_d", "xdot_d", "xddot_d", "kp", "kd", "x", "theta", "thetadot")


def law_function(model, space="actuator"):
    """The computed-torque law as an SX Function of the reference, the gains and the measurements.

    ``(x_d, xdot_d, xddot_d, kp, kd, x, theta, thetadot) -> (tau, theta_d)``, all (6,).
    """
    syms = {name: ca.SX.sym(name, 6) for name in _LAW_INPUTS}
    tau, th_d = computed_torque_law(model, space, (syms["x_d"], syms["xdot_d"], syms["xddot_d"]), syms["kp"],
                                    syms["kd"], syms["x"], syms["theta"], syms["thetadot"])
    return named_function(f"computed_torque_{space}", list(syms.values()), list(syms), [tau, th_d],
                          ["tau", "theta_d"])


def embedded_update(model, space="actuator", fk_tol=1e-12, fk_steps=8, name="srspm_update", law=None):
    """The controller update with the reference and gains as inputs (MX Function).

    ``(x_d, xdot_d, xddot_d, kp, kd, theta, thetadot, x_guess) -> (tau, x, residual, iterations)``:
    pose Newton FK from ``x_guess`` (at most ``fk_steps`` steps; ``residual > fk_tol`` means not
    converged), then the law. A real-time loop feeds ``x`` back as the next ``x_guess``.
    Exported by ``srspm-ctrl codegen``; :class:`ComputedTorque` runs the same Function with
    its trajectory and gains bound. ``law`` is :func:`law_function`'s result when already built.
    """
    law = law or law_function(model, space)
    ins = {name: ca.MX.sym(name, 6) for name in _LAW_INPUTS if name != "x"}
    ins["x_guess"] = ca.MX.sym("x_guess", 6)
    x, residual, iterations = PoseNewton(model, fk_tol).unrolled(ins["theta"], ins["x_guess"], fk_steps)
    tau, _ = law(ins["x_d"], ins["xdot_d"], ins["xddot_d"], ins["kp"], ins["kd"], x, ins["theta"], ins["thetadot"])
    return ca.Function(name, list(ins.values()), [tau, x, residual, iterations], list(ins),
                       ["tau", "x", "residual", "iterations"])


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
        Newton-Raphson FK settings: tolerance on ``|theta_IK(x) - theta|`` [m or rad] and the
        iteration cap; failure raises :class:`~srspm_ctrl.errors.KinematicsError`.
    tau_limit : float or (6,) array, optional
        Symmetric actuator limits [N or N m]; efforts beyond are clipped and counted.
    fk_steps : int
        Newton steps inside the compiled update; an update that needs more continues
        with the Python tracker (up to ``fk_max_iter`` in all).
    codegen : CodegenOptions, optional
        How the update is compiled (default from the environment).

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
    law : casadi.Function
        :func:`law_function` of the model and space.
    update_function : casadi.Function
        The whole update (see :meth:`_build_update`), compiled as :attr:`compiled`.
    """

    def __init__(self, model, trajectory, gains=None, space="actuator", fk_tol=1e-12, fk_max_iter=25,
                 tau_limit=None, fk_steps=8, codegen=None):
        if space not in CONTROL_SPACES:
            raise ValueError(f"space must be one of {CONTROL_SPACES}, got {space!r}")
        self.model = model
        self.trajectory = trajectory
        self.gains = gains or Gains.from_values()
        self.space = space
        self.tau_limit = None if tau_limit is None else np.broadcast_to(np.asarray(tau_limit, float), (6,))
        self.tracker = PoseNewton(model, fk_tol, fk_max_iter)
        self.fk_steps = int(min(fk_steps, fk_max_iter))
        self.codegen = codegen
        self.law = law_function(model, space)
        self.update_function = self._build_update()
        self.compiled = compile_functions([self.update_function], f"{self.update_function.name()}_{model.spec.name}",
                                          codegen, spec_digest=model.spec.digest())
        self._update = BufferedFunction(self.compiled[self.update_function.name()])
        self.reset()

    def reset(self, q_guess=None):
        """Forget the warm start and the statistics; ``q_guess`` (n,) seeds the FK (default: IK of x_d(0))."""
        if q_guess is None:
            q_guess = self.model.inverse_kinematics(self.trajectory(0.0)[0])
        self._x = np.asarray(q_guess, float)[self.model.mechanism.task].copy()
        self.clip_count = 0
        self.updates = 0
        self.fk_iterations = []
        self.update_time_s = 0.0

    def _build_update(self):
        """The whole update as one MX Function (compiled by :func:`~srspm_ctrl.codegen.compile_functions`).

        ``(t, theta, thetadot, x_guess) -> (tau, x, residual, iterations, clipped, x_d, theta_d)``:
        :func:`embedded_update` with the trajectory and the gains bound, then the symmetric
        clipping (``clipped`` counts the clipped actuators).
        """
        n_act = self.model.n_actuators
        t = ca.MX.sym("t")
        theta = ca.MX.sym("theta", n_act)
        thetadot = ca.MX.sym("thetadot", n_act)
        x_guess = ca.MX.sym("x_guess", 6)
        x_d, xd_d, xdd_d = self.trajectory.function(t)
        core = embedded_update(self.model, self.space, self.tracker.tol, self.fk_steps, name=f"core_{self.law.name()}",
                               law=self.law)
        tau, x, residual, iterations = core(x_d, xd_d, xdd_d, ca.DM(self.gains.kp), ca.DM(self.gains.kd), theta,
                                            thetadot, x_guess)
        theta_d = self.model.task_functions["actuator_coordinates"](x_d)
        limit = ca.DM(np.full(n_act, np.inf) if self.tau_limit is None else self.tau_limit)
        clipped_tau = ca.fmin(ca.fmax(tau, -limit), limit)
        clipped = ca.sum1(ca.fabs(tau) > limit)
        return ca.Function(
            f"update_{self.law.name()}", [t, theta, thetadot, x_guess],
            [clipped_tau, x, residual, iterations, clipped, x_d, theta_d],
            ["t", "theta", "thetadot", "x_guess"],
            ["tau", "x", "residual", "iterations", "clipped", "x_d", "theta_d"],
        )

    def __call__(self, t, theta, thetadot):
        """Actuator efforts at time ``t`` [s] from measured ``theta``, ``thetadot`` (6,) each.

        Raises
        ------
        KinematicsError
            The FK root tracker did not converge (names the time and the actuators).
        """
        start = time.perf_counter()
        tau, x, residual, iterations, clipped, x_d, theta_d = self._update(t, theta, thetadot, self._x)
        iterations = int(iterations[0])
        if not residual[0] <= self.tracker.tol:  # more steps than compiled (or non-finite): Python tracker
            x = self.tracker.solve(theta, x, time=t)
            iterations += self.tracker.iterations
            tau, x, residual, _, clipped, x_d, theta_d = self._update(t, theta, thetadot, x)
        self._x = x.copy()
        self.last_reference = (x_d.copy(), theta_d.copy())
        self.clip_count += int(clipped[0])
        self.update_time_s += time.perf_counter() - start
        self.updates += 1
        self.fk_iterations.append(iterations)
        return tau.copy()

    def time_update(self, t, theta, thetadot, repeats=200):
        """Wall time of one update [us]: median over ``repeats`` calls of the compiled update.

        Each call starts from the current warm start, so it includes the Newton steps a
        real update at this state needs. Nothing is changed.
        """
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            self._update(t, theta, thetadot, self._x)
            samples.append(time.perf_counter() - start)
        return 1e6 * float(np.median(samples))

    @property
    def pose_estimate(self):
        """The FK warm start: the pose (6,) of the last update (or of the reset), a copy."""
        return self._x.copy()

    @pose_estimate.setter
    def pose_estimate(self, x):
        self._x = np.array(x, dtype=float).reshape(6)

    def step_count(self, t, theta, thetadot):
        """Newton steps the compiled update takes from the current warm start (nothing changes)."""
        return int(self._update(t, theta, thetadot, self._x)[3][0])

    @property
    def last_q(self):
        """Extended coordinates of the last update's FK pose (closed-form IK), or None."""
        return None if not self.updates else self.model.inverse_kinematics(self._x)
