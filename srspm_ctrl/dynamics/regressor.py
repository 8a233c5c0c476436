"""The inverse dynamics linear in the inertial parameters: ``tau = Y(x, xdot, xddot) p``, for any mechanism.

Each body's standard parameters, about its ``origin`` in body axes (:class:`~srspm_ctrl.mechanisms.base.Body`):
the mass ``m``, the first moments ``m c`` (3) and the inertia about the origin
``I_o = I_c + m (c'c 1 - c c')`` (6: xx, xy, xz, yy, yz, zz). With them the kinetic energy
``T = m |v_o|^2 / 2 + v_o . (omega x R m c) + omega_b' I_o omega_b / 2`` and the potential
``V = g (m z_o + e_z' R m c)`` are linear in the parameters, and so is the generalised force of
Lagrange's equations; the regressor is its exact Jacobian (CasADi), mapped to the actuator efforts
exactly as the model's inverse dynamics is, ``tau = J^-T S' f`` (``S`` the velocity map, ``J`` the
actuator Jacobian). A model with an ``actuators`` section adds per actuator
the rotor's reflected inertia (``tau_i += r_i theta_ddot_i``), Coulomb friction (``tanh(theta_dot_i / v_e)``, the
model's smoothing), the Stribeck peak's excess over it (``(F_s - F_c) exp(-(theta_dot_i / v_s)^2) tanh(theta_dot_i /
v_e)``: linear once its velocity ``v_s`` is fixed; :meth:`Regressor.stribeck_columns` evaluates it at another),
viscous friction (``theta_dot_i``) and an effort offset (1): ``Y p`` is the model's efforts, friction included.

:func:`base_parameters` finds the identifiable combinations numerically.
"""

import os
from functools import cached_property

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions
from ..core.casadi_tools import BufferedFunction, named_function

__all__ = ["Regressor", "STANDARD_PARAMETERS", "base_parameters", "BaseParameters"]

STANDARD_PARAMETERS = ("mass", "mx", "my", "mz", "ixx", "ixy", "ixz", "iyy", "iyz", "izz")
"""The ten standard parameters of a body, in order (first moments and inertia about the body's origin)."""

CHUNK = 128
"""Samples per call of the mapped regressor."""

_ACTUATOR_PARAMETERS = ("rotor_inertia", "coulomb", "stribeck", "viscous", "offset")

DEFAULT_STRIBECK_VELOCITY = 0.05
"""The Stribeck column's velocity [m/s or rad/s] for a model whose friction has no peak (its value is then 0)."""


def _inertia_matrix(p):
    """The symmetric 3 x 3 inertia of its six entries ``(xx, xy, xz, yy, yz, zz)``."""
    return ca.vertcat(ca.horzcat(p[0], p[1], p[2]), ca.horzcat(p[1], p[3], p[4]), ca.horzcat(p[2], p[4], p[5]))


