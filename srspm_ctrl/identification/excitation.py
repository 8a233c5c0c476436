"""Excitation design: a Fourier-series motion whose regressor is as well conditioned as the machine allows.

The decision variables are the series' coefficients (:mod:`~srspm_ctrl.trajectories.fourier`, ``K``
harmonics per task coordinate, ``12 K`` in all). The criterion is the condition number of the
*base* regressor stacked over the optimiser's nodes, each column scaled to unit norm
(:func:`condition_number`: so that the parameters' units do not decide it). The ratio of the extreme
singular values is not smooth where they cross, which stalls a quasi-Newton solver, so the objective
is its smooth bound ``log(sum sigma_i^2) + log(sum sigma_i^-2)`` (between ``2 log cond`` and
``2 log cond + 2 log r``, ``r`` the base parameters' count); the reported figure is the condition number
itself. It enters IPOPT as a ``casadi.Callback`` with an exact gradient: the singular vectors
(``d sigma_i = u_i' dY v_i``), the column scaling's derivative and one reverse sweep of the regressor
(CasADi's ``jtimes``) per evaluation.

The constraints hold at every node: start and end at rest at the start pose (linear equalities on
the coefficients), the pose inside a fraction of the model's workspace box and every reach margin
and joint limit keeping a tenth of its value at home (the box, linear in the coefficients, on a grid ten times finer), and, where the model's motors give them, the actuator speeds within a
fraction of the speed limit and the efforts (inverse dynamics plus friction) within a fraction of the
current limit's effort. Nodes are not enough: after each solve the whole motion is checked on a dense
grid (1 kHz) against the box and the limits themselves, and a class of constraint crossed between nodes
gets its fraction tightened by the ratio of its limit to its peak (the margins' floor doubled) and the
problem is solved again from the last answer.
"""

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.memory import check_memory
from ..errors import InputError, SrspmError
from ..spec.schema import Settings, setting
from ..trajectories.fourier import fourier, fourier_basis, rest_residual

__all__ = ["Excitation", "ExcitationSettings", "design_excitation", "excite", "excitation_scenario", "condition_number",
           "base_regressor_along", "baseline_condition"]

MARGIN_FRACTION = 0.1
"""Each reach and joint-limit margin keeps at least this fraction of its value at home, at every node."""

MAX_CONDITION = 1e8
"""A design whose regressor's condition number exceeds this is refused (an identification on it could not tell its
base parameters apart; good designs reach tens to thousands)."""

DENSE_BYTES_PER_SAMPLE = 2500
"""Memory one sample of the dense check takes at its peak [bytes] (measured: 1.1 GB more for 540 s more at 1 kHz,
about 2,000; with a margin): a design whose period would need more than the machine has free is refused first."""

DENSE_RATE = 1000.0
"""Rate of the dense constraint check after each solve [Hz]."""


