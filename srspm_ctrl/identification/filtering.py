"""Filtering a log for identification: the drives' produced efforts, a zero-phase low-pass, its cutoff.

The positions and the efforts go through the same zero-phase Butterworth low-pass (SciPy's ``filtfilt``);
rates and accelerations are central differences of the filtered positions; the cutoff is chosen from the
log's band by how well a fit on half the log predicts the other half (:func:`choose_cutoff`); the filtered
log is decimated and its ends, where the filter has no past or no future, left out.
"""

from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..errors import InputError, LogError
from .least_squares import _fit_rows, _least_squares, _regressor_rows

__all__ = ["Prepared", "prepare", "produced_efforts", "choose_cutoff", "CUTOFF_MULTIPLES", "EDGE_S",
           "HOLD_OUT_BLOCK_S", "SAMPLES_PER_CUTOFF"]


EDGE_S = 1.0
"""Seconds left out at each end of a filtered log."""


CUTOFF_MULTIPLES = (10.0, 20.0, 40.0, 80.0)
"""Candidate filter cutoffs, in multiples of the log's band (:func:`choose_cutoff`)."""


HOLD_OUT_BLOCK_S = 0.5
"""Length of the alternating blocks the cutoff's hold-out score fits on and predicts [s]."""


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
    """The efforts the drives produced (N, m), as sample ``k``'s equation of motion sees them.

    Each logged command ``u[k]`` is held over its period ``[t_k, t_k+1)``. A model whose motors have a
    ``current_bandwidth`` ``f_c`` produces it through a first-order lag (time constant ``T = 1 / (2 pi f_c)``,
    ``d = e^(-dt / T)``): at the sample instants ``tau[k+1] = d tau[k] + (1 - d) u[k]`` from ``tau[0] = u[0]``,
    and over the period the mean ``u[k] + (tau[k] - u[k]) (1 - d) T / dt``; without a current loop the mean
    is the command. Sample ``k``'s accelerations are central differences over the periods either side of
    it, so its effort is the mean of those two periods' means. Pairing the instant ``tau[k]`` with them
    instead put the efforts 0.34 ms late against the motion (half a period less the lag), which a heavy
    platform's gravity turned into a velocity-proportional error: 3.4-4.2 N s/m on every leg of a
    235 kg cabin's closed-loop log at 1 kHz (0.8 % of its viscous friction), taken up by the viscous
    estimates and the platform's inertia; the true model's residual 0.197 % of the efforts' RMS, 0.090 %
    with the means.
    """
    commanded = log.efforts(model)
    bandwidth = model.actuation.current_bandwidth if model.actuation.present else None
    held = commanded
    if bandwidth is not None:
        dt = float(np.median(np.diff(log.t)))
        decay = np.exp(-2 * np.pi * bandwidth * dt)
        instant = scipy.signal.lfilter([0.0, 1.0 - decay], [1.0, -decay], commanded, axis=0,
                                       zi=commanded[:1])[0]
        held = commanded + (instant - commanded) * (1.0 - decay) / (2 * np.pi * bandwidth * dt)
    produced = held.copy()
    produced[1:] = 0.5 * (held[1:] + held[:-1])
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


def hold_out_blocks(prepared, m):
    """The rows (N m,) of every other ``HOLD_OUT_BLOCK_S`` of a prepared log (True: the second half)."""
    return np.repeat((np.floor(prepared.t / HOLD_OUT_BLOCK_S) % 2).astype(bool), m)


def hold_out_score(y, tau, fit, score, actuator, m):
    """The efforts of the rows ``score`` predicted by a weighted fit of the rows ``fit`` [% RMS of their RMS]."""
    beta = _least_squares(y[fit], tau[fit], actuator[fit], m, covariance=False).wls
    rest = tau[score]
    return float(100.0 * np.sqrt(np.mean((rest - y[score] @ beta) ** 2)) / np.sqrt(np.mean(rest ** 2)))


def choose_cutoff(log, model, base, cutoff=None, replace=None):
    """The filter's cutoff [Hz] and the log prepared with it, with the hold-out scores of the candidates.

    The candidates are ``CUTOFF_MULTIPLES`` times the log's band, within 2 Hz and a tenth of its rate.
    Each is scored by fitting the base parameters (weighted least squares) on every other block of
    ``HOLD_OUT_BLOCK_S`` and predicting the efforts of the blocks between (both halves span the
    whole motion, so both see every base parameter): the lowest RMS error wins. A low cutoff smears the friction's
    step where an actuator reverses (the filtered efforts no longer match the friction of the filtered
    rates); a high one lets the encoder's quantisation into the accelerations. ``cutoff`` given: that one.
    ``replace(y, thetadot)`` -> y, optional: applied to each candidate's regressor (a Stribeck velocity's
    columns, :func:`~srspm_ctrl.identification.friction.with_stribeck`).

    Returns
    -------
    (Prepared, rows, scores)
        ``rows`` the regressor and the efforts of the chosen preparation; ``scores`` cutoff -> error % (None
        when ``cutoff`` is given).
    """
    rate = _check_rate(log)
    band = _band(log.t, log.theta)
    def rows(prepared):
        y, tau = _regressor_rows(model, prepared)
        return (y if replace is None else replace(y, prepared.thetadot)), tau

    if cutoff is not None:
        prepared = prepare(log, model, cutoff, band)
        return prepared, rows(prepared), None
    candidates = sorted({float(np.clip(k * band, 2.0, 0.1 * rate)) for k in CUTOFF_MULTIPLES})
    best, scores = None, {}
    m = model.n_actuators
    for candidate in candidates:
        prepared = prepare(log, model, candidate, band)
        y, tau = rows(prepared)
        used, actuator = _fit_rows(model, prepared)
        fold = hold_out_blocks(prepared, m)
        fit, score = used & ~fold, fold  # fitted as the estimate is, scored on every row (reversals too)
        if min(np.sum(fit), np.sum(score)) < 2 * base.rank:
            continue
        scores[candidate] = hold_out_score(y[:, base.independent], tau, fit, score, actuator, m)
        if best is None or scores[candidate] < scores[best[0].cutoff_hz]:
            best = (prepared, (y, tau))
    if best is None:
        prepared = prepare(log, model, candidates[-1], band)
        return prepared, rows(prepared), scores
    return best[0], best[1], scores
