"""The measurement noise of a log's positions, and what it does to a least-squares fit (errors in variables).

Noise on the positions reaches the regressor through the filtered rates and accelerations, so the regressor
itself is noisy: least squares is then biased (the normal matrix ``Y'Y`` holds the noise's own ``E[D'D]``),
most in the directions the motion excites least, and more the higher the filter's cutoff. Measured on a
synthetic machine with 1 um of white noise on 1 kHz leg lengths, filtered at 20 Hz: a platform-mass
combination 9 % off with a standard deviation of 0.9 %, a yaw-inertia combination 52 % off.

:func:`position_noise` estimates the noise from the log's third differences (a smooth motion's are orders of
magnitude smaller at the rates logs are taken); :func:`regressor_noise` draws the same noise again, ``K`` times,
on the measured positions, prepares each copy as the log was and returns the mean ``E[D'W D]`` and
of the differences ``D`` of the regressor rows (the noise drawn again on top of the log's has the same
effect as the log's own, to first order): the bias-compensated least squares
(:func:`~srspm_ctrl.identification.least_squares.compensated`, ``(Y'WY - E[D'WD]) beta = Y'W tau``) removes the
bias to first order in the noise's variance.
"""

import numpy as np

from .filtering import prepare
from .least_squares import _regressor_rows

__all__ = ["position_noise", "regressor_noise", "NOISE_DRAWS"]


OUTLIER = 10.0
"""Third differences beyond this many robust spreads are jumps, not noise (:func:`position_noise`)."""

NOISE_DRAWS = 4
"""Copies of the noise drawn for :func:`regressor_noise` (the mean over them; seeded, so repeatable)."""


def position_noise(log):
    """The standard deviation of each actuator position's white measurement noise (m,) [m or rad].

    ``var(Delta^3 theta) / 20`` (the third difference of white noise has 20 times its variance), from the
    mean square of the third differences within ``OUTLIER`` times their median-based spread (so that a few
    jumps do not count as noise). The mean square, not the median: an encoder's quantisation makes many third
    differences exactly zero and a few large, and the median then misses it (1 um steps and 0.3 um of noise,
    0.42 um in all: 0.33 um from the median, 0.42 um from the mean square).
    """
    third = np.diff(np.asarray(log.theta, dtype=float), n=3, axis=0)
    if len(third) == 0:
        return np.zeros(log.theta.shape[1])
    robust = np.median(np.abs(third), axis=0) / 0.6745  # the spread of a white noise's third differences
    inside = np.abs(third) <= OUTLIER * np.maximum(robust, np.finfo(float).tiny)
    return np.sqrt(np.sum(np.where(inside, third ** 2, 0.0), axis=0) / np.maximum(inside.sum(axis=0), 1) / 20.0)


def regressor_noise(log, model, prepared, used, weights, columns, replace=None, draws=NOISE_DRAWS, seed=0):
    """``E[D'W D]`` (k, k) of the noise ``D`` the positions' noise puts into the rows of the fit.

    Parameters
    ----------
    log : Log
        The log as read (its positions are redrawn with :func:`position_noise`'s level added).
    model : Model
    prepared : Prepared
        The log as prepared for the fit (its cutoff is reused).
    used : (N m,) bool ndarray
        The rows of the fit.
    weights : (rows,) ndarray
        The fit's row weights (of the rows ``used``).
    columns : (k,) int ndarray
        The regressor's columns of the fit (its base parameters).
    replace : callable, optional
        ``replace(y, thetadot)`` -> y: applied to every copy's regressor as to the log's (a Stribeck velocity).
    draws, seed : int

    Returns
    -------
    (gram (k, k) ndarray, sigma (m,) ndarray)
        ``sigma`` the positions' noise (:func:`position_noise`); ``gram`` zeros when the log shows none.
    """
    from .logs import Log

    sigma = position_noise(log)
    k = len(columns)
    gram = np.zeros((k, k))
    if not np.any(sigma > 0):
        return gram, sigma
    y, _ = _regressor_rows(model, prepared)
    if replace is not None:
        y = replace(y, prepared.thetadot)
    base = y[used][:, columns] * weights[:, None]
    rng = np.random.default_rng(seed)
    for _ in range(draws):
        noisy = Log(log.t, log.theta + sigma * rng.standard_normal(log.theta.shape), effort=log.effort,
                    current=log.current, source=log.source, kind=log.kind, model=log.model)
        again = prepare(noisy, model, prepared.cutoff_hz, prepared.band_hz)
        y_k, _ = _regressor_rows(model, again)
        if replace is not None:
            y_k = replace(y_k, again.thetadot)
        d = y_k[used][:, columns] * weights[:, None] - base
        gram += d.T @ d / draws
    return gram, sigma