def condition_number(y):
    """The condition number of a stacked regressor with each column scaled to unit norm (inf if rank-deficient).

    Parameters
    ----------
    y : (rows, n) ndarray
    """
    norms = np.linalg.norm(y, axis=0)
    if np.any(norms == 0):
        return np.inf
    s = np.linalg.svd(y / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else np.inf


def base_regressor_along(model, base, x, xdot, xddot):
    """The base regressor ``Y_B`` stacked over task states (N, 6) each: (N n_actuators, rank)."""
    return model.regressor_function.batch(x, xdot, xddot)[:, base.independent]


@dataclass
class Excitation:
    """A designed excitation (see :func:`design_excitation`).

    Attributes
    ----------
    start : (n_task,) ndarray
        Start and end pose [m, Gibbs].
    base_frequency : float
        [Hz].
    sine, cosine : (n_task, K) ndarray
        The series' velocity amplitudes [m/s, 1/s].
    duration : float
        [s], whole periods.
    condition_number : float
        Of the column-scaled base regressor on the dense grid.
    peaks : dict
        On the dense grid: ``effort_ratio`` and ``speed_ratio`` (peak over the limit, None without one),
        ``min_margin`` (smallest reach or limit margin), ``box_ratio`` (largest excursion over the box).
    rounds : list of dict
        One per solve: ``iterations``, ``status``, ``condition_number``, the fractions used.
    wall_s : float
    """

    start: np.ndarray
    base_frequency: float
    sine: np.ndarray
    cosine: np.ndarray
    duration: float
    condition_number: float
    peaks: dict
    rounds: list = field(default_factory=list)
    wall_s: float = 0.0

    def trajectory(self):
        """The :class:`~srspm_ctrl.trajectories.base.Trajectory` of the series."""
        return fourier(self.start, self.base_frequency, self.sine, self.cosine, self.duration)

    def trajectory_section(self):
        """The scenario file's ``trajectory`` mapping (type ``fourier``)."""
        return {"type": "fourier", "start": [float(v) for v in self.start], "base_frequency": float(self.base_frequency),
                "sine": np.round(self.sine, 12).tolist(), "cosine": np.round(self.cosine, 12).tolist(),
                "duration": float(self.duration)}


class _LogCondition(ca.Callback):
    """``c -> log(sum sigma^2) + log(sum sigma^-2)`` of the column-scaled ``Y_B(c)``, with its exact gradient."""

    def __init__(self, values, adjoint, shape, columns, opts=None):
        ca.Callback.__init__(self)
        self._values, self._adjoint, self._shape, self._columns = values, adjoint, shape, columns
        self._n = values.nnz_in(0)
        self._cache = (None, None, None)
        self._gradient = _Gradient(self)
        self.construct("log_condition", opts or {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._n, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def evaluate(self, c):
        """``(log cond, gradient)`` at ``c`` (cached for the last point)."""
        c = np.asarray(c, dtype=float).ravel()
        key = c.tobytes()
        if self._cache[0] == key:
            return self._cache[1], self._cache[2]
        m, samples, n_p = self._shape
        full = np.asarray(self._values(c), dtype=float).reshape(m, samples, n_p)
        y = full.transpose(1, 0, 2).reshape(samples * m, n_p)[:, self._columns]
        norms = np.linalg.norm(y, axis=0)
        norms[norms == 0] = 1e-300
        scaled = y / norms
        u, s, vt = np.linalg.svd(scaled, full_matrices=False)
        s = np.maximum(s, 1e-150)
        big, small = np.sum(s ** 2), np.sum(s ** -2.0)
        value = np.log(big) + np.log(small)  # log (||Y||_F^2 ||Y^+||_F^2): cond^2 <= it <= r^2 cond^2, and smooth
        g_scaled = (u * (2 * s / big - 2 * s ** -3.0 / small)) @ vt
        g_y = (g_scaled - scaled * np.sum(g_scaled * scaled, axis=0)) / norms  # through the column scaling
        g_full = np.zeros((samples * m, n_p))
        g_full[:, self._columns] = g_y
        g_full = g_full.reshape(samples, m, n_p).transpose(1, 0, 2).reshape(m, samples * n_p)
        grad = np.asarray(self._adjoint(c, g_full), dtype=float).ravel()
        self._cache = (key, value, grad)
        self.last_condition = float(s[0] / s[-1])
        return value, grad

    last_condition = None
    """The condition number at the nodes of the last point evaluated (IPOPT's last trial point)."""

    def eval(self, arg):
        return [self.evaluate(arg[0])[0]]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        c, out = ca.MX.sym("c", self._n), ca.MX.sym("out", 1)
        return ca.Function(name, [c, out], [self._gradient(c)], inames, onames, opts)


class _Gradient(ca.Callback):
    def __init__(self, parent):
        ca.Callback.__init__(self)
        self._parent = parent
        self.construct("log_condition_gradient", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._parent._n, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, self._parent._n)

    def eval(self, arg):
        return [ca.DM(self._parent.evaluate(arg[0])[1]).T]


class _Problem:
    """The series and every quantity the constraints bound, as functions of the coefficients."""

    def __init__(self, model, start, base_frequency, harmonics):
        self.model, self.start, self.harmonics = model, np.asarray(start, dtype=float), harmonics
        self.base_frequency = base_frequency
        n = model.n_task
        self.n_c = 2 * harmonics * n
        tf = model.task_functions
        x, xd, xdd = (ca.SX.sym(k, n) for k in ("x", "xd", "xdd"))
        thetadot = tf["actuator_jacobian"](x) @ xd
        effort = tf["inverse_dynamics"](x, xd, xdd)
        act = model.actuation
        if act.present:
            effort = effort + model.resisting_efforts_expression(x, xd, thetadot)
        self.point = ca.Function("excitation_point", [x, xd, xdd], [tf["pose_margins"](x), thetadot, effort])

    def motion(self, c, times):
        """``(X, XD, XDD)`` (n_task, N) of the coefficients ``c`` (MX or numbers) at ``times``."""
        n, k = self.model.n_task, self.harmonics
        pos, vel, acc = fourier_basis(np.asarray(times, dtype=float), self.base_frequency, k)
        coeffs = ca.reshape(c, 2 * k, n) if isinstance(c, ca.MX) else np.reshape(c, (n, 2 * k)).T
        # c holds coordinate i's [a_i, b_i] in entries i 2K ... (i + 1) 2K
        if isinstance(c, ca.MX):
            return (ca.DM(self.start) + (ca.DM(pos) @ coeffs).T, (ca.DM(vel) @ coeffs).T, (ca.DM(acc) @ coeffs).T)
        return self.start[:, None] + (pos @ coeffs).T, (vel @ coeffs).T, (acc @ coeffs).T

    def split(self, c):
        """``(sine, cosine)`` (n_task, K) of the coefficient vector."""
        rows = np.asarray(c, dtype=float).reshape(self.model.n_task, 2 * self.harmonics)
        return rows[:, :self.harmonics], rows[:, self.harmonics:]

    def join(self, sine, cosine):
        return np.hstack([sine, cosine]).ravel()

    def rest_matrix(self):
        """``A`` (2 n_task, n_c) with ``A c = 0`` exactly when the motion starts and ends at rest."""
        n, k = self.model.n_task, self.harmonics
        a = np.zeros((2 * n, self.n_c))
        for i in range(n):
            a[i, i * 2 * k:i * 2 * k + k] = 1.0
            a[n + i, i * 2 * k + k:(i + 1) * 2 * k] = np.arange(1, k + 1)
        return a

    def dense(self, c, rate=DENSE_RATE):
        """Margins, actuator rates and efforts (N, .) of ``c`` on a grid of ``rate`` over one period."""
        times = np.arange(0.0, 1.0 / self.base_frequency, 1.0 / rate)
        x, xd, xdd = self.motion(c, times)
        margins, thetadot, effort = (np.asarray(v, dtype=float).T for v in self.point.map(len(times))(x, xd, xdd))
        return x.T, xd.T, xdd.T, margins, thetadot, effort


def _limits(model):
    act = model.actuation
    speed = None if not act.present or act.speed_limit is None else act.speed_limit / act.gain
    return act.effort_limit, speed


@dataclass(frozen=True)
class ExcitationSettings(Settings):
    """Settings of an excitation design (:func:`design_excitation`; ``srspm-ctrl excite`` flags of the same names)."""

    duration: float = setting(10.0, "positive", "length of the motion [s]; whole periods of the base frequency",
                              minimum=1.0, maximum=3600.0, unit="s")
    harmonics: int = setting(10, "int", "harmonics K per task coordinate", minimum=1, maximum=20)
    base_frequency: float = setting(None, "positive", "base frequency [Hz] (default 1 / duration: one period)",
                                    maximum=100.0, unit="Hz")
    nodes: int = setting(100, "int", "optimiser nodes over one period (objective and constraints)", minimum=10,
                         maximum=2000)
    effort_fraction: float = setting(0.7, "positive", "of the current limit's effort (where the model has one)",
                                     maximum=1.0)
    speed_fraction: float = setting(0.7, "positive", "of the motor speed limit (where the model has one)",
                                    maximum=1.0)
    workspace_fraction: float = setting(0.8, "positive", "of the workspace box's half widths about its centre",
                                        maximum=1.0)
    seed: int = setting(0, "int", "seed of the starting coefficients", minimum=0, maximum=2**32 - 1)
    max_iter: int = setting(80, "int", "IPOPT iterations per solve", minimum=1, maximum=100_000)
    rounds: int = setting(4, "int", "solves at most (each after a dense check that failed)", minimum=1, maximum=50)


PROGRESS_EVERY = 10
"""IPOPT iterations between two progress lines of a design."""


class _Iterations(ca.Callback):
    """IPOPT's iteration callback: every ``PROGRESS_EVERY`` iterations a line with the condition number at the
    nodes (of the last point the objective saw) and the worst constraint violation (relative to its bound)."""

    def __init__(self, n_x, n_g, say, objective):
        ca.Callback.__init__(self)
        self._n_x, self._n_g, self._say, self._objective = n_x, n_g, say, objective
        self._round, self._count, self._lbg, self._ubg = 1, 0, np.zeros(n_g), np.zeros(n_g)
        self.construct("excitation_progress", {})

    def start(self, round_, lbg, ubg):
        self._round, self._count, self._lbg, self._ubg = round_, -PROGRESS_EVERY, lbg, ubg  # IPOPT counts from 0

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self._n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self._n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self._count += PROGRESS_EVERY
        g = np.asarray(arg[ca.nlpsol_out().index("g")], dtype=float).ravel()
        over = np.maximum(self._lbg - g, g - self._ubg)
        scale = np.maximum(np.maximum(np.abs(np.where(np.isfinite(self._lbg), self._lbg, 0.0)),
                                      np.abs(np.where(np.isfinite(self._ubg), self._ubg, 0.0))), 1e-9)
        worst = float(np.max(np.maximum(over, 0.0) / scale, initial=0.0))
        condition = self._objective.last_condition
        self._say(f"round {self._round}, iteration {self._count}: condition number {condition:.4g} at the nodes, "
                  f"worst constraint {100 * worst:.3g} % beyond its bound")
        return [0]


def design_excitation(model, settings=None, *, progress=None, **options):
    """Design an excitation trajectory for ``model`` (module docstring).

    Parameters
    ----------
    model : Model
        Numeric; its bodies must declare origins (:mod:`~srspm_ctrl.dynamics.regressor`).
    settings : ExcitationSettings, optional
        ``**options`` override single fields: ``duration`` [s], ``harmonics``, ``base_frequency`` [Hz],
        ``nodes``, ``effort_fraction``, ``speed_fraction``, ``workspace_fraction``, ``seed``,
        ``max_iter``, ``rounds`` (their meanings and ranges: :class:`ExcitationSettings`).
    progress : callable, optional
        ``progress(line)`` every ``PROGRESS_EVERY`` IPOPT iterations and after each solve.

    Returns
    -------
    Excitation

    Raises
    ------
    SrspmError
        No motion within the limits after ``rounds`` solves.
    """
    began = time.perf_counter()
    cfg = ExcitationSettings.from_options(settings, **options)
    base_frequency = _base_frequency(cfg)
    start = np.asarray(model.mechanism.home, dtype=float)
    problem = _Problem(model, start, base_frequency, cfg.harmonics)
    base = excited_base(model)
    nlp = _Nlp(model, problem, base, cfg, base_frequency, progress)
    rng = np.random.default_rng(cfg.seed)
    guess = _feasible_start(problem, rng, nlp.half * cfg.workspace_fraction, nlp.rest)
    fractions = {"effort": cfg.effort_fraction, "speed": cfg.speed_fraction, "workspace": cfg.workspace_fraction,
                 "margin": MARGIN_FRACTION}
    history = []
    for round_ in range(cfg.rounds):
        candidate, stats = nlp.solve(guess, fractions, round_ + 1)
        check = _dense_check(problem, base, candidate, nlp.centre, nlp.half, nlp.effort_limit, nlp.speed_limit)
        entry = {"round": round_ + 1, "iterations": int(stats["iter_count"]), "status": stats["return_status"],
                 "condition_number": check["condition_number"],
                 **{f"{k}_fraction": v for k, v in fractions.items()}, "violations": check["violations"]}
        history.append(entry)
        if progress is not None:
            progress(f"round {round_ + 1}: {entry['iterations']} IPOPT iterations ({entry['status']}), condition "
                     f"number {entry['condition_number']:.4g}"
                     + (f", violated between nodes: {', '.join(check['violations'])}" if check["violations"] else ""))
        if not check["violations"]:
            if not check["condition_number"] <= MAX_CONDITION:
                raise SrspmError(f"the motion within the limits excites the base parameters too little (condition "
                                 f"number {check['condition_number']:.3g}, above {MAX_CONDITION:g}): give more "
                                 "harmonics, a lower base frequency or wider limits; nothing written")
            sine, cosine = problem.split(candidate)
            return Excitation(start, base_frequency, sine, cosine, float(cfg.duration), entry["condition_number"],
                              check["peaks"], history, time.perf_counter() - began)
        for name, ratio in check["ratios"].items():
            if ratio > 1.0:
                fractions[name] *= 0.97 / ratio
        if "reach and joint limits" in check["violations"]:
            fractions["margin"] = min(0.9, 2 * fractions["margin"])
        guess = candidate
    raise SrspmError(f"no excitation within the limits after {cfg.rounds} solves (last violations: "
                     f"{', '.join(history[-1]['violations'])}); try fewer harmonics or a longer duration")


def _base_frequency(cfg):
    """The motion's base frequency [Hz]: the duration must be whole periods of it, one period's dense check must
    fit in memory."""
    duration = cfg.duration
    base_frequency = 1.0 / duration if cfg.base_frequency is None else float(cfg.base_frequency)
    periods = duration * base_frequency
    if abs(periods - round(periods)) > 1e-9 or round(periods) < 1:
        raise InputError(f"{duration:g} s is not a whole number of periods of {base_frequency:g} Hz (the motion "
                         "must end where it starts, at rest)", argument="duration")
    dense_samples = DENSE_RATE / base_frequency
    check_memory(dense_samples * DENSE_BYTES_PER_SAMPLE, f"a design over one {1.0 / base_frequency:g} s period "
                 f"(checked at {DENSE_RATE:g} Hz)", "duration" if cfg.base_frequency is None else "base_frequency",
                 "a shorter period (a higher --base-frequency, the duration whole periods of it)")
    return base_frequency


class _Nlp:
    """The design's one nonlinear program: the regressor's log-condition at the nodes minimised, the motion at rest
    at both ends, inside the workspace box (densely), the reach and joint margins, the speed and effort limits
    (their fractions the bounds a round changes)."""

    def __init__(self, model, problem, base, cfg, base_frequency, progress):
        nodes = cfg.nodes
        times = np.arange(nodes) / (nodes * base_frequency)
        self.effort_limit, self.speed_limit = _limits(model)
        c = ca.MX.sym("c", problem.n_c)
        x, xd, xdd = problem.motion(c, times)
        reg = model.regressor_function.task_function
        y = reg.map(nodes, "thread", os.cpu_count() or 1)(x, xd, xdd)
        g_y = ca.MX.sym("G", y.shape)
        values = ca.Function("excitation_regressor", [c], [y])
        adjoint = ca.Function("excitation_regressor_adjoint", [c, g_y], [ca.jtimes(y, c, g_y, True)])
        objective = _LogCondition(values, adjoint, (model.n_actuators, nodes, len(model.parameter_names())),
                                  base.independent)
        margins, thetadot, effort = problem.point.map(nodes, "thread", os.cpu_count() or 1)(x, xd, xdd)
        self.dense_times = np.arange(0.0, 1.0 / base_frequency, 1.0 / (10 * nodes * base_frequency))
        dense_x = problem.motion(c, self.dense_times)[0]
        self.rest = problem.rest_matrix()
        start = np.asarray(model.mechanism.home, dtype=float)
        # each reach or limit margin keeps a fraction of its value at home (a tenth, more after a crossing)
        self.at_home = np.maximum(np.asarray(problem.point(start, np.zeros_like(start), np.zeros_like(start))[0],
                                             dtype=float).ravel(), 0.0)
        limited = [(name, expr, limit) for name, expr, limit in
                   (("speed", thetadot, self.speed_limit), ("effort", effort, self.effort_limit)) if limit is not None]
        self.limited = [(name, expr.numel(), limit) for name, expr, limit in limited]
        self.n_margins, self.nodes = margins.numel(), nodes
        self.centre, self.half = (np.asarray(v, dtype=float) for v in model.mechanism.workspace)
        # one NLP for every round: a round changes the bounds only
        g = ca.vertcat(ca.mtimes(ca.DM(self.rest), c), ca.vec(dense_x), ca.vec(margins),
                       *(ca.vec(expr) for _, expr, _ in limited))
        options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.max_iter": cfg.max_iter,
                   "ipopt.tol": 1e-6, "ipopt.hessian_approximation": "limited-memory", "ipopt.acceptable_iter": 5,
                   "ipopt.acceptable_tol": 1e-3}
        self.iterations = None
        if progress is not None:
            self.iterations = _Iterations(problem.n_c, g.numel(), progress, objective)
            options.update({"iteration_callback": self.iterations, "iteration_callback_step": PROGRESS_EVERY})
        self.solver = ca.nlpsol("excitation", "ipopt", {"x": c, "f": objective(c), "g": g}, options)

    def solve(self, guess, fractions, round_):
        """One round's solve within ``fractions`` of the limits: the coefficients (at rest to round-off) and
        IPOPT's statistics."""
        box = np.tile(self.half * fractions["workspace"], len(self.dense_times))
        centres = np.tile(self.centre, len(self.dense_times))
        lbg = [np.zeros(self.rest.shape[0]), centres - box, np.tile(fractions["margin"] * self.at_home, self.nodes)]
        ubg = [np.zeros(self.rest.shape[0]), centres + box, np.full(self.n_margins, np.inf)]
        for name, size, limit in self.limited:
            lbg.append(np.full(size, -fractions[name] * limit))
            ubg.append(np.full(size, fractions[name] * limit))
        if self.iterations is not None:
            self.iterations.start(round_, np.concatenate(lbg), np.concatenate(ubg))
        sol = self.solver(x0=guess, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
        candidate = np.asarray(sol["x"], dtype=float).ravel()
        # the rest conditions to round-off (IPOPT meets equalities to its tolerance only)
        rest = self.rest
        return candidate - rest.T @ np.linalg.solve(rest @ rest.T, rest @ candidate), self.solver.stats()


def _feasible_start(problem, rng, box, rest):
    """Small random coefficients at rest (projected on ``rest c = 0``), scaled to a tenth of the box."""
    c = rng.normal(size=problem.n_c)
    c = c - rest.T @ np.linalg.solve(rest @ rest.T, rest @ c)
    times = np.linspace(0.0, 1.0 / problem.base_frequency, 400)
    x, _, _ = problem.motion(c, times)
    excursion = np.max(np.abs(x - problem.start[:, None]), axis=1)
    return c * 0.1 * np.min(box / np.maximum(excursion, 1e-12))


def _dense_check(problem, base, c, centre, box, effort_limit, speed_limit):
    """The motion of ``c`` on the dense grid against the box and the limits; its condition number."""
    x, xd, xdd, margins, thetadot, effort = problem.dense(c)
    ratios = {"workspace": float(np.max(np.abs(x - centre) / box))}
    peaks = {"box_ratio": ratios["workspace"], "min_margin": float(np.min(margins)),
             "effort_ratio": None, "speed_ratio": None,
             "effort_peak": float(np.max(np.abs(effort))), "speed_peak": float(np.max(np.abs(thetadot)))}
    if effort_limit is not None:
        ratios["effort"] = peaks["effort_ratio"] = float(np.max(np.abs(effort)) / effort_limit)
    if speed_limit is not None:
        ratios["speed"] = peaks["speed_ratio"] = float(np.max(np.abs(thetadot)) / speed_limit)
    violations = [k for k, v in ratios.items() if v > 1.0]
    if not np.min(margins) > 0:
        violations.append("reach and joint limits")
    peaks["rest_residual"] = float(np.max(np.abs(rest_residual(*problem.split(c)))))
    step = max(1, len(x) // 1000)  # the condition number on at most 1,000 samples of the grid
    cond = condition_number(base_regressor_along(problem.model, base, x[::step], xd[::step], xdd[::step]))
    return {"ratios": ratios, "peaks": peaks, "violations": violations, "condition_number": cond}


def excited_base(model):
    """The base parameters an excitation is designed for: the model's, without the Stribeck peak's.

    The peak lives below a few tens of millimetres per second, where a motion designed for the inertias
    hardly goes and identification leaves rows out; its columns steer the optimiser towards slow reversals
    instead of the inertias (the electric SRSPM, 20 IPOPT iterations from the same start: condition
    number 388 without them, 1,296 with them, the motion cue's 4,978). Identification finds the peak from
    the slow rows the log does have (:mod:`~srspm_ctrl.identification.friction`).
    """
    regressor = model.regressor_function
    if "stribeck" not in regressor.actuator_parameters:
        return regressor.base
    return regressor.base.without(regressor.column_indices("stribeck"))


BASELINE_SCENARIO = "motion_cue"
"""The shipped motion whose condition number the report sets beside the designed one."""


def baseline_condition(model, base, samples=1000):
    """The condition number of ``BASELINE_SCENARIO``'s motion, re-centred on ``model``'s home, for ``model``.

    The sinusoids of the motion cue (six coordinates at 0.5 to 1.7 Hz) about the model's home position
    instead of the SRSPM's, so that the figure means the same for any mechanism. A lower-mobility model's
    task coordinates each take one of the cue's moving axes' frequency and phase in turn, at half the
    workspace box's half width (an angle ``2 atan(c)`` of a Gibbs component's), about its whole pose at home.
    """
    from ..scenarios.base import load_scenario
    from ..trajectories import trajectory_from_dict

    spec = load_scenario(BASELINE_SCENARIO)
    data = dict(spec.data["trajectory"])
    data["centre"] = [float(v) for v in model.mechanism.home[:3]]
    if not model.full_pose:
        data = _task_baseline(model, data)
    traj = trajectory_from_dict(data, model=model)
    x, xd, xdd = traj.sample(np.linspace(0.0, float(spec.data["duration"]), samples))
    return condition_number(base_regressor_along(model, base, x, xd, xdd))


def _task_baseline(model, cue):
    """The motion cue's sinusoid section ``cue`` moved onto a lower-mobility model's task coordinates."""
    from ..core.geometry import gibbs_to_rpy

    whole = model.task_poses(model.mechanism.home)[0]
    moving = [k for k, f in enumerate(cue["frequency"]) if f > 0]
    half = model.mechanism.workspace[1]
    amplitude, frequency, phase = np.zeros(6), np.zeros(6), np.zeros(6)
    for k, index in enumerate(model.mechanism.pose_indices):
        amplitude[index] = 0.5 * half[k] if index < 3 else np.degrees(2 * np.arctan(0.5 * half[k]))
        frequency[index] = cue["frequency"][moving[k % len(moving)]]
        phase[index] = cue["phase"][moving[k % len(moving)]]
    return dict(cue, centre=whole[0:3].tolist(), orientation_rpy_deg=np.degrees(gibbs_to_rpy(whole[3:6])).tolist(),
                amplitude=amplitude.tolist(), frequency=frequency.tolist(), phase=phase.tolist())


def model_reference(spec, folder=None):
    """How a scenario file in ``folder`` names ``spec``'s model: its shipped name, or its file's path relative to
    ``folder`` (a scenario's model path is read relative to the scenario's own folder, so the two travel
    together); absolute when ``folder`` is None or on another drive."""
    from ..spec.model_spec import load_model_spec

    if spec.file is None:
        raise SrspmError(f"model {spec.name!r} was not loaded from a file: save it to a YAML file first")
    try:
        if load_model_spec(spec.name).file == spec.file:
            return spec.name
    except SrspmError:
        pass
    path = Path(spec.file).resolve()
    if folder is None:
        return str(path)
    try:
        return Path(os.path.relpath(path, Path(folder).resolve())).as_posix()
    except ValueError:  # another drive
        return str(path)


def excitation_scenario(model, excitation, kp=2000.0, folder=None):
    """The tracking scenario (a mapping, the content of ``excitation.yaml``) that runs ``excitation`` on ``model``.

    Computed torque in actuator space at 1 kHz, critically damped (``kd = 2 sqrt(kp)``), with friction
    compensation and 4,096-count motor encoders when the model has drives. ``folder``: where the scenario
    file goes (its model path is written relative to it, ``model_reference``).
    """
    act = model.actuation
    controller = {"space": "actuator", "kp": kp, "kd": float(round(2 * np.sqrt(kp), 9)), "rate": 1000.0}
    data = {"name": f"excitation_{model.spec.name}", "kind": "tracking",
            "description": f"identification excitation of {model.spec.name}: a {excitation.sine.shape[1]}-harmonic "
                           f"Fourier series, condition number {excitation.condition_number:.4g}",
            "model": model_reference(model.spec, folder), "duration": excitation.duration, "settle_time": 0.5,
            "trajectory": excitation.trajectory_section(), "initial": {"offset": [0.0] * model.n_task},
            "controller": controller}
    if act.has_friction:
        controller["friction_compensation"] = True
    if act.present and act.transmission is not None:
        data["sensors"] = {"encoder_counts_per_rev": 4096}
    return data


def excite(model, out_dir, progress=None, plots=True, settings=None, **options):
    """Design an excitation for ``model`` and write ``excitation.yaml``, ``excitation.json`` and a figure.

    Parameters
    ----------
    model : Model
    out_dir : str or Path
        New, empty or an earlier ``excite`` folder (written whole or not at all).
    progress : callable, optional
        ``progress(line)``.
    plots : bool
        Also ``excitation.png``: the pose and the actuators' speed and effort against their limits.
    settings : ExcitationSettings, optional
    **options
        Single fields of :class:`ExcitationSettings` over ``settings``.

    Returns
    -------
    (Excitation, dict)
        The design and the report written as ``excitation.json``.
    """
    import yaml

    from ..core.output import MARKERS, plan_run_folders, write_run
    from ..core.json_values import jsonable

    settings = ExcitationSettings.from_options(settings, **options)  # refused before anything is written
    # a folder that cannot take the output, refused before the design
    plan_run_folders(out_dir, ["excitation"], marker=MARKERS["excite"])
    excitation = design_excitation(model, settings, progress=progress)
    base = excited_base(model)
    baseline = baseline_condition(model, base)
    report = {
        "model": model.spec.name, "duration_s": excitation.duration, "harmonics": int(excitation.sine.shape[1]),
        "base_frequency_hz": excitation.base_frequency, "condition_number": excitation.condition_number,
        "criterion": "condition number of the base regressor, columns scaled to unit norm, over the motion at "
                     f"{DENSE_RATE:g} Hz (at most 1,000 samples)",
        "base_parameters": base.rank, "parameters": len(base.names),
        "baseline": {"scenario": BASELINE_SCENARIO, "condition_number": baseline,
                     "ratio": baseline / excitation.condition_number},
        "peaks": excitation.peaks, "rounds": excitation.rounds, "wall_s": excitation.wall_s,
    }
    scenario = excitation_scenario(model, excitation, folder=out_dir)

    def write(folder):
        (folder / "excitation.yaml").write_text(
            "# Written by srspm-ctrl excite: run it with srspm-ctrl run, then identify from the run.\n"
            + yaml.safe_dump(scenario, sort_keys=False, width=110, default_flow_style=None))
        (folder / "excitation.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
        files = [folder / "excitation.yaml", folder / "excitation.json"]
        if plots:
            files += _plot_excitation(model, excitation, folder)
        return files

    write_run(out_dir, write, marker=MARKERS["excite"])
    return excitation, report


def _plot_excitation(model, excitation, folder):
    from ..viz.plotting import plot_panels

    problem = _Problem(model, excitation.start, excitation.base_frequency, excitation.sine.shape[1])
    c = problem.join(excitation.sine, excitation.cosine)
    x, _, _, _, thetadot, effort = problem.dense(c, rate=200.0)
    t = np.arange(len(x)) / 200.0
    effort_limit, speed_limit = _limits(model)
    names = [f"{n} [{'m' if n in ('x', 'y', 'z') else '-'}]" for n in model.mechanism.task_names]
    panels = [("pose", "m or Gibbs [-]", {n: (t, x[:, i]) for i, n in enumerate(names)})]
    speed = thetadot / (speed_limit or 1.0)
    panels.append(("actuator speed" + (" / limit" if speed_limit else " [m/s or rad/s]"), "",
                   {f"actuator {i + 1}": (t, speed[:, i]) for i in range(model.n_actuators)}))
    load = effort / (effort_limit or 1.0)
    panels.append(("effort" + (" / current limit's" if effort_limit else f" [{model.mechanism.actuator_unit}]"), "",
                   {f"actuator {i + 1}": (t, load[:, i]) for i in range(model.n_actuators)}))
    return plot_panels(panels, folder, title=f"{model.spec.name}: excitation (condition number "
                                             f"{excitation.condition_number:.4g})", filename="excitation.png")
