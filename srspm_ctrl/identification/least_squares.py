"""Least squares on a filtered log: the rows that fit, ordinary and weighted fits, what a log cannot see.

The regressor of the actuator-space state stacked over the samples (:meth:`~srspm_ctrl.dynamics.model.Model.regressor`)
is reduced to the base parameters; rows of an actuator moving slower than :func:`slow_speed`, or near a reversal
of its rate, are left out. Ordinary, then weighted least squares (each actuator's rows by the inverse of its OLS
residual standard deviation); the standard deviations from the weighted fit's covariance. A log that excites
fewer base parameters than there are is refused, naming those it cannot see.
"""

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import LogError

__all__ = ["Fit", "compensated", "slow_speed", "hac_covariance", "RANK_TOLERANCE", "REVERSAL_PERIODS", "HAC_CORRELATION"]


RANK_TOLERANCE = 1e-6
"""A base parameter is seen by a log when the column-scaled base regressor's singular values stay above this
fraction of the largest (its numerical rank is the base parameters' count)."""


REVERSAL_PERIODS = 1.5
"""Rows within this many periods of the cutoff of an actuator's reversal are left out of the fit."""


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


@dataclass
class Fit:
    """Ordinary and weighted least squares of a log's rows (``_least_squares``).

    Attributes
    ----------
    ols, wls : (r,) ndarray
        The estimates.
    std : (r,) ndarray or None
        Standard deviations of the weighted estimate (None when not asked for).
    sigma : (m,) ndarray
        Each actuator's residual spread after the ordinary fit [N or N m].
    weights : (rows,) ndarray
        The weighted fit's row weights, ``1 / sigma`` of the row's actuator.
    lags : int
        The covariance's bandwidth [samples] (0: independent residuals assumed).
    extra_std : float or None
        The standard deviation of the nonlinear parameter whose sensitivity column was given.
    """

    ols: np.ndarray
    wls: np.ndarray
    std: object
    sigma: np.ndarray
    weights: np.ndarray
    lags: int = 0
    extra_std: object = None


