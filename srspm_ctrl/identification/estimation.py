"""Estimation: from a machine log to base parameters, a physically consistent model file and its report.

The steps, each reported in ``identification.json``:

1. **Filtering.** The measured positions and the efforts (the commanded ones through the model's current
   loop, :func:`produced_efforts`) go through the same zero-phase
   Butterworth low-pass (SciPy's ``filtfilt``, 4th order, so no lag between them); rates and
   accelerations are central differences of the filtered positions. The cutoff is chosen from the
   log's own band (the frequency below which 99.9 % of the positions' variance lies, the excitation's
   highest harmonic): of 10, 20, 40 and 80 times it, the one whose fit on half of the log best
   predicts the efforts of the other half (:func:`choose_cutoff`); ``cutoff`` sets it. The filtered log
   is then decimated to three samples per cutoff period (what is above the cutoff is gone, so the rows
   left carry the same information for a fraction of the cost), and a second at each end, where the
   filter has no past or no future, is left out.
2. **The regressor.** Forward kinematics along the samples gives the poses; the regressor of the
   actuator-space state (:meth:`~srspm_ctrl.dynamics.model.Model.regressor`) is stacked over them and
   reduced to the model's base parameters (:func:`~srspm_ctrl.dynamics.regressor.base_parameters`).
   The rows of an actuator moving slower than :func:`slow_speed` (it reverses) are left out of the fit:
   there the friction is neither the model's smoothed sign nor resolvable in a filtered log.
   A log whose motion excites fewer of them than there are (numerical rank of the column-scaled base
   regressor below ``r``, relative tolerance ``RANK_TOLERANCE``) is refused, naming those it
   cannot see.
3. **Least squares.** Ordinary, then weighted (each actuator's rows by the inverse of its OLS
   residual standard deviation); the base parameters' standard deviations come from the weighted
   fit's covariance ``(W' W)^-1``.
4. **Physical consistency.** The standard parameters ``p`` that fit the log as well as the weighted
   least squares' ``p`` do, subject to each body's pseudo-inertia ``[[tr(I_o)/2 1 - I_o, h], [h', m]]``
   positive definite (so masses positive, inertias positive definite with the triangle inequality) and
   the rotor inertias and friction coefficients non-negative: a semidefinite program (``cvxpy`` with
   Clarabel) on the QR-reduced problem. What the log cannot see (the regressor's null space) is pulled
   towards the nominal model, with a weight of 1e-4 of the weakest direction it sees (so no identifiable
   combination moves measurably): only the base parameters are the log's; how a combination splits among
   the bodies (``platform.mass + 2 piston1.mass`` into its terms) is the physically consistent split
   nearest the nominal numbers. The estimate that goes into ``identified.yaml`` is this one.

A semidefinite program rather than a log-Cholesky parametrisation solved by a nonlinear solver: the
problem is convex (one global answer, no starting point), and on the reduced problem (``n_p`` rows)
Clarabel solves it in a fraction of a second for the 13 bodies of the SRSPM (measured in the report's
``timings``).
"""

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.signal

from ..errors import InputError, LogError, SrspmError
from ..spec.schema import Settings, setting
from .logs import DEFAULT_TOPIC, Log, read_log

__all__ = ["Identification", "IdentificationSettings", "identify", "prepare", "produced_efforts", "choose_cutoff", "slow_speed", "RANK_TOLERANCE",
           "CUTOFF_MULTIPLES"]

RANK_TOLERANCE = 1e-6
"""A base parameter is seen by a log when the column-scaled base regressor's singular values stay above this
fraction of the largest (its numerical rank is the base parameters' count)."""

EDGE_S = 1.0
"""Seconds left out at each end of a filtered log."""

CUTOFF_MULTIPLES = (10.0, 20.0, 40.0, 80.0)
"""Candidate filter cutoffs, in multiples of the log's band (:func:`choose_cutoff`)."""

HOLD_OUT_BLOCK_S = 0.5
"""Length of the alternating blocks the cutoff's hold-out score fits on and predicts [s]."""

REVERSAL_PERIODS = 1.5
"""Rows within this many periods of the cutoff of an actuator's reversal are left out of the fit."""

SAMPLES_PER_CUTOFF = 3.0
"""Samples kept per period of the cutoff frequency after filtering (the decimation)."""

_ORDER = 4


@dataclass
class Prepared:
    """A filtered, decimated log ready for the regressor.

    Attributes
    ----------
    t : (N,) ndarray
    theta, thetadot, thetaddot, effort : (N, m) ndarray
    cutoff_hz, band_hz, rate_hz : float
    decimation : int
    """

    t: np.ndarray
    theta: np.ndarray
    thetadot: np.ndarray
    thetaddot: np.ndarray
    effort: np.ndarray
    cutoff_hz: float
    band_hz: float
    rate_hz: float
    decimation: int