class Regressor:
    """The regressor of a model (see the module docstring).

    Parameters
    ----------
    model : Model
        Numeric (no runtime parameters); every body must declare ``origin`` and ``com``.

    Raises
    ------
    ValueError
        A body without an origin (a plug-in mechanism that does not declare them).
    """

    def __init__(self, model):
        missing = [b.name for b in model.system.bodies if b.origin is None or b.com is None]
        if missing:
            raise ValueError(f"the regressor needs each body's origin and com; {', '.join(missing[:3])} "
                             f"{'has' if len(missing) == 1 else 'have'} none")
        self.model = model
        self._chunks = {}

    @cached_property
    def names(self):
        """Parameter names, ``body.parameter`` then ``actuatorK.parameter`` (one per column of ``Y``)."""
        names = [f"{b.name}.{p}" for b in self.model.system.bodies for p in STANDARD_PARAMETERS]
        names += [f"actuator{i + 1}.{p}" for p in self.actuator_parameters for i in range(self.model.n_actuators)]
        return tuple(names)

    @cached_property
    def base(self):
        """The :class:`BaseParameters` of this regressor (:func:`base_parameters` with its defaults), found once."""
        return base_parameters(self)

    @cached_property
    def actuator_parameters(self):
        """The actuator parameters of each actuator, in column order (empty for ideal actuators)."""
        act = self.model.actuation
        if not act.present:
            return ()
        return _ACTUATOR_PARAMETERS

    @cached_property
    def stribeck_velocity(self):
        """The Stribeck velocity of the ``stribeck`` columns [m/s or rad/s]: the model's, or
        ``DEFAULT_STRIBECK_VELOCITY`` for a friction without a peak."""
        act = self.model.actuation
        k = self.model.n_actuators
        if act.present and np.any(act.per_actuator("static", k) > act.per_actuator("coulomb", k)):
            return float(act.stribeck_velocity)
        return DEFAULT_STRIBECK_VELOCITY

    def stribeck_columns(self, thetadot, velocity):
        """The ``stribeck`` columns at another Stribeck velocity: (N m, m), rows as :meth:`actuator_batch`'s.

        Parameters
        ----------
        thetadot : (N, m) array
            Actuator rates [m/s or rad/s].
        velocity : float
            The Stribeck velocity ``v_s`` [m/s or rad/s].
        """
        v = np.asarray(thetadot, dtype=float)
        act = self.model.actuation
        column = np.exp(-(v / velocity) ** 2) * np.tanh(v / act.smoothing_velocity)  # (N, m)
        n, m = v.shape
        out = np.zeros((n, m, m))
        out[:, np.arange(m), np.arange(m)] = column
        return out.reshape(n * m, m)

    def column_indices(self, parameter):
        """The columns of one actuator parameter (``"stribeck"``, ...), actuator 1 first (m,) int."""
        return np.array([self.names.index(f"actuator{i + 1}.{parameter}") for i in range(self.model.n_actuators)])

    def values(self):
        """The model's own parameter values (n_p,) in the order of :attr:`names` (standard ones from its bodies)."""
        out = []
        for body in self.model.system.bodies:
            m = float(body.mass)
            c = np.asarray(body.com, dtype=float).ravel()
            inertia = np.asarray(body.inertia, dtype=float) + m * (c @ c * np.eye(3) - np.outer(c, c))
            out += [m, *(m * c), inertia[0, 0], inertia[0, 1], inertia[0, 2], inertia[1, 1], inertia[1, 2],
                    inertia[2, 2]]
        act = self.model.actuation
        if act.present:
            k = self.model.n_actuators
            each = {name: act.per_actuator(name, k)
                    for name in ("reflected_inertia", "coulomb", "static", "viscous", "effort_offset")}
            value = {"rotor_inertia": each["reflected_inertia"], "coulomb": each["coulomb"],
                     "stribeck": each["static"] - each["coulomb"], "viscous": each["viscous"],
                     "offset": each["effort_offset"]}
            out += [float(v) for p in self.actuator_parameters for v in value[p]]
        return np.array(out)

    @cached_property
    def _extended(self):
        """``Y_e(q, qd, qdd)`` (n_q, n_body_parameters): the extended generalised force per parameter (SX)."""
        system = self.model.system
        q, qd, qdd = system.q, system.qd, system.qdd
        params, kinetic, potential = [], 0, 0
        for body in system.bodies:
            p = ca.SX.sym(body.name, len(STANDARD_PARAMETERS))
            params.append(p)
            m, mc, inertia = p[0], p[1:4], _inertia_matrix(p[4:10])
            v_o = ca.jtimes(body.origin, q, qd)
            omega = system.angular_velocity_of(body)
            rot = body.rotation
            kinetic += 0.5 * m * ca.dot(v_o, v_o) + ca.dot(v_o, ca.cross(rot @ omega, rot @ mc)) \
                + 0.5 * ca.bilin(inertia, omega, omega)
            potential += system.gravity * (m * body.origin[2] + (rot @ mc)[2])
        p = ca.vertcat(*params)
        momentum = ca.gradient(kinetic, qd)
        force = (ca.jtimes(momentum, ca.vertcat(q, qd), ca.vertcat(qd, qdd)) - ca.gradient(kinetic, q)
                 + ca.gradient(potential, q))
        return ca.jacobian(force, p)

    @cached_property
    def task_function(self):
        """``(x, xdot, xddot) -> Y`` (n_actuators, n_p): the regressor of the efforts at task states (SX Function)."""
        model = self.model
        tf = model.task_functions
        x, xd, xdd = (ca.SX.sym(k, model.n_task) for k in ("x", "xdot", "xddot"))
        q = tf["inverse_kinematics"](x)
        qd, qdd = tf["extended_rates"](x, xd, xdd)
        system = model.system
        y_e = ca.substitute(self._extended, ca.vertcat(system.q, system.qd, system.qdd), ca.vertcat(q, qd, qdd))
        rates = tf["velocity_map"](x)  # S = dq_e/dx
        solver = model.actuator_solver(tf["actuator_jacobian"](x))
        task = rates.T @ y_e  # (n_task, n_p)
        columns = [solver.solve_transposed(task[:, j]) for j in range(task.size2())]
        y = ca.horzcat(*columns)
        act = model.actuation
        if act.present:
            k = model.n_actuators
            jac = tf["actuator_jacobian"](x)
            thetad = jac @ xd
            thetadd = jac @ xdd + tf["actuator_bias"](x, xd)
            smooth = ca.tanh(thetad / act.smoothing_velocity)
            peak = ca.exp(-(thetad / self.stribeck_velocity) ** 2) * smooth
            columns = {"rotor_inertia": thetadd, "coulomb": smooth, "stribeck": peak, "viscous": thetad,
                       "offset": ca.DM.ones(k)}
            y = ca.horzcat(y, *(ca.diag(columns[p]) for p in self.actuator_parameters))
        return named_function(f"regressor_{model.spec.name}", [x, xd, xdd], ["x", "xdot", "xddot"], [ca.densify(y)],
                              ["Y"])

    @cached_property
    def actuator_function(self):
        """``(x, thetadot, thetaddot) -> Y`` (n_actuators, n_p): the regressor at a pose and actuator rates (SX Function).

        ``xdot = J^-1 thetadot`` and ``xddot = J^-1 (thetaddot - Jdot xdot)`` inside, ``J`` the actuator Jacobian.
        """
        model = self.model
        tf = model.task_functions
        x = ca.SX.sym("x", model.n_task)
        thetad, thetadd = (ca.SX.sym(k, model.n_actuators) for k in ("thetadot", "thetaddot"))
        solver = model.actuator_solver(tf["actuator_jacobian"](x))
        xd = solver.solve(thetad)
        xdd = solver.solve(thetadd - tf["actuator_bias"](x, xd))
        y = self.task_function(x, xd, xdd)
        return named_function(f"actuator_regressor_{model.spec.name}", [x, thetad, thetadd],
                              ["x", "thetadot", "thetaddot"], [y], ["Y"])

    @cached_property
    def _compiled_actuator_function(self):
        """:attr:`actuator_function` compiled to C (cached on disk; the virtual machine without a compiler)."""
        model = self.model
        name = self.actuator_function.name()
        return compile_functions([self.actuator_function], name, model.codegen, spec_digest=model.spec.digest())[name]

    def actuator_batch(self, x, thetadot, thetaddot):
        """``Y`` stacked over N samples of poses (N, n_task) and actuator rates (N, n_actuators): (N m, n_p).

        Evaluated by the compiled :attr:`actuator_function` (compiled once per model and cached on disk,
        about 15 s; the virtual machine where no C compiler is found), mapped over the samples on the cores.
        """
        return self._stacked(self._compiled_actuator_function, x, thetadot, thetaddot)

    def _stacked(self, function, *args):
        """``function`` (dense, one sample) over N samples in chunks of ``CHUNK`` samples, stacked (N m, n_p).

        One mapped Function of fixed size (threads on the cores) called on numpy buffers: no new map
        per sample count and no conversion of a large CasADi matrix (each about a tenth of a second).
        """
        if function.name() not in self._chunks:
            self._chunks[function.name()] = BufferedFunction(function.map(CHUNK, "thread", os.cpu_count() or 1))
        mapped = self._chunks[function.name()]
        args = [np.atleast_2d(np.asarray(a, dtype=float)) for a in args]
        n = len(args[0])
        m, n_p = self.model.n_actuators, len(self.names)
        out = np.empty((n, m, n_p))
        for start in range(0, n, CHUNK):
            part = [a[start:start + CHUNK] for a in args]
            k = len(part[0])
            if k < CHUNK:  # the last chunk padded with its last sample
                part = [np.vstack([p, np.repeat(p[-1:], CHUNK - k, axis=0)]) for p in part]
            # inputs (nnz, CHUNK) column-major are (CHUNK, nnz) rows; the output (m, CHUNK n_p) column-major
            # is sample k's Y in columns k n_p .. (k + 1) n_p
            res = mapped(*[np.ascontiguousarray(p).ravel() for p in part])[0]
            out[start:start + k] = res.reshape(CHUNK, n_p, m).transpose(0, 2, 1)[:k]
        return out.reshape(n * m, n_p)

    def __call__(self, x, xdot, xddot):
        """``Y`` (n_actuators, n_p) at one task state (numbers)."""
        return np.asarray(self.task_function(x, xdot, xddot), dtype=float)

    def batch(self, x, xdot, xddot):
        """``Y`` stacked over N task states, (N n_actuators, n_p): rows of sample 0, then sample 1, ..."""
        return self._stacked(self.task_function, x, xdot, xddot)


