"""Time-optimal timing of a path under the exact closed-chain effort, current, speed and acceleration limits.

The path is a pose ``x(s)`` for ``s`` in ``[0, 1]`` with its derivatives ``x'`` and ``x''``. Along it the
task-space inverse dynamics of the extended model is

    tau = a(s) s_ddot + b(s) s_dot^2 + c(s),   a = M x',  b = M x'' + C(x, x') x',  c = G,

three calls of the model's own ``inverse_dynamics`` per point (exact, compiled, mapped over the grid).
The actuator rates are ``J x' s_dot`` and their accelerations ``J x' s_ddot + (J x'' + Jdot(x') x') s_dot^2``,
so with ``u = s_ddot`` and ``v = s_dot^2`` every limit is linear in ``(u, v)`` (a speed limit bounds ``v``
alone). This is reachability analysis (Pham and Pham, T-RO 2018, the method of TOPP-RA): on a grid
``s_0 .. s_N`` with ``v_{i+1} = v_i + 2 (s_{i+1} - s_i) u_i``, each limit is enforced at both ends of every
segment with the segment's ``u`` (the first-order interpolation that keeps violations between grid points
small); the backward pass finds the interval of ``v_i`` from which the end is reachable, the forward pass
takes the largest ``u`` that stays inside. Each step is a two-variable linear programme, solved exactly by
eliminating ``u`` (Fourier-Motzkin: every pair of a lower and an upper bound on ``u`` bounds ``v``); the
pairs that do not involve the next interval are formed for all segments at once, the recursion is a
compiled CasADi step folded over the grid (``mapaccum``).

Paths with corners (a velocity jump, like a rectangle's) are split there: the platform must stop at a
corner, and each smooth piece is planned from rest to rest. An ``effort_rate`` limit [N/s or N m/s] is met by
a second pass: where the efforts change faster between grid points, the speed there is capped lower and the
plan is made again. The summary of a plan gives the duration, the binding limit of each segment, and the
worst violation of every limit on a resampling ten times denser than the grid through the model's own
inverse dynamics.
"""

import dataclasses
import time

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions
from ..core.casadi_tools import BufferedFunction, ChunkedFunction, named_function
from ..errors import InputError, SpecError

__all__ = ["PathLimits", "TimeOptimalPlan", "plan_time_optimal", "path_coefficients", "verify", "MIN_GRID",
           "DENSE_FACTOR"]

MIN_GRID = 10
"""The fewest grid points a plan takes."""

DENSE_FACTOR = 10
"""The verification resamples each segment this many times."""

_RATE_PASSES = 40


@dataclasses.dataclass(frozen=True)
class PathLimits:
    """The limits a timing must respect, each a number for every actuator, one per actuator, or None (none).

    Parameters
    ----------
    tau : float or sequence, optional
        Actuator effort [N or N m].
    current : float or sequence, optional
        Motor current [A] (needs the model's ``actuators.motor.torque_constant``): the effort limit
        ``current * G K_t`` (friction is not in the planner's model: leave it a share).
    actuator_speed : float or sequence, optional
        Actuator rate [m/s or rad/s].
    actuator_acceleration : float or sequence, optional
        [m/s^2 or rad/s^2].
    effort_rate : float or sequence, optional
        How fast an effort may change between grid points [N/s or N m/s].
    """

    tau: object = None
    current: object = None
    actuator_speed: object = None
    actuator_acceleration: object = None
    effort_rate: object = None

    def vector(self, name, n):
        """The limit ``name`` as (n,) positive floats, or None; InputError naming it when not."""
        value = getattr(self, name)
        if value is None:
            return None
        arr = np.asarray(value, dtype=float).ravel()
        if arr.size == 1:
            arr = np.full(n, float(arr[0]))
        if arr.shape != (n,):
            raise InputError(f"expected one value or {n} (one per actuator), got {arr.size}", argument=name)
        if not np.all(np.isfinite(arr) & (arr > 0)):
            raise InputError(f"a limit must be a finite number > 0, got {value!r}", argument=name)
        return arr

    def any(self):
        return any(getattr(self, f.name) is not None for f in dataclasses.fields(self))

    def scaled(self, factor):
        """These limits times ``factor`` (> 0), each of them (a plan's share of the machine's limits)."""
        return PathLimits(**{f.name: None if getattr(self, f.name) is None else
                             (np.asarray(getattr(self, f.name), dtype=float) * float(factor)).tolist()
                             for f in dataclasses.fields(self)})


