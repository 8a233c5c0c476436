"""Does the model class explain the log? A lack-of-fit test on the residuals' dependence on velocity.

A friction law the model class does not hold (a drag growing with the square of the speed, a Stribeck peak of
another shape, a position-dependent seal) leaves in the residuals a function of the actuator's velocity that
white noise and inertial misfit do not: the rows of each actuator are put in ``VELOCITY_BINS`` bins of equal
count by velocity, and the share of the residual's variance that the bins' means explain (the correlation
ratio ``eta^2``) is compared with what independent residuals give by chance, ``(bins - 1) / n``. An
actuator is flagged when the share is over ``LACK_OF_FIT_SHARE`` and over ``LACK_OF_FIT_CHANCE`` times
chance. Measured on the untuned machines of the tests (the model class right, 1 um of noise): the largest
share 3.1 % (chance 2 %); with a quadratic drag of ``500 v|v|`` N s^2/m^2 added to the heavy-cabin machine's
efforts (45 N at 0.3 m/s, mostly absorbed by the viscous and Coulomb terms), 16 % on the actuator that moves
fastest, flagged, under 2 % on the others. A subtler law than that passes unflagged: the test is a screen,
not a proof that the model class is right.
"""

import numpy as np

__all__ = ["lack_of_fit", "VELOCITY_BINS", "LACK_OF_FIT_SHARE", "LACK_OF_FIT_CHANCE"]


VELOCITY_BINS = 16
"""Bins of equal count per actuator for :func:`lack_of_fit`."""

LACK_OF_FIT_SHARE = 0.1
"""The share of an actuator's residual variance following its velocity above which the fit is flagged."""

LACK_OF_FIT_CHANCE = 3.0
"""... and above this many times what independent residuals would give by chance."""


def lack_of_fit(thetadot, residual, actuator, unit="N"):
    """The velocity structure of the fit's residuals, per actuator, with a verdict in words.

    Parameters
    ----------
    thetadot : (rows,) ndarray
        The velocity of each fitted row's actuator [m/s or rad/s].
    residual : (rows,) ndarray
        Measured less predicted effort of each row [N or N m].
    actuator : (rows,) int ndarray
    unit : str
        The efforts' unit, for the words.

    Returns
    -------
    dict
        ``flag`` (bool), ``message`` (str), ``velocity_share`` (m,) the share of each actuator's residual
        variance its velocity bins explain, ``chance`` (m,) what chance gives, ``curves`` per actuator the
        bins' ``velocity`` and ``residual`` means (the report's residual-velocity figure).
    """
    m = int(actuator.max()) + 1 if actuator.size else 0
    shares, chances, curves, flagged = [], [], [], []
    for i in range(m):
        v, e = thetadot[actuator == i], residual[actuator == i]
        if len(v) < 4 * VELOCITY_BINS:
            shares.append(0.0), chances.append(1.0), curves.append({"velocity": [], "residual": []})
            continue
        order = np.argsort(v)
        bins = np.array_split(order, VELOCITY_BINS)
        means = np.array([e[b].mean() for b in bins])
        counts = np.array([len(b) for b in bins])
        total = float(np.sum((e - e.mean()) ** 2))
        share = float(np.sum(counts * (means - e.mean()) ** 2) / total) if total > 0 else 0.0
        chance = (VELOCITY_BINS - 1) / len(v)
        shares.append(share), chances.append(chance)
        curves.append({"velocity": [float(v[b].mean()) for b in bins], "residual": [float(x) for x in means]})
        if share > LACK_OF_FIT_SHARE and share > LACK_OF_FIT_CHANCE * chance:
            size = float(np.max(np.abs(means)))
            flagged.append(f"actuator {i + 1} ({100 * share:.0f} % of its residual follows its velocity, up to "
                           f"{size:.3g} {unit})")
    if flagged:
        message = ("the residuals show a friction the model class does not hold: " + "; ".join(flagged)
                   + " (residual_velocity.png shows the law left over)")
    else:
        message = (f"no structure in velocity: at most {100 * max(shares, default=0.0):.1f} % of an actuator's "
                   "residual follows its velocity")
    return {"flag": bool(flagged), "message": message, "velocity_share": shares, "chance": chances,
            "curves": curves}
