"""A fair comparison: the classical washout tuned for a manoeuvre within the workspace another algorithm used.

:func:`tune_classical` searches the classical washout's main settings on a grid (the force scale, the
translational high-pass's frequency, the tilt's low-pass frequency, the rotation scale and the tilt-rate
limit; the tilt limit the angle budget; the damping and break frequencies at their defaults) and keeps the setting with the lowest perceived-motion
error (``perceived_error_rms.in_thresholds``: both senses on every axis in units of their perception
thresholds, :mod:`~srspm_ctrl.cueing.metrics`) whose motion stays within a workspace budget: its largest
displacement and its largest angle no larger than the budget's (typically what the algorithm it is compared
with used), and every pose margin of the exact model non-negative along it when a model is given.
"""

import itertools

import numpy as np

from .cue import cue
from .washout import ClassicalWashout

__all__ = ["tune_classical", "GRID", "TILT_CEILING"]

GRID = {
    "scale_force": (0.3, 0.5, 0.7, 1.0),
    "translation_frequency": (0.8, 1.4, 2.5, 4.0),
    "tilt_frequency": (0.5, 1.0, 2.0),
    "scale_rotation": (0.3, 0.6, 1.0),
    "tilt_rate_limit": tuple(np.radians((3.0, 6.0, 12.0))),
}
"""The settings searched and their values (every combination: 432 washouts). The tilt-rate limit is searched
because the score trades the canals' error against the otoliths' as any algorithm compared may: a tilt faster
than the canals' threshold gives more of a sustained force for a rotation that is felt."""


TILT_CEILING = float(np.radians(60.0))
"""[rad] the largest tilt limit the tuning gives the classical washout, whatever the angle budget."""


def _score(result):
    return result.metrics["perceived_error_rms"]["in_thresholds"]


def tune_classical(telemetry, *, displacement, angle, model=None, head=(0.0, 0.0, 0.0), rate=50.0, grid=None):
    """The best classical washout for a telemetry within a workspace budget.

    Parameters
    ----------
    telemetry : Telemetry or str
    displacement : float
        Largest displacement allowed along any axis [m].
    angle : float
        Largest angle allowed about any axis [rad].
    model : Model, optional
        Also keep every pose margin of the exact model non-negative along the motion.
    head, rate
        As for :func:`~srspm_ctrl.cueing.cue.cue`.
    grid : dict, optional
        Settings and values to search (default :data:`GRID`).

    Returns
    -------
    (CueingResult, dict)
        The best run (None if no setting fits the budget) and ``{"tried", "fitting", "settings"}``.
    """
    grid = GRID if grid is None else grid
    names = list(grid)
    best, best_score, fitting = None, np.inf, 0
    margins = None
    if model is not None:
        import casadi as ca

        x = ca.SX.sym("x", 6)
        margins = ca.Function("tuning_margins", [x], [model.pose_margins_expression(x)])
    # the tilt may use the angle budget (the default limit is 15 deg; the budget is what the other algorithm used)
    tilt = {} if "tilt_limit" in names else {"tilt_limit": float(min(angle, TILT_CEILING))}
    for values in itertools.product(*(grid[n] for n in names)):
        washout = ClassicalWashout(**tilt, **dict(zip(names, values)))
        result = cue(telemetry, washout, head=head, rate=rate, model=model)
        motion = result.motion
        if np.abs(motion.position).max() > displacement or np.abs(motion.angles).max() > angle:
            continue
        if margins is not None and not _within(result, margins):
            continue
        fitting += 1
        score = _score(result)
        if score < best_score:
            best, best_score = result, score
    settings = None if best is None else {n: getattr(best.algorithm, n) for n in (*names, *tilt)}
    return best, {"tried": int(np.prod([len(grid[n]) for n in names])), "fitting": fitting, "settings": settings}


def _within(result, margins):
    from ..core.geometry import rpy_to_gibbs

    rows = result.rows
    poses = np.column_stack([rows[:, 1:4], np.array([rpy_to_gibbs(*np.radians(r)) for r in rows[:, 4:7]])])
    values = np.asarray(margins.map(len(poses))(poses.T))
    return bool(np.all(values >= 0))
