"""Model-predictive cueing: the perceived-motion error over a horizon, under the machine's exact limits.

Every cueing period the platform's next accelerations are planned over a horizon (``steps`` steps of
``horizon / steps`` seconds, a coarse grid; or, with ``first_step``, steps growing geometrically from it, each
step's terms weighted by its duration) by a convex QP solved with CasADi's DAQP interface:

- **prediction**: the platform's pose deviation ``s = (x, y, z, roll, pitch, yaw)`` from the neutral pose as
  double integrators of the planned accelerations ``u`` (held over each step), and the otolith and canal
  models (:mod:`~srspm_ctrl.cueing.vestibular`) driven by the platform's linearised specific force
  ``(u_x - g pitch, u_y + g roll, u_z)`` and angular velocity ``(roll', pitch', yaw')``;
- **cost**: the perceived specific force and angular velocity against the vehicle's over the horizon (the
  telemetry ahead is known: offline cueing; less what a platform at rest is perceived to feel), with weights
  ``q_force``, ``q_rate``, plus the washout terms ``q_position |s|^2``, ``q_velocity |s'|^2`` and
  ``r_acceleration |u|^2``;
- **constraints**: every margin of the model's pose check (the legs' reach, actuator strokes, joint cones,
  leg clearances: ``Model.pose_margins_expression``, the exact model's) and, with ``singularity_constraints``
  1 (the default; 0 leaves them out and halves a period's cost), both singularity measures above their
  threshold (the workspace atlas's, ``Model.conditioning_expressions``) at every step, linearised about the
  last plan shifted by one period, at least ``margin`` (in each margin's own unit; a margin undefined at its
  linearisation point is dropped for that period); the accelerations within ``acceleration_limit``. The
  constraints hold at the prediction grid's steps, not between them.

The first planned acceleration is applied over one cueing period (exact for the double integrators and the
vestibular models), then the horizon moves on. The linear model's matrices are computed once; a period costs
the constraints' linearisation (one mapped CasADi call) and one QP.
"""

import dataclasses
import time

import casadi as ca
import numpy as np
import scipy.linalg

from ..build.codegen import compile_functions
from ..core.casadi_tools import named_function
from ..core.geometry import rpy_to_gibbs
from ..dynamics.statics import SINGULARITY_THRESHOLD
from ..errors import InputError, NumericalError
from .telemetry import GRAVITY
from .vestibular import canal, otolith, perceive, state_space
from .washout import PlatformMotion, _positive

__all__ = ["MPCCueing", "margins_function"]


_MARGINS = {}


def margins_function(model, singularities=True):
    """``cueing_margins(s, neutral) -> (margins, d margins / d s)`` of the platform's deviation ``s = (x, y, z, roll,
    pitch, yaw)`` from the position ``neutral`` (3,) [m]: every margin of the model's pose check and, with
    ``singularities``, both singularity measures less their threshold, and their Jacobian (n_margins, 6).

    Compiled once per model and choice (cached on disk as every compiled Function is; about 30 s for the 6-RSS
    with the singularity measures, whose Jacobian is 40,000 operations), since a period evaluates it at every
    step of the horizon: 0.3 ms for 20 steps compiled, against 5 ms on CasADi's virtual machine.
    """
    key = (model.spec.digest(), bool(singularities))
    if key not in _MARGINS:
        s_sym, centre = ca.SX.sym("s", 6), ca.SX.sym("neutral", 3)
        pose = ca.vertcat(centre + s_sym[0:3], rpy_to_gibbs(s_sym[3], s_sym[4], s_sym[5]))
        margins = model.pose_margins_expression(pose)
        if singularities:
            measures = model.conditioning_expressions()
            singular = ca.substitute(ca.vertcat(measures["gain"], measures["configuration"]), model.task_symbols[0],
                                     pose)
            margins = ca.vertcat(margins, singular - SINGULARITY_THRESHOLD)
        function = named_function("cueing_margins", [s_sym, centre], ["s", "neutral"],
                                  [margins, ca.jacobian(margins, s_sym)], ["margins", "jacobian"])
        name = f"cueing_margins_{model.spec.name}{'' if singularities else '_no_singularities'}"
        _MARGINS[key] = compile_functions([function], name, model.codegen,
                                          spec_digest=model.spec.digest())["cueing_margins"]
    return _MARGINS[key]


