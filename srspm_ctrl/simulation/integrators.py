"""Integrators: embedded adaptive Runge-Kutta pairs (RKF45, Dormand-Prince) and CVODES.

An integrator takes the right-hand side either as a ``casadi.Function``
``(t, y) -> ydot`` -- then the stepping loop itself (stages, error control, step-size
update) is one compiled CasADi loop of guarded attempts, called once per output time --
or as a Python callable, needed when the right-hand side runs a root tracker.

A :class:`Guard` (``y -> margin``, negative past a limit) is checked after every accepted step,
inside the compiled loop too, so a run that crosses a joint limit stops at the step that
crossed it.
"""

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions, selection_key
from ..core.casadi_tools import BufferedFunction
from ..core.layout import Layout
from ..errors import NumericalError, SrspmError
from ..spec.schema import Settings, setting

__all__ = ["TABLEAUS", "AdaptiveRK", "Cvodes", "IntegrationResult", "make_integrator", "Guard",
           "IntegratorSettings", "SteppingIntegratorSettings", "METHODS", "rk_stages", "step_collapsed",
           "stepper_layout", "COLLAPSE_RATIO"]

COLLAPSE_RATIO = 1e-14
"""A rejected step whose next size is below this times ``max(1, |t|)`` [s] has collapsed: at that size
the step no longer changes ``t`` in double precision, so the run can only stall."""


def step_collapsed(h_new, t):
    """True (numbers) or a CasADi flag (symbols) when the proposed step ``h_new`` [s] at time ``t`` has collapsed."""
    if isinstance(h_new, (ca.SX, ca.MX)) or isinstance(t, (ca.SX, ca.MX)):
        return h_new < COLLAPSE_RATIO * ca.fmax(1.0, ca.fabs(t))
    return h_new < COLLAPSE_RATIO * max(1.0, abs(t))


def stepper_layout(n_state, extra=()):
    """The named layout of a compiled stepping loop's state vector ``z``.

    ``t`` [s], the next trial step ``h`` [s], the ``steps`` accepted and ``rejected`` so far, the
    ``status`` (``AdaptiveRK.STATUS_OK`` and the others), the state ``y`` (n_state,), then the
    ``extra`` fields a loop carries along (name, size), in order.
    """
    return Layout([("t", 1), ("h", 1), ("steps", 1), ("rejected", 1), ("status", 1), ("y", n_state), *extra])


def rk_stages(method, stage, t, y, h, carry=None):
    """One explicit Runge-Kutta step of the Butcher pair ``method``: every stage, the solution and its error.

    Works on numbers and on CasADi expressions alike (the one stage loop of every integrator).

    Parameters
    ----------
    method : str
        A key of ``TABLEAUS``.
    stage : callable
        ``stage(t_i, y_i, carry) -> (ydot_i, carry)``: the right-hand side at a stage, threading a
        value from stage to stage (a root tracker's warm start; ``carry`` is passed through
        untouched by a stateless right-hand side).
    t, h : float or scalar expression
        Time [s] and step [s].
    y : (n,) array or expression
    carry : optional
        The first stage's ``carry``.

    Returns
    -------
    y_next, err : the propagated solution and the embedded error estimate
    stages : list of (t_i, y_i, carry_i)
        Where each stage was evaluated and the carry it returned.
    """
    c, a, b_hi, b_lo, _ = TABLEAUS[method]
    ks, stages = [], []
    for i, ci in enumerate(c):
        yi = y
        for j, aij in enumerate(a[i]):
            if aij:
                yi = yi + (h * aij) * ks[j]
        ti = t + ci * h
        k, carry = stage(ti, yi, carry)
        ks.append(k)
        stages.append((ti, yi, carry))
    y_next = y + h * sum(bi * k for bi, k in zip(b_hi, ks) if bi)
    err = h * sum((bh - bl) * k for bh, bl, k in zip(b_hi, b_lo, ks) if bh != bl)
    return y_next, err, stages

_STEP_CACHE = {}

