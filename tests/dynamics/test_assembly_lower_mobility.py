"""Every assembly mode of a lower-mobility model, against the intersections of its legs' circles or spheres.

Given the actuator values, each leg's elbow is fixed, so the effector of a five-bar lies where two circles
(radius the distal link, about the elbows) meet, and a Delta's plate where three spheres (radius the rod,
about the elbows moved in by the plate's radius) meet: two candidates each, in closed form (no Newton).
The modes the search finds are exactly the candidates whose inverse kinematics, on the model's working
modes, gives those actuator values.
"""

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc


def _elbows_and_ends(model, x):
    """Per leg its elbow and its end (the effector, or the plate's joint) at the task pose ``x``, (legs, 3) each."""
    xs, q = model.task_symbols
    lines = model.mechanism.leg_lines(q)
    points = np.asarray(ca.Function("lines", [xs], [ca.horzcat(*[p for line in lines for p in line])])(x)).T
    points = points.reshape(len(lines), 3, 3)
    return points[:, 1], points[:, 2]


def _circles(c1, c2, radius):
    """The two points (2, 3) where circles of ``radius`` about ``c1``, ``c2`` meet in the x-z plane."""
    d = np.linalg.norm(c2 - c1)
    mid = (c1 + c2) / 2
    h = np.sqrt(radius ** 2 - (d / 2) ** 2)
    normal = np.cross(c2 - c1, [0.0, 1.0, 0.0]) / d
    return np.array([mid + h * normal, mid - h * normal])


def _spheres(centres, radius):
    """The two points (2, 3) at distance ``radius`` from each of three centres (3, 3) (trilateration)."""
    p1, p2, p3 = centres
    ex = (p2 - p1) / np.linalg.norm(p2 - p1)
    i = ex @ (p3 - p1)
    ey = (p3 - p1 - i * ex) / np.linalg.norm(p3 - p1 - i * ex)
    ez = np.cross(ex, ey)
    d, j = np.linalg.norm(p2 - p1), ey @ (p3 - p1)
    x = d / 2
    y = (i ** 2 + j ** 2 - 2 * i * x) / (2 * j)
    z = np.sqrt(radius ** 2 - x ** 2 - y ** 2)
    return np.array([p1 + x * ex + y * ey + s * z * ez for s in (1.0, -1.0)])


def _solving(model, candidates, theta):
    """The candidates (task poses) whose inverse kinematics, within reach, gives ``theta``."""
    out = []
    for x in candidates:
        q = np.asarray(model.task_functions["inverse_kinematics"](x), float).ravel()
        if np.all(np.isfinite(q)) and np.max(np.abs(q[model.mechanism.actuators] - theta)) < 1e-9:
            out.append(x)
    return np.array(out).reshape(len(out), model.n_task)


@pytest.mark.parametrize("family", ["five_bar", "delta"])
def test_every_mode_is_a_meeting_point_of_the_legs_that_the_working_modes_keep(family):
    model = sc.load_model(family)
    rng = np.random.default_rng(4)
    counts = set()
    for _ in range(6):
        x = model.mechanism.home + rng.uniform(-0.9, 0.9, model.n_task) * model.mechanism.workspace[1]
        theta = np.asarray(model.task_functions["actuator_coordinates"](x), float).ravel()
        elbows, ends = _elbows_and_ends(model, x)
        if family == "five_bar":
            radius = float(np.linalg.norm(ends[0] - elbows[0]))
            candidates = _circles(elbows[0], elbows[1], radius)[:, [0, 2]]
        else:
            offsets = ends - x  # each plate joint from the plate's centre (the plate is level)
            radius = float(np.linalg.norm(ends[0] - elbows[0]))
            candidates = _spheres(elbows - offsets, radius)
        expected = _solving(model, candidates, theta)
        modes = model.forward_kinematics_all(theta, limits=False)
        found = np.array([m.x for m in modes]).reshape(len(modes), model.n_task)
        assert modes.complete and len(found) == len(expected) >= 1
        for point in expected:  # each candidate found once, to the Newton tolerance
            assert np.min(np.max(np.abs(found - point), axis=1)) < 1e-9
        counts.add(len(found))
    assert counts == {1}  # measured: the working modes keep one of the two meeting points on both


def test_a_3rrr_at_a_pose_has_the_pose_among_its_modes_each_solving_the_actuators():
    model = sc.load_model("rrr3_planar")
    x = np.array([0.01, -0.015, 0.05])
    theta = np.asarray(model.task_functions["actuator_coordinates"](x), float).ravel()
    modes = model.forward_kinematics_all(theta)
    assert modes.complete and 1 <= len(modes) <= 6  # a 3-RRR's forward kinematics has at most six solutions
    assert min(np.max(np.abs(m.x - x)) for m in modes) < 1e-10
    for mode in modes:
        q = np.asarray(model.task_functions["inverse_kinematics"](mode.x), float).ravel()
        assert np.max(np.abs(q[model.mechanism.actuators] - theta)) < 1e-9
        assert mode.height == pytest.approx(0.0, abs=1e-12) and abs(mode.angle - 2 * np.arctan(abs(mode.x[2]))) < 1e-9
    distinct = np.array([m.x for m in modes])
    assert len({tuple(np.round(row, 6)) for row in distinct}) == len(modes)