def _platform_model():
    """Continuous ``z' = A z + B u``, perceived ``y = C z`` of the module's prediction (z: s, s', otoliths, canals)."""
    ao, bo, co, _ = state_space(otolith())
    ac, bc, cc, _ = state_space(canal())
    no, nc = ao.shape[0], ac.shape[0]
    n = 12 + 3 * no + 3 * nc
    a, b, c = np.zeros((n, n)), np.zeros((n, 6)), np.zeros((6, n))
    a[0:6, 6:12] = np.eye(6)
    b[6:12, :] = np.eye(6)
    for j in range(3):
        o = slice(12 + j * no, 12 + (j + 1) * no)
        a[o, o] = ao
        b[o, j] = bo[:, 0]  # the acceleration along the axis
        if j == 0:
            a[o, 4] += -GRAVITY * bo[:, 0]  # pitch tilts gravity into -x
        elif j == 1:
            a[o, 3] += GRAVITY * bo[:, 0]  # roll tilts gravity into +y
        c[j, o] = co[0]
        k = slice(12 + 3 * no + j * nc, 12 + 3 * no + (j + 1) * nc)
        a[k, k] = ac
        a[k, 9 + j] = bc[:, 0]  # driven by the angle rates
        c[3 + j, k] = cc[0]
    return a, b, c


def _discrete(a, b, dt):
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = scipy.linalg.expm(big * dt)
    return e[:n, :n], e[:n, n:]