@dataclasses.dataclass
class TimeOptimalPlan:
    """A timing ``s(t)`` of a path: the grid, the squared path speed and the path acceleration.

    Attributes
    ----------
    s : (K,) ndarray
        Grid points in ``[0, 1]`` (pieces between corners joined: a corner appears twice).
    v : (K,) ndarray
        ``s_dot^2`` at the grid points [1/s^2].
    u : (K - 1,) ndarray
        ``s_ddot`` on each segment [1/s^2].
    t : (K,) ndarray
        The time at each grid point [s] (``t[-1]`` is the duration).
    binding : (K - 1,) object ndarray
        The limit that binds on each segment (``"actuator 3 effort"``, ``"speed"``, ...).
    summary : dict
        ``topp_duration_s``, ``topp_max_violation_pct`` (the worst of every limit on the dense resampling),
        per limit ``violation_pct``, the binding limits' shares, timings.
    efforts : (K, n_actuators) ndarray
        The efforts at the grid points [N or N m] (with the mean path acceleration of the two segments
        around each: what the effort-rate limit is measured on).
    max_v : (K,) ndarray
        The largest ``s_dot^2`` the limits allow at each grid point with some ``s_ddot`` (the maximum
        velocity curve of the phase plane).
    reachable_v : (K,) ndarray
        The largest ``s_dot^2`` from which the path's end is still reachable within the limits (the
        backward pass's controllable sets); the plan runs below both.
    """

    s: np.ndarray
    v: np.ndarray
    u: np.ndarray
    t: np.ndarray
    binding: np.ndarray
    summary: dict
    efforts: np.ndarray = None
    max_v: np.ndarray = None
    reachable_v: np.ndarray = None

    @property
    def duration(self):
        return float(self.t[-1])

    def at(self, times):
        """``s, s_dot, s_ddot`` (each (M,)) at ``times`` [s] (clamped to the plan)."""
        times = np.clip(np.asarray(times, dtype=float), 0.0, self.t[-1])
        k = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, len(self.u) - 1)
        tau = times - self.t[k]
        rate = np.sqrt(np.maximum(self.v[k], 0.0))
        return self.s[k] + rate * tau + 0.5 * self.u[k] * tau ** 2, rate + self.u[k] * tau, self.u[k].copy()


def path_coefficients(model):
    """``topp_coefficients(x, xs, xss) -> (a, b, c, rate, accel_b)`` of a model, compiled (cached).

    ``a, b, c`` (n_actuators,) of ``tau = a s_ddot + b s_dot^2 + c`` from its task-space inverse dynamics,
    ``rate = J x'`` (the actuator rates per unit ``s_dot``), ``accel_b = J x'' + Jdot(x') x'`` (their
    accelerations are ``rate s_ddot + accel_b s_dot^2``).
    """
    return _coefficients(model)[0].function


_COEFFICIENTS = {}


def _coefficients(model):
    key = model.spec.digest()
    if key not in _COEFFICIENTS:
        n = model.n_task
        x, xs, xss = (ca.SX.sym(name, n) for name in ("x", "xs", "xss"))
        inverse = model.task_functions["inverse_dynamics"]
        zero = ca.DM.zeros(n)
        c = inverse(x, zero, zero)
        a = inverse(x, zero, xs) - c
        b = inverse(x, xs, xss) - c
        jac = model.task_functions["actuator_jacobian"](x)
        bias = model.task_functions["actuator_bias"](x, xs)
        fn = named_function("topp_coefficients", [x, xs, xss], ["x", "xs", "xss"],
                            [a, b, c, jac @ xs, jac @ xss + bias], ["a", "b", "c", "rate", "accel_b"])
        tau = inverse(x, xs, xss)
        check = named_function("topp_check", [x, xs, xss], ["x", "xdot", "xddot"],
                               [tau, jac @ xs, jac @ xss + model.task_functions["actuator_bias"](x, xs)],
                               ["tau", "thetadot", "thetaddot"])
        margins = named_function("topp_margins", [x], ["x"], [model.pose_margins_expression(x)], ["margins"])
        lib = compile_functions([fn, check, margins], "topp_coefficients", model.codegen,
                                spec_digest=model.spec.digest())
        _COEFFICIENTS[key] = (ChunkedFunction(lib["topp_coefficients"], CHUNK, 2),
                              ChunkedFunction(lib["topp_check"], CHUNK, 2),
                              ChunkedFunction(lib["topp_margins"], CHUNK, 1))
    return _COEFFICIENTS[key]


CHUNK = 128


def _evaluate(fn, columns):
    """A :class:`~srspm_ctrl.core.casadi_tools.ChunkedFunction` over columns of inputs (n, K): (m, K) arrays."""
    return fn(*[c.T for c in columns], by_entry=True)


