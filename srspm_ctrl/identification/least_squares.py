"""Least squares on a filtered log: the rows that fit, ordinary and weighted fits, what a log cannot see.

The regressor of the actuator-space state stacked over the samples (:meth:`~srspm_ctrl.dynamics.model.Model.regressor`)
is reduced to the base parameters; rows of an actuator moving slower than :func:`slow_speed`, or near a reversal
of its rate, are left out. Ordinary, then weighted least squares (each actuator's rows by the inverse of its OLS
residual standard deviation); the standard deviations from the weighted fit's covariance. A log that excites
fewer base parameters than there are is refused, naming those it cannot see.
"""

import numpy as np
import scipy.linalg

from ..errors import LogError

__all__ = ["slow_speed", "RANK_TOLERANCE", "REVERSAL_PERIODS"]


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


def _effort_error(y, tau, parameters, m):
    """Predicted against measured efforts: (rms error % of the effort's rms, per actuator, measured, predicted)."""
    predicted = (y @ parameters).reshape(-1, m)
    measured = tau.reshape(-1, m)
    error = measured - predicted
    overall = 100.0 * np.sqrt(np.mean(error ** 2)) / np.sqrt(np.mean(measured ** 2))
    per = 100.0 * np.sqrt(np.mean(error ** 2, axis=0)) / np.sqrt(np.mean(measured ** 2, axis=0))
    return float(overall), per, measured, predicted
