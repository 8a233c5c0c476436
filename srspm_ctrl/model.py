"""The public model object: a mechanism, its extended dynamics and both mappings.

>>> import srspm_ctrl as sc
>>> m = sc.load_model("srspm")
>>> q_e = m.inverse_kinematics([0, 0, 1.1, 0, 0, 0])
"""

from functools import cached_property

import casadi as ca
import numpy as np

from .casadi_tools import LazyFunctions, dense_solver, named_function, robust_pivot_order
from .checks import conditioning
from .errors import KinematicsError
from .kinematics import NewtonTracker
from .lagrangian import ConstrainedLagrangian
from .mechanisms import get_mechanism
from .reduction import ExplicitReduction, ReducedModel, substitute_coordinates
from .spec import ModelSpec, load_model_spec

__all__ = ["Model", "load_model"]


def _vec(value, n, what):
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{what} must have shape ({n},), got {np.shape(value)}")
    return arr


class Model:
    """A parallel manipulator modelled in extended coordinates and mapped to task and actuator space.

    Parameters
    ----------
    spec : ModelSpec
        Validated model parameters.

    Attributes
    ----------
    spec : ModelSpec
    mechanism : Mechanism
        Bodies, loop closures and closed-form IK as SX expressions.
    system : ConstrainedLagrangian
        The extended model ``M q_dd + h + G = Q + J' lambda``.
    task : ReducedModel
        Mapping onto the task pose ``x`` (uses IK, never root finding).
    actuator : ReducedModel
        Mapping onto the actuator coordinates (needs FK root tracking).
    """

    def __init__(self, spec):
        self.spec = spec
        self.mechanism = get_mechanism(spec.mechanism).build(spec)
        mech = self.mechanism
        self.system = ConstrainedLagrangian(
            mech.q, mech.bodies, mech.constraints, gravity=spec.gravity, names=mech.coordinate_names
        )
        self.n_actuators = mech.actuators.size

    def __repr__(self):
        return f"Model({self.spec.name!r}, mechanism={self.spec.mechanism!r}, n_q={self.system.n})"

    # -- mappings -------------------------------------------------------------
    @cached_property
    def task(self):
        """The extended model mapped to task space (independent ``x``)."""
        return ReducedModel(self.system, self.mechanism.task, self.mechanism.actuators, label="x")

    @cached_property
    def actuator(self):
        """The extended model mapped to actuator space (independent actuator coordinates)."""
        return ReducedModel(
            self.system, self.mechanism.actuators, self.mechanism.actuators, label="theta"
        )

    @cached_property
    def task_functions(self):
        """Named Functions of the task-space model, each with the pose ``x`` as first input.

        ``forward_dynamics(x, xdot, tau) -> xddot``, ``inverse_dynamics(x, xdot, xddot) -> tau``,
        ``mass_matrix(x) -> M``, ``bias(x, xdot) -> b``, ``gravity(x) -> G``,
        ``input_matrix(x) -> B``, ``energy(x, xdot) -> E``, ``velocity_map(x) -> S``,
        ``extended_rates(x, xdot, xddot) -> (qdot_e, qddot_e)``,
        ``inverse_kinematics(x) -> q_e``, ``reach(x) -> margins``,
        ``actuator_coordinates(x) -> theta``, ``actuator_jacobian(x) -> d theta/dx``,
        ``actuator_bias(x, xdot) -> Jdot xdot``, ``fk_residual(theta, x)`` and ``fk_step(theta, x)``
        (the pose Newton of :class:`~srspm_ctrl.kinematics.PoseNewton`). A
        :class:`~srspm_ctrl.casadi_tools.LazyFunctions` mapping: each is built on first use.
        """
        x, q_of_x = self._task_symbols
        reduced = self.task.functions
        builders = {
            name: (lambda name=name: substitute_coordinates(reduced[name], q_of_x, x, "x"))
            for name in reduced
            if name != "inverse_dynamics"
        }
        # inverse dynamics through the IK itself (forward sweeps for the rates, one reverse sweep
        # for S' f, the actuator Jacobian by static-pivot LU): 2,874 operations against 3,482 for
        # the loop-closure route of self.task, which the tests keep as the reference
        builders["inverse_dynamics"] = lambda: self.task_explicit.inverse_dynamics
        builders["inverse_kinematics"] = lambda: named_function("inverse_kinematics", [x], ["x"], [q_of_x], ["q_e"])
        builders["reach"] = lambda: named_function("reach", [x], ["x"], [self.mechanism.reach(x)], ["margin"])
        builders.update(self._actuator_kinematics(x, q_of_x))
        return LazyFunctions(builders)

    @cached_property
    def _task_symbols(self):
        """The pose symbol ``x`` (6,) and ``q_e(x)`` (n,) SX by the closed-form IK."""
        x = ca.SX.sym("x", self.mechanism.task.size)
        return x, self.mechanism.inverse_kinematics(x)

    @cached_property
    def task_explicit(self):
        """The extended model mapped to task space through the IK map ``q_e(x)`` (no ``J_d`` solves)."""
        x, q_of_x = self._task_symbols
        return ExplicitReduction(self.system, q_of_x, x, self.mechanism.actuators, label="x",
                                 pivots=self.actuator_pivots)

    @cached_property
    def _pivot_choice(self):
        """``(order, worst growth)`` of the actuator Jacobian's static LU, or ``(None, nan)``."""
        radius = self.spec.value("base", "radius")
        level = np.zeros((120, 6))
        level[:, 2] = np.linspace(0.025, 3.0, len(level)) * radius
        margins, _ = self._probe_poses(level)
        heights = level[np.all(margins > 0, axis=1), 2]
        if not heights.size:
            return None, float("nan")
        # symmetric poses first: there a fixed order can meet an exact zero pivot (a minor that
        # vanishes by symmetry), which random poses never show; then a fixed random sample
        symmetric = []
        for z in heights[:: max(1, len(heights) // 12)]:
            symmetric.append([0.0, 0.0, z, 0.0, 0.0, 0.0])
            for axis in range(6):
                for sign in (1.0, -1.0):
                    pose = [0.0, 0.0, z, 0.0, 0.0, 0.0]
                    pose[axis] += sign * (0.2 * radius if axis < 3 else 0.2)
                    symmetric.append(pose)
        rng = np.random.default_rng(0)  # the choice is deterministic per model
        n = 600
        scattered = np.column_stack([rng.uniform(-0.3, 0.3, (n, 2)) * radius,
                                     rng.uniform(heights.min(), heights.max(), n), rng.uniform(-0.3, 0.3, (n, 3))])
        margins, jacobians = self._probe_poses(np.vstack([symmetric, scattered]))
        stack = jacobians[np.all(margins > 0, axis=1) & np.all(np.isfinite(jacobians), axis=(1, 2))]
        if not len(stack):
            return None, float("nan")
        rcond = conditioning(stack)
        return robust_pivot_order(stack[rcond >= 0.1 * np.max(rcond)])

    def _probe_poses(self, poses):
        """Reach margins (N, legs) and actuator Jacobians (N, m, 6) at poses (N, 6), one mapped call."""
        margins, jac = self._pose_probe.map(len(poses))(np.asarray(poses, dtype=float).T)
        jac = np.asarray(jac, dtype=float).reshape(self.n_actuators, len(poses), self.mechanism.task.size)
        return np.asarray(margins, dtype=float).T, jac.transpose(1, 0, 2)

    @cached_property
    def actuator_pivots(self):
        """Pivot order ``(rows, cols)`` of the static LU solves of the actuator Jacobian, or None.

        Chosen once per model for the smallest worst-case growth factor
        (:func:`~srspm_ctrl.casadi_tools.robust_pivot_order`) over sample poses at heights across
        the reachable level, centred range in ``(0, 3 r_b]`` (``r_b`` the base radius): the
        symmetric ones (level and centred, or moved along or turned about one axis by
        ``0.2 r_b`` or 0.2 Gibbs), where a fixed order could meet an exact zero pivot, and 600
        fixed pseudo-random ones (offsets up to ``0.3 r_b``, Gibbs components up to 0.3). The
        reachable, well-conditioned ones (rcond at least a tenth of the best) count. None when no
        sample is reachable; the solves then pivot at run time.
        """
        return self._pivot_choice[0]

    @property
    def pivot_growth(self):
        """Worst growth factor of the chosen pivot order over its sample poses (1 is ideal; nan without one)."""
        return self._pivot_choice[1]

    @cached_property
    def _pose_probe(self):
        """``x -> (reach margins, d theta / dx)`` on the virtual machine, for build-time choices."""
        x, _ = self._task_symbols
        return ca.Function("pose_probe", [x], [self.mechanism.reach(x), self._actuator_jacobian])

    @cached_property
    def _actuator_jacobian(self):
        """``d theta / dx`` (6, 6) SX of the closed-form IK."""
        x, q_of_x = self._task_symbols
        return ca.jacobian(q_of_x[self.mechanism.actuators.tolist()], x)

    def actuator_solver(self, jacobian):
        """Solver of an actuator Jacobian ``d theta / dx`` (6, 6) SX: ``.solve(b)``, ``.solve_transposed(b)``.

        :class:`~srspm_ctrl.casadi_tools.StaticLU` in the order of :attr:`actuator_pivots`, or
        :class:`~srspm_ctrl.casadi_tools.PivotingSolve` (``casadi.solve``) for a model without a
        pivot order (no reachable sample pose).
        """
        return dense_solver(jacobian, self.actuator_pivots)

    def _actuator_kinematics(self, x, q_of_x):
        """Builders of the closed-form actuator kinematics ``theta(x)`` and the pose Newton step (no root tracking)."""
        act = self.mechanism.actuators.tolist()
        xd = ca.SX.sym("xdot", x.numel())
        theta_sym = ca.SX.sym("theta", len(act))
        theta = q_of_x[act]
        jac = self._actuator_jacobian
        bias = ca.jtimes(ca.jtimes(theta, x, xd), x, xd)
        gap = theta - theta_sym
        return {
            "actuator_coordinates": lambda: named_function("actuator_coordinates", [x], ["x"], [theta], ["theta"]),
            "actuator_jacobian": lambda: named_function("actuator_jacobian", [x], ["x"], [jac], ["J"]),
            "actuator_bias": lambda: named_function("actuator_bias", [x, xd], ["x", "xdot"], [bias], ["Jdot_xdot"]),
            "fk_residual": lambda: named_function("fk_residual", [theta_sym, x], ["theta", "x"],
                                                  [ca.mmax(ca.fabs(gap))], ["residual"]),
            "fk_step": lambda: named_function("fk_step", [theta_sym, x], ["theta", "x"],
                                              # Newton corrects its own step errors: no refinement
                                              [x - self.actuator_solver(jac).solve(gap, refine=False)], ["x_next"]),
        }

    def tracker(self, tol=1e-12, max_iter=25, singularity_measure="none", singularity_threshold=0.0):
        """A Newton-Raphson FK root tracker on the actuator-space mapping (see NewtonTracker)."""
        return NewtonTracker(
            self.actuator, tol=tol, max_iter=max_iter,
            singularity_measure=singularity_measure, singularity_threshold=singularity_threshold,
        )

    # -- public contract (SPEC.md section 6) ----------------------------------
    def inverse_kinematics(self, x):
        """Extended coordinates of a task pose by the closed-form IK.

        Parameters
        ----------
        x : (6,) array
            Task pose: position [m] and Gibbs vector [-].

        Returns
        -------
        (n,) ndarray
            ``q_e`` in the mechanism's ordering (SPEC.md sections 2, 3).

        Raises
        ------
        KinematicsError
            The pose is out of reach; the message names the leg.
        """
        x = self._check_reach(x)
        q = np.asarray(self.task_functions["inverse_kinematics"](x)).ravel()
        if not np.all(np.isfinite(q)):
            raise KinematicsError("IK produced non-finite coordinates", pose=x)
        return q

    def _check_reach(self, x):
        """``x`` as a (6,) array, or :class:`KinematicsError` naming the first leg out of reach."""
        x = _vec(x, 6, "x")
        margins = np.asarray(self.task_functions["reach"](x)).ravel()
        bad = np.flatnonzero(~(margins > 0))
        if bad.size:
            why = self.mechanism.reach_message or "out of reach"
            raise KinematicsError(
                f"pose unreachable by leg {bad[0] + 1}: {why} (margin {margins[bad[0]]:.3g})", pose=x
            )
        return x

    def forward_kinematics(self, theta, x0, tol=1e-12, max_iter=25):
        """Task pose from actuator coordinates by Newton-Raphson, started at ``x0``.

        Parameters
        ----------
        theta : (6,) array
            Actuator coordinates [m for prismatic, rad for revolute].
        x0 : (6,) array
            Initial guess of the pose; picks the assembly branch.
        tol : float
            Loop-closure tolerance [m].
        max_iter : int
            Newton iteration cap.

        Returns
        -------
        (6,) ndarray
            The pose ``x``.
        """
        q = self.forward_kinematics_full(theta, self.inverse_kinematics(x0), tol=tol, max_iter=max_iter)
        return q[self.mechanism.task]

    def forward_kinematics_full(self, theta, q_guess, tol=1e-12, max_iter=25):
        """Extended coordinates ``q_e`` (n,) from actuators, warm-started from ``q_guess`` (n,)."""
        theta = _vec(theta, self.n_actuators, "theta")
        q_guess = _vec(q_guess, self.system.n, "q_guess")
        d = self.tracker(tol, max_iter).solve(theta, q_guess[self.actuator.dependent])
        return self.actuator.assemble(theta, d)

    def forward_dynamics(self, x, xdot, tau):
        """Task-space accelerations ``xddot`` (6,) from pose, rates and actuator efforts ``tau`` [N or N m]."""
        return self._call("forward_dynamics", x, xdot, _vec(tau, self.n_actuators, "tau"))

    def inverse_dynamics(self, x, xdot, xddot):
        """Actuator efforts ``tau`` (6,) [N or N m] that produce ``xddot`` at ``(x, xdot)``."""
        return self._call("inverse_dynamics", x, xdot, _vec(xddot, 6, "xddot"))

    def energy(self, x, xdot):
        """Total mechanical energy [J] at pose ``x`` and rates ``xdot``; potential zero at z = 0."""
        return float(self._call("energy", x, xdot)[0])

    def _call(self, name, x, xdot, *rest):
        x = self._check_reach(x)
        out = self.task_functions[name](x, _vec(xdot, 6, "xdot"), *rest)
        return np.asarray(out).ravel()


_MODEL_CACHE = {}


def load_model(name_or_spec, overrides=None):
    """Load a model by shipped name (``"srspm"``, ``"rss6"``), path, or :class:`ModelSpec`.

    Models with the same content are built once per process and shared (they are read-only).

    Parameters
    ----------
    name_or_spec : str, Path or ModelSpec
    overrides : dict, optional
        Parameters to replace, e.g. ``{"platform": {"mass": 0.25}}``.

    Returns
    -------
    Model
    """
    spec = name_or_spec if isinstance(name_or_spec, ModelSpec) else load_model_spec(name_or_spec)
    spec = spec.with_overrides(overrides)
    key = spec.digest()
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = Model(spec)
    return _MODEL_CACHE[key]
