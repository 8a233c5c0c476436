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
from ..errors import SpecError
from ..spec.schema import setting
from .base import UPDATE_INPUTS, UPDATE_OUTPUTS, Controller, QPParts, limit_values
from .gains import DEFAULT_NATURAL_FREQUENCY
from .pose_estimate import PoseEstimator
from .mpc_qp import qp_functions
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
                                                      "the pose and rate weights", per="task", maximum=1e4)
    damping: object = setting(None, "gain", "zeta of the unconstrained plan (default 1)", per="task", maximum=1e3)
    pose_weight: object = setting(None, "gain", "Q per task coordinate [per (m or Gibbs)^2], overrides "
                                                "natural_frequency", per="task", maximum=1e20)
    rate_weight: object = setting(None, "gain", "R per task coordinate, overrides damping", per="task", maximum=1e20)
    acceleration_weight: object = setting(1.0, "gain", "S per task coordinate on a - a_ref [per (m/s^2)^2]",
                                          per="task", maximum=1e20)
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
        self.builder, self.finisher = qp_functions(self)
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
        """``(x, v) -> (M^-1, b)``: the effort-to-acceleration map at a state, ``a = M^-1 (tau - b)`` (SX).

        ``M^-1`` is (n_task, n_actuators): for a redundant model ``M_x^-1 J'`` (the forward dynamics' effort
        Jacobian), and ``b`` the efforts the distribution gives the motion without acceleration: every
        ``tau`` with ``J' tau = J' b`` has the same accelerations, so the plan chooses among them.
        """
        tf = self.model.task_functions
        n = self.model.n_task
        x, v = ca.SX.sym("x", n), ca.SX.sym("v", n)
        bias = tf["inverse_dynamics"](x, v, ca.DM.zeros(n))
        # the forward dynamics' effort Jacobian M_x^-1 J' from the task-space mass matrix by its Cholesky factor
        # (5,561 operations on the SRSPM with the bias, against 8,447 for the inverse of ID's Jacobian in the
        # acceleration: the same matrix, ID being affine in the acceleration)
        factor = ca.chol(tf["mass_matrix"](x))
        inverse = ca.solve(factor, ca.solve(factor.T, tf["actuator_jacobian"](x).T))
        return named_function(f"mpc_stage_{self.model.spec.name}", [x, v], ["x", "v"], [inverse, bias],
                              ["mass_inverse", "bias"])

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