def _band(t, theta):
    """The frequency [Hz] below which 99.9 % of the positions' variance lies."""
    detrended = theta - theta.mean(axis=0)
    power = np.sum(np.abs(np.fft.rfft(detrended, axis=0)) ** 2, axis=1)
    freqs = np.fft.rfftfreq(len(t), d=float(np.median(np.diff(t))))
    cumulative = np.cumsum(power[1:]) / max(np.sum(power[1:]), 1e-300)
    return float(freqs[1:][min(np.searchsorted(cumulative, 0.999), len(cumulative) - 1)])


def _check_rate(log):
    """The log's sampling rate [Hz]; LogError if the samples are not evenly spaced."""
    steps = np.diff(log.t)
    if np.max(np.abs(steps - np.median(steps))) > 1e-3 * np.median(steps):
        raise LogError("the samples are not evenly spaced in time (filtering needs a fixed rate; resample first)",
                       file=log.source, column="t", row=int(np.argmax(np.abs(steps - np.median(steps)))) + 1)
    return 1.0 / float(np.median(steps))


def produced_efforts(log, model):
    """The efforts the drives produced (N, m): the log's commanded ones through the model's current loop.

    A model whose motors have a ``current_bandwidth`` ``f_c`` produces each command through a first-order
    lag; the log's commands, held between samples, give the produced efforts exactly:
    ``tau[k+1] = e^(-2 pi f_c dt) tau[k] + (1 - e^(-2 pi f_c dt)) u[k]``, from ``tau[0] = u[0]``. Without a
    current loop they are the commands.
    """
    commanded = log.efforts(model)
    bandwidth = model.actuation.current_bandwidth if model.actuation.present else None
    if bandwidth is None:
        return commanded
    decay = np.exp(-2 * np.pi * bandwidth * float(np.median(np.diff(log.t))))
    produced = scipy.signal.lfilter([0.0, 1.0 - decay], [1.0, -decay], commanded, axis=0,
                                    zi=commanded[:1])[0]
    return produced


def prepare(log, model, cutoff, band=None):
    """Filter, differentiate and decimate a log at a cutoff (module docstring, step 1).

    Parameters
    ----------
    log : Log
    model : Model
        For the efforts of a log of currents.
    cutoff : float
        [Hz], below half the log's rate.
    band : float, optional
        The log's band [Hz] when already known (reported; computed otherwise).

    Returns
    -------
    Prepared
    """
    t = log.t
    rate = _check_rate(log)
    if not 0 < cutoff < 0.5 * rate:
        raise InputError(f"expected a cutoff between 0 and half the log's rate ({0.5 * rate:g} Hz), got {cutoff}",
                         argument="cutoff")
    b, a = scipy.signal.butter(_ORDER, cutoff / (0.5 * rate))
    if len(t) <= 3 * max(len(a), len(b)):
        raise LogError(f"{len(t)} samples are too few to filter", file=log.source, column="t")
    theta = scipy.signal.filtfilt(b, a, log.theta, axis=0)
    effort = scipy.signal.filtfilt(b, a, produced_efforts(log, model), axis=0)
    dt = 1.0 / rate
    thetadot = np.gradient(theta, dt, axis=0)
    thetaddot = np.gradient(thetadot, dt, axis=0)
    step = max(1, int(rate / (SAMPLES_PER_CUTOFF * cutoff)))
    keep = np.arange(0, len(t), step)
    keep = keep[(t[keep] >= t[0] + EDGE_S) & (t[keep] <= t[-1] - EDGE_S)]
    return Prepared(t[keep], theta[keep], thetadot[keep], thetaddot[keep], effort[keep], float(cutoff),
                    _band(t, log.theta) if band is None else band, rate, step)