def _step_functions(lines):
    """The backward and forward steps of reachability analysis for ``lines`` lower and upper bounds on u.

    A padding step (its interval ``[end, end]``, no lines) maps any interval to ``[end, end]`` and any
    speed inside it to itself, so a fold over more steps than the grid has, padded at its start, gives
    the grid's result: one compiled fold serves every grid up to its length.
    """
    lo_next, hi_next = ca.SX.sym("lo_next"), ca.SX.sym("hi_next")
    alpha, beta, gamma, delta = (ca.SX.sym(name, lines) for name in ("alpha", "beta", "gamma", "delta"))
    x_lo, x_hi, step = ca.SX.sym("x_lo"), ca.SX.sym("x_hi"), ca.SX.sym("step")
    inf = ca.inf
    w = 1 / (2 * step)
    # (static lower l, next upper): (alpha_l + w) v <= hi_next w - beta_l; (next lower, static upper r):
    # (-w - gamma_r) v <= delta_r - lo_next w
    ks = ca.vertcat(alpha + w, -w - gamma)
    rs = ca.vertcat(hi_next * w - beta, delta - lo_next * w)
    tiny = 1e-300
    upper = ca.mmin(ca.if_else(ks > tiny, rs / ks, inf))
    lower = ca.mmax(ca.if_else(ks < -tiny, rs / ks, -inf))
    broken = ca.mmax(ca.if_else(ca.fabs(ks) <= tiny, -rs, -inf))  # k = 0 and r < 0: no v at all
    hi = ca.if_else(broken > 0, -inf, ca.fmin(x_hi, upper))
    lo = ca.fmax(x_lo, ca.fmax(lower, 0))
    data = ca.vertcat(alpha, beta, gamma, delta, x_lo, x_hi, step)
    backward = ca.Function("topp_backward", [ca.vertcat(lo_next, hi_next), data], [ca.vertcat(lo, hi)],
                           ["next", "data"], ["interval"])
    v = ca.SX.sym("v")
    u_hi = ca.fmin(ca.mmin(gamma * v + delta), (hi_next - v) * w)
    u_lo = ca.fmax(ca.mmax(alpha * v + beta), (lo_next - v) * w)
    u = ca.fmax(u_hi, u_lo)
    v_next = ca.fmin(ca.fmax(v + 2 * step * u, lo_next), hi_next)
    u = (v_next - v) * w  # the u that lands on v_next exactly (the clamp only removes round-off)
    forward = ca.Function("topp_forward", [v, ca.vertcat(alpha, beta, gamma, delta, lo_next, hi_next, step)],
                          [v_next, u], ["v", "data"], ["v_next", "u"])
    return backward, forward


_FOLDS = {}


def _folds(lines, segments):
    """Compiled folds of the backward and forward steps over at least ``segments`` steps (a power of two,
    compiled once per size and cached): ``(backward, forward, steps)``."""
    steps = 1 << max(4, int(np.ceil(np.log2(max(segments, 1)))))
    key = (lines, steps)
    if key not in _FOLDS:
        backward, forward = _step_functions(lines)
        folded = [ca.Function(f"{f.name()}_{steps}", *_fold_io(f, steps)) for f in (backward, forward)]
        lib = compile_functions(folded, f"topp_folds_{lines}_{steps}")
        _FOLDS[key] = (BufferedFunction(lib[folded[0].name()]), BufferedFunction(lib[folded[1].name()]), steps)
    return _FOLDS[key]


def _fold_io(function, steps):
    accumulated = function.mapaccum(steps)
    inputs = [ca.MX.sym(accumulated.name_in(i), accumulated.sparsity_in(i)) for i in range(accumulated.n_in())]
    outputs = accumulated(*inputs)
    outputs = outputs if isinstance(outputs, (list, tuple)) else [outputs]
    return inputs, list(outputs), accumulated.name_in(), accumulated.name_out()


def _padded(data, steps, pad_column):
    """``data`` (rows, K) padded at its start to ``steps`` columns with ``pad_column``."""
    missing = steps - data.shape[1]
    return np.hstack([np.repeat(pad_column[:, None], missing, axis=1), data]) if missing > 0 else data


def _rows(coef, limits, n, effort_limit):
    """Constraint rows ``lo <= A u + B v + C <= hi`` per grid point: (K, R) arrays and their names."""
    a, b, c, rate, accel_b = coef
    rows_a, rows_b, rows_c, bounds, names = [], [], [], [], []
    if effort_limit is not None:
        for j in range(n):
            rows_a.append(a[j]), rows_b.append(b[j]), rows_c.append(c[j]), bounds.append(effort_limit[j])
            names.append(f"actuator {j + 1} effort")
    accel = limits.get("actuator_acceleration")
    if accel is not None:
        for j in range(n):
            rows_a.append(rate[j]), rows_b.append(accel_b[j]), rows_c.append(np.zeros_like(rate[j]))
            bounds.append(accel[j])
            names.append(f"actuator {j + 1} acceleration")
    if not rows_a:
        return None
    return (np.array(rows_a).T, np.array(rows_b).T, np.array(rows_c).T, np.array(bounds), names)


