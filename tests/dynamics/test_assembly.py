"""Every branch of the forward kinematics (Model.forward_kinematics_all), against poses built from known modes."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import InputError

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)

MODELS = ("srspm", "rss6", "pus6")


def gibbs(rot):
    """The Gibbs vector of a rotation matrix, written out: vee(R - R') / (1 + trace R)."""
    return np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]]) / (1 + np.trace(rot))


def rotation(c):
    cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return ((1 - c @ c) * np.eye(3) + 2 * np.outer(c, c) + 2 * cx) / (1 + c @ c)


def poses(model, n, seed):
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    out = []
    while len(out) < n:
        x = centre + rng.uniform(-0.5, 0.5, 6) * half
        if model.pose_problems(x[None, :]) is None:
            out.append(x)
    return out


@pytest.mark.parametrize("name", MODELS)
def test_the_branches_hold_the_pose_they_came_from_and_do_not_grow_with_more_starts(name):
    model = sc.load_model(name)
    act = model.mechanism.actuators
    for x in poses(model, 3, seed=5):
        theta = model.inverse_kinematics(x)[act]
        modes = model.forward_kinematics_all(theta)
        assert any(np.max(np.abs(m.x - x)) <= 1e-9 for m in modes)  # the known mode is found
        for m in modes:
            assert m.residual <= 1e-12
            assert np.max(np.abs(m.q_e[act] - theta)) <= 1e-12 and np.allclose(m.q_e, model.inverse_kinematics(m.x))
        distinct = [np.max(np.abs(a.x - b.x)) for i, a in enumerate(modes) for b in modes[i + 1:]]
        assert not distinct or min(distinct) > 1e-7
        assert len(model.forward_kinematics_all(theta, starts=8000)) == len(modes)  # completeness: no new mode


def test_the_stewart_platforms_modes_come_in_mirror_pairs_through_the_base_plane():
    """Base and platform are planar: reflecting a pose through z = 0 (R -> S R S, S = diag(1, 1, -1)) keeps every
    leg's length, so each mode's mirror is a mode too; the count is even."""
    model = sc.load_model("srspm")
    s = np.diag([1.0, 1.0, -1.0])
    for x in poses(model, 3, seed=6):
        modes = model.forward_kinematics_all(model.inverse_kinematics(x)[6:12])
        assert len(modes) % 2 == 0 and len(modes) >= 2
        for m in modes:
            mirror = np.concatenate([s @ m.x[:3], gibbs(s @ rotation(m.x[3:]) @ s)])
            assert any(np.max(np.abs(other.x - mirror)) <= 1e-8 for other in modes)


def test_values_no_pose_reaches_give_no_branch_and_values_outside_the_strokes_are_refused():
    model = sc.load_model("srspm")
    assert model.forward_kinematics_all([4.9, 0.6, 4.9, 0.6, 4.9, 0.6]) == []  # the legs cannot meet
    with pytest.raises(InputError, match="leg 1 length 0.1 is outside its stroke"):
        model.forward_kinematics_all([0.1] + [1.25] * 5)
    with pytest.raises(InputError, match="theta"):
        model.forward_kinematics_all([1.25] * 5)
    with pytest.raises(InputError, match="finite"):
        model.forward_kinematics_all([np.nan] * 6)
