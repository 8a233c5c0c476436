"""The public model object: a mechanism, its extended dynamics and both mappings.

>>> import srspm_ctrl as sc
>>> m = sc.load_model("srspm")
>>> q_e = m.inverse_kinematics([0, 0, 1.1, 0, 0, 0])
"""

import os
from functools import cached_property

import casadi as ca
import numpy as np

from ..core.casadi_tools import LazyFunctions, dense_solver, named_function, robust_pivot_order
from ..core.inputs import as_count, as_points, as_positive, broadcast_points
from ..errors import InputError, InputTypeError, KinematicsError, LimitError, NumericalError, SpecError, short
from ..mechanisms import get_mechanism
from ..spec.model_spec import ModelSpec, ParametricSpec, load_model_spec
from .api import CheckedCall, finite_flag
from .checks import conditioning
from .kinematics import NEWTON, NewtonTracker, unrolled_newton
from .lagrangian import ConstrainedLagrangian
from .reduction import ExplicitReduction, ReducedModel, substitute_coordinates

__all__ = ["Model", "load_model"]


class Model:
    """A parallel manipulator modelled in extended coordinates and mapped to task and actuator space.

    Parameters
    ----------
    spec : ModelSpec
        Validated model parameters.
    static_pivots : bool
        Solve the actuator Jacobian by a static-pivot LU in an order chosen once per model
        (:attr:`actuator_pivots`, the default); False pivots at run time (``casadi.solve``), the
        reference the tests hold the static order against.
    parameters : sequence of str
        Dynamic parameters (keys ending in ``mass``, ``inertia`` or ``com``, e.g. ``"platform.mass"``)
        that stay symbols: the dynamics Functions then take them as runtime inputs, so one compiled
        plant serves every value a study tries (:func:`~srspm_ctrl.simulation.plant.plant_of`). Such a
        model is a plant for studies; its public numpy methods need numbers and refuse.

    Attributes
    ----------
    spec : ModelSpec
    mechanism : Mechanism
        Bodies, loop closures, closed-form IK, limits, home and workspace as SX expressions.
    system : ConstrainedLagrangian
        The extended model ``M q_dd + h + G = Q + J' lambda``.
    n_q, n_task, n_actuators : int
        Sizes of the extended coordinates, the task pose and the actuators.

    Raises
    ------
    SpecError
        The model's home pose is out of reach or outside its limits (key ``home``).
    """

    def __init__(self, spec, static_pivots=True, parameters=()):
        self.spec = spec
        self.static_pivots = bool(static_pivots)
        symbolic = ParametricSpec(spec, parameters)
        self.parameter_keys = symbolic.keys
        self.parameters = symbolic.symbols
        self.parameter_defaults = symbolic.values_of(spec)
        self._symbolic_spec = symbolic
        self.mechanism = get_mechanism(spec.mechanism).build(symbolic if parameters else spec)
        mech = self.mechanism
        self.system = ConstrainedLagrangian(
            mech.q, mech.bodies, mech.constraints, gravity=spec.gravity, names=mech.coordinate_names,
            parameters=self.parameters,
        )
        self.n_q = self.system.n
        self.n_task = mech.task.size
        self.n_actuators = mech.actuators.size
        problem = self.pose_problems(mech.home[None, :])
        if problem is not None:
            raise SpecError(f"the home pose {short(mech.home.tolist())} is not a valid pose of this model: "
                            f"{problem[2]}", file=spec.file, key="home")

    def __repr__(self):
        return f"Model({self.spec.name!r}, mechanism={self.spec.mechanism!r}, n_q={self.n_q})"

    def parameter_values_of(self, spec):
        """The runtime parameters' values (n_params,) that ``spec`` (same mechanism and keys) gives them."""
        return self._symbolic_spec.values_of(spec)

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
        ``inverse_kinematics(x) -> q_e``, ``reach(x) -> margins`` (one per leg, > 0 when assembled),
        ``limits(x) -> values`` (of :attr:`limit_table`), ``pose_margins(x) -> margins`` (reach
        margins then the limits' distances to their bounds, all >= 0 on a valid pose),
        ``actuator_coordinates(x) -> theta``, ``actuator_jacobian(x) -> d theta/dx``,
        ``actuator_bias(x, xdot) -> Jdot xdot``, ``fk_residual(theta, x)`` and ``fk_step(theta, x)``
        (the pose Newton of :class:`~srspm_ctrl.dynamics.kinematics.PoseNewton`). A
        :class:`~srspm_ctrl.core.casadi_tools.LazyFunctions` mapping: each is built on first use.
        """
        x, q_of_x = self.task_symbols
        reduced = self.task.functions
        free = self.system.allow_free
        builders = {
            name: (lambda name=name: substitute_coordinates(reduced[name], q_of_x, x, "x", allow_free=free))
            for name in reduced
            if name != "inverse_dynamics"
        }
        # inverse dynamics through the IK itself (forward sweeps for the rates, one reverse sweep
        # for S' f, the actuator Jacobian by static-pivot LU): 2,874 operations against 3,482 for
        # the loop-closure route of self.task, which the tests keep as the reference
        builders["inverse_dynamics"] = lambda: self.task_explicit.inverse_dynamics
        builders["inverse_kinematics"] = lambda: named_function("inverse_kinematics", [x], ["x"], [q_of_x], ["q_e"])
        builders["reach"] = lambda: named_function("reach", [x], ["x"], [self.mechanism.reach(x)], ["margin"])
        builders["limits"] = lambda: named_function("limits", [x], ["x"], [self._limit_values], ["value"])
        builders["pose_margins"] = lambda: named_function("pose_margins", [x], ["x"], [self.pose_margins_expression(x)],
                                                          ["margin"])
        builders.update(self._actuator_kinematics(x, q_of_x))
        return LazyFunctions(builders)

    @cached_property
    def task_symbols(self):
        """The pose symbol ``x`` (n_task,) and ``q_e(x)`` (n_q,) SX by the closed-form IK."""
        x = ca.SX.sym("x", self.n_task)
        return x, self.mechanism.inverse_kinematics(x)

    @cached_property
    def task_explicit(self):
        """The extended model mapped to task space through the IK map ``q_e(x)`` (no ``J_d`` solves)."""
        x, q_of_x = self.task_symbols
        return ExplicitReduction(self.system, q_of_x, x, self.mechanism.actuators, label="x",
                                 pivots=self.actuator_pivots)

    # -- reach and limits -----------------------------------------------------
    @cached_property
    def _limits(self):
        x, _ = self.task_symbols
        return self.mechanism.limits(x)

    @cached_property
    def limit_table(self):
        """The model's joint limits: tuple of ``(name, lower, upper, unit)`` (bounds may be None)."""
        return tuple((lim.name, lim.lower, lim.upper, lim.unit) for lim in self._limits)

    @cached_property
    def _limit_values(self):
        return ca.vertcat(*[lim.value for lim in self._limits]) if self._limits else ca.SX(0, 1)

    def pose_margins_expression(self, x):
        """Reach margins, then each limit's distance to its lower and upper bound, (k,) SX of ``x``.

        All entries are > 0 (reach) and >= 0 (limits) exactly on a valid pose. Which entry is
        which is :attr:`margin_names`.
        """
        x_sym, _ = self.task_symbols
        parts = [self.mechanism.reach(x_sym)]
        for lim in self._limits:
            if lim.lower is not None:
                parts.append(lim.value - lim.lower)
            if lim.upper is not None:
                parts.append(lim.upper - lim.value)
        margins = ca.vertcat(*parts)
        return ca.substitute(margins, x_sym, x) if x is not x_sym else margins

    def pose_ok_expression(self, x):
        """SX scalar, 1 exactly on a valid pose ``x``: every reach margin > 0 and every limit margin >= 0."""
        margins = self.pose_margins_expression(x)
        legs = self._n_reach
        ok = ca.mmin(margins[:legs]) > 0
        return ca.logic_and(ok, ca.mmin(margins[legs:]) >= 0) if margins.numel() > legs else ok

    @cached_property
    def margin_names(self):
        """What each entry of ``pose_margins`` measures: ``("reach", leg)`` or ``(limit index, "lower" | "upper")``."""
        legs = self._n_reach
        names = [("reach", i) for i in range(legs)]
        for k, lim in enumerate(self._limits):
            if lim.lower is not None:
                names.append((k, "lower"))
            if lim.upper is not None:
                names.append((k, "upper"))
        return tuple(names)

    @cached_property
    def _margin_probe(self):
        """``x -> (pose margins, limit values)`` on the virtual machine (build-time checks)."""
        x, _ = self.task_symbols
        return ca.Function("margin_probe", [x], [self.pose_margins_expression(x), self._limit_values])

    def describe_margin(self, index, pose_values=None):
        """One line saying what the margin ``index`` of ``pose_margins`` means at a pose.

        Parameters
        ----------
        index : int
        pose_values : (n_limits,) array, optional
            ``limits(x)`` at the pose, for the value in the message.
        """
        what, which = self.margin_names[index]
        if what == "reach":
            return f"pose unreachable by leg {which + 1}: {self.mechanism.reach_message or 'out of reach'}"
        name, lower, upper, unit = self.limit_table[what]
        value = "" if pose_values is None else f" {pose_values[what]:.6g} {unit}"
        bound = lower if which == "lower" else upper
        side = "below its lower" if which == "lower" else "above its upper"
        return f"{name}{value} {side} limit {bound:.6g} {unit}"

    @cached_property
    def _n_reach(self):
        """Number of reach margins (the first entries of ``pose_margins``)."""
        return self.mechanism.reach(self.task_symbols[0]).numel()

    def pose_problems(self, poses):
        """The first invalid pose of a stack, or None.

        Parameters
        ----------
        poses : (N, n_task) ndarray

        Returns
        -------
        (row, index, message) or None
            The row, the entry of ``pose_margins`` that fails (:attr:`margin_names`) and a line
            saying what it means.
        """
        poses = np.asarray(poses, dtype=float)
        probe = self._margin_probe if len(poses) == 1 else self._margin_probe.map(len(poses))
        margins, values = probe(poses.T)
        margins, values = np.asarray(margins, dtype=float).T, np.asarray(values, dtype=float).T
        n_reach = self._n_reach
        bad = np.zeros(margins.shape, dtype=bool)
        bad[:, :n_reach] = ~(margins[:, :n_reach] > 0)
        bad[:, n_reach:] = ~(margins[:, n_reach:] >= 0)
        rows = np.flatnonzero(bad.any(axis=1))
        if not rows.size:
            return None
        row = int(rows[0])
        index = int(np.flatnonzero(bad[row])[0])
        return row, index, self.describe_margin(index, values[row] if values.size else None)

    def check_poses(self, x, argument="x", single=True, time=None, row=None):
        """Raise :class:`KinematicsError` / :class:`LimitError` naming the first invalid pose of ``x`` (N, n_task).

        The message names the row of ``argument`` when ``single`` is False (``row``: the row that
        ``x``'s first row is, when ``x`` is a slice of a batch).
        """
        problem = self.pose_problems(x)
        if problem is None:
            return
        row_in, index, message = problem
        where = "" if single and row is None else f"{argument} row {row_in + (row or 0)}: "
        row = row_in
        what, _ = self.margin_names[index]
        if what == "reach":
            raise KinematicsError(where + message, pose=x[row], time=time)
        name, lower, upper, _ = self.limit_table[what]
        raise LimitError(where + message, limit=name, bound=lower if self.margin_names[index][1] == "lower" else upper,
                         pose=x[row], time=time)

    # -- pivot order of the actuator Jacobian ----------------------------------
    @cached_property
    def _pivot_choice(self):
        """``(order, worst growth)`` of the actuator Jacobian's static LU, or ``(None, nan)``."""
        if not self.static_pivots:
            return None, float("nan")
        centre, half = self.mechanism.workspace
        # symmetric poses first: there a fixed order can meet an exact zero pivot (a minor that
        # vanishes by symmetry), which random poses never show; then a fixed random sample
        symmetric = [self.mechanism.home]
        z_axis = 2
        for dz in np.linspace(-1.0, 1.0, 13):
            level = centre.copy()
            level[z_axis] += dz * half[z_axis]
            level[3:] = 0.0
            symmetric.append(level)
            for axis in range(self.n_task):
                for sign in (1.0, -1.0):
                    if half[axis] > 0:
                        pose = level.copy()
                        pose[axis] += sign * 0.5 * half[axis]
                        symmetric.append(pose)
        rng = np.random.default_rng(0)  # the choice is deterministic per model
        scattered = centre + rng.uniform(-1.0, 1.0, (600, self.n_task)) * half
        poses = np.vstack([symmetric, scattered])
        margins, jacobians = self.probe_poses(poses)
        n_reach = self._n_reach
        ok = np.all(margins[:, :n_reach] > 0, axis=1) & np.all(np.isfinite(jacobians), axis=(1, 2))
        stack = jacobians[ok]
        if not len(stack):
            return None, float("nan")
        rcond = conditioning(stack)
        return robust_pivot_order(stack[rcond >= 0.1 * np.max(rcond)])

    def probe_poses(self, poses):
        """Reach margins (N, legs) and actuator Jacobians ``d theta / dx`` (N, n_actuators, n_task) at poses (N, n_task).

        One mapped call on the virtual machine (a build-time tool: the pivot choice, the tests).
        """
        margins, jac = self._pose_probe.map(len(poses))(np.asarray(poses, dtype=float).T)
        jac = np.asarray(jac, dtype=float).reshape(self.n_actuators, len(poses), self.n_task)
        return np.asarray(margins, dtype=float).T, jac.transpose(1, 0, 2)

    @cached_property
    def actuator_pivots(self):
        """Pivot order ``(rows, cols)`` of the static LU solves of the actuator Jacobian, or None.

        Chosen once per model for the smallest worst-case growth factor
        (:func:`~srspm_ctrl.core.casadi_tools.robust_pivot_order`) over sample poses of the
        mechanism's workspace box: the home pose, level poses at 13 heights across the box and
        those moved along or turned about one axis by half the box's half width (where a fixed
        order could meet an exact zero pivot), and 600 fixed pseudo-random poses in the box.
        The assembled, well-conditioned ones (rcond at least a tenth of the best) count. None
        when no sample is assembled; the solves then pivot at run time.
        """
        return self._pivot_choice[0]

    @property
    def pivot_growth(self):
        """Worst growth factor of the chosen pivot order over its sample poses (1 is ideal; nan without one)."""
        return self._pivot_choice[1]

    @cached_property
    def _pose_probe(self):
        """``x -> (reach margins, d theta / dx)`` on the virtual machine, for build-time choices."""
        x, _ = self.task_symbols
        return ca.Function("pose_probe", [x], [self.mechanism.reach(x), self.actuator_jacobian_expression])

    @cached_property
    def actuator_jacobian_expression(self):
        """``d theta / dx`` (n_actuators, n_task) SX of the closed-form IK."""
        x, q_of_x = self.task_symbols
        return ca.jacobian(q_of_x[self.mechanism.actuators.tolist()], x)

    def actuator_solver(self, jacobian):
        """Solver of an actuator Jacobian ``d theta / dx`` (SX): ``.solve(b)``, ``.solve_transposed(b)``.

        :class:`~srspm_ctrl.core.casadi_tools.StaticLU` in the order of :attr:`actuator_pivots`, or
        :class:`~srspm_ctrl.core.casadi_tools.PivotingSolve` (``casadi.solve``) for a model without a
        pivot order (no assembled sample pose).
        """
        return dense_solver(jacobian, self.actuator_pivots)

    def _actuator_kinematics(self, x, q_of_x):
        """Builders of the closed-form actuator kinematics ``theta(x)`` and the pose Newton step (no root tracking)."""
        act = self.mechanism.actuators.tolist()
        xd = ca.SX.sym("xdot", x.numel())
        theta_sym = ca.SX.sym("theta", len(act))
        theta = q_of_x[act]
        jac = self.actuator_jacobian_expression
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

    def tracker(self, tol=NEWTON.tol, max_iter=NEWTON.max_iter, singularity_measure="none", singularity_threshold=0.0):
        """A Newton-Raphson FK root tracker on the actuator-space mapping (see NewtonTracker)."""
        return NewtonTracker(
            self.actuator, tol=tol, max_iter=max_iter,
            singularity_measure=singularity_measure, singularity_threshold=singularity_threshold,
        )

    # -- public contract (docs/conventions.md) ----------------------------------
    # Every method evaluates one compiled, checked call (dynamics/api.py): a single point is one
    # buffered call, a batch of N points (arrays of N rows) one mapped call. Python looks closer
    # only when the call's flag says an input, the pose or a result is not valid.
    FK_COMPILED_STEPS = NEWTON.cold_steps  # Newton steps inside the compiled forward kinematics; more continue in Python

    @cached_property
    def _calls(self):
        """The checked calls by name, each compiled on first use (:class:`~srspm_ctrl.dynamics.api.CheckedCall`)."""
        return LazyFunctions({name: (lambda name=name: self._checked_call(name)) for name in _PUBLIC_CALLS})

    def parameter_values(self, spec):
        """The runtime parameters' values (n_params,) from a numeric spec of the same structure (e.g. with overrides)."""
        return self._symbolic_spec.values_of(spec)

    def _checked_call(self, name):
        if self.parameter_keys:
            raise InputError(f"this model keeps {list(self.parameter_keys)} as runtime parameters: its numpy "
                             "methods need numbers; load it without parameters", argument="parameters")
        n, m = self.n_task, self.n_actuators
        tf = self.task_functions
        x, xd, xdd, tau = (ca.SX.sym(k, w) for k, w in (("x", n), ("xdot", n), ("xddot", n), ("tau", m)))
        pose_ok = self.pose_ok_expression
        if name in ("inverse_kinematics", "forward_dynamics", "inverse_dynamics", "energy"):
            ins, in_names = {
                "inverse_kinematics": ([x], ["x"]),
                "forward_dynamics": ([x, xd, tau], ["x", "xdot", "tau"]),
                "inverse_dynamics": ([x, xd, xdd], ["x", "xdot", "xddot"]),
                "energy": ([x, xd], ["x", "xdot"]),
            }[name]
            out = tf[name](*ins)
            ok = ca.logic_and(ca.logic_and(finite_flag(*ins), pose_ok(x)), finite_flag(out))
            return CheckedCall(name, ins, in_names, [out], [tf[name].name_out(0)], ok, f"api_{name}_{self.spec.name}",
                               self.spec.digest())
        # forward kinematics, and the actuator-space calls built on it: MX with guarded Newton steps
        theta, thetad, thetadd, tau_m = (ca.MX.sym(k, m) for k in ("theta", "thetadot", "thetaddot", "tau"))
        x0 = ca.MX.sym("x_guess", n)
        tol, max_iter = ca.MX.sym("tol"), ca.MX.sym("max_iter")
        pose, residual, iterations = self._fk_unrolled(theta, x0, tol, max_iter)
        converged = ca.logic_and(residual <= tol, finite_flag(pose))
        margins_ok = ca.Function("pose_ok", [x], [pose_ok(x)])(pose)
        ok = ca.logic_and(ca.logic_and(finite_flag(theta, x0), converged), margins_ok)
        if name == "forward_kinematics":
            return CheckedCall(name, [theta, x0, tol, max_iter], ["theta", "x_guess", "tol", "max_iter"],
                               [pose, residual, iterations], ["x", "residual", "iterations"], ok,
                               f"api_{name}_{self.spec.name}", self.spec.digest())
        jac = tf["actuator_jacobian"](pose)
        xdot = ca.solve(jac, thetad)
        bias = tf["actuator_bias"](pose, xdot)
        extra = {"actuator_forward_dynamics": ([thetad, tau_m], ["thetadot", "tau"]),
                 "actuator_inverse_dynamics": ([thetad, thetadd], ["thetadot", "thetaddot"]),
                 "actuator_energy": ([thetad], ["thetadot"])}[name]
        if name == "actuator_forward_dynamics":
            out, label = jac @ tf["forward_dynamics"](pose, xdot, tau_m) + bias, "thetaddot"
        elif name == "actuator_inverse_dynamics":
            out, label = tf["inverse_dynamics"](pose, xdot, ca.solve(jac, thetadd - bias)), "tau"
        else:
            out, label = tf["energy"](pose, xdot), "E"
        ok = ca.logic_and(ca.logic_and(ok, finite_flag(*extra[0])), finite_flag(out, xdot))
        return CheckedCall(name, [theta, *extra[0], x0, tol, max_iter],
                           ["theta", *extra[1], "x_guess", "tol", "max_iter"], [out, pose, residual, iterations],
                           [label, "x", "residual", "iterations"], ok, f"api_{name}_{self.spec.name}",
                           self.spec.digest())

    def _fk_unrolled(self, theta, x, tol, max_iter):
        """At most :attr:`FK_COMPILED_STEPS` guarded pose-Newton steps (MX): a step is taken while
        ``residual > tol`` and fewer than ``max_iter`` were taken; returns ``(x, residual, iterations)``."""
        tf = self.task_functions
        return unrolled_newton(tf["fk_residual"], tf["fk_step"], tol, theta, x, self.FK_COMPILED_STEPS, cap=max_iter)

    def compiled_function(self, name):
        """The compiled, checked Function behind a public method, for embedding in your own CasADi graph.

        Parameters
        ----------
        name : str
            ``inverse_kinematics``, ``forward_dynamics``, ``inverse_dynamics``, ``energy``,
            ``forward_kinematics``, ``actuator_forward_dynamics``, ``actuator_inverse_dynamics`` or
            ``actuator_energy``.

        Returns
        -------
        casadi.Function
            Named inputs and outputs as the method's, plus a last output ``ok`` (1 when the inputs and
            results are finite and the pose is within reach and limits). It is the compiled library's
            Function (callable on numbers, and on MX symbols inside a graph); its SX original, with
            derivatives for optimisation and the operation count, is :meth:`symbolic_function`.
        """
        return self._calls[self._call_name(name)].compiled

    def symbolic_function(self, name):
        """The SX Function of :meth:`compiled_function` (AD, code generation with your own problem)."""
        return self._calls[self._call_name(name)].function

    def operation_count(self, name):
        """SX operations of :meth:`compiled_function` ``name`` (deterministic per CasADi version)."""
        from ..core.casadi_tools import operation_count

        return operation_count(self.symbolic_function(name)) if self.symbolic_function(name).is_a("SXFunction") \
            else operation_count(self.symbolic_function(name).expand())

    @staticmethod
    def _call_name(name):
        if name not in _PUBLIC_CALLS:
            raise InputError(f"no such call; the compiled public calls are {list(_PUBLIC_CALLS)}", argument="name")
        return name

    @cached_property
    def _fast(self):
        """The single-point fast paths by name (:meth:`CheckedCall.fast`), filled on first use."""
        calls = self._calls

        class Fast(dict):
            def __missing__(self, name):
                self[name] = calls[name].fast
                return self[name]

        return Fast()

    def _call(self, name, named, extra=()):
        """Evaluate a public call at one point or a batch, or raise the named error of the first bad row."""
        widths = dict(zip(named, _PUBLIC_CALLS[name][1](self)))
        arrays, single = broadcast_points(named, widths)
        call = self._calls[name]
        scalars = [np.full((arrays[0].shape[0], 1), v) for v in extra]
        if single:
            outs = [o.copy()[None, :] for o in call.single(*[a[0] for a in arrays], *extra)]
            outs[-1] = outs[-1][:, 0]
        else:
            outs = call.batch(*arrays, *scalars)
        bad = np.flatnonzero(outs[-1] != 1.0)
        if bad.size:
            self._explain(name, arrays, outs, int(bad[0]), single, extra[0] if extra else None)
        return outs, single

    def _explain(self, name, arrays, outs, row, single, tol):
        """Raise the error that makes row ``row`` of a call invalid (the flag says only that one is).

        The inputs were already checked finite; what is left is the pose (reach, limits), the FK's
        convergence (``tol``, for the actuator-space calls) and results that are not finite.
        """
        where = "" if single else f" (row {row})"
        at = None if single else row
        if tol is None:
            self.check_poses(arrays[0][row:row + 1], argument="x", row=at)
        else:
            residual = float(outs[2][row, 0])
            if not residual <= tol:
                raise KinematicsError(f"Newton-Raphson FK did not converge{where}", pose=arrays[0][row],
                                      residual=residual)
            self.check_poses(outs[1][row:row + 1], argument="pose from theta", row=at)
        raise NumericalError(f"{name} gave non-finite values{where} (rates or efforts too large for the "
                             "arithmetic?)", quantity=self.symbolic_function(name).name_out(0))

    def inverse_kinematics(self, x):
        """Extended coordinates of task poses by the closed-form IK.

        Parameters
        ----------
        x : (n_task,) or (N, n_task) array
            Task pose(s): position [m] and Gibbs vector [-].

        Returns
        -------
        (n_q,) or (N, n_q) ndarray
            ``q_e`` in the mechanism's ordering (docs/conventions.md).

        Raises
        ------
        KinematicsError
            A pose is out of reach; the message names the leg (and the row of a batch).
        LimitError
            A pose is outside a joint limit; the message names the joint, its value and the bound.
        InputError, InputTypeError
            ``x`` has the wrong shape or type, or non-finite entries.
        """
        fast = self._fast["inverse_kinematics"](x)
        if fast is not None:
            return fast
        outs, single = self._call("inverse_kinematics", {"x": x})
        return outs[0][0] if single else outs[0]

    def forward_dynamics(self, x, xdot, tau):
        """Task-space accelerations from poses, rates and actuator efforts.

        Parameters
        ----------
        x, xdot : (n_task,) or (N, n_task) array
            Pose [m, Gibbs] and its rate [m/s, 1/s].
        tau : (n_actuators,) or (N, n_actuators) array
            Actuator efforts [N or N m].

        Returns
        -------
        (n_task,) or (N, n_task) ndarray
            ``xddot`` [m/s^2, 1/s^2]. A single point whose arguments are float64 numpy arrays of the
            right shape takes the fast path (one compiled, buffered call).

        Raises
        ------
        InputError, InputTypeError, KinematicsError, LimitError, NumericalError
            Naming the argument (and the row of a batch), the leg or the limit, or the result that
            is not finite.
        """
        fast = self._fast["forward_dynamics"](x, xdot, tau)
        if fast is not None:
            return fast
        outs, single = self._call("forward_dynamics", {"x": x, "xdot": xdot, "tau": tau})
        return outs[0][0] if single else outs[0]

    def inverse_dynamics(self, x, xdot, xddot):
        """Actuator efforts ``tau`` [N or N m] that produce ``xddot`` at ``(x, xdot)``; shapes as :meth:`forward_dynamics`."""
        fast = self._fast["inverse_dynamics"](x, xdot, xddot)
        if fast is not None:
            return fast
        outs, single = self._call("inverse_dynamics", {"x": x, "xdot": xdot, "xddot": xddot})
        return outs[0][0] if single else outs[0]

    def energy(self, x, xdot):
        """Total mechanical energy [J] at poses ``x`` and rates ``xdot``; potential zero at z = 0.

        Returns a float for one point, an (N,) array for a batch.
        """
        fast = self._fast["energy"](x, xdot)
        if fast is not None:
            return float(fast[0])
        outs, single = self._call("energy", {"x": x, "xdot": xdot})
        return float(outs[0][0, 0]) if single else outs[0][:, 0]

    def forward_kinematics(self, theta, x0, tol=NEWTON.tol, max_iter=NEWTON.max_iter, warm_start="guess"):
        """Task poses from actuator coordinates by Newton-Raphson on the closed-form IK, started at ``x0``.

        Parameters
        ----------
        theta : (n_actuators,) or (N, n_actuators) array
            Actuator coordinates [m for prismatic, rad for revolute].
        x0 : (n_task,) or, for a batch with ``warm_start="guess"``, (N, n_task) array
            Initial guess of the pose; picks the assembly branch.
        tol : float
            Convergence when ``max |theta_IK(x) - theta| <= tol`` [m or rad].
        max_iter : int
            Newton iteration cap (>= 0).
        warm_start : {"guess", "previous"}
            For a batch: every row starts from ``x0`` (its row of ``x0``), or row ``k`` starts from
            row ``k - 1``'s solution (following a trajectory; row 0 from ``x0``).

        Returns
        -------
        (n_task,) or (N, n_task) ndarray
            The pose ``x``.

        Raises
        ------
        KinematicsError
            No convergence (naming the row of a batch and the residual), or the solution is out of reach.
        LimitError
            The solution is outside a joint limit.
        """
        if max_iter.__class__ is int and max_iter >= 0 and tol.__class__ is float and 0 < tol < np.inf:
            fast = self._fast["forward_kinematics"](theta, x0, tol, float(max_iter))
            if fast is not None:
                return fast
        tol = as_positive(tol, "tol")
        max_iter = as_count(max_iter, "max_iter")
        if warm_start not in ("guess", "previous"):
            raise InputError(f"expected 'guess' or 'previous', got {short(warm_start)}", argument="warm_start")
        (theta,), single = broadcast_points({"theta": theta}, {"theta": self.n_actuators})
        x0, x0_single = as_points(x0, self.n_task, "x0", batch=warm_start == "guess")
        if warm_start == "previous" and not single:
            return self._fk_along(theta, x0[0], tol, max_iter)
        if not x0_single and x0.shape[0] != theta.shape[0]:
            raise InputError(f"{x0.shape[0]} guesses for {theta.shape[0]} rows of theta", argument="x0")
        x0 = np.broadcast_to(x0, (theta.shape[0], self.n_task))
        call = self._calls["forward_kinematics"]
        args = [theta, x0, np.full((theta.shape[0], 1), tol), np.full((theta.shape[0], 1), float(max_iter))]
        if single:
            outs = [o.copy()[None, :] for o in call.single(theta[0], x0[0], tol, float(max_iter))]
            outs[-1] = outs[-1][:, 0]
        else:
            outs = call.batch(*args)
        poses = outs[0]
        for row in np.flatnonzero(outs[-1] != 1.0):
            poses[row] = self._fk_finish(theta[row], poses[row], outs, int(row), tol, max_iter, single)
        return poses[0] if single else poses

    def _fk_finish(self, theta, x, outs, row, tol, max_iter, single):
        """A row the compiled FK did not finish: more Newton steps in Python, or the named error."""
        from .kinematics import PoseNewton

        residual, done = float(outs[1][row, 0]), int(outs[2][row, 0])  # outputs: x, residual, iterations, ok
        where = "" if single else f" (row {row})"
        if residual > tol and done < max_iter and np.all(np.isfinite(x)):
            try:
                x = PoseNewton(self, tol, max_iter - done).solve(theta, x)
            except KinematicsError as exc:
                raise KinematicsError(f"Newton-Raphson FK did not converge to {tol:.1e} in {max_iter} "
                                      f"iterations{where}", pose=theta, residual=exc.residual) from None
        elif not residual <= tol:
            raise KinematicsError(f"Newton-Raphson FK did not converge to {tol:.1e} in {max_iter} iterations{where}",
                                  pose=theta, residual=residual)
        self.check_poses(np.asarray(x)[None, :], argument="x", single=True)
        return x

    def _fk_along(self, theta, x0, tol, max_iter):
        """Rows solved in order, each from the previous row's solution (one mapped compiled call per chunk)."""
        call = self._calls["forward_kinematics"]
        poses = np.empty((theta.shape[0], self.n_task))
        x = x0
        for row in range(theta.shape[0]):  # each row needs the one before: the compiled call per row
            outs = [o.copy()[None, :] for o in call.single(theta[row], x, tol, float(max_iter))]
            if outs[-1][0, 0] != 1.0:
                outs[-1] = outs[-1][:, 0]
                outs[0][0] = self._fk_finish(theta[row], outs[0][0], outs, 0, tol, max_iter, True)
            poses[row] = x = outs[0][0]
        return poses

    def forward_kinematics_full(self, theta, q_guess, tol=NEWTON.tol, max_iter=NEWTON.max_iter):
        """Extended coordinates ``q_e`` (n_q,) from actuators by the extended root tracker, warm-started from ``q_guess`` (n_q,)."""
        theta = as_points(theta, self.n_actuators, "theta", batch=False)[0][0]
        q_guess = as_points(q_guess, self.n_q, "q_guess", batch=False)[0][0]
        d = self.tracker(tol, max_iter).solve(theta, q_guess[self.actuator.dependent])
        return self.actuator.assemble(theta, d)

    def _actuator_call(self, name, named, x_guess, tol, max_iter):
        tol = as_positive(tol, "tol")
        max_iter = as_count(max_iter, "max_iter")
        return self._call(name, {**named, "x_guess": x_guess}, extra=(tol, float(max_iter)))

    def actuator_forward_dynamics(self, theta, thetadot, tau, x_guess, tol=NEWTON.tol, max_iter=NEWTON.max_iter):
        """Actuator accelerations ``thetaddot`` from actuator positions, rates and efforts.

        The pose comes from the compiled pose-Newton FK started at ``x_guess``; shapes as
        :meth:`forward_dynamics` with actuator coordinates [m or rad] in place of the pose.
        """
        outs, single = self._actuator_call("actuator_forward_dynamics", {"theta": theta, "thetadot": thetadot,
                                                                        "tau": tau}, x_guess, tol, max_iter)
        return outs[0][0] if single else outs[0]

    def actuator_inverse_dynamics(self, theta, thetadot, thetaddot, x_guess, tol=NEWTON.tol, max_iter=NEWTON.max_iter):
        """Actuator efforts [N or N m] that produce ``thetaddot`` at ``(theta, thetadot)``; the pose by FK from ``x_guess``."""
        outs, single = self._actuator_call("actuator_inverse_dynamics", {"theta": theta, "thetadot": thetadot,
                                                                        "thetaddot": thetaddot}, x_guess, tol,
                                           max_iter)
        return outs[0][0] if single else outs[0]

    def actuator_energy(self, theta, thetadot, x_guess, tol=NEWTON.tol, max_iter=NEWTON.max_iter):
        """Total mechanical energy [J] at actuator positions and rates; the pose by FK from ``x_guess``."""
        outs, single = self._actuator_call("actuator_energy", {"theta": theta, "thetadot": thetadot}, x_guess, tol,
                                           max_iter)
        return float(outs[0][0, 0]) if single else outs[0][:, 0]


# widths of each public call's point arguments (the scalars tol, max_iter come after)
_PUBLIC_CALLS = {
    "inverse_kinematics": ("x", lambda m: [m.n_task]),
    "forward_dynamics": ("x", lambda m: [m.n_task, m.n_task, m.n_actuators]),
    "inverse_dynamics": ("x", lambda m: [m.n_task, m.n_task, m.n_task]),
    "energy": ("x", lambda m: [m.n_task, m.n_task]),
    "forward_kinematics": ("theta", lambda m: [m.n_actuators, m.n_task]),
    "actuator_forward_dynamics": ("theta", lambda m: [m.n_actuators] * 3 + [m.n_task]),
    "actuator_inverse_dynamics": ("theta", lambda m: [m.n_actuators] * 3 + [m.n_task]),
    "actuator_energy": ("theta", lambda m: [m.n_actuators] * 2 + [m.n_task]),
}


_MODEL_CACHE = {}


def load_model(name_or_spec, overrides=None, parameters=()):
    """Load a model by shipped name (``"srspm"``, ``"rss6"``, ``"pus6"``), path, or :class:`ModelSpec`.

    Models with the same content are built once per process and shared (they are read-only).

    Parameters
    ----------
    name_or_spec : str, Path or ModelSpec
    overrides : dict, optional
        Parameters to replace, e.g. ``{"platform": {"mass": 0.25}}``.
    parameters : sequence of str
        Dynamic parameters kept as runtime inputs (see :class:`Model`); their values here are the defaults.

    Returns
    -------
    Model

    Raises
    ------
    InputTypeError
        ``name_or_spec`` is not a name, a path or a ModelSpec, or ``overrides`` is not a mapping.
    SpecError
        No such model, an invalid file, or overrides the model's checks refuse.
    """
    if isinstance(name_or_spec, ModelSpec):
        spec = name_or_spec
    elif isinstance(name_or_spec, (str, os.PathLike)):
        spec = load_model_spec(name_or_spec)
    else:
        raise InputTypeError(f"expected a model name, a path or a ModelSpec, got {short(name_or_spec)}",
                             argument="name_or_spec")
    if overrides is not None and not isinstance(overrides, dict):
        raise InputTypeError(f"expected a mapping of model keys, got {short(overrides)}", argument="overrides")
    spec = spec.with_overrides(overrides)
    parameters = tuple(parameters)
    key = (spec.digest(), parameters)
    if key not in _MODEL_CACHE:
        _MODEL_CACHE[key] = Model(spec, parameters=parameters)
    return _MODEL_CACHE[key]
