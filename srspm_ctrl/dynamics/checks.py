"""Consistency and conditioning measures (report section 4.2)."""

import numpy as np

from ..errors import SingularityError

__all__ = ["conditioning", "check_conditioning", "CONDITIONING_MEASURES", "energy_drift_pct"]

CONDITIONING_MEASURES = ("rcond", "det", "none")


def conditioning(matrix, measure="rcond"):
    """Conditioning measure of a square matrix, or of each of a stack; small means nearly singular.

    Parameters
    ----------
    matrix : (n, n) or (N, n, n) array
        Typically the dependent-coordinate constraint Jacobian ``J_d``; a stack is measured in
        one vectorised call.
    measure : {"rcond", "det"}
        ``rcond``: reciprocal 2-norm condition number ``sigma_min / sigma_max`` [-];
        ``det``: ``|det|`` (the report's measure, unit depends on the columns).

    Returns
    -------
    float, or (N,) ndarray for a stack
        A matrix with non-finite entries measures NaN.
    """
    matrix = np.asarray(matrix, dtype=float)
    if matrix.ndim == 2 and measure == "rcond" and np.isfinite(matrix).all():
        # one matrix, the per-solve check of a root tracker: no stack bookkeeping
        sv = np.linalg.svd(matrix, compute_uv=False)
        return float(sv[-1] / sv[0]) if sv[0] > 0 else 0.0
    stack = matrix.reshape((-1,) + matrix.shape[-2:])
    finite = np.all(np.isfinite(stack), axis=(1, 2))
    out = np.full(len(stack), np.nan)
    if measure == "rcond":
        sv = np.linalg.svd(stack[finite], compute_uv=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[finite] = np.where(sv[:, 0] > 0, sv[:, -1] / sv[:, 0], 0.0)
    elif measure == "det":
        out[finite] = np.abs(np.linalg.det(stack[finite]))
    else:
        raise ValueError(f"unknown conditioning measure {measure!r}; use one of {CONDITIONING_MEASURES}")
    return float(out[0]) if matrix.ndim == 2 else out


def check_conditioning(matrix, measure, threshold, *, time=None, pose=None, residual=None):
    """Conditioning measure of ``J_d``, raising :class:`~srspm_ctrl.errors.SingularityError` below ``threshold``.

    Parameters
    ----------
    matrix : (n, n) array
        Dependent-coordinate constraint Jacobian.
    measure : {"rcond", "det", "none"}
        ``none`` skips the check and returns nan.
    threshold : float
    time, pose, residual : optional
        Where it happened, for the message.

    Returns
    -------
    float
    """
    if measure == "none":
        return np.nan
    value = conditioning(matrix, measure)
    if value < threshold:
        raise SingularityError(
            f"gain-type singularity approached: {measure}(J_d) too small",
            time=time, pose=pose, residual=residual, measure=value, threshold=threshold,
        )
    return value


def energy_drift_pct(energy):
    """``100 (E(t) - E(0)) / E(0)`` for a series of energies [J] -> [%].

    A start at exactly zero energy (a planar linkage lying in the base plane, at rest) is measured against
    the largest ``|E(t)|`` instead, and a series that stays at zero has no drift.
    """
    energy = np.asarray(energy, dtype=float)
    scale = energy[0] if energy[0] != 0 else np.max(np.abs(energy))
    if scale == 0:
        return np.zeros_like(energy)
    return 100.0 * (energy - energy[0]) / scale