def choose_cutoff(log, model, base, cutoff=None):
    """The filter's cutoff [Hz] and the log prepared with it, with the hold-out scores of the candidates.

    The candidates are ``CUTOFF_MULTIPLES`` times the log's band, within 2 Hz and a tenth of its rate.
    Each is scored by fitting the base parameters (weighted least squares) on every other block of
    ``HOLD_OUT_BLOCK_S`` and predicting the efforts of the blocks between (both halves span the
    whole motion, so both see every base parameter): the lowest RMS error wins. A low cutoff smears the friction's
    step where an actuator reverses (the filtered efforts no longer match the friction of the filtered
    rates); a high one lets the encoder's quantisation into the accelerations. ``cutoff`` given: that one.

    Returns
    -------
    (Prepared, rows, scores)
        ``rows`` the regressor and the efforts of the chosen preparation; ``scores`` cutoff -> error % (None
        when ``cutoff`` is given).
    """
    rate = _check_rate(log)
    band = _band(log.t, log.theta)
    if cutoff is not None:
        prepared = prepare(log, model, cutoff, band)
        return prepared, _regressor_rows(model, prepared), None
    candidates = sorted({float(np.clip(k * band, 2.0, 0.1 * rate)) for k in CUTOFF_MULTIPLES})
    best, scores = None, {}
    m = model.n_actuators
    for candidate in candidates:
        prepared = prepare(log, model, candidate, band)
        y, tau = _regressor_rows(model, prepared)
        used, actuator = _fit_rows(model, prepared)
        fold = np.repeat((np.floor(prepared.t / HOLD_OUT_BLOCK_S) % 2).astype(bool), m)  # alternate blocks
        fit, score = used & ~fold, fold  # fitted as the estimate is, scored on every row (reversals too)
        y_base = y[:, base.independent]
        if min(np.sum(fit), np.sum(score)) < 2 * base.rank:
            continue
        _, beta, _, _, _ = _least_squares(y_base[fit], tau[fit], actuator[fit], m)
        rest = tau[score]
        scores[candidate] = float(100.0 * np.sqrt(np.mean((rest - y_base[score] @ beta) ** 2))
                                  / np.sqrt(np.mean(rest ** 2)))
        if best is None or scores[candidate] < scores[best[0].cutoff_hz]:
            best = (prepared, (y, tau))
    if best is None:
        prepared = prepare(log, model, candidates[-1], band)
        return prepared, _regressor_rows(model, prepared), scores
    return best[0], best[1], scores