def _speed_cap(rate, limits, n):
    speed = limits.get("actuator_speed")
    k = rate.shape[1]
    if speed is None:
        return np.full(k, np.inf)
    with np.errstate(divide="ignore"):
        caps = (speed[:, None] / np.abs(rate)) ** 2
    return np.min(caps, axis=0)


def _lines(rows_a, rows_b, rows_c, lo, hi):
    """Bounds on u as lines ``u >= alpha v + beta`` and ``u <= gamma v + delta`` (inf where a row has no u),
    and the bounds on v alone of the rows without u: (v_lo, v_hi) per row set."""
    scale = np.abs(rows_b) + np.abs(rows_c) + np.abs(hi)
    has_u = np.abs(rows_a) > 1e-12 * scale
    safe = np.where(has_u, rows_a, 1.0)
    positive = rows_a > 0
    low_c, high_c = np.where(positive, lo, hi), np.where(positive, hi, lo)
    alpha = np.where(has_u, -rows_b / safe, 0.0)
    beta = np.where(has_u, (low_c - rows_c) / safe, -np.inf)
    gamma = alpha.copy()
    delta = np.where(has_u, (high_c - rows_c) / safe, np.inf)
    # rows without u: lo - C <= B v <= hi - C
    v_lo = np.full(rows_a.shape, -np.inf)
    v_hi = np.full(rows_a.shape, np.inf)
    bsafe = np.where(rows_b != 0, rows_b, 1.0)
    pos_b, neg_b = (~has_u) & (rows_b > 0), (~has_u) & (rows_b < 0)
    v_hi = np.where(pos_b, (hi - rows_c) / bsafe, v_hi)
    v_lo = np.where(pos_b, (lo - rows_c) / bsafe, v_lo)
    v_hi = np.where(neg_b, (lo - rows_c) / bsafe, v_hi)
    v_lo = np.where(neg_b, (hi - rows_c) / bsafe, v_lo)
    flat = (~has_u) & (rows_b == 0) & ((rows_c < lo) | (rows_c > hi))
    v_hi = np.where(flat, -np.inf, v_hi)
    return alpha, beta, gamma, delta, v_lo.max(axis=1), v_hi.min(axis=1)