@dataclasses.dataclass(frozen=True)
class MPCCueing:
    """Model-predictive cueing (the module's docs); :meth:`run` needs the model (its limits)."""

    horizon: float = 4.0
    steps: int = 20
    first_step: float = 0.0
    q_force: float = 1.0
    q_rate: float = 10.0
    q_position: float = 1.0
    q_velocity: float = 0.5
    r_acceleration: float = 0.01
    acceleration_limit: float = 20.0
    margin: float = 0.01
    singularity_constraints: float = 1.0
    name = "mpc_cueing"
    needs_model = True

    def __post_init__(self):
        for field in ("horizon", "q_force", "q_rate", "q_position", "q_velocity", "r_acceleration",
                      "acceleration_limit"):
            _positive(field, getattr(self, field), "algorithm.")
        if not (float(self.steps).is_integer() and 2 <= self.steps <= 200):
            raise InputError(f"a whole number in [2, 200], got {self.steps!r}", argument="algorithm.steps")
        if self.singularity_constraints not in (0.0, 1.0):
            raise InputError(f"1 (on) or 0 (off), got {self.singularity_constraints!r}",
                             argument="algorithm.singularity_constraints")
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise InputError(f"must be >= 0, got {self.margin!r}", argument="algorithm.margin")
        if not (np.isfinite(self.first_step) and 0.0 <= self.first_step <= self.horizon / self.steps):
            raise InputError(f"0 (a uniform grid) or a step in (0, horizon / steps] [s], got {self.first_step!r}",
                             argument="algorithm.first_step")

    def durations(self):
        """The prediction grid's steps [s] (steps,): uniform, or growing geometrically from ``first_step`` so that
        they fill the horizon."""
        steps, first = int(self.steps), float(self.first_step)
        if first == 0.0 or np.isclose(first * steps, self.horizon):
            return np.full(steps, self.horizon / steps)
        low, high = 1.0, 2.0
        while first * (high ** steps - 1) / (high - 1) < self.horizon:
            high *= 2.0
        for _ in range(200):  # bisection on the ratio
            ratio = 0.5 * (low + high)
            low, high = (ratio, high) if first * (ratio ** steps - 1) / (ratio - 1) < self.horizon else (low, ratio)
        durations = first * ratio ** np.arange(steps)
        return durations * (self.horizon / durations.sum())

    def _step_function(self, lin, neutral, n_m, steps, n, hess, ys_g, ys_p, s_g, s_p, v_g, v_p, wy, ws):
        """One period as one CasADi Function ``(z, reference, last plan) -> (u0, plan, ok)``: the margins'
        linearisation, the QP's data and its DAQP solve in one graph (no data crosses into Python)."""
        z, ref, plan = ca.MX.sym("z", n), ca.MX.sym("reference", 6 * steps), ca.MX.sym("plan", 6 * steps)
        values, jac = lin(ca.reshape(plan, 6, steps), ca.repmat(ca.DM(neutral), 1, steps))  # (n_m, steps), (n_m, 6 steps)
        s_free = ca.mtimes(ca.DM(s_p), z)
        rows, lower = [], []
        for j in range(steps):
            jj = jac[:, 6 * j:6 * (j + 1)]
            rows.append(ca.mtimes(jj, ca.DM(s_g[6 * j:6 * (j + 1)])))
            lower.append(self.margin - values[:, j] - ca.mtimes(jj, s_free[6 * j:6 * (j + 1)] - plan[6 * j:6 * (j + 1)]))
        grad = (ca.mtimes(ca.DM((ys_g.T * wy)), ca.mtimes(ca.DM(ys_p), z) - ref)
                + self.q_position * ca.mtimes(ca.DM((s_g.T * ws) @ s_p), z)
                + self.q_velocity * ca.mtimes(ca.DM((v_g.T * ws) @ v_p), z))
        solver = ca.conic("cueing_qp", "daqp", {"h": ca.Sparsity.dense(6 * steps, 6 * steps),
                                                "a": ca.Sparsity.dense(steps * n_m, 6 * steps)},
                          {"error_on_fail": False})
        limit = self.acceleration_limit
        a_mat, lba = ca.vertcat(*rows), ca.vertcat(*lower)
        # a margin undefined at its linearisation point (the inverse kinematics out of its domain there) is dropped
        # for this period: its row zero, its bound -inf
        defined = ca.logic_and(lba == lba, ca.sum2(ca.fabs(a_mat)) == ca.sum2(ca.fabs(a_mat)))
        a_mat = ca.if_else(ca.repmat(defined, 1, 6 * steps), a_mat, 0.0)
        lba = ca.if_else(defined, lba, -ca.inf)
        sol = solver(h=ca.DM(hess), g=grad, a=a_mat, lba=lba, uba=ca.inf, lbx=-limit, ubx=limit)
        u = sol["x"]
        planned = s_free + ca.mtimes(ca.DM(s_g), u)
        # a plan is kept only if it meets the linearised margins and the bounds (an infeasible QP's answer does not)
        slack = ca.mmin(ca.mtimes(a_mat, u) - lba)
        ok = ca.logic_and(slack >= -1e-6, ca.mmax(ca.fabs(u)) <= limit * (1 + 1e-9))
        return ca.Function("cueing_step", [z, ref, plan], [u[:6], planned, ok])

    @staticmethod
    def _shifted(plan, grid, dt):
        """The next period's linearisation points: the plan's poses (6 steps,) at its grid's times moved on by one
        period, interpolated along the plan (held at its last pose beyond it)."""
        poses = plan.reshape(-1, 6)
        later = np.minimum(grid + dt, grid[-1])
        return np.column_stack([np.interp(later, grid, poses[:, j]) for j in range(6)]).ravel()

    def run(self, telemetry, model=None, neutral=None, progress=None):
        """The platform motion of a uniformly sampled telemetry on ``model`` about ``neutral`` (default its home).

        Returns
        -------
        PlatformMotion
            Its ``info``: QPs solved, the cueing period and the solves' median, 99th percentile and largest
            time [s].
        """
        if model is None:
            raise InputError("model-predictive cueing plans within a model's limits: give the model",
                             argument="model")
        tel = telemetry
        t = tel.t
        dt = float(t[1] - t[0])
        steps = int(self.steps)
        durations = self.durations()
        grid = np.cumsum(durations)  # the grid's times ahead of the period's start [s]
        neutral = np.asarray(model.mechanism.home[:3] if neutral is None else neutral, dtype=float)
        a, b, c = _platform_model()
        n = a.shape[0]
        phi_dt, gam_dt = _discrete(a, b, dt)
        # condensed prediction over the horizon: z_(j+1) = P_j z0 + sum_i G_ji u_i, step j of durations[j]
        maps = [_discrete(a, b, float(h)) for h in durations]
        big_p = np.zeros((steps * n, n))
        big_g = np.zeros((steps * n, steps * 6))
        p_j, g_j = np.eye(n), np.zeros((n, steps * 6))
        for j, (phi, gam) in enumerate(maps):
            p_j, g_j = phi @ p_j, phi @ g_j
            g_j[:, j * 6:(j + 1) * 6] = gam
            big_p[j * n:(j + 1) * n], big_g[j * n:(j + 1) * n] = p_j, g_j
        sel_y = np.kron(np.eye(steps), c)
        sel_s = np.kron(np.eye(steps), np.eye(n)[0:6])
        sel_v = np.kron(np.eye(steps), np.eye(n)[6:12])
        # each step's terms weighted by its duration (the integral over the horizon; 1 on a uniform grid)
        weight = durations / durations.mean()
        wy = np.kron(weight, np.r_[[self.q_force] * 3, [self.q_rate] * 3])
        ws = np.kron(weight, np.ones(6))
        ys_g, s_g, v_g = sel_y @ big_g, sel_s @ big_g, sel_v @ big_g
        ys_p, s_p, v_p = sel_y @ big_p, sel_s @ big_p, sel_v @ big_p
        hess = (ys_g.T * wy) @ ys_g + self.q_position * (s_g.T * ws) @ s_g + self.q_velocity * (v_g.T * ws) @ v_g \
            + self.r_acceleration * np.diag(ws)
        hess = 0.5 * (hess + hess.T)
        # the vehicle's perceived motion on the fine grid, less what a platform at rest gives (gravity's perception):
        # the deviations the platform's motion must make; a telemetry that starts mid-manoeuvre is cued from rest
        vf, vw = perceive(t, tel.specific_force, tel.angular_velocity)
        rest, _ = perceive(t[:2], np.tile([0.0, 0.0, GRAVITY], (2, 1)), np.zeros((2, 3)))
        reference = np.column_stack([vf - rest[0], vw])
        # the exact model's margins and their derivative in s, mapped over the horizon (compiled once per model)
        margins = margins_function(model, bool(self.singularity_constraints))
        lin = margins.map(steps)
        n_m = margins.size1_out(0)
        step = self._step_function(lin, neutral, n_m, steps, n, hess, ys_g, ys_p, s_g, s_p, v_g, v_p, wy, ws)
        z = np.zeros(n)
        plan_s = np.zeros(6 * steps)
        position, angles = np.zeros((len(t), 3)), np.zeros((len(t), 3))
        seconds = []
        for k in range(len(t)):
            position[k], angles[k] = z[0:3], z[3:6]
            clock = time.perf_counter()
            times = t[k] + grid
            ref = np.column_stack([np.interp(times, t, reference[:, j]) for j in range(6)]).ravel()
            u0, plan, ok = step(z, ref, plan_s)
            if not float(ok) > 0:
                raise NumericalError("the cueing QP found no plan within the machine's limits", quantity="mpc_cueing",
                                     time=float(t[k]))
            plan = np.asarray(plan).ravel()
            plan_s = self._shifted(plan, grid, dt)
            z = phi_dt @ z + gam_dt @ np.asarray(u0).ravel()
            seconds.append(time.perf_counter() - clock)
            if progress is not None and k % 50 == 0:
                progress(k, len(t))
        info = {"qps": len(seconds), "period_s": dt, "solve_s_median": float(np.median(seconds)),
                "solve_s_p99": float(np.percentile(seconds, 99)), "solve_s_max": float(np.max(seconds))}
        return PlatformMotion(t, position, angles, np.zeros((len(t), 3)), self.name, info)
