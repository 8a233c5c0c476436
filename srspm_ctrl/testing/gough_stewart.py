"""Independent oracle: every forward-kinematics solution of a 6-6 Gough-Stewart platform by homotopy continuation.

Used by the tests and the benchmarks against :meth:`~srspm_ctrl.dynamics.assembly.AssemblyModes.forward_kinematics_all`;
it shares no code with the toolkit (numpy only). The forward kinematics of a general 6-6 platform, with
unknowns the platform position ``p`` and its rotation matrix ``R`` (complex), is the polynomial system
``R' R - I = 0`` (6 equations) and ``|p + R a_i - b_i|^2 - l_i^2 = 0`` (i = 1..6), which has 40 isolated complex solutions with ``det R = 1`` for generic numbers (Raghavan 1993; Lazard
1993; Mourrain 1993). Dietmaier (1998) found a geometry whose 40 are all real; their real Newton
search (:func:`dietmaier_start`) therefore finds all of them, and the count of 40 proves it. Any other
platform's solutions are the ends of the 40 paths of the parameter homotopy ``P(s) = (1 - s) P_0 + s P_1``
from Dietmaier's numbers ``P_0`` to the target's ``P_1``, ``s = gamma t / (1 + (gamma - 1) t)``, ``t`` from
0 to 1, with a random complex ``gamma`` (the "gamma trick": the path then meets no singular parameter
with probability one). Paths that fail (they pass near a point where a solution runs off to infinity)
are tracked again with another ``gamma``; the target's solutions are complete once 40 distinct ends
are found. Paths: fourth-order Runge-Kutta predictor on ``dz/dt = -F_z^-1 F_t``, three Newton
corrector steps that must contract, step halving and growth.
"""

from functools import lru_cache

import numpy as np

__all__ = ["DIETMAIER", "dietmaier_start", "fk_solutions", "real_postures", "residual"]

DIETMAIER = {
    "base": np.array([[0, 0, 0], [1.107915, 0, 0], [0.549094, 0.756063, 0], [0.735077, -0.223935, 0.525991],
                      [0.514188, -0.526063, -0.368418], [0.590473, 0.094733, -0.205018]]),
    "platform": np.array([[0, 0, 0], [0.542805, 0, 0], [0.956919, -0.528915, 0], [0.665885, -0.353482, 1.402538],
                          [0.478359, 1.158742, 0.107672], [-0.137087, -0.235121, 0.353913]]),
    "lengths": np.array([1.0, 0.645275, 1.086284, 1.503439, 1.281933, 0.771071]),
}
"""Dietmaier's platform: base points, platform points [m] (leg i joins base i to platform i), leg lengths [m]."""

_PAIRS = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
SOLUTIONS = 40


def _system(z, base, top, squares):
    """``F`` (n, 12) and ``F_z`` (n, 12, 12) at ``z = [p, R row by row]`` (n, 12) with per-path numbers
    ``base``, ``top`` (n, 6, 3) and ``squares`` (n, 6) of the leg lengths."""
    n = z.shape[0]
    p, rot = z[:, :3], z[:, 3:].reshape(n, 3, 3)
    gram = np.swapaxes(rot, 1, 2) @ rot
    d = p[:, None, :] + np.einsum("nij,nkj->nki", rot, top) - base
    f = np.concatenate([np.stack([gram[:, i, j] - (i == j) for i, j in _PAIRS], -1), np.sum(d * d, -1) - squares], -1)
    jac = np.zeros((n, 12, 12), dtype=z.dtype)
    for row, (i, j) in enumerate(_PAIRS):
        for k in range(3):
            jac[:, row, 3 + 3 * k + i] += rot[:, k, j]
            jac[:, row, 3 + 3 * k + j] += rot[:, k, i]
    jac[:, 6:, :3] = 2 * d
    jac[:, 6:, 3:] = (2 * d[:, :, :, None] * top[:, :, None, :]).reshape(n, 6, 9)
    return f, jac, d


def residual(z, base, top, lengths):
    """Largest ``|F|`` of solutions ``z`` (n, 12) of the platform ``base``, ``top`` (6, 3), ``lengths`` (6,)."""
    n = len(z)
    f, _, _ = _system(np.asarray(z), np.broadcast_to(base, (n, 6, 3)), np.broadcast_to(top, (n, 6, 3)),
                      np.broadcast_to(np.asarray(lengths) ** 2, (n, 6)))
    return np.max(np.abs(f), axis=1)


