"""The 6-RSS in the same engine (issue 4): Pinocchio agreement, IK branches, reach, statics."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import srspm_ctrl as sc
from conftest import random_states

HOME = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def rss6():
    return sc.load_model("rss6")


def test_home_crank_angles(rss6):
    q = rss6.inverse_kinematics(HOME)
    assert np.allclose(q[6:12], 0.3398, atol=5e-5)  # SPEC.md section 3 (19.47 deg)
    assert np.max(np.abs(np.asarray(rss6.system.functions["constraints"](q)))) < 1e-15


def test_forward_dynamics_matches_pinocchio(rss6):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.pinocchio_oracle import PinocchioOracle

    oracle = PinocchioOracle(rss6)
    rng = np.random.default_rng(2026)
    for x, xd, tau in random_states(rng, 20, centre=np.array([0, 0, 0.35, 0, 0, 0]),
                                    pose_box=(0.05, 0.05, 0.05, 0.05, 0.05, 0.05), rate=0.3, force=100.0):
        xdd = rss6.forward_dynamics(x, xd, tau)
        p_ddot, w_dot, _ = oracle.forward_dynamics(x, xd, tau)
        ours = np.concatenate(oracle.task_to_platform(x, xd, xdd))
        ref = np.concatenate([p_ddot, w_dot])
        assert np.max(np.abs(ours - ref)) <= 1e-8 * np.max(np.abs(ref))


pose = st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(0.25, 0.45),
                 st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05))


@settings(max_examples=40, deadline=None)
@given(pose)
def test_fk_of_ik_round_trip(rss6, x):
    x = np.array(x)
    q = rss6.inverse_kinematics(x)
    assert np.allclose(rss6.forward_kinematics(q[6:12], x + 0.01, tol=1e-13), x, rtol=0, atol=1e-11)


def test_branch_is_respected(rss6):
    other = sc.load_model(rss6.spec.with_overrides({"ik_branch": -1}))
    q_out, q_in = rss6.inverse_kinematics(HOME), other.inverse_kinematics(HOME)
    assert np.all(q_out[6:12] > q_in[6:12])  # +1 tilts outwards
    for q in (q_out, q_in):
        assert np.max(np.abs(np.asarray(rss6.system.functions["constraints"](q)))) < 1e-14


def test_unreachable_pose_names_the_leg(rss6):
    with pytest.raises(sc.KinematicsError, match="leg"):
        rss6.inverse_kinematics([0, 0, 2.0, 0, 0, 0])


def test_static_torques_balance_gravity_by_virtual_work(rss6):
    tau = rss6.inverse_dynamics(HOME, np.zeros(6), np.zeros(6))
    assert np.ptp(tau) <= 1e-10 * np.max(np.abs(tau))  # pure heave pose: all six equal
    q = rss6.inverse_kinematics(HOME)
    s = np.asarray(rss6.task_functions["velocity_map"](HOME))
    grav = np.asarray(rss6.system.functions["gravity"](q)).ravel()
    for axis in range(6):  # tau . dtheta/dx_k = dV/dx_k for every task direction
        assert np.isclose(tau @ s[6:12, axis], grav @ s[:, axis], rtol=1e-10, atol=1e-9 * np.max(np.abs(tau)))


def test_inverse_of_forward_dynamics(rss6):
    rng = np.random.default_rng(9)
    for x, xd, tau in random_states(rng, 10, centre=np.array([0, 0, 0.35, 0, 0, 0]),
                                    pose_box=(0.05,) * 6, rate=0.3, force=100.0):
        xdd = rss6.forward_dynamics(x, xd, tau)
        assert np.allclose(rss6.inverse_dynamics(x, xd, xdd), tau, rtol=0, atol=1e-9 * np.max(np.abs(tau)))


def test_rod_axial_inertia_must_be_zero(tmp_path):
    from srspm_ctrl.spec import find_resource, load_yaml, model_search_path
    import yaml

    data = load_yaml(find_resource("rss6", model_search_path(), "model"))
    data["rod"]["inertia"] = [0.0283, 0.0283, 1e-5]
    path = tmp_path / "r.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(sc.SpecError, match="rod.inertia"):
        sc.load_model(path)
