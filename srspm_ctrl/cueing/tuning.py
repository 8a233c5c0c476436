"""A fair comparison: the classical washout tuned for a manoeuvre within the workspace another algorithm used.

:func:`tune_classical` searches the classical washout's main settings on a grid (the force scale, the
translational high-pass's frequency, the tilt's low-pass frequency and the rotation scale; the damping,
break frequency and tilt limits at their defaults) and keeps the setting with the lowest total perceived
specific-force error (the angular-velocity error weighted by ``rate_weight`` [s^2/rad^2 per m^2/s^4],
added) whose motion stays within a workspace budget: its largest displacement and its largest angle no
larger than the budget's (typically what the algorithm it is compared with used), and every pose margin
of the exact model non-negative along it when a model is given.
"""

import itertools

import numpy as np

from .cue import cue
from .washout import ClassicalWashout

__all__ = ["tune_classical", "GRID"]

GRID = {
    "scale_force": (0.3, 0.5, 0.7, 1.0),
    "translation_frequency": (0.8, 1.2, 1.8, 2.5, 4.0),
    "tilt_frequency": (0.5, 1.0, 2.0),
    "scale_rotation": (0.3, 0.6, 1.0),
}
"""The settings searched and their values (every combination: 180 washouts)."""


def _score(result, rate_weight):
    e = result.metrics["perceived_error_rms"]
    return e["total_specific_force"] ** 2 + rate_weight * e["total_angular_velocity"] ** 2


def tune_classical(telemetry, *, displacement, angle, model=None, head=(0.0, 0.0, 0.0), rate=50.0,
                   rate_weight=10.0, grid=None):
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
    rate_weight : float
        Weight of the squared angular-velocity error beside the squared specific-force error.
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
    for values in itertools.product(*(grid[n] for n in names)):
        washout = ClassicalWashout(**dict(zip(names, values)))
        result = cue(telemetry, washout, head=head, rate=rate, model=model)
        motion = result.motion
        if np.abs(motion.position).max() > displacement or np.abs(motion.angles).max() > angle:
            continue
        if margins is not None and not _within(result, margins):
            continue
        fitting += 1
        score = _score(result, rate_weight)
        if score < best_score:
            best, best_score = result, score
    settings = None if best is None else {n: getattr(best.algorithm, n) for n in names}
    return best, {"tried": int(np.prod([len(grid[n]) for n in names])), "fitting": fitting, "settings": settings}


def _within(result, margins):
    from ..core.geometry import rpy_to_gibbs

    rows = result.rows
    poses = np.column_stack([rows[:, 1:4], np.array([rpy_to_gibbs(*np.radians(r)) for r in rows[:, 4:7]])])
    values = np.asarray(margins.map(len(poses))(poses.T))
    return bool(np.all(values >= 0))