def _uniform_rotations(count, rng):
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def _real_newton(z, base, top, squares, steps=60):
    """Damped Newton on the real system from starts ``z`` (n, 12); returns the last iterates."""
    n = len(z)
    args = (np.broadcast_to(base, (n, 6, 3)), np.broadcast_to(top, (n, 6, 3)), np.broadcast_to(squares, (n, 6)))
    for _ in range(steps):
        f, jac, _ = _system(z, *args)
        with np.errstate(all="ignore"):
            step = np.linalg.lstsq(jac[0], -f[0], rcond=None)[0][None] if n == 1 else None
            if step is None:
                try:
                    step = np.linalg.solve(jac, -f[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    step = np.array([np.linalg.lstsq(j, -g, rcond=None)[0] for j, g in zip(jac, f)])
            size = np.max(np.abs(step), axis=1)
            step *= np.minimum(1.0, 0.3 / np.where(np.isfinite(size), np.maximum(size, 1e-300), np.inf))[:, None]
        z = z + np.nan_to_num(step)
    return z


@lru_cache(maxsize=1)
def dietmaier_start(seed=0):
    """Dietmaier's 40 real postures (40, 12) ``[p, R row by row]``, found by real Newton from random starts.

    Raises
    ------
    RuntimeError
        Fewer than 40 after 20,000 starts (the count is what proves completeness).
    """
    rng = np.random.default_rng(seed)
    base, top, squares = DIETMAIER["base"], DIETMAIER["platform"], DIETMAIER["lengths"] ** 2
    found = []
    for _ in range(40):
        rot = _uniform_rotations(500, rng)
        z = np.hstack([rng.uniform(-1.5, 1.5, (500, 3)), rot.reshape(500, 9)])
        z = _real_newton(z, base, top, squares)
        res = residual(z, base, top, np.sqrt(squares))
        for row in z[res < 1e-11]:
            if np.linalg.det(row[3:].reshape(3, 3)) > 0 and not any(np.max(np.abs(row - f)) < 1e-6 for f in found):
                found.append(row)
        if len(found) == SOLUTIONS:
            return np.array(found)
    raise RuntimeError(f"found {len(found)} of Dietmaier's 40 postures")


def _track(z, start, target, gamma, h0=0.01, h_max=0.05, h_min=1e-12):
    """Track solutions ``z`` (n, 12) of ``start`` numbers to ``target`` numbers; returns ``(z, ok (n,))``."""
    delta = [b - a for a, b in zip(start, target)]
    n = len(z)
    z = z.astype(complex).copy()
    t, h = np.zeros(n), np.full(n, h0)
    active, failed = np.ones(n, bool), np.zeros(n, bool)

    def numbers(tt):
        s = gamma * tt / (1 + (gamma - 1) * tt)
        ds = gamma / (1 + (gamma - 1) * tt) ** 2
        return [a + s.reshape((-1,) + (1,) * a.ndim) * d for a, d in zip(start, delta)], ds

    def velocity(zz, tt):
        (base, top, squares), ds = numbers(tt)
        _, jac, d = _system(zz, base, top, squares)
        rot = zz[:, 3:].reshape(-1, 3, 3)
        d_top = delta[1] * ds[:, None, None]
        d_base = delta[0] * ds[:, None, None]
        f_t = np.zeros_like(zz)
        f_t[:, 6:] = 2 * np.sum(d * (np.einsum("nij,nkj->nki", rot, d_top) - d_base), -1) - delta[2] * ds[:, None]
        return -np.linalg.solve(jac, f_t[..., None])[..., 0]

    while active.any():
        idx = np.flatnonzero(active)
        z0, t0 = z[idx], t[idx]
        hh = np.minimum(h[idx], 1 - t0)
        with np.errstate(all="ignore"):
            try:
                k1 = velocity(z0, t0)
                k2 = velocity(z0 + hh[:, None] / 2 * k1, t0 + hh / 2)
                k3 = velocity(z0 + hh[:, None] / 2 * k2, t0 + hh / 2)
                k4 = velocity(z0 + hh[:, None] * k3, t0 + hh)
                zp = z0 + hh[:, None] / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            except np.linalg.LinAlgError:
                zp = np.full_like(z0, np.nan)
            tp = t0 + hh
            (base, top, squares), _ = numbers(tp)
            ok = np.all(np.isfinite(zp), axis=1)
            zp[~ok] = 1.0
            scale = 1 + np.max(np.abs(zp), axis=1)
            previous = None
            for _ in range(3):
                f, jac, _ = _system(zp, base, top, squares)
                try:
                    dz = np.linalg.solve(jac, -f[..., None])[..., 0]
                except np.linalg.LinAlgError:
                    dz = np.array([np.linalg.lstsq(j, -g, rcond=None)[0] for j, g in zip(jac, f)])
                zp = zp + dz
                size = np.max(np.abs(dz), axis=1) / scale
                if previous is not None:
                    ok &= (size <= 0.25 * previous) | (size < 1e-11)
                previous = size
            ok &= np.isfinite(size) & (size < 1e-9)
        z[idx[ok]], t[idx[ok]] = zp[ok], tp[ok]
        h[idx[ok]] = np.minimum(h_max, h[idx[ok]] * 1.6)
        h[idx[~ok]] *= 0.5
        active &= t < 1 - 1e-15
        lost = active & ((h < h_min) | (np.max(np.abs(z), axis=1) > 1e8))
        failed |= lost
        active &= ~lost
    return z, ~failed


def fk_solutions(base, top, lengths, seed=0, tries=12):
    """Every complex forward-kinematics solution (k, 12) ``[p, R row by row]`` of a 6-6 platform.

    Parameters
    ----------
    base, top : (6, 3) array
        Base points (base frame) and platform points (platform frame) [m]; leg i joins point i to point i.
    lengths : (6,) array
        Leg lengths [m].
    seed : int
        Of the random ``gamma``.
    tries : int
        Homotopies at most (another ``gamma`` each) before giving up on 40 distinct ends.

    Returns
    -------
    (k, 12) complex ndarray
        Distinct solutions, each refined by three Newton steps; ``k = 40`` proves the set complete (fewer:
        the platform is not generic, or paths were lost).
    """
    rng = np.random.default_rng(seed)
    start_z = dietmaier_start()
    start = [DIETMAIER["base"].astype(complex), DIETMAIER["platform"].astype(complex),
             (DIETMAIER["lengths"] ** 2).astype(complex)]
    target = [np.asarray(base, complex), np.asarray(top, complex), np.asarray(lengths, float).astype(complex) ** 2]
    found = []
    todo = np.arange(SOLUTIONS)
    for _ in range(tries):
        gamma = np.exp(2j * np.pi * rng.uniform())
        z, ok = _track(start_z[todo], start, target, gamma)
        z = z[ok]
        n = len(z)
        for _ in range(3):
            f, jac, _ = _system(z, np.broadcast_to(target[0], (n, 6, 3)), np.broadcast_to(target[1], (n, 6, 3)),
                                np.broadcast_to(target[2], (n, 6)))
            z = z + np.linalg.solve(jac, -f[..., None])[..., 0]
        for row in z:  # one solution when every coordinate agrees to 1e-6 of its size
            if not any(np.max(np.abs(row - f) / (1 + np.abs(f))) < 1e-6 for f in found):
                found.append(row)
        if len(found) >= SOLUTIONS:
            break
        todo = np.flatnonzero(~ok) if (~ok).any() else np.arange(SOLUTIONS)
    return np.array(found)


def real_postures(base, top, lengths, seed=0, imaginary=1e-8):
    """The real postures of a 6-6 platform: ``(positions (k, 3) [m], rotations (k, 3, 3), complex count)``.

    A solution is real when every imaginary part is below ``imaginary``; ``complex count`` of 40 proves
    that the real ones listed are all there are.
    """
    z = fk_solutions(base, top, lengths, seed=seed)
    real = np.array([row.real for row in z if np.max(np.abs(row.imag)) < imaginary]).reshape(-1, 12)
    return real[:, :3], real[:, 3:].reshape(-1, 3, 3), len(z)