# (c, A, b of the propagated solution, b of the embedded estimate, order of the estimate)
TABLEAUS = {
    "rkf45": (
        [0, 1 / 4, 3 / 8, 12 / 13, 1, 1 / 2],
        [
            [],
            [1 / 4],
            [3 / 32, 9 / 32],
            [1932 / 2197, -7200 / 2197, 7296 / 2197],
            [439 / 216, -8, 3680 / 513, -845 / 4104],
            [-8 / 27, 2, -3544 / 2565, 1859 / 4104, -11 / 40],
        ],
        [16 / 135, 0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55],
        [25 / 216, 0, 1408 / 2565, 2197 / 4104, -1 / 5, 0],
        4,
    ),
    "dopri5": (
        [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1],
        [
            [],
            [1 / 5],
            [3 / 40, 9 / 40],
            [44 / 45, -56 / 15, 32 / 9],
            [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
            [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
            [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84],
        ],
        [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0],
        [5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100, 1 / 40],
        4,
    ),
}


METHODS = tuple(TABLEAUS) + ("cvodes",)


@dataclass(frozen=True)
class IntegratorSettings(Settings):
    """Integrator settings of an open-loop run (YAML: the ``integrator`` section)."""

    method: str = setting("rkf45", "choice", "rkf45 (the report's), dopri5 or cvodes", choices=METHODS)
    rtol: float = setting(1e-10, "positive", "relative tolerance", minimum=1e-15, maximum=1.0)
    atol: float = setting(1e-12, "positive", "absolute tolerance", minimum=1e-18, maximum=1.0)
    max_steps: int = setting(1_000_000, "int", "cap on integration steps", maximum=100_000_000)

    def build(self, codegen=None):
        """The integrator object (:class:`AdaptiveRK` or :class:`Cvodes`)."""
        return make_integrator(self.method, rtol=self.rtol, atol=self.atol, max_steps=self.max_steps,
                               codegen=codegen)


_DEFAULTS = IntegratorSettings()  # the one place the integrators' defaults live; every signature below reads it


@dataclass(frozen=True)
class SteppingIntegratorSettings(IntegratorSettings):
    """Integrator settings of a closed loop: an embedded Runge-Kutta pair stepping between control samples."""

    method: str = setting("rkf45", "choice", "rkf45 or dopri5 (a closed loop steps between control samples; "
                                             "cvodes cannot)", choices=tuple(TABLEAUS))
    rtol: float = setting(1e-9, "positive", "relative tolerance", minimum=1e-15, maximum=1.0)
    atol: float = setting(1e-11, "positive", "absolute tolerance", minimum=1e-18, maximum=1.0)


@dataclass(frozen=True)
class Guard:
    """A stop condition checked after every accepted step.

    Attributes
    ----------
    function : casadi.Function
        ``y -> margin`` (scalar); negative means the state crossed a limit.
    error : callable
        ``error(t, y) -> Exception`` describing the crossing (the joint, its value, the bound).
    """

    function: ca.Function
    error: Callable


@dataclass
class IntegrationResult:
    """Output samples of one integration, possibly cut short.

    Attributes
    ----------
    t : (N,) ndarray
        Output times reached [s].
    y : (N, n) ndarray
        States at those times.
    t_last, y_last : float, (n,) ndarray
        Last accepted state (may lie between output times when stopped early).
    steps, rejected, rhs_evaluations : int
        Work statistics.
    failure : Exception or None
        The error that stopped the integration, if any.
    """

    t: np.ndarray
    y: np.ndarray
    t_last: float
    y_last: np.ndarray
    steps: int = 0
    rejected: int = 0
    rhs_evaluations: int = 0
    failure: Exception = None
    h_next: float = None
    stats: dict = field(default_factory=dict)


class AdaptiveRK:
    """Embedded explicit Runge-Kutta with error-per-step control.

    Parameters
    ----------
    method : {"rkf45", "dopri5"}
        Butcher pair; RKF45 is the report's (GSL ``rkf45``). Both propagate the
        fifth-order solution.
    rtol, atol : float
        Relative and absolute tolerances of the max-norm error estimate.
    max_steps : int
        Cap on accepted plus rejected steps.
    h_init : float, optional
        First trial step [s]; default from the output spacing.
    codegen : CodegenOptions, optional
        How the stepping loop of a symbolic right-hand side is compiled (default from the
        environment: compiled C when a compiler is found).
    attempts : int
        Step attempts per call of the compiled loop.

    Notes
    -----
    One step-size controller serves every path: :meth:`step_control` builds it as CasADi
    expressions, inlined into the compiled loop (:meth:`advance_function`) for a symbolic
    right-hand side, and evaluated numerically step by step for a Python right-hand side
    or when a callback must see every step.
    """

    STATUS_OK, STATUS_COLLAPSED, STATUS_GUARD = 0.0, 1.0, 2.0

    def __init__(self, method=_DEFAULTS.method, rtol=_DEFAULTS.rtol, atol=_DEFAULTS.atol, max_steps=_DEFAULTS.max_steps,
                 h_init=None, codegen=None,
                 attempts=16):
        if method not in TABLEAUS:
            raise ValueError(f"unknown Runge-Kutta method {method!r}; known: {sorted(TABLEAUS)}")
        self.method = method
        self.rtol, self.atol = float(rtol), float(atol)
        self.max_steps = int(max_steps)
        self.h_init = h_init
        self.codegen = codegen
        self.attempts = int(attempts)

    def _stages(self, f, t, y, h):
        y_next, err, _ = rk_stages(self.method, lambda ti, yi, carry: (f(ti, yi), carry), t, y, h)
        return y_next, err

    def step_control(self, t, t_out, h, h_try, y, y_next, err):
        """Accept or reject a trial step and propose the next step size (CasADi expressions).

        Parameters
        ----------
        t, t_out, h, h_try : scalar SX or MX
            Current time, the output time the step may not pass, the step size before
            clipping to ``t_out`` and the step tried [s].
        y, y_next, err : (n,) SX or MX
            State, propagated state and the embedded error estimate.

        Returns
        -------
        accept, t_new, h_new, err_norm
            ``err_norm`` is the max-norm of ``err`` scaled by ``atol + rtol max(|y|, |y_next|)``;
            a non-finite estimate counts as infinite (the step is rejected and shrunk tenfold).
        """
        order = TABLEAUS[self.method][4]
        scale = self.atol + self.rtol * ca.fmax(ca.fabs(y), ca.fabs(y_next))
        err_norm = ca.mmax(ca.fabs(err) / scale) if y.numel() else 0 * t
        err_norm = ca.if_else(err_norm < np.inf, err_norm, np.inf)
        accept = err_norm <= 1.0
        shrink = 0.9 * err_norm ** (-1.0 / (order + 1))
        grow = ca.if_else(err_norm == 0, 5.0, ca.fmin(5.0, shrink))
        # a step clipped to hit an output time says nothing about the next one
        h_accepted = ca.if_else(h_try < h, ca.fmax(h, h_try * grow), h_try * grow)
        t_accepted = ca.if_else(h_try >= t_out - t, t_out, t + h_try)
        h_new = ca.if_else(accept, h_accepted, h_try * ca.fmax(0.1, shrink))
        return accept, ca.if_else(accept, t_accepted, t), h_new, err_norm

    def _control_function(self, n):
        key = ("control", self.method, self.rtol, self.atol, n)
        if key not in _STEP_CACHE:
            t, t_out, h, h_try = (ca.SX.sym(k) for k in ("t", "t_out", "h", "h_try"))
            y, y_next, err = (ca.SX.sym(k, n) for k in ("y", "y_next", "err"))
            outs = self.step_control(t, t_out, h, h_try, y, y_next, err)
            _STEP_CACHE[key] = ca.Function("step_control", [t, t_out, h, h_try, y, y_next, err], list(outs))
        return _STEP_CACHE[key]

    def step_function(self, rhs):
        """One Function ``(t, y, h[, p]) -> (y_next, error_estimate)`` holding every stage.

        ``rhs`` is ``(t, y) -> ydot`` or ``(t, y, p) -> ydot`` with a parameter held over the step.
        """
        # built once per (method, rhs) for the process; the cache holds rhs, so its id stays unique
        key = (self.method, id(rhs))
        if key not in _STEP_CACHE:
            t = ca.SX.sym("t")
            h = ca.SX.sym("h")
            y = ca.SX.sym("y", rhs.size1_in(1))
            p = [ca.SX.sym("p", rhs.size1_in(2))] if rhs.n_in() == 3 else []
            y_next, err = self._stages(lambda ti, yi: rhs(ti, yi, *p), t, y, h)
            names = ["t", "y", "h"] + ["p"] * len(p)
            _STEP_CACHE[key] = (
                rhs,
                ca.Function(f"{self.method}_step", [t, y, h, *p], [y_next, err], names, ["y_next", "err"]),
            )
        return _STEP_CACHE[key][1]

    def attempt_function(self, rhs, guard=None):
        """One guarded step attempt as an MX Function ``(z, t_out, p) -> z`` (built once per rhs and guard).

        ``z = [t, h, steps, rejected, status, y]``; an attempt with ``t >= t_out``, a collapsed
        step size or a crossed guard changes nothing and costs nothing (short-circuit switch).
        """
        key = ("attempt", self.method, self.rtol, self.atol, id(rhs), id(guard))
        if key not in _STEP_CACHE:
            _STEP_CACHE[key] = ((rhs, guard), self._build_attempt(rhs, guard))
        return _STEP_CACHE[key][1]

    def attempts_expression(self, rhs, z, t_out, p, guard=None):
        """``z`` after ``attempts`` guarded attempts towards ``t_out``, as an MX expression."""
        attempt = self.attempt_function(rhs, guard)
        return attempt.mapaccum(f"{self.method}_attempts", self.attempts)(z, t_out, p)[:, -1]

    def _build_attempt(self, rhs, guard=None):
        n = rhs.size1_in(1)
        n_p = rhs.size1_in(2) if rhs.n_in() == 3 else 0
        layout = stepper_layout(n)
        z = ca.MX.sym("z", layout.size)
        t_out = ca.MX.sym("t_out")
        p = ca.MX.sym("p", n_p)
        zs = layout.unpack(z)
        t, h, status, y = zs["t"], zs["h"], zs["status"], zs["y"]
        h_try = ca.fmin(h, t_out - t)
        y_next, err = self._stages(lambda ti, yi: rhs(ti, yi, p) if n_p else rhs(ti, yi), t, y, h_try)
        accept, t_new, h_new, _ = self.step_control(t, t_out, h, h_try, y, y_next, err)
        collapsed = ca.logic_and(ca.logic_not(accept), step_collapsed(h_new, t))
        new_status = ca.if_else(collapsed, self.STATUS_COLLAPSED, status)
        if guard is not None:
            crossed = ca.logic_and(accept, guard.function(y_next) < 0)
            new_status = ca.if_else(crossed, self.STATUS_GUARD, new_status)
        stepped = layout.pack(t=t_new, h=h_new, steps=zs["steps"] + accept, rejected=zs["rejected"] + 1 - accept,
                              status=new_status, y=ca.if_else(accept, y_next, y))
        active = ca.logic_and(t < t_out, status == self.STATUS_OK)
        z_new = ca.if_else(active, stepped, z, True)
        return ca.Function(f"{self.method}_attempt_{rhs.name()}", [z, t_out, p], [z_new], ["z", "t_out", "p"],
                           ["z_next"])

    def advance_function(self, rhs, guard=None):
        """``(z, t_out, p) -> z`` after ``attempts`` guarded attempts, compiled when possible.

        Cached per process on the right-hand side, the guard and what decides compilation
        (:func:`~srspm_ctrl.build.codegen.selection_key`), so a loop built without a compiler is
        never reused where one is available.
        """
        key = ("advance", self.method, self.rtol, self.atol, self.attempts, id(rhs), id(guard),
               selection_key(self.codegen))
        if key not in _STEP_CACHE:
            attempt = self.attempt_function(rhs, guard)
            z, t_out = ca.MX.sym("z", attempt.size1_in(0)), ca.MX.sym("t_out")
            p = ca.MX.sym("p", attempt.size1_in(2))
            name = f"advance_{rhs.name()}" + ("" if guard is None else f"_{guard.function.name()}")
            advance = ca.Function(name, [z, t_out, p], [self.attempts_expression(rhs, z, t_out, p, guard)],
                                  ["z", "t_out", "p"], ["z_next"])
            _STEP_CACHE[key] = ((rhs, guard), compile_functions([advance], advance.name(), self.codegen))
        return _STEP_CACHE[key][1]

    def prepare(self, rhs, on_step=None, guard=None):
        """Build (or load) the compiled loop :meth:`integrate` will use, so timing can leave it out."""
        if isinstance(rhs, ca.Function) and on_step is None:
            self.advance_function(rhs, guard)

    def integrate(self, rhs, t_eval, y0, on_step=None, progress=None, params=None, h0=None, guard=None):
        """Integrate from ``t_eval[0]`` through every output time.

        Parameters
        ----------
        rhs : casadi.Function or callable
            ``(t, y) -> ydot``, or a Function ``(t, y, p) -> ydot`` taking ``params``.
        t_eval : (N,) array
            Increasing output times [s]; the first is the initial time.
        y0 : (n,) array
            Initial state.
        on_step : callable, optional
            ``on_step(t, y)`` after every accepted step; may raise to stop. Without it a
            symbolic ``rhs`` runs in the compiled loop (:meth:`advance_function`).
        progress : callable, optional
            ``progress(t)`` at every output time.
        params : (m,) array, optional
            Parameter held constant (e.g. a zero-order-held input) for a
            ``(t, y, p)`` right-hand side.
        h0 : float, optional
            First trial step [s], e.g. ``h_next`` of the previous interval.
        guard : Guard, optional
            Checked after every accepted step; a crossing stops the run with ``guard.error``.

        Returns
        -------
        IntegrationResult
            Stopped early (``failure`` set) when ``rhs`` or ``on_step`` raised an
            :class:`~srspm_ctrl.errors.SrspmError`, the step size collapsed or the guard was crossed.
        """
        t_eval = np.asarray(t_eval, dtype=float)
        span = t_eval[-1] - t_eval[0]
        h = h0 or self.h_init or (span / max(len(t_eval) - 1, 1)) * 1e-2
        if isinstance(rhs, ca.Function) and on_step is None:
            return self._integrate_compiled(rhs, t_eval, np.array(y0, dtype=float), h, progress, params, guard)
        return self._integrate_stepwise(rhs, t_eval, np.array(y0, dtype=float), h, on_step, progress, params, guard)

    def _integrate_compiled(self, rhs, t_eval, y, h, progress, params, guard):
        compiled = self.advance_function(rhs, guard)
        advance = BufferedFunction(next(iter(compiled.functions.values())))
        p = np.zeros(0) if params is None else np.asarray(params, dtype=float)
        layout = stepper_layout(y.size)
        z = layout.pack(t=t_eval[0], h=h, steps=0.0, rejected=0.0, status=self.STATUS_OK, y=y)
        i_t, i_h, i_status = layout.index("t"), layout.index("h"), layout.index("status")
        i_steps, i_rejected, y_part = layout.index("steps"), layout.index("rejected"), layout.slice("y")
        ts, ys = [t_eval[0]], [y.copy()]
        failure = None
        try:
            for t_out in t_eval[1:]:
                while z[i_t] < t_out:
                    if z[i_steps] + z[i_rejected] >= self.max_steps:
                        raise SrspmError(f"integrator exceeded {self.max_steps} steps at t = {z[i_t]:.6g} s")
                    z = advance(z, t_out, p)[0].copy()
                    if z[i_status] == self.STATUS_COLLAPSED:
                        raise _collapsed(z[i_h], z[i_t])
                    if z[i_status] == self.STATUS_GUARD:
                        raise guard.error(z[i_t], z[y_part].copy())
                ts.append(z[i_t])
                ys.append(z[y_part].copy())
                if progress is not None:
                    progress(z[i_t])
        except SrspmError as exc:
            failure = exc
        steps, rejected = int(z[i_steps]), int(z[i_rejected])
        return IntegrationResult(
            t=np.array(ts), y=np.array(ys), t_last=z[i_t], y_last=z[y_part].copy(), steps=steps, rejected=rejected,
            rhs_evaluations=(steps + rejected) * len(TABLEAUS[self.method][0]), failure=failure, h_next=z[i_h],
        )

    def _integrate_stepwise(self, rhs, t_eval, y, h, on_step, progress, params, guard):
        if isinstance(rhs, ca.Function):
            fun = self.step_function(rhs)
            extra = () if params is None else (params,)

            def step(t, y, h):
                y_next, err = fun(t, y, h, *extra)
                return np.asarray(y_next).ravel(), np.asarray(err).ravel()

        else:

            def step(t, y, h):
                return self._stages(lambda ti, yi: np.asarray(rhs(ti, yi), dtype=float).ravel(), t, y, h)

        control = self._control_function(y.size)
        ts, ys = [t_eval[0]], [y.copy()]
        t = t_eval[0]
        steps = rejected = 0
        failure = None
        try:
            for t_out in t_eval[1:]:
                while t < t_out:
                    if steps + rejected >= self.max_steps:
                        raise SrspmError(f"integrator exceeded {self.max_steps} steps at t = {t:.6g} s")
                    h_try = min(h, t_out - t)
                    y_next, err = step(t, y, h_try)
                    accept, t_new, h_new, _ = (float(v) for v in control(t, t_out, h, h_try, y, y_next, err))
                    h = h_new
                    if accept:
                        t, y = t_new, y_next
                        steps += 1
                        if guard is not None and float(guard.function(y)) < 0:
                            raise guard.error(t, y.copy())
                        if on_step is not None:
                            on_step(t, y)
                    else:
                        rejected += 1
                        if step_collapsed(h, t):
                            raise _collapsed(h, t)
                ts.append(t)
                ys.append(y.copy())
                if progress is not None:
                    progress(t)
        except SrspmError as exc:
            failure = exc
        return IntegrationResult(
            t=np.array(ts), y=np.array(ys), t_last=t, y_last=y, steps=steps, rejected=rejected,
            rhs_evaluations=(steps + rejected) * len(TABLEAUS[self.method][0]), failure=failure, h_next=h,
        )


def _collapsed(h, t):
    return NumericalError(f"the integrator's step size collapsed to {h:.2e} s (stiffness, a singularity or a "
                          "non-finite right-hand side)", quantity="step size", time=float(t))


class Cvodes:
    """CasADi's CVODES (variable-order BDF/Adams) on a symbolic right-hand side.

    Parameters
    ----------
    rtol, atol : float
        Tolerances passed to CVODES.
    """

    method = "cvodes"

    def __init__(self, rtol=_DEFAULTS.rtol, atol=_DEFAULTS.atol, max_steps=_DEFAULTS.max_steps, **_ignored):
        self.rtol, self.atol = float(rtol), float(atol)
        self.max_steps = int(max_steps)

    def prepare(self, rhs, on_step=None, guard=None):
        """Nothing to build ahead: CVODES is set up per call."""

    def integrate(self, rhs, t_eval, y0, on_step=None, progress=None, params=None, h0=None, guard=None):
        """As :meth:`AdaptiveRK.integrate`; ``rhs`` must be a ``casadi.Function``; ``h0`` is unused.

        ``on_step`` and the ``guard`` are checked at the output times only (CVODES steps internally).
        """
        if not isinstance(rhs, ca.Function):
            raise SrspmError("cvodes needs a symbolic right-hand side (not a Newton root tracker)")
        t_eval = np.asarray(t_eval, dtype=float)
        y = ca.MX.sym("y", rhs.size1_in(1))
        t = ca.MX.sym("t")
        if rhs.n_in() == 3:
            p = ca.MX.sym("p", rhs.size1_in(2))
            dae = {"x": y, "t": t, "p": p, "ode": rhs(t, y, p)}
            args = {"p": np.asarray(params, dtype=float)}
        else:
            dae = {"x": y, "t": t, "ode": rhs(t, y)}
            args = {}
        opts = {"abstol": self.atol, "reltol": self.rtol, "max_num_steps": self.max_steps}
        y0 = np.array(y0, dtype=float)
        try:
            F = ca.integrator("cvodes", "cvodes", dae, float(t_eval[0]), [float(v) for v in t_eval[1:]], opts)
            grid = np.asarray(F(x0=y0, **args)["xf"]).T
        except RuntimeError:
            grid = None  # failed somewhere: redo interval by interval to keep what was computed
        ts, ys = [t_eval[0]], [y0]
        failure = None
        for k, (t0, t1) in enumerate(zip(t_eval[:-1], t_eval[1:])):
            try:
                if grid is not None:
                    y_next = grid[k]
                else:
                    F = ca.integrator("cvodes_interval", "cvodes", dae, float(t0), [float(t1)], opts)
                    y_next = np.asarray(F(x0=ys[-1], **args)["xf"]).ravel()
                if guard is not None and float(guard.function(y_next)) < 0:
                    raise guard.error(t1, np.asarray(y_next).copy())
                if on_step is not None:
                    on_step(t1, y_next)
            except SrspmError as exc:
                failure = exc
                break
            except RuntimeError as exc:
                failure = SrspmError(f"cvodes failed on [{t0:.6g}, {t1:.6g}] s: {exc}")
                break
            ts.append(t1)
            ys.append(y_next)
            if progress is not None:
                progress(t1)
        return IntegrationResult(
            t=np.array(ts), y=np.array(ys), t_last=ts[-1], y_last=ys[-1], failure=failure
        )


def make_integrator(method=_DEFAULTS.method, rtol=_DEFAULTS.rtol, atol=_DEFAULTS.atol, max_steps=_DEFAULTS.max_steps,
                    codegen=None):
    """An integrator object by name: ``rkf45``, ``dopri5`` or ``cvodes``.

    ``codegen`` (:class:`~srspm_ctrl.build.codegen.CodegenOptions`) sets how the Runge-Kutta loop is
    compiled; CVODES runs CasADi's own C++ loop over the right-hand side.
    """
    if method == "cvodes":
        return Cvodes(rtol=rtol, atol=atol, max_steps=max_steps)
    return AdaptiveRK(method=method, rtol=rtol, atol=atol, max_steps=max_steps, codegen=codegen)