@dataclass
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    model : Model
        The nominal model the log was identified against.
    base : BaseParameters
    beta : dict of str -> (r,) ndarray
        Base parameter estimates by method: ``ols``, ``wls``, ``consistent``.
    beta_std : (r,) ndarray
        Standard deviations of the weighted estimate.
    parameters : (n_p,) ndarray
        The physically consistent standard parameters, in the order of ``model.parameter_names()``.
    report : dict
        The content of ``identification.json``.
    spec : ModelSpec
        The identified model (what ``identified.yaml`` holds), loaded and checked.
    """

    model: object
    base: object
    beta: dict
    beta_std: np.ndarray
    parameters: np.ndarray
    report: dict
    spec: object

    @property
    def relative_std(self):
        """``beta_std / |beta|`` of the weighted estimate (r,)."""
        return _relative(self.beta_std, self.beta["wls"])

    def identified_model(self):
        """The identified :class:`~srspm_ctrl.dynamics.model.Model`."""
        from ..dynamics.model import load_model

        return load_model(self.spec)


def _relative(std, value):
    """Standard deviations over the magnitudes of the values they belong to."""
    return std / np.maximum(np.abs(value), 1e-300)


def _regressor_rows(model, prepared):
    y = model.regressor(prepared.theta, prepared.thetadot, prepared.thetaddot)
    return y, prepared.effort.reshape(-1)


def _unseen(model, base, y_base, source):
    """Refuse a log whose motion does not see every base parameter (naming those it cannot)."""
    norms = np.linalg.norm(y_base, axis=0)
    dead = np.flatnonzero(norms <= 1e-12 * max(norms.max(), 1e-300))
    scaled = y_base / np.where(norms > 0, norms, 1.0)
    _, r, perm = scipy.linalg.qr(scaled, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    rank = int(np.sum(diag > RANK_TOLERANCE * diag[0]))
    unseen = sorted(set(perm[rank:].tolist()) | set(dead.tolist()))
    if unseen:
        names = base.describe(4)
        listed = "; ".join(names[j] for j in unseen[:3]) + (" ..." if len(unseen) > 3 else "")
        raise LogError(f"the motion excites {len(names) - len(unseen)} of the model's {len(names)} base parameters "
                       f"(numerical rank at {RANK_TOLERANCE:g}); unidentifiable from it: {listed} (design an "
                       "excitation with srspm-ctrl excite)", file=source)
    s = np.linalg.svd(scaled, compute_uv=False)
    return float(s[0] / s[-1])


def _least_squares(y_base, tau, actuator, m):
    """OLS, then WLS weighted per actuator: (beta_ols, beta_wls, std_wls, sigma per actuator, row weights).

    ``actuator`` (rows,) is the actuator of each row.
    """
    beta_ols, *_ = np.linalg.lstsq(y_base, tau, rcond=None)
    residual = tau - y_base @ beta_ols
    share = max(len(tau) - y_base.shape[1], 1) / len(tau)  # the degrees of freedom, shared out by rows
    counts = np.bincount(actuator, minlength=m)
    sigma = np.sqrt(np.bincount(actuator, residual ** 2, minlength=m) / np.maximum(counts * share, 1))
    sigma = np.where(sigma > 0, sigma, max(sigma.max(), 1e-12))
    weights = 1.0 / sigma[actuator]
    weighted = y_base * weights[:, None]
    beta_wls, *_ = np.linalg.lstsq(weighted, tau * weights, rcond=None)
    r = np.linalg.qr(weighted, mode="r")
    r_inv = scipy.linalg.solve_triangular(r, np.eye(r.shape[0]))
    std = np.sqrt(np.sum(r_inv ** 2, axis=1))  # diag((W'W)^-1), the weighted residual having unit variance
    return beta_ols, beta_wls, std, sigma, weights


def slow_speed(model):
    """The actuator speed [m/s or rad/s] below which a row is left out of the fit (0: none is).

    Where an actuator reverses its friction is neither the model's smoothed sign nor resolvable in a
    filtered log: below five Stribeck velocities (of a friction with a peak) or twenty smoothing velocities.
    """
    act = model.actuation
    if not act.present or not act.has_friction:
        return 0.0
    peak = not (isinstance(act.static, float) and isinstance(act.coulomb, float) and act.static <= act.coulomb)
    return float(max(5.0 * act.stribeck_velocity if peak else 0.0, 20.0 * act.smoothing_velocity))


def _fit_rows(model, prepared):
    """The rows that enter the fit (N m,) and the actuator of every row (N m,).

    Left out, for a model with friction: an actuator slower than :func:`slow_speed`, and within
    ``REVERSAL_PERIODS`` periods of the cutoff of a reversal of its rate, where the filter spreads the
    friction's step over the neighbouring samples (the filtered efforts then hold a step the friction of the
    filtered rates no longer has).
    """
    m = model.n_actuators
    actuator = np.tile(np.arange(m), len(prepared.t))
    keep = np.abs(prepared.thetadot) >= slow_speed(model)  # (N, m)
    if model.actuation.present and model.actuation.has_friction:
        window = REVERSAL_PERIODS / prepared.cutoff_hz
        for j in range(m):
            signs = np.sign(prepared.thetadot[:, j])
            flips = prepared.t[1:][signs[1:] * signs[:-1] < 0]
            if flips.size:
                nearest = np.min(np.abs(prepared.t[:, None] - flips[None, :]), axis=1)
                keep[:, j] &= nearest > window
    return keep.reshape(-1), actuator


def _pseudo_inertia_map():
    """``vec(J) = A p`` (16, 10): the pseudo-inertia ``[[tr(I_o)/2 1 - I_o, h], [h', m]]`` of a body's standard
    parameters ``(m, h_x, h_y, h_z, xx, xy, xz, yy, yz, zz)`` (column-major ``vec``)."""
    a = np.zeros((4, 4, 10))
    inertia = {(0, 0): 4, (0, 1): 5, (0, 2): 6, (1, 1): 7, (1, 2): 8, (2, 2): 9}
    for (i, j), col in inertia.items():
        a[i, j, col] -= 1.0
        if i != j:
            a[j, i, col] -= 1.0
    for i in range(3):
        for col in (4, 7, 9):  # tr(I_o) / 2 on the diagonal
            a[i, i, col] += 0.5
        a[i, 3, 1 + i] = a[3, i, 1 + i] = 1.0
    a[3, 3, 0] = 1.0
    return a.reshape(16, 10, order="F")


_PSEUDO_INERTIA = _pseudo_inertia_map()


@dataclass
class _Reduced:
    """The weighted least-squares problem reduced by QR, in the nominal parameters' units ``u = p / reference``.

    ``|r_p u - z|^2`` is the weighted fit (up to a constant) over the efforts' norm, ``r_p = U S V'``; ``u_ls``
    its least-squares solution in the directions the log sees (singular values above ``RANK_TOLERANCE`` of
    the largest); ``pull`` the weight of ``|u - u_nominal|^2``: 1e-4 of the weakest seen direction's.
    """

    r_p: np.ndarray
    z: np.ndarray
    reference: np.ndarray
    singular: np.ndarray
    right_t: np.ndarray
    u_ls: np.ndarray
    pull: float
    noise: float
    constrained: list
    fixed: list
    nonnegative: list


def _reduced(model, y, tau, weights, nominal, regularisation=1e-4):
    names = model.parameter_names()
    n_p = len(names)
    reference = np.maximum(np.abs(nominal), 1e-3 * np.max(np.abs(nominal)))
    weighted = y * (weights / np.mean(weights))[:, None]
    target = tau * weights / np.mean(weights)
    size = np.linalg.norm(target)
    _, r = np.linalg.qr(np.hstack([weighted * reference / size, target[:, None] / size]), mode="reduced")
    r_p, z = r[:n_p + 1, :n_p], r[:n_p + 1, n_p]
    left, singular, right_t = np.linalg.svd(r_p, full_matrices=False)
    seen = singular > RANK_TOLERANCE * singular[0]
    u_ls = right_t[seen].T @ ((left[:, seen].T @ z) / singular[seen])
    norms = np.linalg.norm(r_p, axis=0)
    index = {name: k for k, name in enumerate(names)}
    constrained, fixed = [], []
    for body in model.system.bodies:
        k = index[f"{body.name}.mass"]
        # a body the efforts do not see at all keeps its numbers; every other one is held physical
        (fixed if norms[k:k + 10].max() <= 1e-12 * norms.max() else constrained).append(k)
    nonnegative = [k for k, name in enumerate(names) if name.startswith("actuator")
                   and name.rsplit(".", 1)[1] in ("rotor_inertia", "coulomb", "viscous")]
    # the residual per row, in the fit's units: |r[n_p, n_p]| is the residual's norm (QR of [W Y, W tau])
    noise = abs(float(r[n_p, n_p])) / np.sqrt(max(len(target) - int(seen.sum()), 1)) if r.shape[0] > n_p else 0.0
    return _Reduced(r_p, z, reference, singular, right_t, u_ls, regularisation * float(singular[seen][-1]) ** 2,
                    noise, constrained, fixed, nonnegative)


KNOWN_TO = 10.0
"""The physically consistent estimate first keeps the least-squares value of every direction whose standard
deviation is below ``1 / KNOWN_TO`` of the nominal parameters' size: singular value above ``KNOWN_TO`` times the
residual's per row."""

KEPT_DECADES = 4
"""Then a decade fewer at a time, this many times at most, until a physical completion exists."""


def _consistent_lmi(problem, nominal):
    """The physically consistent estimate as semidefinite programs (``cvxpy`` with Clarabel).

    Keep the least-squares value of every direction the log sees well and choose the rest so that each
    body's pseudo-inertia is at least 1e-6 of its nominal mass times the identity and the coefficients are
    non-negative, nearest the nominal numbers. "Well" starts at every direction the log knows to a tenth
    of the nominal numbers' size (``KNOWN_TO``: a singular value at least ten times the residual per row)
    and drops the weakest decade by decade (``KEPT_DECADES``) until such a completion exists: the weakest
    directions are the noisiest, and a noisy least-squares value there is what makes a body unphysical
    (keeping every direction above ``RANK_TOLERANCE`` instead let noise into the completion: a model 1.8 %
    off along the Lissajous curve, measured). The directions kept are then the least squares' exactly, whatever the solver's tolerance.
    Only if none is feasible does the fit give way as a whole (the least-squares objective under the same
    constraints).

    Returns
    -------
    (p (n_p,), solve_s, solver) with ``solver`` saying which stage answered.
    """
    import cvxpy as cp

    n_p = len(nominal)
    u_nominal = nominal / problem.reference

    def solve(u, objective):
        p = cp.multiply(problem.reference, u)
        constraints = [p[k:k + 10] == nominal[k:k + 10] for k in problem.fixed]
        for k in problem.constrained:
            pseudo = cp.reshape(_PSEUDO_INERTIA @ p[k:k + 10], (4, 4), order="F")  # symmetric by construction
            constraints.append(pseudo >> 1e-6 * max(float(nominal[k]), 1e-3) * np.eye(4))
        constraints += [p[k] >= 0 for k in problem.nonnegative]
        program = cp.Problem(cp.Minimize(objective), constraints)
        try:
            program.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None
        if program.status != "optimal":
            return None
        return np.asarray(p.value, dtype=float).ravel()

    began = time.perf_counter()
    coefficients = problem.right_t @ problem.u_ls  # u_ls in the singular basis
    # the directions kept first: those whose least-squares value the log knows to a tenth of the nominal
    # numbers' size (standard deviation noise / sigma_i in the units u); fewer, a decade at a time
    first = max(RANK_TOLERANCE, KNOWN_TO * problem.noise / problem.singular[0])
    for fraction in [first * 10.0 ** k for k in range(KEPT_DECADES)]:
        kept = problem.singular > fraction * problem.singular[0]
        rest = problem.right_t[~kept].T
        if not rest.shape[1]:
            continue
        n = cp.Variable(rest.shape[1])
        u = problem.right_t[kept].T @ coefficients[kept] + rest @ n
        found = solve(u, cp.sum_squares(u - u_nominal))
        if found is not None:
            return found, time.perf_counter() - began, (f"clarabel (LMI; {int(kept.sum())} directions above "
                                                         f"{fraction:g} of the strongest kept)")
    u = cp.Variable(n_p)
    found = solve(u, cp.sum_squares(problem.r_p @ (u - problem.u_ls)) + problem.pull * cp.sum_squares(u - u_nominal))
    if found is None:
        raise SrspmError("the physically consistent estimate failed (Clarabel found no physical parameters)")
    return found, time.perf_counter() - began, "clarabel (LMI, the whole fit)"


def _consistent(model, y, tau, weights, nominal):
    """The physically consistent standard parameters, the solver's time and its name."""
    return _consistent_lmi(_reduced(model, y, tau, weights, nominal), nominal)


def _body_section(model, parameters):
    """The ``bodies`` section of standard parameters: per body mass, COM from its origin and inertia about the COM."""
    names = model.parameter_names()
    index = {name: k for k, name in enumerate(names)}
    section = {}
    for body in model.system.bodies:
        k = index[f"{body.name}.mass"]
        m, h = parameters[k], parameters[k + 1:k + 4]
        xx, xy, xz, yy, yz, zz = parameters[k + 4:k + 10]
        c = h / m
        about_origin = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        about_com = about_origin - m * (c @ c * np.eye(3) - np.outer(c, c))
        section[body.name] = {"mass": float(m), "com": [float(v) for v in c],
                              "inertia": [float(about_com[i, j]) for i, j in
                                          ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]}
    return section


def _identified_spec(model, parameters):
    """The identified model: the nominal file with every body's parameters and the actuators' mean coefficients."""
    from ..spec.model_spec import ModelSpec

    data = model.spec.to_dict()
    data["name"] = f"{model.spec.name}_identified"
    data["description"] = f"{model.spec.name} with inertial and friction parameters identified from a log"
    data["source"] = "srspm-ctrl identify (identification.json gives the log, the fit and each estimate)"
    data["bodies"] = _body_section(model, parameters)
    act = model.actuation
    if act.present:
        names = model.parameter_names()
        per = {key: np.array([parameters[names.index(f"actuator{i + 1}.{key}")] for i in range(model.n_actuators)])
               for key in ("rotor_inertia", "coulomb", "viscous")}
        section = data["actuators"]
        if act.has_rotor:
            section["rotor_inertia"] = float(np.mean(per["rotor_inertia"]) / act.gain ** 2)
        section["friction"]["coulomb"] = float(np.mean(per["coulomb"]))
        section["friction"]["viscous"] = float(np.mean(per["viscous"]))
        # the regressor has no Stribeck peak (:mod:`~srspm_ctrl.dynamics.regressor`): nor has the identified model
        section["friction"]["static"] = None
        section["friction"]["stribeck_velocity"] = None
    return ModelSpec.from_dict(data)


def _effort_error(y, tau, parameters, m):
    """Predicted against measured efforts: (rms error % of the effort's rms, per actuator, measured, predicted)."""
    predicted = (y @ parameters).reshape(-1, m)
    measured = tau.reshape(-1, m)
    error = measured - predicted
    overall = 100.0 * np.sqrt(np.mean(error ** 2)) / np.sqrt(np.mean(measured ** 2))
    per = 100.0 * np.sqrt(np.mean(error ** 2, axis=0)) / np.sqrt(np.mean(measured ** 2, axis=0))
    return float(overall), per, measured, predicted


def _load(log, model, topic, joints):
    if isinstance(log, Log):
        return log
    return read_log(log, model.n_actuators, topic=topic, joints=joints)


@dataclass(frozen=True)
class IdentificationSettings(Settings):
    """Settings of an identification (:func:`identify`; ``srspm-ctrl identify`` flags of the same names)."""

    cutoff: float = setting(None, "positive", "filter cutoff [Hz] (default chosen from the log's band)",
                            maximum=1e6, unit="Hz")
    topic: str = setting(DEFAULT_TOPIC, "string", "a ROS 2 bag's topic of sensor_msgs/msg/JointState")
    joints: tuple = setting(None, "list", "a bag's joint names in actuator order (default the first message's)")

    def check(self, file=None, prefix=""):
        from ..errors import SpecError

        if self.joints is not None:
            names = list(self.joints)
            if not all(isinstance(n, str) and n.strip() for n in names):
                raise SpecError(f"expected joint names, got {names}", file=file, key=self.key_of("joints", prefix))
            if len(set(names)) != len(names):
                twice = sorted({n for n in names if names.count(n) > 1})
                raise SpecError(f"joint {twice[0]!r} named more than once", file=file,
                                key=self.key_of("joints", prefix))


def identify(log, model, out_dir=None, validate=None, settings=None, *, plots=True, progress=None, **options):
    """Identify a model's base parameters from a log and write a physically consistent model file.

    >>> result = sc.identify("out/excitation", "srspm_electric", out_dir="out/identified",
    ...                      validate="out/lissajous")                                # doctest: +SKIP
    >>> result.report["validation"]["torque_rms_error_pct"]                          # doctest: +SKIP

    Parameters
    ----------
    log : str, Path or Log
        A run folder, a CSV or Parquet file or a ROS 2 bag (:mod:`~srspm_ctrl.identification.logs`).
    model : Model or str
        The nominal model (its structure: bodies, actuators; its numbers seed what the log cannot see).
    out_dir : str or Path, optional
        Where ``identified.yaml``, ``identification.json`` and the figures go (written whole or not at all).
    validate : str, Path or Log, optional
        A held-out log: the identified model's effort prediction error on it is reported.
    settings : IdentificationSettings, optional
        ``**options`` override single fields: ``cutoff`` (filter cutoff [Hz], default from the log's
        band), ``topic`` and ``joints`` (of a bag, :func:`~srspm_ctrl.identification.logs.read_log`).
    plots : bool
    progress : callable, optional
        ``progress(line)`` per step.

    Returns
    -------
    Identification

    Raises
    ------
    LogError
        A log that cannot be used (the file, the column and the row named), or that does not excite the
        base parameters.
    """
    from ..dynamics.model import Model, load_model

    from ..core.output import plan_run_folders

    cfg = IdentificationSettings.from_options(settings, **options)
    cutoff, topic, joints = cfg.cutoff, cfg.topic, cfg.joints
    say = progress or (lambda line: None)
    if out_dir is not None:
        plan_run_folders(out_dir, ["identification"])  # a folder that cannot take the output, refused first
    model = model if isinstance(model, Model) else load_model(model)
    timings = {}
    began = time.perf_counter()
    log = _load(log, model, topic, joints)
    held_out = None if validate is None else _load(validate, model, topic, joints)
    timings["read_s"] = time.perf_counter() - began

    regressor = model.regressor_function
    base = regressor.base
    mark = time.perf_counter()
    prepared, (y, tau), scores = choose_cutoff(log, model, base, cutoff)
    timings["filter_and_regressor_s"] = time.perf_counter() - mark
    say(f"{log.source}: {len(log.t)} samples at {log.rate:.4g} Hz; band {prepared.band_hz:.3g} Hz, cutoff "
        f"{prepared.cutoff_hz:.3g} Hz, {len(prepared.t)} samples kept")
    m = model.n_actuators
    used, actuator = _fit_rows(model, prepared)
    n_rows = int(np.sum(used))
    if n_rows < 2 * base.rank:
        raise LogError(f"{len(prepared.t)} samples after filtering ({n_rows} equations) for {base.rank} base "
                       "parameters: the log is too short", file=log.source, column="t")
    y_fit, tau_fit = y[used], tau[used]
    y_base = y_fit[:, base.independent]
    condition = _unseen(model, base, y_base, log.source)

    mark = time.perf_counter()
    beta_ols, beta_wls, std, sigma, weights = _least_squares(y_base, tau_fit, actuator[used], m)
    timings["least_squares_s"] = time.perf_counter() - mark
    nominal = regressor.values()
    mark = time.perf_counter()
    parameters, lmi_s, solver = _consistent(model, y_fit, tau_fit, weights, nominal)
    timings["consistent_s"] = time.perf_counter() - mark
    beta_consistent = base.combination @ parameters
    spec = _identified_spec(model, parameters)
    Model(spec)  # the identified model loads and passes the model checks (a SpecError would name the key)
    timings["total_s"] = time.perf_counter() - began
    say(f"identified {base.rank} base parameters (condition number {condition:.4g}) in {timings['total_s']:.2f} s")

    fit_pct, fit_per, measured, predicted = _effort_error(y, tau, parameters, m)
    residual = measured - predicted
    descriptions = base.describe(6)
    relative = _relative(std, beta_wls)
    report = {
        "model": model.spec.name, "log": log.source, "log_kind": log.kind, "samples": int(len(log.t)),
        "rate_hz": prepared.rate_hz, "band_hz": prepared.band_hz, "cutoff_hz": prepared.cutoff_hz,
        "cutoff_scores_pct": None if scores is None else {f"{k:.4g}": v for k, v in scores.items()},
        "filter": f"Butterworth order {_ORDER}, zero phase (filtfilt), on positions and efforts",
        "decimation": prepared.decimation, "samples_used": int(len(prepared.t)), "equations": n_rows,
        "slow_speed": slow_speed(model), "rows_left_out_slow": int(np.sum(~used)),
        "parameters": len(base.names), "rank": base.rank, "condition_number": condition,
        "base_parameters": [{"combination": descriptions[j], "value": float(beta_consistent[j]),
                             "ols": float(beta_ols[j]), "wls": float(beta_wls[j]), "std": float(std[j]),
                             "relative_std": float(relative[j]), "nominal": float(base.combination[j] @ nominal)}
                            for j in range(base.rank)],
        "relative_std": [float(v) for v in relative],
        "residual_rms": [float(v) for v in np.sqrt(np.mean(residual ** 2, axis=0))],
        "residual_rms_pct": [float(v) for v in fit_per], "fit_rms_error_pct": fit_pct,
        "noise_std_per_actuator": [float(v) for v in sigma],
        "physically_consistent": True, "consistent_solver": solver, "consistent_solve_s": lmi_s,
        "actuators": _actuator_report(model, parameters), "timings": timings,
    }
    validation = None
    if held_out is not None:
        held = prepare(held_out, model, prepared.cutoff_hz)
        pct, per, v_measured, v_predicted = _effort_error(*_regressor_rows(model, held), parameters, m)
        report["validation"] = {"log": held_out.source, "torque_rms_error_pct": pct,
                                "per_actuator_pct": [float(v) for v in per], "samples_used": int(len(held.t))}
        validation = (held.t, v_measured, v_predicted)
        say(f"held-out effort error {pct:.3g} % RMS on {held_out.source}")
    result = Identification(model, base, {"ols": beta_ols, "wls": beta_wls, "consistent": beta_consistent}, std,
                            parameters, report, spec)
    if out_dir is not None:
        _write(result, out_dir, plots, (prepared.t, measured, predicted), validation)
    return result


def _actuator_report(model, parameters):
    if not model.actuation.present:
        return None
    names = model.parameter_names()
    return {key: [float(parameters[names.index(f"actuator{i + 1}.{key}")]) for i in range(model.n_actuators)]
            for key in model.regressor_function.actuator_parameters}


def _write(result, out_dir, plots, fit, validation):
    import yaml

    from ..core.output import write_run
    from ..core.json_values import jsonable

    model = result.model

    def write(folder):
        (folder / "identified.yaml").write_text(
            "# Written by srspm-ctrl identify: the nominal model with the identified inertial and friction\n"
            "# parameters (bodies section: every body's mass, COM and inertia). identification.json says how.\n"
            + yaml.safe_dump(result.spec.to_dict(), sort_keys=False, width=110, default_flow_style=None))
        (folder / "identification.json").write_text(json.dumps(jsonable(result.report), indent=2) + "\n")
        files = [folder / "identified.yaml", folder / "identification.json"]
        if plots:
            files += _plots(model, folder, fit, validation)
        return files

    write_run(Path(out_dir), write)


def _plots(model, folder, fit, validation):
    from ..viz.plotting import plot_panels

    unit = model.mechanism.actuator_unit
    files = []
    figures = [("fit", fit, "identification_efforts.png")]
    if validation is not None:
        figures.append(("held-out log", validation, "validation_efforts.png"))
    for what, (t, measured, predicted), name in figures:
        panels = [(f"actuator {i + 1}", f"effort [{unit}]", {"measured": (t, measured[:, i]),
                                                            "predicted": (t, predicted[:, i])})
                  for i in range(model.n_actuators)]
        files += plot_panels(panels, folder, title=f"{model.spec.name}: measured and identified efforts ({what})",
                             filename=name)
        if what == "fit":
            rate = 1.0 / float(np.median(np.diff(t)))
            spectra = []
            for i in range(model.n_actuators):
                f, pxx = scipy.signal.welch(measured[:, i] - predicted[:, i], fs=rate, nperseg=min(256, len(t)))
                spectra.append((f"actuator {i + 1}", f"PSD [{unit}^2/Hz]", {"residual": (f, pxx)}))
            files += plot_panels(spectra, folder, title=f"{model.spec.name}: residual spectrum",
                                 filename="residual_spectrum.png", xlabel="frequency [Hz]", log=True)
    return files