class BaseParameters:
    """The identifiable combinations of a regressor's parameters (see :func:`base_parameters`).

    Attributes
    ----------
    names : tuple of str
        All parameter names.
    independent : (r,) int
        Columns kept, in the order of the base parameters.
    combination : (r, n_p) ndarray
        ``beta = combination @ p``: each base parameter as a linear combination of the standard ones.
    rank : int
    tolerance : float
        The rank tolerance used (relative to the largest diagonal entry of the QR factor ``R``).
    """

    def __init__(self, names, independent, combination, tolerance):
        self.names, self.independent, self.combination = names, independent, combination
        self.rank, self.tolerance = len(independent), tolerance

    def without(self, columns):
        """These base parameters less those that are one of ``columns`` (a model class without those terms).

        Parameters
        ----------
        columns : (k,) int array
            Columns of the regressor (standard parameters) to leave out: base parameters of their own (no other
            base parameter combines them beyond round-off; ValueError otherwise).
        """
        columns = np.asarray(columns, dtype=int)
        own = self.combination[:, columns].copy()
        own[np.isin(self.independent, columns), :] = 0.0  # a base parameter's own column
        if np.max(np.abs(own), initial=0.0) > 1e-6:
            raise ValueError("a base parameter combines a column that leaves with others")
        keep = ~np.isin(self.independent, columns)
        combination = self.combination[keep].copy()
        combination[:, columns] = 0.0
        return BaseParameters(self.names, self.independent[keep], combination, self.tolerance)

    def describe(self, digits=6):
        """Each base parameter as text, e.g. ``'platform.mass + 2 cylinder1.mass'``."""
        out = []
        for row in self.combination:
            terms = []
            for j in np.flatnonzero(np.abs(row) > 10.0 ** -digits):
                coef = row[j]
                text = self.names[j] if abs(coef - 1) < 10.0 ** -digits else f"{coef:.{digits}g} {self.names[j]}"
                terms.append(text)
            out.append(" + ".join(terms).replace("+ -", "- "))
        return out