def _static_range(alpha, beta, gamma, delta):
    """The v range every pair of a lower and an upper line allows, per segment (vectorised over segments)."""
    k = alpha[:, :, None] - gamma[:, None, :]
    r = delta[:, None, :] - beta[:, :, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = r / k
    finite = np.isfinite(r)
    upper = np.where((k > 0) & finite, ratio, np.inf).min(axis=(1, 2))
    lower = np.where((k < 0) & finite, ratio, -np.inf).max(axis=(1, 2))
    broken = ((k == 0) & (r < 0)).any(axis=(1, 2))
    return lower, np.where(broken, -np.inf, upper)


def _plan_piece(s, coef, limits, n, effort_limit, v_start, v_end, caps):
    """Reachability analysis on one smooth piece: ``v`` at the grid points and ``u`` per segment, or the index of
    the first grid point no timing can pass (and why)."""
    k = len(s)
    step = np.diff(s)
    rows = _rows(coef, limits, n, effort_limit)
    cap = np.minimum(_speed_cap(coef[3], limits, n), caps)
    if rows is None:
        raise InputError("give at least one limit on the efforts or the accelerations (tau, current, "
                         "actuator_acceleration): a speed limit alone leaves the timing free", argument="limits")
    ra, rb, rc, bound, names = rows
    lo, hi = -bound[None, :], bound[None, :]
    # each segment's own rows at its start, and its end's rows with v_end = v + 2 step u
    seg_a = np.hstack([ra[:-1], ra[1:] + 2 * step[:, None] * rb[1:]])
    seg_b = np.hstack([rb[:-1], rb[1:]])
    seg_c = np.hstack([rc[:-1], rc[1:]])
    seg_lo, seg_hi = np.hstack([lo, lo]), np.hstack([hi, hi])
    alpha, beta, gamma, delta, v_lo_rows, v_hi_rows = _lines(seg_a, seg_b, seg_c, seg_lo, seg_hi)
    pair_lo, pair_hi = _static_range(alpha, beta, gamma, delta)
    x_lo = np.maximum(np.maximum(pair_lo, v_lo_rows), 0.0)
    x_hi = np.minimum(np.minimum(pair_hi, v_hi_rows), cap[:-1])
    static_bad = np.flatnonzero(x_lo > x_hi * (1 + 1e-12) + 1e-300)
    holding_bad = np.flatnonzero(np.any((rc < lo - 1e-9 * bound) | (rc > hi + 1e-9 * bound), axis=1))
    if holding_bad.size:
        i = int(holding_bad[0])
        j = int(np.argmax(np.abs(rc[i]) / bound))
        return None, None, i, (f"holding the platform still there needs {abs(rc[i, j]):.4g} where {names[j]} allows "
                               f"{bound[j]:.4g}")
    if static_bad.size:
        return None, None, int(static_bad[0]), "no speed satisfies the limits there"
    lines = alpha.shape[1]
    backward, forward, steps = _folds(lines, k - 1)
    data = np.vstack([alpha.T, beta.T, gamma.T, delta.T, x_lo, x_hi, step])     # (4L + 3, K - 1)
    end = min(v_end, cap[-1])
    idle = np.concatenate([np.zeros(lines), np.full(lines, -np.inf), np.zeros(lines), np.full(lines, np.inf),
                           [end, end, 1.0]])
    # buffers are column-major: the (rows, steps) data goes in as its transpose's rows
    folded = backward(np.array([end, end]), _padded(data[:, ::-1], steps, idle).T.ravel())[0].reshape(steps, 2).T
    intervals = folded[:, steps - (k - 1):][:, ::-1]
    lows, highs = np.append(intervals[0], end), np.append(intervals[1], end)
    empty = np.flatnonzero(lows > highs * (1 + 1e-9) + 1e-12)
    if empty.size:
        return None, None, int(empty[-1]), "the limits leave no speed there from which the end is reachable"
    if v_start > highs[0] * (1 + 1e-9) + 1e-12:
        return None, None, 0, "the start speed is above what the limits allow"
    v0 = max(v_start, lows[0])
    fdata = np.vstack([alpha.T, beta.T, gamma.T, delta.T, lows[1:], highs[1:], step])
    idle = np.concatenate([np.zeros(lines), np.full(lines, -np.inf), np.zeros(lines), np.full(lines, np.inf),
                           [v0, v0, 1.0]])
    v_next, u = (o[steps - (k - 1):].copy() for o in forward(v0, _padded(fdata, steps, idle).T.ravel()))
    curves = (np.append(x_hi, min(cap[-1], x_hi[-1] if np.isfinite(x_hi[-1]) else cap[-1])), highs)
    return np.concatenate([[v0], v_next]), u, None, (names, curves)


def _dense(function):
    """``function`` with dense outputs (a path's structural zeros, as numbers)."""
    inputs = [ca.SX.sym(function.name_in(i), function.sparsity_in(i)) for i in range(function.n_in())]
    outs = function(*inputs)
    outs = outs if isinstance(outs, (list, tuple)) else [outs]
    return ca.Function(function.name(), inputs, [ca.densify(o) for o in outs], function.name_in(),
                       function.name_out())


def _piece_lengths(s, xs, bounds):
    """Each piece's share of the path: its length in task coordinates (trapezoids over the samples ``s``,
    ``xs`` (6, M) the path's derivative there) plus a tenth of the whole length per unit ``s`` (a stretch where
    the pose does not move still counts): the pieces share the grid in proportion to it."""
    speed = np.linalg.norm(xs, axis=0)
    length = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(s))])
    mixed = length + 0.1 * (length[-1] if length[-1] > 0 else 1.0) * s
    at = np.interp(bounds, s, mixed)
    return np.diff(at)


def _corners(path, samples):
    """The s where the path's velocity jumps (a corner), refined by bisection; and the samples looked at,
    ``(corners, s (M,), xs (6, M))``."""
    s = np.linspace(0.0, 1.0, samples)
    _, xs, xss = _evaluate(path, [s[None, :]])
    jump = np.linalg.norm(np.diff(xs, axis=1), axis=0)
    size = np.maximum(np.linalg.norm(xs[:, :-1], axis=0), np.linalg.norm(xs[:, 1:], axis=0))
    smooth = 4 * np.diff(s) * np.maximum(np.linalg.norm(xss[:, :-1], axis=0), np.linalg.norm(xss[:, 1:], axis=0))
    found = []
    for i in np.flatnonzero(jump > 0.3 * size + smooth + 1e-12):
        a, b = s[i], s[i + 1]
        one = path.function
        va = np.asarray(one(a)[1], dtype=float).ravel()
        for _ in range(60):
            m = 0.5 * (a + b)
            vm = np.asarray(one(m)[1], dtype=float).ravel()
            if np.linalg.norm(vm - va) > 0.3 * np.linalg.norm(va):
                b = m
            else:
                a, va = m, vm
        corner = 0.5 * (a + b)
        if 1e-8 < corner < 1 - 1e-8:  # a jump at an end (a lap's wrap) is the next lap's
            found.append(corner)
    return found, s, xs


