"""The friction a log shows: whether the actuators have a Stribeck peak, and its velocity.

The regressor's ``stribeck`` columns (:mod:`~srspm_ctrl.dynamics.regressor`) are linear in the peak's excess
``F_s - F_c`` once its velocity ``v_s`` is fixed: the fit is separable. :func:`choose_stribeck` scores the model
without a peak and with one at each velocity of a geometric grid, by how well a fit on half of the log
predicts the efforts of the other half (the alternating blocks of
:func:`~srspm_ctrl.identification.filtering.choose_cutoff`); a peak is kept only when it predicts better by
``STRIBECK_GAIN``. Its velocity is then refined between the grid's neighbours of the best (a bounded search
in ``log v_s``) on the same hold-out score, taken both ways round (the in-sample residual drifts to lower
velocities on a noisy log), and
:func:`velocity_column` gives the fit's sensitivity to it, so that the base parameters' covariance counts
the velocity's own uncertainty (the Gauss-Newton linearisation of the separable fit). Velocities whose columns the fitted rows cannot see (a peak gone below the slowest row kept) are
not candidates.
"""

from dataclasses import dataclass

import numpy as np

from .filtering import hold_out_blocks, hold_out_score

__all__ = ["StribeckChoice", "choose_stribeck", "velocity_column", "with_stribeck", "STRIBECK_GAIN", "STRIBECK_GRID"]


STRIBECK_GAIN = 0.02
"""A Stribeck peak is kept when it lowers the hold-out error by this fraction of the error without one."""


STRIBECK_GRID = tuple(float(v) for v in np.geomspace(0.5, 64.0, 15))
"""The candidate Stribeck velocities, in multiples of the slowest speed a fitted row has (ratio 1.41)."""


@dataclass
class StribeckChoice:
    """What :func:`choose_stribeck` found.

    Attributes
    ----------
    velocity : float or None
        The Stribeck velocity [m/s or rad/s] kept, None when the log shows no peak (or cannot see one).
    velocity_std : float or None
        Its standard deviation [m/s or rad/s] (set by the estimate that uses it).
    scores : dict of float -> float
        Hold-out error [% RMS] per candidate velocity (``0.0``: the model without a peak).
    given : bool
        The velocity was the user's (no search).
    slowest_visible : float or None
        The slowest candidate velocity whose peak the fitted rows see [m/s or rad/s]: a peak well below it
        leaves no trace in the log (None when the velocity was given).
    """

    velocity: object
    scores: dict
    given: bool = False
    velocity_std: object = None
    slowest_visible: object = None

    @property
    def at_visible_edge(self):
        """The best candidate is the slowest the log can see: the machine's peak may be slower, beyond the log."""
        grid = sorted(k for k in self.scores if k > 0)
        return bool(self.velocity is not None and not self.given and grid and self.slowest_visible is not None
                    and min(grid, key=self.scores.get) == self.slowest_visible)

    def message(self):
        """What the log says of the peak, in words (None when it says nothing worth a line)."""
        if self.at_visible_edge:
            return (f"the best Stribeck velocity is the slowest this log can see ({self.slowest_visible:.3g}): the "
                    "machine's peak may be slower, where no fitted row reaches, so the peak's base parameters are "
                    "marked undetermined (an excitation with slow passages, or stribeck_velocity, settles it)")
        return None

    def report(self):
        """The ``stribeck`` entry of ``identification.json``."""
        return {"velocity": self.velocity, "velocity_std": self.velocity_std, "given": self.given,
                "slowest_visible": self.slowest_visible, "at_visible_edge": self.at_visible_edge,
                "message": self.message(),
                "hold_out_scores_pct": {("none" if k == 0.0 else f"{k:.4g}"): v for k, v in self.scores.items()}}


def with_stribeck(regressor, y, thetadot, velocity):
    """``y`` (N m, n_p) with its ``stribeck`` columns at ``velocity`` (zero where it is None)."""
    y = y.copy()
    columns = regressor.column_indices("stribeck")
    y[:, columns] = 0.0 if velocity is None else regressor.stribeck_columns(thetadot, velocity)
    return y