def base_parameters(regressor, samples=120, seed=0, tolerance=1e-8):
    """The base parameters of a regressor: a rank-revealing QR with column pivoting of ``Y`` over random states.

    Parameters
    ----------
    regressor : Regressor
    samples : int
        Random reachable states (poses in the workspace box, random rates and accelerations) stacked.
    seed : int
    tolerance : float
        A column is dependent when its ``|R_jj|`` is below ``tolerance`` times the largest: the numerical
        rank of the stacked regressor (its columns scaled to unit norm first, so that units do not decide).

    Returns
    -------
    BaseParameters
    """
    model = regressor.model
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    poses = []
    while len(poses) < samples:
        x = centre + rng.uniform(-0.5, 0.5, model.n_task) * half
        if model.pose_problems(x[None, :]) is None:
            poses.append(x)
    x = np.array(poses)
    y = regressor.batch(x, rng.normal(0, 0.5, x.shape), rng.normal(0, 2.0, x.shape))
    norms = np.linalg.norm(y, axis=0)
    used = norms > 1e-10 * norms.max()  # a parameter that moves nothing (a mass at a fixed joint) gives round-off
    scaled = y[:, used] / norms[used]
    import scipy.linalg  # imported here: a run that never asks for the base parameters does not pay for scipy

    _, r, perm = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > tolerance * diag[0]))
    columns = np.flatnonzero(used)
    independent, dependent = columns[perm[:rank]], columns[perm[rank:]]
    # Y_D = Y_B K (least squares in the scaled columns): beta = p_B + K p_D
    k = scipy.linalg.solve_triangular(r[:rank, :rank], r[:rank, rank:])
    k = k * norms[dependent][None, :] / norms[independent][:, None]
    combination = np.zeros((rank, len(regressor.names)))
    combination[np.arange(rank), independent] = 1.0
    combination[:, dependent] = k
    return BaseParameters(regressor.names, independent, combination, tolerance)