def plan_time_optimal(model, path, limits, grid=400, start_speed=0.0, end_speed=0.0, *, dense=True):
    """The fastest timing of a path within the limits.

    Parameters
    ----------
    model : Model
    path : casadi.Function
        ``s -> (x (6,), x' (6,), x'' (6,))`` for ``s`` in ``[0, 1]``.
    limits : PathLimits or dict
    grid : int
        Grid points over the path (at least :data:`MIN_GRID`; shared by its pieces in proportion to their
        lengths in ``s``).
    start_speed, end_speed : float
        ``s_dot`` at the ends [1/s] (0: at rest). A path with corners stops at each of them.
    dense : bool
        Verify on a resampling :data:`DENSE_FACTOR` times denser (the summary's violations), and plan once more on
        half the grid: the summary's ``refinement`` says how far the duration is from its converged value
        (a first-order extrapolation from the two grids).

    Returns
    -------
    TimeOptimalPlan

    Raises
    ------
    InputError
        A bad limit or grid (named); ``SpecError`` (key ``limits``) when no timing can follow the path,
        naming the first ``s`` it cannot pass and the reason.
    """
    began = time.perf_counter()
    if isinstance(limits, dict):
        limits = PathLimits(**limits)
    if not (isinstance(grid, (int, np.integer)) and grid >= MIN_GRID):
        raise InputError(f"the grid needs at least {MIN_GRID} points, got {grid!r}", argument="grid")
    for name, value in (("start_speed", start_speed), ("end_speed", end_speed)):
        if not (np.isfinite(value) and value >= 0):
            raise InputError(f"expected a path speed >= 0, got {value!r}", argument=name)
    n = model.n_actuators
    vectors = {f.name: limits.vector(f.name, n) for f in dataclasses.fields(PathLimits)}
    effort = vectors["tau"]
    if vectors["current"] is not None:
        per_amp = model.actuation.effort_per_amp
        if per_amp is None:
            raise InputError("a current limit needs the model's motors (actuators.motor.torque_constant)",
                             argument="current")
        from_current = vectors["current"] * per_amp
        effort = from_current if effort is None else np.minimum(effort, from_current)
    coefficients = _coefficients(model)[0]
    path = ChunkedFunction(_dense(path), CHUNK)
    corners, samples, derivatives = _corners(path, max(2 * grid, 400))
    bounds = [0.0, *corners, 1.0]
    pieces = []
    lengths = _piece_lengths(samples, derivatives, np.array(bounds))
    for k, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
        points = max(MIN_GRID, int(round(grid * lengths[k] / sum(lengths))))
        eps = 1e-10 * (b - a)
        # one-sided at the corners, and short of s = 1 (a closed path's end: the next lap's derivatives)
        pieces.append(np.linspace(a + (eps if k > 0 else 0.0), b - eps, points))
    caps, best = None, None
    for passes in range(1, _RATE_PASSES + 1):
        plan = _plan(model, path, coefficients, pieces, vectors, n, effort, start_speed, end_speed, caps)
        if vectors["effort_rate"] is None:
            break
        worst = _worst_rate(plan, vectors["effort_rate"])
        if best is None or worst < best[0]:
            best = (worst, plan)
        if worst <= 1.0:
            break
        caps = _rate_caps(plan, vectors["effort_rate"], caps)
    if vectors["effort_rate"] is not None:
        plan = best[1]  # the pass whose efforts change slowest (the limit met, or as near as the passes came)
        plan.summary["effort_rate_passes"] = passes
    planned_s = time.perf_counter() - began
    plan.summary["plan_s"] = planned_s
    plan.summary["grid"] = int(len(plan.s))
    plan.summary["corners"] = [float(c) for c in corners]
    if dense:
        plan.summary.update(verify(model, path, plan, vectors, effort))
        coarse = plan_time_optimal(model, path.function, limits, max(MIN_GRID, grid // 2), start_speed, end_speed,
                                   dense=False).duration
        # the duration converges from above about linearly in the grid spacing (measured orders 0.8 to 1.2)
        converged = plan.duration - (coarse - plan.duration)
        plan.summary["refinement"] = {"half_grid_duration_s": coarse, "estimated_converged_s": converged,
                                      "from_converged_pct": 100 * (plan.duration - converged) / converged}
    return plan


def _plan(model, path, coefficients, pieces, vectors, n, effort, start_speed, end_speed, caps):
    s_all, v_all, u_all, names_all, curves = [], [], [], [], []
    offset = 0
    for k, s in enumerate(pieces):
        x, xs, xss = _evaluate(path, [s[None, :]])
        margins = _coefficients(model)[2](x.T)[0]
        n_reach = model.margin_names.index(next(m for m in model.margin_names if m[0] != "reach")) \
            if any(m[0] != "reach" for m in model.margin_names) else len(model.margin_names)
        bad = ~(margins[:, :n_reach] > 0).all(axis=1) | ~(margins[:, n_reach:] >= 0).all(axis=1)
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            _, _, message = model.pose_problems(x.T[row:row + 1])
            raise SpecError(f"the path leaves the model's workspace at s = {s[row]:.6g}: {message}", key="path")
        coef = [np.asarray(c, dtype=float) for c in _evaluate(coefficients, [x, xs, xss])]
        v_start = start_speed ** 2 if k == 0 else 0.0
        v_end = end_speed ** 2 if k == len(pieces) - 1 else 0.0
        piece_caps = np.full(len(s), np.inf) if caps is None else caps[offset:offset + len(s)]
        v, u, bad, named = _plan_piece(s, coef, vectors, n, effort, v_start, v_end, piece_caps)
        if v is None:
            raise SpecError(f"no timing follows the path within the limits from s = {s[bad]:.6g}: {named}",
                            key="limits")
        names, piece_curves = named
        curves.append(piece_curves)
        s_all.append(s), v_all.append(v), u_all.append(u)
        names_all.append((coef, names))
        offset += len(s)
    s = np.concatenate(s_all)
    v = np.concatenate(v_all)
    # between pieces (a corner, at rest on both sides) a join of zero length and zero time
    u = np.concatenate([np.append(u, 0.0) for u in u_all])[:-1]
    dts = []
    for piece_s, piece_v in zip(s_all, v_all):
        rates = np.sqrt(np.maximum(piece_v, 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            piece_dt = 2 * np.diff(piece_s) / (rates[:-1] + rates[1:])
        if not np.all(np.isfinite(piece_dt)):
            stuck = piece_s[int(np.flatnonzero(~np.isfinite(piece_dt))[0])]
            raise SpecError(f"the timing stops at s = {stuck:.6g}: the limits allow no motion there", key="limits")
        dts.append(np.append(piece_dt, 0.0))
    dt = np.concatenate(dts)[:-1]
    t = np.concatenate([[0.0], np.cumsum(dt)])
    binding = _binding(names_all, s_all, v_all, u_all, vectors, effort)
    shares = {}
    for name in binding:
        kind = name.split(" ", 2)[-1] if name.startswith("actuator") else name
        shares[kind] = shares.get(kind, 0) + 1
    summary = {"topp_duration_s": float(t[-1]),
               "binding_share": {k: v_ / len(binding) for k, v_ in shares.items()} if binding.size else {},
               "binding_segments": _runs(s, binding)}
    plan = TimeOptimalPlan(s, v, u, t, binding, summary)
    plan.max_v = np.concatenate([c[0] for c in curves])
    plan.reachable_v = np.concatenate([c[1] for c in curves])
    # the grid's efforts from the coefficients already evaluated (the mean u of the segments around a point)
    a, b, c = (np.hstack([coef[k] for coef, _ in names_all]) for k in range(3))
    u_mid = np.concatenate([[u[0]], 0.5 * (u[:-1] + u[1:]), [u[-1]]])
    plan.efforts = (a * u_mid + b * v + c).T
    return plan


def _binding(names_all, s_all, v_all, u_all, vectors, effort):
    """The limit with the least relative slack on each segment (a corner's join: ``"corner"``)."""
    out = []
    for piece, ((coef, names), s, v, u) in enumerate(zip(names_all, s_all, v_all, u_all)):
        a, b, c, rate, accel_b = coef
        rows = []
        if effort is not None:
            rows += [(a[j], b[j], c[j], effort[j]) for j in range(len(effort))]
        if vectors["actuator_acceleration"] is not None:
            lim = vectors["actuator_acceleration"]
            rows += [(rate[j], accel_b[j], 0 * rate[j], lim[j]) for j in range(len(lim))]
        slack = np.array([1 - np.maximum(np.abs(ra[:-1] * u + rb[:-1] * v[:-1] + rc[:-1]),
                                         np.abs(ra[1:] * u + rb[1:] * v[1:] + rc[1:])) / bound
                          for ra, rb, rc, bound in rows])
        labels = list(names)
        if vectors["actuator_speed"] is not None:
            speed = vectors["actuator_speed"]
            slack = np.vstack([slack, [1 - np.max(np.abs(rate[:, i + 1]) * np.sqrt(v[i + 1]) / speed)
                                       for i in range(len(u))]])
            labels.append("speed")
        out += [labels[j] for j in np.argmin(slack, axis=0)]
        if piece < len(names_all) - 1:
            out.append("corner")
    return np.asarray(out, dtype=object)


def _runs(s, binding):
    """Consecutive segments bound by the same limit: ``[{"from_s", "to_s", "limit"}]``."""
    runs = []
    for i, name in enumerate(binding):
        if runs and runs[-1]["limit"] == name:
            runs[-1]["to_s"] = float(s[i + 1])
        else:
            runs.append({"from_s": float(s[i]), "to_s": float(s[i + 1]), "limit": str(name)})
    return runs


def _segment_rates(plan, limit):
    """How fast the efforts change over each segment, relative to ``limit``: (K - 1,) the worst actuator's."""
    tau = plan.efforts
    dt = np.diff(plan.t)
    with np.errstate(divide="ignore", invalid="ignore"):
        rate = np.where(dt[:, None] > 0, np.abs(np.diff(tau, axis=0)) / dt[:, None], 0.0) / limit[None, :]
    return rate.max(axis=1)


def _worst_rate(plan, limit):
    return float(np.max(_segment_rates(plan, limit)))


def _rate_caps(plan, limit, caps):
    """Lower the speed caps at both ends of every segment whose efforts change faster than ``limit``."""
    worst = _segment_rates(plan, limit)
    caps = np.full(len(plan.s), np.inf) if caps is None else caps.copy()
    for i in np.flatnonzero(worst > 1.0):
        factor = (0.97 / worst[i]) ** (2 / 3)  # the effort rate grows about as s_dot^3 (s_dot once for the time)
        for j in (i, i + 1):
            caps[j] = min(caps[j], plan.v[j] * factor)
    return caps


def verify(model, path, plan, vectors, effort):
    """The worst violation of every limit on a resampling :data:`DENSE_FACTOR` times denser, through
    ``model.inverse_dynamics`` itself: ``{"topp_max_violation_pct", "violation_pct": {limit: pct}}``."""
    fine = []
    for i in range(len(plan.u)):
        if plan.s[i + 1] > plan.s[i]:
            fine.append(np.linspace(plan.s[i], plan.s[i + 1], DENSE_FACTOR, endpoint=False) if i < len(plan.u) - 1
                        else np.linspace(plan.s[i], plan.s[i + 1], DENSE_FACTOR + 1))
    fine_s = np.concatenate(fine)
    k = np.clip(np.searchsorted(plan.s, fine_s, side="right") - 1, 0, len(plan.u) - 1)
    v = np.maximum(plan.v[k] + 2 * plan.u[k] * (fine_s - plan.s[k]), 0.0)
    x, xs, xss = path(fine_s[:, None])
    rate = np.sqrt(v)[:, None]
    xd = xs * rate
    xdd = xs * plan.u[k][:, None] + xss * v[:, None]
    out = {}
    # the model's own inverse dynamics and actuator kinematics at every dense point
    tau, thetadot, thetaddot = _coefficients(model)[1](x, xd, xdd)
    if effort is not None:
        out["effort"] = 100 * max(0.0, float(np.max(np.abs(tau) / effort[None, :])) - 1)
    if vectors["actuator_speed"] is not None:
        out["actuator_speed"] = 100 * max(0.0, float(np.max(np.abs(thetadot) / vectors["actuator_speed"])) - 1)
    if vectors["actuator_acceleration"] is not None:
        out["actuator_acceleration"] = 100 * max(0.0, float(np.max(np.abs(thetaddot)
                                                                   / vectors["actuator_acceleration"])) - 1)
    if vectors["effort_rate"] is not None:
        tau = plan.efforts
        dt = np.diff(plan.t)
        with np.errstate(divide="ignore", invalid="ignore"):
            rates = np.where(dt[:, None] > 0, np.abs(np.diff(tau, axis=0)) / dt[:, None], 0.0)
        out["effort_rate"] = 100 * max(0.0, float(np.max(rates / vectors["effort_rate"][None, :])) - 1)
    return {"topp_max_violation_pct": max(out.values()) if out else 0.0, "violation_pct": out,
            "dense_samples": int(len(fine_s))}
