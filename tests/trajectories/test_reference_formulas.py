"""The shipped scenarios' references against the report's definitions, written out here.

Positions, rates and accelerations at many instants, from the formulas of the report (circle,
Lissajous curve of its Table A.2, rectangle at constant speed) and their derivatives by hand.
"""

import numpy as np
import pytest

from srspm_ctrl.scenarios.base import load_scenario

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)

T = np.linspace(0.0, 3.0, 301)


def sample(traj, times):
    rows = [traj(t) for t in times]
    return [np.array([np.asarray(r[i], float).ravel() for r in rows]) for i in range(3)]


def test_the_circle_is_the_reports():
    """Radius 0.4 m about (0, 0, 1.0), one turn in 1.57 s, orientation held at zero."""
    traj = load_scenario("circle").parts["trajectory"]
    x, v, a = sample(traj, T)
    w = 2 * np.pi / 1.57
    assert np.allclose(x[:, 0], 0.4 * np.cos(w * T), atol=1e-12)
    assert np.allclose(x[:, 1], 0.4 * np.sin(w * T), atol=1e-12)
    assert np.allclose(x[:, 2], 1.0, atol=1e-12) and np.allclose(x[:, 3:], 0.0)
    assert np.allclose(v[:, :2], 0.4 * w * np.column_stack([-np.sin(w * T), np.cos(w * T)]), atol=1e-11)
    assert np.allclose(a[:, :2], -w**2 * x[:, :2], atol=1e-10)
    assert np.allclose(v[:, 2:], 0.0) and np.allclose(a[:, 2:], 0.0)


def test_the_lissajous_curve_is_table_a2():
    """x = 0.4 sin(2t - pi/2), y = 0.2 sin(8t), z = 1 + 0.133 sin(4t - pi/2), orientation zero."""
    traj = load_scenario("lissajous").parts["trajectory"]
    x, v, a = sample(traj, T)
    amp, freq, phase = np.array([0.4, 0.2, 0.133]), np.array([2.0, 8.0, 4.0]), np.array([np.pi / 2, 0.0, np.pi / 2])
    arg = freq * T[:, None] - phase
    assert np.allclose(x[:, :3], np.array([0.0, 0.0, 1.0]) + amp * np.sin(arg), atol=1e-12)
    assert np.allclose(v[:, :3], amp * freq * np.cos(arg), atol=1e-11)
    assert np.allclose(a[:, :3], -amp * freq**2 * np.sin(arg), atol=1e-10)
    assert np.allclose(x[:, 3:], 0.0) and np.allclose(v[:, 3:], 0.0) and np.allclose(a[:, 3:], 0.0)


def _rectangle(t, period, a=1.0, b=0.5):
    """Corner (-0.5, -0.25) at t = 0, along +x first, counter-clockwise, constant speed 2 (a + b) / period."""
    speed = 2 * (a + b) / period
    s = (t * speed) % (2 * (a + b))
    corners = np.array([[-a / 2, -b / 2], [a / 2, -b / 2], [a / 2, b / 2], [-a / 2, b / 2], [-a / 2, -b / 2]])
    edges = np.cumsum([0.0, a, b, a, b])
    k = np.searchsorted(edges, s, side="right") - 1
    direction = (corners[k + 1] - corners[k]) / np.linalg.norm(corners[k + 1] - corners[k], axis=1)[:, None]
    return corners[k] + (s - edges[k])[:, None] * direction, speed * direction


@pytest.mark.parametrize("name, period", [("rectangle_4s", 4.0), ("rectangle_2s", 2.0)])
def test_the_rectangle_is_the_reports(name, period):
    traj = load_scenario(name).parts["trajectory"]
    times = T[np.abs((T * 3.0 / period) % 1.5 - np.round((T * 3.0 / period) % 1.5 / 0.5) * 0.5) > 1e-6]
    x, v, a = sample(traj, times)  # away from the corners, where the rate jumps
    pos, vel = _rectangle(times, period)
    assert np.allclose(x[:, :2], pos, atol=1e-12) and np.allclose(x[:, 2], 1.0)
    assert np.allclose(v[:, :2], vel, atol=1e-12)
    assert np.allclose(np.linalg.norm(v[:, :2], axis=1), 3.0 / period, atol=1e-12)
    assert np.allclose(a, 0.0) and np.allclose(x[:, 3:], 0.0)
