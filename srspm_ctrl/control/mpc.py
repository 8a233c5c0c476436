"""Model-predictive control on the exact task-space model (report section 8.2).

``controller: {type: mpc, ...}`` plans the actuator efforts over a horizon of ``horizon`` steps of
``step`` seconds, within hard effort limits, and applies the first; it re-plans every control
period (a real-time iteration: one QP per period, linearised along the previous plan).

The formulation (chosen by measurement: ``benchmarks/run.py`` reproduces the figures)
--------------------------------------------------------------------------------------
The prediction is the extended model mapped to task space in its *inverse-dynamics* form. The
pose is an exact double integrator, ``x_{k+1} = x_k + h v_k + h^2/2 a_k``, ``v_{k+1} = v_k + h a_k``;
the efforts and the accelerations are tied by the exact task-space inverse dynamics,
``tau_k = ID(x_k, v_k, a_k) = M_k a_k + b_k``, which is affine in ``a``. Along the guess (the
previous plan's accelerations rolled out from the measured state) ``M_k`` and ``b_k`` are
evaluated exactly; the state they are evaluated at is then held (a frozen-state linearisation), so
``a_k = M_k^-1 (tau_k - b_k)`` is an affine map of the efforts. At the first stage, whose state is the
measured one, the map is exact: the effort applied is the plan's to round-off. The decision
variables are the efforts themselves, held over blocks of steps (move blocking: ``blocks``), so the
effort limits are simple bounds of a small dense QP::

    min  sum_k  w_k (|x_k - x_ref,k|^2_Q + |v_k - v_ref,k|^2_R) + |a_k - a_ref,k|^2_S
         + effort_weight |tau|^2 + effort_change_weight |tau_j - tau_(j-1)|^2
    s.t. -tau_limit <= tau_j <= tau_limit        (every block j; hard)

with the reference's exact pose, rate and acceleration at each step (a preview over the horizon).
By default ``Q = omega_n^4 S``, ``R = 2 (2 zeta^2 - 1) omega_n^2 S`` per coordinate: the unconstrained
plan is then the LQR of the error dynamics whose continuous gains are computed torque's
``K_p = omega_n^2``, ``K_d = 2 zeta omega_n`` (for ``zeta >= 1/sqrt(2)``), so with limits far away the MPC
behaves like computed torque, and near them it plans instead of clipping.

The QP is solved by DAQP (a dual active-set solver for dense QPs) compiled into the update with
the rest of it (its header and static library ship in the CasADi wheel), or by any CasADi ``conic``
plugin (``qpoases``, ``osqp``, ``proxqp``, ``qrqp``) through compiled calls around the plugin, with warm
starts and iteration counts.

With real drives (a model whose motors have a speed limit, or ``state_constraints: true``) the plan
also keeps the motors' speeds within their limit and the actuators within their strokes, as soft
constraints with one slack per kind and an exact (L1) penalty: a plan always exists, and the
slacks are zero whenever the limits can be kept. The rows are linear in the efforts along the guess
(``J_k`` the actuator Jacobian there) and checked at the first ``state_constraint_stages`` block ends;
the plan is accepted when the KKT conditions hold to ``qp_tol``.

Never silently wrong: the plan is accepted only when it is finite and its projected-gradient
optimality residual is below ``qp_tol``; otherwise that period applies the computed-torque law
(clipped to the limits) and counts a fallback. The applied effort is clipped to the limits in any
case (a hard guarantee: ``mpc_effort_violation`` is the applied efforts' largest excess, zero;
``mpc_plan_excess`` the plans' before that clip, round-off).
"""

import contextlib
import os
import sys
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions, embeddable_solvers
from ..core.casadi_tools import BufferedFunction, named_function
from ..core.layout import Layout
from ..errors import InputError, SpecError
from ..spec.schema import setting
from .base import UPDATE_INPUTS, UPDATE_OUTPUTS, Controller, QPParts, friction_feedforward, limit_values
from .computed_torque import computed_torque_law
from .gains import DEFAULT_NATURAL_FREQUENCY
from .pose_estimate import PoseEstimator
from .pose_feedback import PoseFeedbackSettings

__all__ = ["MPC", "MPCSettings", "default_blocks", "lqr_weights", "QP_SOLVERS"]

QP_SOLVERS = ("daqp", "qrqp", "qpoases", "osqp", "proxqp")
_PLUGIN_OPTIONS = {
    "daqp": {},
    "qrqp": {"print_iter": False, "print_header": False, "print_info": False},
    "qpoases": {"printLevel": "none", "sparse": False, "hessian_type": "posdef"},
    "osqp": {"osqp": {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 20000, "polish": False},
             "warm_start_primal": True, "warm_start_dual": True},
    "proxqp": {"proxqp": {"eps_abs": 1e-10}},
}