def choose_stribeck(regressor, base, prepared, y, tau, used, actuator, slowest, velocity=None):
    """The Stribeck velocity a log shows (module docstring), or the user's.

    Parameters
    ----------
    regressor : Regressor
    base : BaseParameters
    prepared : Prepared
        The filtered log (its rates give the columns).
    y, tau : (N m, n_p), (N m,) ndarray
        The regressor and the efforts of every row.
    used : (N m,) bool ndarray
        The rows that enter the fit.
    actuator : (N m,) int ndarray
    slowest : float
        The slowest speed a fitted row has [m/s or rad/s] (the grid's unit).
    velocity : float, optional
        The user's Stribeck velocity: no search.

    Returns
    -------
    StribeckChoice
    """
    if velocity is not None:
        return StribeckChoice(float(velocity), {}, given=True)
    m = regressor.model.n_actuators
    columns = regressor.column_indices("stribeck")
    in_base = np.isin(base.independent, columns)
    others = base.independent[~in_base]
    fold = hold_out_blocks(prepared, m)
    fit, score = used & ~fold, used & fold
    if min(np.sum(fit), np.sum(score)) < 2 * base.rank:
        return StribeckChoice(None, {})
    scores = {0.0: hold_out_score(y[:, others], tau, fit, score, actuator, m)}
    visible = None
    speeds = np.abs(prepared.thetadot.reshape(-1))[used]
    top = float(np.quantile(speeds, 0.5)) if speeds.size else 0.0
    for multiple in STRIBECK_GRID:
        v_s = multiple * max(slowest, 1e-9)
        if v_s > top:  # a peak over half the rows' speeds is the Coulomb level and the viscous slope again
            break
        trial = with_stribeck(regressor, y, prepared.thetadot, v_s)[:, base.independent]
        peak = trial[:, in_base]
        # the columns the fitted rows see: each actuator's at least a thousandth of its Coulomb column's size
        seen = np.linalg.norm(peak[fit], axis=0) > 1e-3 * np.linalg.norm(y[fit][:, regressor.column_indices(
            "coulomb")], axis=0)
        if not np.all(seen):
            continue
        visible = v_s if visible is None else visible
        scores[v_s] = hold_out_score(trial, tau, fit, score, actuator, m)
    grid = sorted(k for k in scores if k > 0)
    if not grid:
        return StribeckChoice(None, scores, slowest_visible=visible)
    best = min(grid, key=scores.get)
    if scores[best] > (1.0 - STRIBECK_GAIN) * scores[0.0]:
        return StribeckChoice(None, scores, slowest_visible=visible)
    k = grid.index(best)
    low, high = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    return StribeckChoice(_refined(regressor, base, prepared, y, tau, fit, score, actuator, best, low, high),
                          scores, slowest_visible=visible)


def _refined(regressor, base, prepared, y, tau, fit, score, actuator, best, low, high):
    """The velocity in ``[low, high]`` whose fit on the blocks ``fit`` best predicts the blocks ``score`` and the
    other way round (the mean of the two hold-out scores).

    Held out, not in-sample: on a noisy log the in-sample residual drifts towards lower velocities (a
    machine with a 20 mm/s peak and 1 um of noise: 14.1 mm/s in-sample, the hold-out grid's best 20 mm/s).
    """
    import scipy.optimize

    m = regressor.model.n_actuators

    def both_ways(log_v):
        trial = with_stribeck(regressor, y, prepared.thetadot, float(np.exp(log_v)))[:, base.independent]
        return (hold_out_score(trial, tau, fit, score, actuator, m)
                + hold_out_score(trial, tau, score, fit, actuator, m))

    if high <= low:
        return float(best)
    found = scipy.optimize.minimize_scalar(both_ways, bounds=(np.log(low), np.log(high)), method="bounded",
                                           options={"xatol": 1e-3})
    return float(np.exp(found.x)) if found.fun <= both_ways(np.log(best)) else float(best)


def velocity_column(regressor, thetadot, velocity, peaks):
    """The efforts' sensitivity to the Stribeck velocity, ``d(Y p)/d v_s`` (N m,), at peaks ``F_s - F_c`` (m,).

    ``d/dv_s [exp(-(v/v_s)^2)] = 2 v^2 / v_s^3 exp(-(v/v_s)^2)``, times ``tanh(v / v_e)`` and each actuator's peak.
    """
    v = np.asarray(thetadot, dtype=float)
    act = regressor.model.actuation
    column = 2 * v ** 2 / velocity ** 3 * np.exp(-(v / velocity) ** 2) * np.tanh(v / act.smoothing_velocity)
    return (column * np.asarray(peaks, dtype=float)[None, :]).reshape(-1)
