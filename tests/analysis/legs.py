"""The SRSPM's legs by hand (docs/conventions.md): attachment points, rotations, segment distances."""

import numpy as np


def hexagon(radius, pair_angle, offset):
    """Semi-regular hexagon by hand: pairs centred at offset + 120 deg k, vertices at +- pair_angle / 2."""
    angles = [offset + 2 * np.pi * k / 3 + s * pair_angle / 2 for k in range(3) for s in (-1, 1)]
    return np.array([[radius * np.cos(a), radius * np.sin(a), 0.0] for a in angles])


def rotation(c):
    """R of a Gibbs vector by hand: I + 2 ([c]x + [c]x^2) / (1 + c'c)."""
    cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return np.eye(3) + 2 * (cx + cx @ cx) / (1 + c @ c)


def ups_legs(x):
    """Base joints b_i and platform joints (world) of the SRSPM by hand (leg i to platform vertex i - 1)."""
    base = hexagon(1.0, 0.2985, 0.0)
    top = np.roll(hexagon(0.5803, 0.6573, np.pi / 3), 1, axis=0)
    return base, x[0:3] + top @ rotation(x[3:6]).T


def point_segment(p, a, b):
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
    return np.linalg.norm(p - (a + t * (b - a)))


def segments(p0, p1, q0, q1):
    """Segment-segment distance by cases: the interior stationary point when it lies inside, else the four
    point-segment distances (one of the closest points is an end)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, b, e = d1 @ d1, d1 @ d2, d2 @ d2
    best = min(point_segment(p0, q0, q1), point_segment(p1, q0, q1), point_segment(q0, p0, p1),
               point_segment(q1, p0, p1))
    det = a * e - b * b
    if det > 1e-14:
        s, t = np.linalg.solve([[a, -b], [-b, e]], [-(d1 @ r), d2 @ r])
        if 0 <= s <= 1 and 0 <= t <= 1:
            best = min(best, np.linalg.norm(r + s * d1 - t * d2))
    return best


def angle(u, v):
    return np.arctan2(np.linalg.norm(np.cross(u, v)), np.dot(u, v))