def _least_squares(y_base, tau, actuator, m, sample=None, covariance=True, sensitivity=None):
    """OLS, then WLS weighted per actuator (:class:`Fit`).

    ``actuator`` (rows,) is the actuator of each row, ``sample`` (rows,) the log sample it belongs to (rows in
    time order). The standard deviations are the weighted fit's, by :func:`hac_covariance` over the samples
    (``sample`` given) or from ``(W' W)^-1`` with independent residuals (``sample`` None); ``covariance``
    False: none, for a fit that is only scored. ``sensitivity`` (rows,): the efforts' derivative in a
    nonlinear parameter the fit was made at (a Stribeck velocity), whose uncertainty the covariance then
    counts (the Gauss-Newton linearisation: the column joins the regressor for the covariance alone).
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
    if not covariance:
        return Fit(beta_ols, beta_wls, None, sigma, weights)
    r = y_base.shape[1]
    if sample is None:
        r_factor = np.linalg.qr(weighted, mode="r")
        r_inv = scipy.linalg.solve_triangular(r_factor, np.eye(r))
        std = np.sqrt(np.sum(r_inv ** 2, axis=1))  # diag((W'W)^-1), the weighted residual having unit variance
        return Fit(beta_ols, beta_wls, std, sigma, weights)
    jacobian = weighted if sensitivity is None else np.hstack([weighted, (sensitivity * weights)[:, None]])
    cov, lags = hac_covariance(jacobian, tau * weights - weighted @ beta_wls, sample)
    std = np.sqrt(np.diag(cov))
    return Fit(beta_ols, beta_wls, std[:r], sigma, weights, lags, None if sensitivity is None else float(std[r]))


SWAMPED = 0.05
"""A direction of the normal matrix keeps its uncompensated value when the noise's share of it leaves less than
this fraction (:func:`compensated`): the motion excites it less than the noise does, and its base parameters are
marked weak."""


def compensated(weighted, target, gram, sample, lags, sensitivity=None):
    """Bias-compensated least squares: ``(X'X - E[D'D]) beta = X'y`` and its covariance.

    ``X`` the (weighted) regressor, ``y`` the (weighted) efforts, ``E[D'D]`` what the regressor's own noise
    adds to the normal matrix (:func:`~srspm_ctrl.identification.noise.regressor_noise`). The covariance is
    :func:`hac_covariance`'s sandwich with the compensated normal matrix as its bread.

    Parameters
    ----------
    weighted : (rows, r) ndarray
    target : (rows,) ndarray
    gram : (r, r) ndarray
    sample : (rows,) int ndarray
    lags : int
        The bandwidth (the uncompensated fit's).
    sensitivity : (rows,) ndarray, optional
        As for ``_least_squares`` (a nonlinear parameter's column, for the covariance alone).

    Returns
    -------
    (beta (r,), std (r,), extra_std float or None, weak (r,) bool)
        ``weak``: the base parameters that lean on a direction the noise swamps (the compensated normal
        matrix not positive there: the motion excites it less than the noise does).
    """
    r = weighted.shape[1]
    q, r_factor = np.linalg.qr(weighted, mode="reduced")
    inverse, swamped_basis = _compensated_inverse(r_factor, gram)
    beta = inverse @ (r_factor.T @ (q.T @ target))
    residual = target - weighted @ beta
    samples, index = np.unique(sample, return_inverse=True)
    jacobian = weighted if sensitivity is None else np.hstack([weighted, sensitivity[:, None]])
    scores = np.zeros((len(samples), jacobian.shape[1]))
    np.add.at(scores, index, jacobian * residual[:, None])
    if sensitivity is not None:  # the normal matrix bordered by the nonlinear parameter's column
        padded = np.zeros((r + 1, r + 1))
        padded[:r, :r] = gram
        inverse, _ = _compensated_inverse(np.linalg.qr(jacobian, mode="r"), padded)
    std = np.sqrt(np.maximum(np.diag(_sandwich(inverse, scores, lags)), 0.0))
    weak = (np.abs(swamped_basis[:r]).max(axis=1) > 0.1 if swamped_basis.shape[1] else np.zeros(r, dtype=bool))
    return beta, std[:r], None if sensitivity is None else float(std[r]), weak


def _compensated_inverse(r_factor, gram):
    """``(R'R - G)^-1`` from the QR factor ``R`` of the regressor, and the directions the noise swamps.

    ``R'R - G = R' (1 - H) R`` with ``H = R^-T G R^-1``, whose eigenvalues are the noise's share of the apparent
    information in each direction (0: none, 1: all): ``(1 - H)^-1`` with the directions whose share leaves
    less than ``SWAMPED`` left uncompensated (share 0). Triangular solves, never the normal matrix, so that
    the regressor's conditioning is not squared.

    Returns
    -------
    (inverse (k, k) ndarray, basis (k, s) ndarray)
        ``basis``: the swamped directions in the parameters, each of unit length.
    """
    k = r_factor.shape[0]
    r_inv = scipy.linalg.solve_triangular(r_factor, np.eye(k))
    h = r_inv.T @ gram @ r_inv
    share, u = np.linalg.eigh(0.5 * (h + h.T))
    swamped = share >= 1.0 - SWAMPED
    gain = np.where(swamped, 1.0, 1.0 / (1.0 - np.minimum(share, 1.0 - SWAMPED)))
    inverse = r_inv @ (u * gain) @ u.T @ r_inv.T
    basis = r_inv @ u[:, swamped]
    return inverse, basis / np.maximum(np.linalg.norm(basis, axis=0), 1e-300)


def _sandwich(bread, scores, lags):
    """``bread S_L bread'`` (:func:`_bartlett`), its diagonal raised where the lags would bring a variance below
    ``bread S_0 bread'``'s (adding a non-negative diagonal keeps it a covariance)."""
    cov = bread @ _bartlett(scores, lags) @ bread.T
    white = np.einsum("ij,jk,ik->i", bread, scores.T @ scores, bread)
    return cov + np.diag(np.maximum(white - np.diag(cov), 0.0))


def _bartlett(scores, lags):
    """``sum_l (1 - l / (L + 1)) (G_l + G_l')`` of per-sample scores (n, k): the Newey-West middle."""
    s = scores.T @ scores
    for lag in range(1, lags + 1):
        g = scores[:-lag].T @ scores[lag:]
        s += (1.0 - lag / (lags + 1.0)) * (g + g.T)
    return s


HAC_CORRELATION = 0.05
"""The bandwidth of :func:`hac_covariance` covers the lags at which the residuals' autocorrelation stays above
this (twice that span, so that the Bartlett kernel's taper does not cut the correlation short)."""


def hac_covariance(x, e, sample, lags=None):
    """The covariance of a least-squares estimate whose residuals are correlated in time (Newey-West).

    ``(X'X)^-1 S (X'X)^-1`` with ``S = sum_l k(l) (G_l + G_l')``, ``G_l = sum_k g_k g_(k+l)'`` over the log's
    samples ``k``, ``g_k = X_k' e_k`` the score of sample ``k``'s rows (every actuator at that instant, so that
    residuals shared between actuators count too), ``k(l) = 1 - l / (L + 1)`` (Bartlett: ``S`` stays positive
    semidefinite). A filtered log's residuals are correlated over the filter's memory and over whatever the
    model leaves unexplained; the covariance from independent residuals understates the spread then, by as
    much as the correlation is long. No variance is let below its value without the lags (White's,
    ``L = 0``): noise differentiated by the filter correlates the residuals negatively at short lags, which
    can shrink them. Measured on the shipped excitation run on a machine with 1 um of noise while its efforts
    were still paired 0.34 ms late with the motion (a bias, :func:`~srspm_ctrl.identification.filtering.produced_efforts`):
    the truth within 3 sigma for 79 % of the base parameters with ``L = 4`` alone, 95 % with the floor; with
    the efforts paired right, 100 % either way. The floor stays: a misfit the model does not know of is
    what it guards against.

    Parameters
    ----------
    x : (rows, r) ndarray
        The (weighted) regressor.
    e : (rows,) ndarray
        The (weighted) residuals.
    sample : (rows,) int ndarray
        Each row's sample, non-decreasing.
    lags : int, optional
        The bandwidth ``L`` [samples]; by default twice the span of lags over which the residuals'
        autocorrelation (pooled over the actuators) stays above ``HAC_CORRELATION``, at most a quarter of the
        samples.

    Returns
    -------
    (cov (r, r) ndarray, L int)
    """
    samples, index = np.unique(sample, return_inverse=True)
    n = len(samples)
    scores = np.zeros((n, x.shape[1]))
    np.add.at(scores, index, x * e[:, None])
    if lags is None:
        pooled = np.zeros(n)
        np.add.at(pooled, index, e)  # one series: a residual shared by the actuators adds up
        lags = _correlation_span(pooled, max(n // 4, 1))
    lags = int(min(max(lags, 0), max(n - 1, 0)))
    r = np.linalg.qr(x, mode="r")
    r_inv = scipy.linalg.solve_triangular(r, np.eye(r.shape[0]))
    return _sandwich(r_inv @ r_inv.T, scores, lags), lags  # the bread (X'X)^-1


def _correlation_span(series, limit):
    """Twice the number of lags over which ``series``' autocorrelation stays above ``HAC_CORRELATION``."""
    centred = series - series.mean()
    n = len(centred)
    spectrum = np.fft.rfft(centred, 2 * n)
    acf = np.fft.irfft(np.abs(spectrum) ** 2)[:n]
    if acf[0] <= 0:
        return 0
    acf = acf / acf[0]
    below = np.flatnonzero(acf < HAC_CORRELATION)
    span = int(below[0]) if below.size else n
    return int(min(2 * span, limit))


SLOW_SMOOTHING = 10.0
"""Rows of an actuator slower than this many friction smoothing velocities are left out (:func:`slow_speed`):
``tanh(10) = 1 - 4e-9``, the smoothed sign is the sign. Twenty hid a Stribeck peak of 10 mm/s behind a 20 mm/s
threshold (a machine with a 1 mm/s smoothing velocity: held-out effort error 2.2 % at twenty, 0.20 % at ten);
five let the filter's smearing of the reversals in (coverage of the reported uncertainty 81 % at five, 98-100 %
at ten, on the untuned machines of the tests)."""


def slow_speed(model):
    """The actuator speed [m/s or rad/s] below which a row is left out of the fit (0: none is).

    Where an actuator reverses its friction is neither the model's smoothed sign nor resolvable in a
    filtered log: below ``SLOW_SMOOTHING`` smoothing velocities. (Above them a Stribeck peak is in the model
    class: :mod:`~srspm_ctrl.identification.friction` finds its velocity.)
    """
    act = model.actuation
    if not act.present or not act.has_friction:
        return 0.0
    return float(SLOW_SMOOTHING * act.smoothing_velocity)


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


def _effort_error(y, tau, parameters, m):
    """Predicted against measured efforts: (rms error % of the effort's rms, per actuator, measured, predicted)."""
    predicted = (y @ parameters).reshape(-1, m)
    measured = tau.reshape(-1, m)
    error = measured - predicted
    overall = 100.0 * np.sqrt(np.mean(error ** 2)) / np.sqrt(np.mean(measured ** 2))
    per = 100.0 * np.sqrt(np.mean(error ** 2, axis=0)) / np.sqrt(np.mean(measured ** 2, axis=0))
    return float(overall), per, measured, predicted
