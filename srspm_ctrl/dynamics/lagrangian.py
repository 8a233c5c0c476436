"""The generic constrained-Lagrangian engine.

A mechanism is a set of rigid bodies whose COM positions and orientations are
CasADi SX expressions of the extended coordinates ``q_e``, plus loop-closure
equations ``eta(q_e) = 0``. From these alone the engine derives, exactly by
algorithmic differentiation, the energies and every term of

    M(q) q_dd + h(q, q_d) + G(q) = Q + J_eta(q)' lambda          (report eq. 5.4)

It knows nothing about Stewart platforms. It never forms what a caller does not
ask for: the generalised force ``M q_dd + h + G`` is the sum of the
bodies' Newton-Euler forces projected by virtual power, so inverse dynamics never
builds ``M``; ``M`` and ``h`` themselves come from the Lagrangian ``T`` (tests hold the
two forms equal).
"""

from functools import cached_property

import casadi as ca
import numpy as np

from ..core.geometry import angular_velocity_from_points, body_angular_velocity
from ..spec.model_spec import ANGULAR_VELOCITY_FORMULATIONS

__all__ = ["ConstrainedLagrangian"]


class ConstrainedLagrangian:
    """Lagrangian dynamics of bodies subject to holonomic loop closures.

    Parameters
    ----------
    q : (n,) SX
        Pure symbol of the extended coordinates.
    bodies : sequence of Body
        The mechanism's bodies (:class:`~srspm_ctrl.mechanisms.base.Body`: mass, inertia,
        position, rotation and optionally the rate matrix, expressions of ``q``).
    constraints : (m,) SX
        Loop-closure residuals ``eta(q)`` [m].
    gravity : float
        Gravitational acceleration along -z [m/s^2].
    names : sequence of str, optional
        Coordinate names, for messages and plots.
    parameters : SX, optional
        Runtime parameters the bodies depend on (masses, inertias, COMs of a parametric model):
        free symbols of the Functions here, inputs of the ones built on top.
    armature : dict of int -> float or SX, optional
        Inertia added on single coordinates, ``{index: a}`` (a motor rotor reflected through its
        transmission onto an actuator coordinate): ``T += a qd_i^2 / 2``, so ``M_ii += a`` and the
        generalised force gains ``a qdd_i`` (Pinocchio's ``armature``).
    angular_velocity : {"rotation_derivative", "three_point_velocities"}
        One of :data:`~srspm_ctrl.spec.model_spec.ANGULAR_VELOCITY_FORMULATIONS`; both give the same dynamics to round-off
        (tested), at different operation counts.

    Raises
    ------
    ValueError
        An unknown formulation, or ``three_point_velocities`` when no body declares three points.

    Notes
    -----
    Every derived quantity is exposed as a named ``casadi.Function`` in
    :attr:`functions`; reductions call them on SX arguments, which inlines them.
    """

    def __init__(self, q, bodies, constraints, gravity=9.81, names=None, parameters=None,
                 angular_velocity="rotation_derivative", armature=None):
        if angular_velocity not in ANGULAR_VELOCITY_FORMULATIONS:
            raise ValueError(f"angular_velocity must be one of {ANGULAR_VELOCITY_FORMULATIONS}, got {angular_velocity!r}")
        if angular_velocity == "three_point_velocities" and all(b.points is None for b in bodies):
            raise ValueError("three_point_velocities needs a body that declares three points (Body.points); "
                             "none of these bodies does")
        self.angular_velocity = angular_velocity
        self.armature = dict(armature or {})
        if not q.is_valid_input():
            raise ValueError("q must be a pure SX symbol")
        self.q = q
        self.n = q.numel()
        self.m = constraints.numel()
        self.bodies = tuple(bodies)
        self.constraints = constraints
        self.gravity = float(gravity)
        self.names = tuple(names) if names is not None else tuple(f"q{i}" for i in range(self.n))
        self.qd = ca.SX.sym("qd", self.n)
        self.qdd = ca.SX.sym("qdd", self.n)
        self.parameters = ca.SX(0, 1) if parameters is None else parameters
        self.allow_free = self.parameters.numel() > 0

    def angular_velocity_of(self, body):
        """The body-frame angular velocity (3,) SX of ``body`` (one of the system's bodies), linear in ``qd``,
        by the system's ``angular_velocity`` formulation."""
        if self.angular_velocity == "three_point_velocities" and body.points is not None:
            points = [body.position + body.rotation @ ca.DM(np.asarray(p, float)) for p in body.points]
            world = angular_velocity_from_points(points, [ca.jtimes(p, self.q, self.qd) for p in points])
            return body.rotation.T @ world
        if body.rate_matrix is not None:
            return body.rate_matrix @ self.qd
        return body_angular_velocity(body.rotation, self.q, self.qd)

    def angular_velocity_jacobian(self, name):
        """``J_w(q)`` (3, n) SX of the body called ``name``: its body-frame angular velocity is ``J_w q_dot``.

        Formed by this system's ``angular_velocity`` formulation.

        Raises
        ------
        KeyError
            No body has that name.
        """
        for body in self.bodies:
            if body.name == name:
                return ca.jacobian(self.angular_velocity_of(body), self.qd)
        raise KeyError(name)

    @cached_property
    def _translations(self):
        """Per body ``(body, J_v = dp/dq)``: the sparse COM velocity Jacobians."""
        return tuple((body, ca.jacobian(body.position, self.q)) for body in self.bodies)

    @cached_property
    def _rotations(self):
        """Bodies grouped by orientation: ``(w, J_w = dw/dqd, I)`` per distinct rotation.

        Bodies that share one rotation expression (the two links of a prismatic leg) share
        ``w`` and ``J_w``, and their rotational terms ``I w_dot + w x I w`` and ``J_w' I J_w``
        are linear in the body-axes inertia ``I``: one term with the summed inertia replaces
        one per body.
        """
        groups = []
        for body in self.bodies:
            # numbers (numpy) or, for a parametric model, SX; summed as CasADi matrices either way
            inertia = body.inertia if isinstance(body.inertia, ca.SX) else ca.DM(np.asarray(body.inertia, float))
            for group in groups:
                if ca.is_equal(group[0], body.rotation, 2):
                    group[2] = group[2] + inertia
                    break
            else:
                groups.append([body.rotation, body, inertia])
        out = []
        for _, body, inertia in groups:
            w = self.angular_velocity_of(body)
            out.append((w, ca.jacobian(w, self.qd), inertia))
        return tuple(out)

    # -- energies -------------------------------------------------------------
    @cached_property
    def kinetic_energy(self):
        """Kinetic energy ``T(q, qd)`` [J], SX scalar: translation per body, rotation per rotation group."""
        total = 0
        for body, j_v in self._translations:
            v = j_v @ self.qd
            total += 0.5 * body.mass * ca.dot(v, v)
        for w, _, inertia in self._rotations:
            total += 0.5 * ca.bilin(inertia, w, w)
        for i, a in self.armature.items():
            total += 0.5 * a * self.qd[i] ** 2
        return total

    @cached_property
    def potential_energy(self):
        """Gravitational potential ``V(q)`` [J], zero at z = 0, SX scalar."""
        return sum(body.mass * self.gravity * body.position[2] for body in self.bodies)

    @cached_property
    def momentum(self):
        """Generalised momentum ``dT/dqd = M(q) qd``, (n,) SX (reverse mode)."""
        return ca.gradient(self.kinetic_energy, self.qd)

    # -- equations of motion --------------------------------------------------
    @cached_property
    def mass_matrix(self):
        """Generalised mass matrix ``M(q) = sum_b m J_v' J_v + J_w' I J_w``, (n, n) sparse SX.

        Body by body from the sparse velocity Jacobians ``J_v = dp/dq`` and ``J_w = dw/dqd``:
        the Hessian of ``T`` in ``qd`` (tests hold the two equal) without differentiating ``T``.
        """
        total = ca.SX(self.n, self.n)
        for body, j_v in self._translations:
            total += body.mass * (j_v.T @ j_v)
        for _, j_w, inertia in self._rotations:
            total += j_w.T @ inertia @ j_w
        for i, a in self.armature.items():
            total[i, i] += a
        return total

    @cached_property
    def gravity_force(self):
        """Potential force ``G(q) = dV/dq``, (n,) SX."""
        return ca.gradient(self.potential_energy, self.q)

    @cached_property
    def coriolis_force(self):
        """Coriolis/centripetal force ``h(q, qd) = d(M qd)/dq qd - dT/dq``, (n,) SX."""
        return ca.jtimes(self.momentum, self.q, self.qd) - ca.gradient(self.kinetic_energy, self.q)

    @cached_property
    def coriolis_matrix(self):
        """A factor ``C(q, qd)`` with ``C qd = h``: ``C = 1/2 dh/dqd`` (h is quadratic in qd), (n, n) SX.

        Used to show the structure of ``h`` (report Fig. 6.4); it shares ``h``'s sparsity.
        """
        return 0.5 * ca.jacobian(self.coriolis_force, self.qd)

    @cached_property
    def generalized_force(self):
        """``M qdd + h + G``: the force the coordinates need for ``qdd``, (n,) SX.

        By virtual power (Jourdain's principle, equal to Lagrange's equations): each body
        contributes ``J_v' m (a + g e_z) + J_w' (I w_dot + w x I w)`` with its COM velocity
        Jacobian ``J_v = dp/dq`` and angular-velocity Jacobian ``J_w = dw/dqd``, both sparse
        (a leg's body depends on its own leg's coordinates only). Accelerations are forward
        sweeps along ``(qd, qdd)``; ``M`` is never formed, nor is ``dT/dq``.
        """
        q, qd, qdd = self.q, self.qd, self.qdd
        state, rates = ca.vertcat(q, qd), ca.vertcat(qd, qdd)
        lift = ca.DM([0.0, 0.0, self.gravity])
        total = ca.SX.zeros(self.n)
        for body, j_v in self._translations:
            # a = d/dt (dp/dq qd) as a forward sweep of the directional derivative (cheaper than J_v qd)
            total += j_v.T @ (body.mass * (ca.jtimes(ca.jtimes(body.position, q, qd), state, rates) + lift))
        for w, j_w, inertia in self._rotations:
            total += j_w.T @ (inertia @ ca.jtimes(w, state, rates) + ca.cross(w, inertia @ w))
        for i, a in self.armature.items():
            total[i] += a * qdd[i]
        return total

    # -- constraints ----------------------------------------------------------
    @cached_property
    def constraint_jacobian(self):
        """``J_eta = d eta / dq``, (m, n) sparse SX."""
        return ca.jacobian(self.constraints, self.q)

    @cached_property
    def constraint_bias(self):
        """``J_eta_dot qd``: the velocity-product term of ``d^2 eta / dt^2``, (m,) SX."""
        eta_dot = ca.jtimes(self.constraints, self.q, self.qd)
        return ca.jtimes(eta_dot, self.q, self.qd)

    # -- named Functions ------------------------------------------------------
    @cached_property
    def functions(self):
        """Named ``casadi.Function`` objects of the extended model, keyed by name."""
        q, qd, qdd = self.q, self.qd, self.qdd
        defs = {
            "kinetic_energy": ([q, qd], ["q_e", "qdot_e"], [self.kinetic_energy], ["T"]),
            "potential_energy": ([q], ["q_e"], [self.potential_energy], ["V"]),
            "energy": (
                [q, qd],
                ["q_e", "qdot_e"],
                [self.kinetic_energy + self.potential_energy],
                ["E"],
            ),
            "mass_matrix": ([q], ["q_e"], [self.mass_matrix], ["M"]),
            "coriolis": ([q, qd], ["q_e", "qdot_e"], [self.coriolis_force], ["h"]),
            "gravity": ([q], ["q_e"], [self.gravity_force], ["G"]),
            "generalized_force": (
                [q, qd, qdd],
                ["q_e", "qdot_e", "qddot_e"],
                [self.generalized_force],
                ["f"],
            ),
            "constraints": ([q], ["q_e"], [self.constraints], ["eta"]),
            "constraint_jacobian": ([q], ["q_e"], [self.constraint_jacobian], ["J_eta"]),
            "constraint_bias": ([q, qd], ["q_e", "qdot_e"], [self.constraint_bias], ["Jdot_qdot"]),
            # report section 4.2: max-norm loop-closure residuals of order 0, 1, 2
            "consistency": (
                [q, qd, qdd],
                ["q_e", "qdot_e", "qddot_e"],
                [
                    ca.mmax(ca.fabs(self.constraints)),
                    ca.mmax(ca.fabs(self.constraint_jacobian @ qd)),
                    ca.mmax(ca.fabs(self.constraint_jacobian @ qdd + self.constraint_bias)),
                ],
                ["e1", "e2", "e3"],
            ),
        }
        options = {"allow_free": True} if self.allow_free else {}
        return {
            name: ca.Function(name, ins, outs, in_names, out_names, options)
            for name, (ins, in_names, outs, out_names) in defs.items()
        }
