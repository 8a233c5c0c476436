"""A finite Fourier series per task coordinate: the excitation trajectories of identification.

Coordinate ``i`` of the pose [m, Gibbs] at time ``t`` [s], with ``w = 2 pi f`` (``f`` the base
frequency [Hz]) and ``K`` harmonics::

    x_i(t) = start_i + sum_k  a_ik / (k w) sin(k w t)  -  b_ik / (k w) (cos(k w t) - 1)
    xdot_i(t) = sum_k  a_ik cos(k w t) + b_ik sin(k w t)

so ``x(0) = start`` for any coefficients; the coefficients ``a`` (``sine``) and ``b`` (``cosine``)
are velocity amplitudes [m/s, 1/s]. The motion repeats every ``1 / f`` seconds and is at rest at
``t = 0`` (and so at every period) exactly when ``sum_k a_ik = 0`` and ``sum_k k b_ik = 0``
(:func:`rest_residual`); ``srspm-ctrl excite`` designs coefficients that are.
"""

import casadi as ca
import numpy as np

from ..errors import SpecError, short
from ..spec.schema import Field
from .base import TrajectoryType, make_trajectory

__all__ = ["fourier", "fourier_basis", "rest_residual", "FOURIER"]


def fourier_basis(times, base_frequency, harmonics):
    """The series' basis at ``times``: ``x = start + B_x @ c`` and likewise for the rates.

    Parameters
    ----------
    times : (N,) array or SX
        [s].
    base_frequency : float
        [Hz].
    harmonics : int
        ``K``.

    Returns
    -------
    position, velocity, acceleration : (N, 2K) ndarray (or SX)
        Columns ``a_1 .. a_K`` then ``b_1 .. b_K`` of one coordinate: coordinate ``i`` of the pose is
        ``start_i + position @ [a_i, b_i]``.
    """
    w = 2 * np.pi * base_frequency
    k = np.arange(1, harmonics + 1, dtype=float)
    if isinstance(times, ca.SX):
        arg = times @ ca.DM(k * w).T
        sin, cos = ca.sin(arg), ca.cos(arg)
        return (ca.horzcat(sin / (k * w)[None, :], (1 - cos) / (k * w)[None, :]), ca.horzcat(cos, sin),
                ca.horzcat(-sin * (k * w)[None, :], cos * (k * w)[None, :]))
    arg = np.outer(np.asarray(times, dtype=float), k * w)
    sin, cos = np.sin(arg), np.cos(arg)
    return (np.hstack([sin / (k * w), (1 - cos) / (k * w)]), np.hstack([cos, sin]),
            np.hstack([-sin * (k * w), cos * (k * w)]))


def rest_residual(sine, cosine):
    """``(sum_k a_ik, sum_k k b_ik)`` per coordinate, (2, n) : zero when the motion starts and ends at rest."""
    sine, cosine = np.atleast_2d(sine), np.atleast_2d(cosine)
    k = np.arange(1, sine.shape[1] + 1)
    return np.vstack([sine.sum(axis=1), cosine @ k])


def fourier(start, base_frequency, sine, cosine, duration=None):
    """The Fourier-series trajectory (module docstring).

    Parameters
    ----------
    start : (n,) array
        Pose at ``t = 0`` [m, Gibbs]: six coordinates, or a lower-mobility task's ``n``.
    base_frequency : float
        [Hz].
    sine, cosine : (n, K) array
        Velocity amplitudes ``a`` and ``b`` [m/s, 1/s].
    duration : float, optional
        Natural length [s] (default one period, ``1 / base_frequency``).
    """
    sine, cosine = np.asarray(sine, dtype=float), np.asarray(cosine, dtype=float)
    t = ca.SX.sym("t")
    position, _, _ = fourier_basis(t, base_frequency, sine.shape[1])
    coefficients = ca.DM(np.hstack([sine, cosine]).T)  # (2K, n)
    pose = ca.DM(np.asarray(start, dtype=float)) + (position @ coefficients).T
    return make_trajectory("fourier", pose, t, 1.0 / base_frequency if duration is None else duration, extends=True)


class _Fourier(TrajectoryType):
    name = "fourier"
    schema = {
        "start": Field("vector", "pose at t = 0 [m, Gibbs]: six numbers, or a lower-mobility model's task "
                                 "coordinates", length=0, minimum=-1e3, maximum=1e3),
        "base_frequency": Field("positive", "base frequency f [Hz]; the motion repeats every 1 / f", unit="Hz",
                                minimum=1e-4, maximum=1e3),
        "sine": Field("list", "a: one list of K velocity amplitudes per coordinate of start [m/s, 1/s]"),
        "cosine": Field("list", "b: one list of K velocity amplitudes per coordinate of start [m/s, 1/s]"),
        "duration": Field("positive", "natural length [s] (default one period)", default=None, unit="s",
                          minimum=1e-3, maximum=1e6),
    }

    def build(self, params, *, file=None, prefix="trajectory", base=None):
        n = len(params["start"])
        if n > 6:
            raise SpecError(f"expected six numbers or a task's fewer, got {n}", file=file, key=f"{prefix}.start")
        arrays = {}
        for key in ("sine", "cosine"):
            value = params[key]
            rows = value if all(isinstance(r, list) for r in value) else None
            if rows is None or len(rows) != n or len({len(r) for r in rows}) != 1 or not rows[0]:
                raise SpecError(f"expected {n} lists of K numbers (one per coordinate of start), got {short(value)}",
                                file=file, key=f"{prefix}.{key}")
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for r in rows for v in r):
                raise SpecError(f"expected numbers, got {short(value)}", file=file, key=f"{prefix}.{key}")
            try:
                arrays[key] = np.array(rows, dtype=float)
            except (TypeError, ValueError):
                raise SpecError(f"expected numbers, got {short(value)}", file=file, key=f"{prefix}.{key}") from None
            if not np.all(np.isfinite(arrays[key])) or np.max(np.abs(arrays[key])) > 1e3:
                raise SpecError("expected finite amplitudes of at most 1e3", file=file, key=f"{prefix}.{key}")
        if arrays["sine"].shape != arrays["cosine"].shape:
            raise SpecError(f"sine has {arrays['sine'].shape[1]} harmonics, cosine {arrays['cosine'].shape[1]}",
                            file=file, key=f"{prefix}.cosine")
        return fourier(params["start"], params["base_frequency"], arrays["sine"], arrays["cosine"],
                       params["duration"])


FOURIER = _Fourier()