@contextlib.contextmanager
def _native_stdout_silenced():
    """Standard output of native code (file descriptor 1) sent to the null device for the block."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def default_blocks(horizon):
    """The default move blocking of ``horizon`` steps: single steps first, then doubling (sums to ``horizon``).

    20 steps: ``(1, 1, 1, 1, 2, 2, 4, 4, 4)`` -- nine effort vectors, the first four one step each.
    """
    blocks, size, left = [], 1, int(horizon)
    while left > 0:
        for _ in range(4 if size == 1 else 2):
            if left <= 0:
                break
            take = min(size, left)
            blocks.append(take)
            left -= take
        size *= 2
    return tuple(blocks)


def lqr_weights(natural_frequency, damping):
    """``(pose, rate)`` weights per unit acceleration weight whose continuous LQR gains are ``omega_n^2, 2 zeta omega_n``.

    For ``e'' = u`` with cost ``q e^2 + r e'^2 + u^2`` the LQR gains are ``sqrt(q)`` and ``sqrt(r + 2 sqrt(q))``:
    ``q = omega_n^4``, ``r = 2 (2 zeta^2 - 1) omega_n^2`` (zero below ``zeta = 1/sqrt(2)``).
    """
    wn = np.asarray(natural_frequency, dtype=float)
    zeta = np.asarray(damping, dtype=float)
    return wn**4, np.maximum(2.0 * (2.0 * zeta**2 - 1.0) * wn**2, 0.0)


@dataclass(frozen=True)
class MPCSettings(PoseFeedbackSettings):
    """Settings of :class:`MPC` (YAML: ``controller: {type: mpc, ...}``)."""

    horizon: int = setting(20, "int", "prediction steps", minimum=1, maximum=400)
    step: float = setting(0.005, "positive", "prediction step [s] after the first (which is the control period)",
                          maximum=1.0, unit="s")
    blocks: object = setting(None, "list", "steps each planned effort is held for (sum = horizon); default: "
                                           "1, 1, 1, 1, 2, 2, 4, 4, ... (for 20 steps: nine efforts)")
    natural_frequency: object = setting(None, "gain", "omega_n [rad/s] of the unconstrained plan (default "
                                                      f"{DEFAULT_NATURAL_FREQUENCY:.4f}, computed torque's); sets "
                                                      "the pose and rate weights", length=6, maximum=1e4)
    damping: object = setting(None, "gain", "zeta of the unconstrained plan (default 1)", length=6, maximum=1e3)
    pose_weight: object = setting(None, "gain", "Q per task coordinate [per (m or Gibbs)^2], overrides "
                                                "natural_frequency", length=6, maximum=1e20)
    rate_weight: object = setting(None, "gain", "R per task coordinate, overrides damping", length=6, maximum=1e20)
    acceleration_weight: object = setting(1.0, "gain", "S per task coordinate on a - a_ref [per (m/s^2)^2]",
                                          length=6, maximum=1e20)
    terminal_weight: float = setting(1.0, "positive", "multiplies Q and R at the last step", maximum=1e9)
    effort_weight: float = setting(0.0, "nonnegative", "on the planned efforts squared [per N^2 or (N m)^2]",
                                   maximum=1e9)
    effort_change_weight: float = setting(0.0, "nonnegative", "on changes between consecutive planned efforts "
                                                              "(and from the last applied)", maximum=1e9)
    solver: str = setting("daqp", "choice", "QP solver: daqp (compiled into the update), qrqp, or a CasADi "
                                            "plugin called between compiled steps (qpoases, osqp, proxqp)",
                          choices=QP_SOLVERS)
    embed: bool = setting(True, "bool", "compile the QP solver into the update when it can be (daqp, qrqp); false: "
                                        "call it between two compiled halves (warm starts, iteration counts)")
    warm_start: bool = setting(True, "bool", "solvers called between compiled halves: start from the previous "
                                             "solution and multipliers")
    qp_tol: float = setting(1e-6, "positive", "a plan is accepted when its projected-gradient residual is below "
                                              "this (relative to the gradient's size); else computed torque",
                            maximum=1.0)
    compiled_loop: bool = setting(False, "bool", "run inside the compiled closed loop (faster; per-step timings "
                                                 "then come from timing the update at the run's end)")
    state_constraints: object = setting(None, "bool", "plan within the motors' speed limit and the actuators' "
                                                     "strokes as soft constraints (default: when the model's motors "
                                                     "have a speed limit)")
    state_constraint_stages: int = setting(2, "int", "the soft state constraints are checked at the ends of this "
                                                     "many first effort blocks (default 2: the next two control "
                                                     "periods; each costs the QP)", minimum=1, maximum=400)
    state_constraint_weight: float = setting(1e6, "positive", "exact (L1) penalty per unit of the largest planned "
                                                              "excess of the motor speed limit or the actuator "
                                                              "stroke, each as a fraction of its limit (soft "
                                                              "constraints: a plan always exists)", maximum=1e12)

    def check(self, file=None, prefix=""):
        if self.blocks is not None:
            blocks = list(self.blocks)
            if not blocks or not all(isinstance(b, int) and not isinstance(b, bool) and b >= 1 for b in blocks):
                raise SpecError(f"expected a list of whole numbers >= 1, got {blocks}", file=file,
                                key=self.key_of("blocks", prefix))
            if sum(blocks) != self.horizon:
                raise SpecError(f"the blocks sum to {sum(blocks)}, the horizon is {self.horizon} steps", file=file,
                                key=self.key_of("blocks", prefix))
        if self.pose_weight is not None and self.natural_frequency is not None:
            raise SpecError("give pose_weight or natural_frequency, not both", file=file,
                            key=self.key_of("pose_weight", prefix))
        if self.rate_weight is not None and self.damping is not None:
            raise SpecError("give rate_weight or damping, not both", file=file, key=self.key_of("rate_weight", prefix))
        if self.solver == "daqp" and "daqp" not in embeddable_solvers():
            raise SpecError("daqp's header and library are not in this CasADi wheel; choose qrqp, qpoases, osqp or "
                            "proxqp", file=file, key=self.key_of("solver", prefix))

    @property
    def block_sizes(self):
        return tuple(self.blocks) if self.blocks is not None else default_blocks(self.horizon)


class MPC(Controller):
    """Model-predictive control with hard effort limits on the exact task-space model (see the module docstring).

    Memory: ``[x (n_task), planned accelerations (n_task x horizon), last applied effort (n_actuators),
    fallbacks, the plans' worst excess over the limits, the applied efforts' worst excess]``. ``work``:
    Newton iterations of the FK. ``clipped`` counts efforts at their limits (planned there).

    Parameters
    ----------
    settings : MPCSettings, optional
    **options
        Fields of :class:`MPCSettings`.
    """

    name = "mpc"
    label = "MPC"
    Settings = MPCSettings
    RUNTIME_SETTINGS = ("rate", "tau_limit", "natural_frequency", "damping", "pose_weight", "rate_weight",
                        "acceleration_weight", "terminal_weight", "effort_weight", "effort_change_weight", "qp_tol",
                        "warm_start", "compiled_loop", "state_constraint_weight")

    # -- parameters -----------------------------------------------------------
    def _frequency_damping(self):
        """``(omega_n, zeta)`` (n_task,) of the settings (defaults: computed torque's, critically damped)."""
        s, n = self.settings, self.model.n_task
        wn = np.broadcast_to(np.asarray(DEFAULT_NATURAL_FREQUENCY if s.natural_frequency is None
                                        else s.natural_frequency, float), (n,))
        return wn, np.broadcast_to(np.asarray(1.0 if s.damping is None else s.damping, float), (n,))

    def weights(self):
        """``(Q, R, S)`` per task coordinate, each (n_task,)."""
        s, n = self.settings, self.model.n_task
        wn, zeta = self._frequency_damping()
        accel = np.broadcast_to(np.asarray(s.acceleration_weight, float), (n,))
        q, r = lqr_weights(wn, zeta)
        q = q * accel if s.pose_weight is None else np.broadcast_to(np.asarray(s.pose_weight, float), (n,))
        r = r * accel if s.rate_weight is None else np.broadcast_to(np.asarray(s.rate_weight, float), (n,))
        return q.astype(float), r.astype(float), accel.astype(float)

    def fallback_gains(self):
        """Computed torque's ``(K_p, K_d)`` (n_task,) for the fallback law: ``omega_n^2``, ``2 zeta omega_n``."""
        wn, zeta = self._frequency_damping()
        return wn**2, 2 * zeta * wn

    def runtime_parameters(self):
        """``[Q, R, S, terminal, effort, effort change, qp_tol, K_p, K_d, limits, first step]``: the update's ``params``.

        The first prediction step is the control period (the time the first effort is held for), the
        others ``step``; continuous control plans with ``step`` throughout.
        """
        q, r, accel = self.weights()
        kp, kd = self.fallback_gains()
        s = self.settings
        first = float(s.step) if self.period is None else float(self.period)
        return self.parameter_layout.pack(
            pose_weight=q, rate_weight=r, acceleration_weight=accel, terminal_weight=s.terminal_weight,
            effort_weight=s.effort_weight, effort_change_weight=s.effort_change_weight, qp_tol=s.qp_tol, kp=kp, kd=kd,
            limit=limit_values(self.tau_limit, self.model.n_actuators), first_step=first,
            state_weight=s.state_constraint_weight)

    def _layouts(self):
        """The named layouts of the update's ``params`` and ``memory`` (sizes from the model and the horizon).

        ``params``: the cost weights per task coordinate, the scalar weights and the QP tolerance, the
        fallback's gains, the effort limits and the first prediction step [s]. ``memory``: the FK's
        warm start, the planned accelerations (n_task, horizon), the last effort, and three counters
        carried from period to period (refused plans, the largest planned and applied excess over
        the limits).
        """
        n, m, big_n = self.model.n_task, self.model.n_actuators, self.horizon
        self.parameter_layout = Layout([
            ("pose_weight", n), ("rate_weight", n), ("acceleration_weight", n), ("terminal_weight", 1),
            ("effort_weight", 1), ("effort_change_weight", 1), ("qp_tol", 1), ("kp", n), ("kd", n), ("limit", m),
            ("first_step", 1), ("state_weight", 1)])
        self.memory_layout = Layout([("x_guess", n), ("plan", (n, big_n)), ("tau_prev", m), ("fallbacks", 1),
                                     ("plan_excess", 1), ("applied_excess", 1), ("state_excess", 1)])

    @property
    def loop_update(self):
        # a tracker that finds the pose in Python before the update keeps the loop in Python
        return self.update if self.settings.compiled_loop and self.tracker.prior is None else None

    # -- the problem ----------------------------------------------------------
    def _build(self):
        model, s = self.model, self.settings
        n, m = model.n_task, model.n_actuators
        if n != m:
            raise InputError("the MPC needs as many actuators as task coordinates", argument="model")
        self.blocks = s.block_sizes
        self.horizon, self.h = s.horizon, float(s.step)
        self._layouts()
        self.n_memory = self.memory_layout.size
        self.tracker = PoseEstimator(model, s.tracker, s.fk_tol, s.fk_max_iter)
        self.fk_steps = int(min(s.fk_steps, s.fk_max_iter))
        self.parameters = self.runtime_parameters()
        self.embedded = s.embed and s.solver in embeddable_solvers()
        self._preview = self.reference.function.map(self.horizon)  # the first plan's guess, per run
        self._stage = self._stage_function()
        xs, rates = ca.SX.sym("x", n), ca.SX.sym("thetadot", m)
        self._velocity = named_function(f"mpc_velocity_{model.spec.name}", [xs, rates], ["x", "thetadot"],
                                        [model.actuator_solver(model.task_functions["actuator_jacobian"](xs))
                                         .solve(rates)], ["xdot"])
        self.builder, self.finisher = self._qp_functions()
        with _native_stdout_silenced():  # qpOASES prints its licence banner when a solver is made
            self.qp_solver = ca.conic("mpc_qp", s.solver, {"h": ca.Sparsity.dense(self.n_z, self.n_z),
                                                           "a": ca.Sparsity.dense(self.n_rows, self.n_z)},
                                      {**_PLUGIN_OPTIONS[s.solver], "error_on_fail": False})
        if self.embedded:
            self.update = self._embedded_update()
        else:  # the plugin is called between two compiled Functions (see step)
            self.update = None
            lib = compile_functions([self.builder, self.finisher], f"mpc_split_{model.spec.name}", self.codegen,
                                    spec_digest=model.spec.digest())
            self._buffered_builder = BufferedFunction(lib[self.builder.name()])
            self._buffered_finisher = BufferedFunction(lib[self.finisher.name()])

    def _stage_function(self):
        """``(x, v) -> (M^-1, b)``: the effort-to-acceleration map at a state, ``a = M^-1 (tau - b)`` (SX)."""
        tf = self.model.task_functions
        n = self.model.n_task
        x, v, a = ca.SX.sym("x", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
        tau = tf["inverse_dynamics"](x, v, a)
        mass = ca.jacobian(tau, a)  # constant in a: ID is affine in the acceleration
        bias = ca.substitute(tau, a, ca.DM.zeros(n))
        inverse = ca.solve(mass, ca.DM.eye(n))
        return named_function(f"mpc_stage_{self.model.spec.name}", [x, v], ["x", "v"], [inverse, bias],
                              ["mass_inverse", "bias"])

    def _qp_functions(self):
        """The compiled halves of an update around the QP: ``builder`` and ``finisher`` (MX Functions)."""
        model = self.model
        n, m, big_n, h = model.n_task, model.n_actuators, self.horizon, self.h
        nb = len(self.blocks)
        self.n_var = n * nb
        t, theta, thetadot = ca.MX.sym("t"), ca.MX.sym("theta", m), ca.MX.sym("thetadot", m)
        memory, params = ca.MX.sym("memory", self.n_memory), ca.MX.sym("params", self.parameters.size)
        par, mem = self.parameter_layout.unpack(params), self.memory_layout.unpack(memory)
        q, r, sw = par["pose_weight"], par["rate_weight"], par["acceleration_weight"]
        terminal, w_tau, w_dtau = par["terminal_weight"], par["effort_weight"], par["effort_change_weight"]
        kp, kd, limit, h0 = par["kp"], par["kd"], par["limit"], par["first_step"]
        steps = [h0] + [h] * (big_n - 1)
        x_guess, plan, tau_prev = mem["x_guess"], mem["plan"], mem["tau_prev"]
        # pose by FK from the warm start, rates through the actuator Jacobian
        x, residual, iterations, converged = self.tracker.unrolled(theta, x_guess, self.fk_steps)
        v = self._velocity(x, thetadot)
        # the reference over the horizon (exact expressions), and the guess rolled out from the measured state
        elapsed = ca.vertcat(0, h0 + h * ca.DM(np.arange(big_n)))  # t_k - t, k = 0 .. N
        x_ref, v_ref, a_ref = self.reference.function.map(big_n + 1)((t + elapsed).T)
        xs, vs = [x], [v]
        for k in range(big_n - 1):
            xs.append(xs[-1] + steps[k] * vs[-1] + steps[k] ** 2 / 2 * plan[:, k])
            vs.append(vs[-1] + steps[k] * plan[:, k])
        inverse, bias = self._stage.map(big_n)(ca.horzcat(*xs), ca.horzcat(*vs))
        # a = c + T tau: T has block (k, block of k) = M_k^-1; c_k = -M_k^-1 b_k
        rows = []
        stage_block = [j for j, size in enumerate(self.blocks) for _ in range(size)]
        c = []
        for k in range(big_n):
            mk = inverse[:, k * n:(k + 1) * n]
            row = [ca.MX(n, n) for _ in range(nb)]
            row[stage_block[k]] = mk
            rows.append(ca.horzcat(*row))
            c.append(-ca.mtimes(mk, bias[:, k]))
        big_t = ca.vertcat(*rows)
        c = ca.vertcat(*c)
        # cost in a (stage-major): x_k - x_ref,k = free_k + sum_j Cx[k, j] a_j, likewise for v; step j lasts
        # h_j (h_0 the control period, then h): Cx[k, j] = h_j^2 / 2 + h_j (t_k - t_(j+1)), Cv[k, j] = h_j
        cx, cv = np.zeros((big_n, big_n)), np.zeros((big_n, big_n))
        for k in range(1, big_n + 1):
            for j in range(1, k):
                cx[k - 1, j] = h * h / 2 + h * h * (k - 1 - j)
                cv[k - 1, j] = h
        col_x = h0 * h0 / 2 + h0 * h * ca.DM(np.arange(big_n))
        cx_mx = ca.horzcat(col_x, ca.DM(cx[:, 1:]))
        cv_mx = ca.horzcat(ca.repmat(h0, big_n, 1), ca.DM(cv[:, 1:]))
        kx, kv = ca.kron(cx_mx, ca.DM.eye(n)), ca.kron(cv_mx, ca.DM.eye(n))
        # each term weighted by the time it stands for (a quadrature of the continuous cost, in units of h):
        # the error at t_k by the step that ends there, an acceleration by its step; the last error by terminal
        duration = ca.vertcat(h0 / h, ca.DM.ones(big_n - 1))
        last = ca.DM.zeros(big_n)
        last[-1] = 1
        w_stage = duration * (1 - last) + terminal * last
        wq = ca.vec(ca.mtimes(q, w_stage.T))  # (n N,) stage-major: stage k's n entries, then the next
        wr = ca.vec(ca.mtimes(r, w_stage.T))
        ws = ca.vec(ca.mtimes(sw, duration.T))
        free_x = ca.vec(ca.repmat(x, 1, big_n) + ca.mtimes(v, elapsed[1:].T)) - ca.vec(x_ref[:, 1:])
        free_v = ca.vec(ca.repmat(v, 1, big_n)) - ca.vec(v_ref[:, 1:])
        g_a = 2 * (ca.mtimes(kx.T, wq * free_x) + ca.mtimes(kv.T, wr * free_v) - ws * ca.vec(a_ref[:, :big_n]))
        h_tau, g_tau = self._condensed(inverse, c, g_a, q, r, ws, cx_mx, cv_mx, w_stage, stage_block)
        sizes = ca.DM(np.repeat(np.asarray(self.blocks, float), n))
        h_tau += 2 * w_tau * ca.diag(sizes)
        diff = np.eye(nb) - np.eye(nb, k=-1)
        dk = ca.DM(ca.kron(ca.DM(diff), ca.DM.eye(n)))
        h_tau += 2 * w_dtau * ca.mtimes(dk.T, dk)
        g_tau -= 2 * w_dtau * ca.vertcat(tau_prev, ca.DM.zeros(n * (nb - 1)))
        # scale the efforts by the limits (or 1 kN without limits) so the QP is well conditioned
        scale = ca.if_else(limit < np.inf, limit, 1000.0)
        scale_all = ca.repmat(scale, nb, 1)
        h_scaled = h_tau * ca.mtimes(scale_all, scale_all.T)
        h_scaled = (h_scaled + h_scaled.T) / 2
        g_scaled = g_tau * scale_all
        # the drives add the friction at the measured rates to the planned efforts (friction_compensation):
        # the plan's bounds leave room for it, so the applied effort stays within the limit
        friction = friction_feedforward(self.model, self.settings.friction_compensation, x, thetadot)
        lower = ca.repmat(ca.if_else(limit < np.inf, (-limit - friction) / scale, -np.inf), nb, 1)
        upper = ca.repmat(ca.if_else(limit < np.inf, (limit - friction) / scale, np.inf), nb, 1)
        # soft state constraints (motor speed, actuator stroke): two-sided rows with one slack per kind
        kinds = self._state_predictions(x, v, xs, elapsed, kx, kv, c, ca.mtimes(big_t, ca.diag(scale_all)))
        self.n_slack, self.n_z = len(kinds), self.n_var + len(kinds)
        a_rows, lba, uba = [], [], []
        for j, (y0, y1) in enumerate(kinds):
            column = ca.DM.zeros(y1.size1(), len(kinds))
            column[:, j] = 1
            a_rows += [ca.horzcat(y1, -column), ca.horzcat(y1, column)]
            lba += [-np.inf * ca.DM.ones(y1.size1()), -1 - y0]
            uba += [1 - y0, np.inf * ca.DM.ones(y1.size1())]
        self.n_rows = sum(r.size1() for r in a_rows)
        a_qp = ca.vertcat(*a_rows) if a_rows else ca.MX(0, self.n_z)
        lba_qp = ca.vertcat(*lba) if lba else ca.MX(0, 1)
        uba_qp = ca.vertcat(*uba) if uba else ca.MX(0, 1)
        if kinds:  # the exact penalty w s on each slack, a small quadratic w 1e-4 s^2 keeps the Hessian definite
            w_state = par["state_weight"]
            h_scaled = ca.diagcat(h_scaled, 1e-4 * w_state * ca.DM.eye(len(kinds)))
            g_scaled = ca.vertcat(g_scaled, w_state * ca.DM.ones(len(kinds)))
            lower = ca.vertcat(lower, ca.DM.zeros(len(kinds)))
            upper = ca.vertcat(upper, np.inf * ca.DM.ones(len(kinds)))
        # the fallback: computed torque at the FK pose, clipped
        reference_now = (x_ref[:, 0], v_ref[:, 0], a_ref[:, 0])
        tau_ct, theta_d = computed_torque_law(model, "actuator", reference_now, kp, kd, x, theta, thetadot)
        tau_ct = ca.fmin(ca.fmax(tau_ct + friction, -limit), limit)
        fk_ok = converged
        # T is carried as its blocks M_k^-1 (n, n N): its other entries are zeros
        carry_layout = Layout([("x", n), ("c", n * big_n), ("inverse", (n, n * big_n)), ("scale", self.n_var),
                               ("tau_ct", m), ("x_ref", n), ("theta_ref", m), ("iterations", 1), ("fk_ok", 1),
                               ("friction", m)])
        carry = carry_layout.pack(x=x, c=c, inverse=inverse, scale=scale_all, tau_ct=tau_ct, x_ref=x_ref[:, 0],
                                  theta_ref=theta_d, iterations=iterations, fk_ok=fk_ok, friction=friction)
        builder = ca.Function(f"mpc_builder_{model.spec.name}", [t, theta, thetadot, memory, params],
                              [ca.densify(o) for o in (h_scaled, g_scaled, lower, upper, carry, a_qp, lba_qp, uba_qp)],
                              list(UPDATE_INPUTS), ["h", "g", "lbx", "ubx", "carry", "a", "lba", "uba"])
        # finisher: accept or fall back, the next memory
        n_z, n_rows = self.n_z, self.n_rows
        sol, h_in, g_in = ca.MX.sym("tau_scaled", n_z), ca.MX.sym("h", n_z, n_z), ca.MX.sym("g", n_z)
        lbx_in, ubx_in = ca.MX.sym("lbx", n_z), ca.MX.sym("ubx", n_z)
        a_in, lba_in, uba_in = ca.MX.sym("a", n_rows, n_z), ca.MX.sym("lba", n_rows), ca.MX.sym("uba", n_rows)
        lam_x_in, lam_a_in = ca.MX.sym("lam_x", n_z), ca.MX.sym("lam_a", n_rows)
        carry_in = ca.MX.sym("carry", carry_layout.size)
        memory_in, params_in = ca.MX.sym("memory", self.n_memory), ca.MX.sym("params", self.parameters.size)
        cin, mem_in = carry_layout.unpack(carry_in), self.memory_layout.unpack(memory_in)
        c_c, inverse_c, scale_c, ct_c = cin["c"], cin["inverse"], cin["scale"], cin["tau_ct"]
        limit_in = self.parameter_layout.get(params_in, "limit")
        qp_tol_in = self.parameter_layout.get(params_in, "qp_tol")
        gradient = ca.mtimes(h_in, sol) + g_in
        finite = ca.sum1(ca.fabs(sol) < np.inf) == n_z
        if not n_rows:  # simple bounds only: the projected gradient
            projected = sol - ca.fmin(ca.fmax(sol - gradient, lbx_in), ubx_in)
            qp_ok = ca.logic_and(finite, ca.mmax(ca.fabs(projected)) <= qp_tol_in * (1 + ca.mmax(ca.fabs(g_in))))
        else:  # the KKT conditions: stationarity (H z + g + A' lam_a + lam_x = 0) and primal feasibility
            stationary = gradient + ca.mtimes(a_in.T, lam_a_in) + lam_x_in
            rows = ca.mtimes(a_in, sol)
            tol_tau = qp_tol_in * (1 + ca.mmax(ca.fabs(g_in[:self.n_var])))
            feasible = ca.logic_and(ca.mmin(rows - lba_in) >= -qp_tol_in, ca.mmin(uba_in - rows) >= -qp_tol_in)
            qp_ok = ca.logic_and(ca.logic_and(finite, feasible), ca.logic_and(
                ca.mmax(ca.fabs(stationary[:self.n_var])) <= tol_tau,
                ca.mmax(ca.fabs(stationary[self.n_var:])) <= qp_tol_in * (1 + ca.mmax(ca.fabs(g_in[self.n_var:])))))
        tau_plan = sol[:self.n_var] * scale_c
        state_excess = ca.mmax(sol[self.n_var:]) if self.n_slack else ca.DM(0)
        tau0 = tau_plan[:m] + cin["friction"]
        excess = ca.mmax(ca.fabs(tau0) - limit_in)
        tau_out = ca.if_else(qp_ok, ca.fmin(ca.fmax(tau0, -limit_in), limit_in), ct_c)
        # a_k = c_k + M_k^-1 tau_(block of k): T tau without T's zeros
        plan_next = c_c + ca.vertcat(*[
            ca.mtimes(inverse_c[:, k * n:(k + 1) * n], tau_plan[stage_block[k] * n:(stage_block[k] + 1) * n])
            for k in range(self.horizon)])
        fallbacks = mem_in["fallbacks"] + ca.if_else(qp_ok, 0, 1)
        plan_excess = ca.fmax(mem_in["plan_excess"], ca.if_else(qp_ok, ca.fmax(excess, 0), 0))
        applied_excess = ca.fmax(mem_in["applied_excess"], ca.fmax(ca.mmax(ca.fabs(tau_out) - limit_in), 0))
        memory_next = self.memory_layout.pack(
            x_guess=cin["x"], plan=ca.if_else(qp_ok, plan_next, ca.vec(mem_in["plan"])), tau_prev=tau_out,
            fallbacks=fallbacks, plan_excess=plan_excess, applied_excess=applied_excess,
            state_excess=ca.fmax(mem_in["state_excess"], ca.if_else(qp_ok, state_excess, 0)))
        clipped = ca.sum1(ca.fabs(tau_out) >= limit_in * (1 - 1e-12))
        finisher = ca.Function(f"mpc_finisher_{model.spec.name}",
                               [sol, h_in, g_in, lbx_in, ubx_in, carry_in, memory_in, params_in, a_in, lba_in, uba_in,
                                lam_x_in, lam_a_in],
                               [tau_out, memory_next, cin["fk_ok"], clipped, cin["x_ref"], cin["theta_ref"],
                                cin["iterations"], qp_ok],
                               ["tau_scaled", "h", "g", "lbx", "ubx", "carry", "memory", "params", "a", "lba", "uba",
                                "lam_x", "lam_a"],
                               [*UPDATE_OUTPUTS, "qp_ok"])
        return builder, finisher

    def _condensed(self, inverse, c, g_a, q, r, ws, cx, cv, w_stage, stage_block):
        """The cost in the efforts, ``H = T' H_a T`` and ``g = T' (H_a c + g_a)``, by blocks of small dense products.

        In the accelerations the Hessian is ``H_a = 2 (kron(Cx' W Cx, diag q) + kron(Cv' W Cv, diag r) + diag ws)``:
        its block (k, l) is diagonal, ``d_kl = Ax[k, l] q + Av[k, l] r (+ 2 ws_k when k = l)`` with
        ``Ax = 2 Cx' W Cx``, ``Av = 2 Cv' W Cv`` (N x N, symmetric). ``T`` has one block per stage, ``M_k^-1`` in
        the column of its effort block, so block (b, c) of ``H`` is ``sum_(k in b) M_k^-T sum_(l in c) diag(d_kl)
        M_l^-1``: the inner sums for all k at once as one product per block c of the stages' ``vec(M_l^-T)``
        with rows of ``Ax`` and ``Av``, the outer as one (n x n|b|) (n|b| x n) product per pair of blocks
        (b <= c, the rest by symmetry). No (nN x nN) matrix is formed.

        Parameters
        ----------
        inverse : MX (n, n N)
            ``[M_0^-1 ... M_(N-1)^-1]``.
        c : MX (n N,)
            The accelerations at zero effort, stage-major.
        g_a : MX (n N,)
            The cost's gradient in the accelerations at ``a = 0``.
        q, r : MX (n,)
            Pose and rate weights; ``ws`` (n N,) the acceleration weights per stage.
        cx, cv : MX (N, N)
            The poses' and rates' sensitivities to the accelerations; ``w_stage`` (N,) the stages' weights.
        stage_block : list of int
            The effort block of each stage (contiguous runs).

        Returns
        -------
        h_tau : MX (n nb, n nb)
        g_tau : MX (n nb,)
        """
        n, big_n, nb = self.model.n_task, self.horizon, len(self.blocks)
        ax = 2 * ca.mtimes([cx.T, ca.diag(w_stage), cx])
        av = 2 * ca.mtimes([cv.T, ca.diag(w_stage), cv])
        members = [[k for k in range(big_n) if stage_block[k] == b] for b in range(nb)]
        transposed = ca.horzcat(*[inverse[:, k * n:(k + 1) * n].T for k in range(big_n)])  # [M_k^-T]
        vec_t = ca.reshape(transposed, n * n, big_n)  # column l: vec(M_l^-T)
        ones = ca.DM.ones(n, 1)
        q_cols, r_cols = ca.repmat(ca.kron(q, ones), 1, big_n), ca.repmat(ca.kron(r, ones), 1, big_n)
        ws_cols = ca.kron(2 * ca.reshape(ws, n, big_n), ones)  # column k: 2 ws_k, each entry n times
        own = ws_cols * vec_t  # column k: vec(M_k^-T diag(2 ws_k)), the diagonal blocks' own term
        blocks = [[None] * nb for _ in range(nb)]
        for cb, cols in enumerate(members):
            # column k: vec(G_kc'), G_kc = sum_(l in c) diag(d_kl) M_l^-1
            g_t = (q_cols * ca.mtimes(vec_t[:, cols], ax[cols, :]) + r_cols * ca.mtimes(vec_t[:, cols], av[cols, :]))
            g_t[:, cols] = g_t[:, cols] + own[:, cols]
            for bb in range(cb + 1):
                rows = members[bb]
                stacked = ca.reshape(g_t[:, rows], n, n * len(rows)).T  # [G_kc, k in b] stacked
                blocks[bb][cb] = ca.mtimes(transposed[:, n * rows[0]:n * (rows[-1] + 1)], stacked)
                if bb != cb:
                    blocks[cb][bb] = blocks[bb][cb].T
        h_tau = ca.blockcat(blocks)
        c_cols = ca.reshape(c, n, big_n)
        y = ca.vec(ca.repmat(q, 1, big_n) * ca.mtimes(c_cols, ax) + ca.repmat(r, 1, big_n) * ca.mtimes(c_cols, av)
                   + 2 * ca.reshape(ws, n, big_n) * c_cols) + g_a  # H_a c + g_a
        g_tau = ca.vertcat(*[ca.mtimes(transposed[:, n * rows[0]:n * (rows[-1] + 1)],
                                       y[n * rows[0]:n * (rows[-1] + 1)]) for rows in members])
        return h_tau, g_tau

    def _state_predictions(self, x, v, xs, elapsed, kx, kv, c, t_scaled):
        """The soft state constraints as affine maps of the scaled efforts, each ``(y0, y1)``: feasible when
        ``-1 <= y0 + y1 tau_scaled <= 1`` at every prediction step (MX).

        ``speed``: the motors' speeds ``G J_k v_k`` over the speed limit; ``stroke``: the actuator
        coordinates, ``theta(xs_k) + J_k (x_k - xs_k)``, about the middle of their stroke over its half
        width; both at the steps that end the first ``state_constraint_stages`` effort blocks. ``J_k``
        is the actuator Jacobian along the guess ``xs`` (a linearisation, like the dynamics'). Sets
        ``state_constraint_kinds``.
        """
        model, big_n = self.model, self.horizon
        tf = model.task_functions
        actuation = model.actuation
        bounds = {i: (lo, hi) for i, lo, hi, _ in model.actuator_limits}
        stroke = len(bounds) == model.n_actuators and all(lo is not None and hi is not None
                                                          for lo, hi in bounds.values())
        speed = actuation.speed_limit is not None
        wanted = speed if self.settings.state_constraints is None else bool(self.settings.state_constraints)
        self.state_constraint_kinds = tuple(k for k, on in (("speed", speed), ("stroke", stroke)) if on and wanted)
        if not self.state_constraint_kinds:
            return []
        n = model.n_task
        # checked at the ends of the first effort blocks (where the plan's accelerations can change course):
        # the plan is made again every period, and each row checked costs the QP (measured in benchmarks/run.py)
        stages = (np.cumsum(self.blocks) - 1)[:self.settings.state_constraint_stages]
        rows = np.concatenate([np.arange(k * n, (k + 1) * n) for k in stages]).tolist()
        at = [xs[min(k + 1, big_n - 1)] for k in stages]  # the guess near where x_(k+1) lands
        jac = ca.diagcat(*[tf["actuator_jacobian"](xk) for xk in at])  # (m K, n K)
        a0, a1 = c, t_scaled  # the planned accelerations: a0 + a1 tau_scaled
        out = []
        if speed:
            kv_rows = kv[rows, :]
            v0 = ca.vec(ca.repmat(v, 1, len(stages))) + ca.mtimes(kv_rows, a0)
            gain = actuation.gain / actuation.speed_limit
            out.append((gain * ca.mtimes(jac, v0), gain * ca.mtimes(jac, ca.mtimes(kv_rows, a1))))
        if stroke:
            lo = np.array([bounds[i][0] for i in range(model.n_actuators)], float)
            hi = np.array([bounds[i][1] for i in range(model.n_actuators)], float)
            mid = ca.DM(np.tile((lo + hi) / 2, len(stages)))
            half = ca.DM(np.tile((hi - lo) / 2, len(stages)))
            kx_rows = kx[rows, :]
            x0 = ca.vec(ca.repmat(x, 1, len(stages)) + ca.mtimes(v, elapsed[(stages + 1).tolist()].T)) \
                + ca.mtimes(kx_rows, a0)
            theta_at = ca.vertcat(*[tf["actuator_coordinates"](xk) for xk in at])
            offset = theta_at - ca.mtimes(jac, ca.vertcat(*at))
            out.append(((offset + ca.mtimes(jac, x0) - mid) / half, ca.mtimes(jac, ca.mtimes(kx_rows, a1)) / half))
        return out

    def _embedded_update(self):
        """The whole update as one Function (QP solver inside), compiled by :meth:`setup`."""
        ins = [ca.MX.sym(name, size) for name, size in zip(
            UPDATE_INPUTS, (1, self.model.n_actuators, self.model.n_actuators, self.n_memory, self.parameters.size))]
        h_qp, g_qp, lbx, ubx, carry, a_qp, lba, uba = self.builder(*ins)
        res = self.qp_solver(h=h_qp, g=g_qp, lbx=lbx, ubx=ubx, a=a_qp, lba=lba, uba=uba)
        outs = self.finisher(res["x"], h_qp, g_qp, lbx, ubx, carry, ins[3], ins[4], a_qp, lba, uba, res["lam_x"],
                             res["lam_a"])
        return ca.Function(f"update_mpc_{self.settings.solver}_{self.model.spec.name}", ins, outs[:len(UPDATE_OUTPUTS)],
                           list(UPDATE_INPUTS), list(UPDATE_OUTPUTS))

    # -- running ----------------------------------------------------------------
    def initial_memory(self, x_estimate):
        self.tracker.reset()
        times = self.h * np.arange(self.horizon).reshape(1, -1)
        a_ref = np.asarray(self._preview(times)[2], dtype=float)  # (n_task, horizon)
        return self.memory_layout.pack(x_guess=np.asarray(x_estimate, float).reshape(self.model.n_task), plan=a_ref,
                                       tau_prev=np.zeros(self.model.n_actuators), fallbacks=0.0, plan_excess=0.0,
                                       applied_excess=0.0, state_excess=0.0)

    def create_data(self, x_estimate=None):
        data = super().create_data(x_estimate)
        data.stats.update(step_us=[], qp_iterations=[], warm=None)
        return data

    def _split_update(self, t, theta, thetadot, memory, data):
        """The plugin path: compiled builder, the plugin QP (warm-started), compiled finisher."""
        h_qp, g_qp, lbx, ubx, carry, a_qp, lba, uba = (o.copy() for o in self._buffered_builder(
            t, theta, thetadot, memory, self.parameters))
        kwargs = {}
        if self.settings.warm_start and data.stats.get("warm") is not None:
            kwargs = data.stats["warm"]
        res = self.qp_solver(h=h_qp.reshape(self.n_z, self.n_z, order="F"), g=g_qp, lbx=lbx, ubx=ubx,
                             a=a_qp.reshape(self.n_rows, self.n_z, order="F"), lba=lba, uba=uba, **kwargs)
        stats = self.qp_solver.stats()
        data.stats["qp_iterations"].append(int(stats.get("iter_count", stats.get("n_iter", -1)) or -1))
        sol = np.asarray(res["x"], dtype=float).ravel()
        data.stats["warm"] = {"x0": res["x"], "lam_x0": res["lam_x"], "lam_a0": res["lam_a"]}
        outs = self._buffered_finisher(sol, h_qp, g_qp, lbx, ubx, carry, memory, self.parameters, a_qp, lba, uba,
                                       np.asarray(res["lam_x"], float).ravel(), np.asarray(res["lam_a"], float).ravel())
        return dict(zip([*UPDATE_OUTPUTS, "qp_ok"], (o.copy() for o in outs)))

    def _evaluate(self, t, theta, thetadot, memory, data):
        if self.embedded:
            return {k: v.copy() for k, v in self.evaluate_update(t, theta, thetadot, memory).items()}
        return self._split_update(t, theta, thetadot, memory, data)

    def step(self, data, t, theta, thetadot):
        """Efforts at ``t`` [s]: FK, the QP, the first planned effort (or computed torque when the plan is refused)."""
        self.require_setup()
        start = time.perf_counter()
        layout = self.memory_layout
        out = self.tracker.update(lambda memory: self._evaluate(t, theta, thetadot, memory, data), theta, data.memory,
                                  t, lambda m: layout.get(m, "x_guess"), lambda m, x: layout.set(m, "x_guess", x))
        seconds = time.perf_counter() - start
        data.stats["step_us"].append(1e6 * seconds)
        self.record(data, out, seconds)
        return out["tau"].copy()

    def summary(self, data):
        out = self.tracker.summarise(super().summary(data))
        # per-step wall times of the steps Python drove; inside the compiled loop there are none to time
        # (controller_update_us then times the compiled update at the run's end)
        steps = np.asarray([] if self.settings.compiled_loop else data.stats.get("step_us", []), dtype=float)
        iterations = [i for i in data.stats.get("qp_iterations", []) if i >= 0]
        q, r, accel = self.weights()
        counters = self.memory_layout.unpack(data.memory)
        out.update({
            "mpc_step_us_median": float(np.median(steps)) if steps.size else None,
            "mpc_step_us_p99": float(np.percentile(steps, 99)) if steps.size else None,
            "mpc_step_us_max": float(steps.max()) if steps.size else None,
            "mpc_iterations": float(np.mean(iterations)) if iterations else None,
            "mpc_iterations_max": int(max(iterations)) if iterations else None,
            "mpc_fallbacks": int(round(float(counters["fallbacks"]))),
            "mpc_infeasible": 0,  # the QP has simple bounds only (lower < upper): always feasible
            "mpc_effort_violation": float(max(counters["applied_excess"], 0.0)),  # applied efforts beyond the limits
            "mpc_plan_excess": float(max(counters["plan_excess"], 0.0)),  # the QP's first effort beyond them (round-off)
            # the plans' largest excess of the motor speed limit or the stroke, as a fraction of it (soft)
            "mpc_planned_state_violation": float(max(counters["state_excess"], 0.0)) if self.n_slack else None,
            "mpc_state_constraints": list(self.state_constraint_kinds),
            "mpc_horizon": self.horizon,
            "mpc_horizon_s": self.horizon * self.h,
            "mpc_blocks": list(self.blocks),
            "mpc_solver": self.settings.solver,
            "controller_space": "task",
            "controller": {"type": self.name, "pose_weight": q.tolist(), "rate_weight": r.tolist(),
                           "acceleration_weight": accel.tolist(), "horizon": self.horizon, "step_s": self.h},
        })
        return out

    def qp_parts(self):
        """The builder and the finisher around the QP: an export solves it with DAQP in C, whichever solver
        this controller uses in Python."""
        self.require_setup()
        return QPParts(self.builder, self.finisher, self.n_z, self.n_rows, bool(self.settings.warm_start))

    def export_functions(self):
        """The whole update as one Function, when the solver compiles into C (daqp, qrqp)."""
        return [self.update] if self.update is not None else []
