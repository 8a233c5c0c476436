"""The 6-RSS in the same engine: Pinocchio agreement, IK branches, reach, statics."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import srspm_ctrl as sc
from support import RSS_HOME, random_states

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)

HOME = RSS_HOME


@pytest.fixture(scope="module")
def rss6():
    return sc.load_model("rss6")


def test_home_crank_angles(rss6):
    q = rss6.inverse_kinematics(HOME)
    assert np.allclose(q[6:12], 0.3398, atol=5e-5)  # docs/conventions.md (19.47 deg)
    assert np.max(np.abs(np.asarray(rss6.system.functions["constraints"](q)))) < 1e-15


def test_forward_dynamics_matches_pinocchio(rss6):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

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
    other = sc.load_model(rss6.spec.with_overrides({"ik_branch": -1, "limits": {"actuator": None}}))  # cranks at -2.3 rad
    q_out, q_in = rss6.inverse_kinematics(HOME), other.inverse_kinematics(HOME)
    assert np.all(q_out[6:12] > q_in[6:12])  # +1 tilts outwards
    for q in (q_out, q_in):
        assert np.max(np.abs(np.asarray(rss6.system.functions["constraints"](q)))) < 1e-14


def test_unreachable_pose_names_the_leg(rss6):
    with pytest.raises(sc.KinematicsError, match="leg"):
        rss6.inverse_kinematics([0, 0, 2.0, 0, 0, 0])


def test_static_torques_against_the_twins_virtual_work(rss6):
    """The six crank torques holding the home pose: equal by symmetry, and equal to the independent
    twin's dV/dtheta (its own closure, its own potential, central differences)."""
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    tau = rss6.inverse_dynamics(HOME, np.zeros(6), np.zeros(6))
    assert np.ptp(tau) <= 1e-10 * np.max(np.abs(tau))  # pure heave pose: all six equal
    theirs = PinocchioOracle(rss6).statics(HOME)
    assert np.max(np.abs(tau - theirs)) <= 1e-7 * np.max(np.abs(theirs))  # measured 4e-10 (differences)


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


# -- heave inverse dynamics (report section 6.3, Figs. 6.7-6.8) -----------------------------------
G_LIMIT = 0.8 * 9.80665


@pytest.fixture(scope="module")
def heave():
    return sc.run_scenario("heave_rss6", progress=False)


def _peak_second_derivative(coefficients):
    """max |s2(u)| on [0, 1], s2 the second derivative of the polynomial s (numpy coefficients), from s3's roots."""
    second = np.polyder(coefficients, 2)
    candidates = [0.0, 1.0] + [r.real for r in np.roots(np.polyder(second)) if abs(r.imag) < 1e-12 and 0 <= r.real <= 1]
    return max(abs(np.polyval(second, u)) for u in candidates)


def test_shortest_rest_to_rest_duration_from_the_profiles_polynomial():
    from srspm_ctrl.trajectories import rest_to_rest_min_duration

    peak = _peak_second_derivative([6.0, -15.0, 10.0, 0.0, 0.0, 0.0])  # 10 / sqrt(3), found independently
    assert peak == pytest.approx(10 / np.sqrt(3), rel=1e-12)
    for distance, limit in ((0.1, G_LIMIT), (0.35, 3.0), (1.0, 50.0)):
        assert rest_to_rest_min_duration(distance, limit, "quintic") == pytest.approx(
            np.sqrt(distance * peak / limit), rel=1e-12)


def test_heave_duration_is_the_shortest_within_the_limit(heave):
    s = heave.summary
    # the quintic 10 u^3 - 15 u^4 + 6 u^5, its peak |s''| found here from its own polynomial:
    # d max|s''| / T^2 = a_max  ->  T = sqrt(d max|s''| / a_max)
    peak = _peak_second_derivative([6.0, -15.0, 10.0, 0.0, 0.0, 0.0])
    assert np.isclose(s["motion_duration_s"], np.sqrt(0.1 * peak / G_LIMIT), rtol=1e-12)
    assert s["peak_acceleration_m_s2"] <= G_LIMIT * (1 + 1e-9)
    assert s["peak_acceleration_m_s2"] >= G_LIMIT * (1 - 1e-3)  # sampled: 301 points resolve the peak
    assert np.allclose(heave["x"][[0, -1], 2], [0.3, 0.4], rtol=0, atol=1e-15)
    assert np.allclose(heave["xdot"][[0, -1]], 0.0, atol=1e-14)
    assert heave.summary["peak_tau"] == pytest.approx(634.39, abs=5e-3)  # the README's figure


def test_heave_torques_reproduce_the_motion(heave, rss6):
    # FD(ID) = xddot_d with our own forward dynamics, at every 30th sample (public API)
    for k in range(0, len(heave.t), 30):
        x, xd, xdd, tau = (heave[n][k] for n in ("x", "xdot", "xddot", "tau"))
        assert np.allclose(rss6.forward_dynamics(x, xd, tau), xdd, rtol=0, atol=1e-10 * max(1.0, np.abs(xdd).max()))
    assert heave.summary["fd_id_residual_max"] < 1e-10


def test_heave_torques_reproduce_the_motion_in_pinocchio(heave, rss6):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    oracle = PinocchioOracle(rss6)
    for k in range(0, len(heave.t), 50):
        x, xd, xdd, tau = (heave[n][k] for n in ("x", "xdot", "xddot", "tau"))
        p_ddot, w_dot, _ = oracle.forward_dynamics(x, xd, tau)
        assert np.allclose(p_ddot, xdd[0:3], rtol=0, atol=1e-8 * 9.81)
        assert np.allclose(w_dot, 0.0, atol=1e-8)


def test_heave_torques_are_equal_and_static_at_the_ends(heave, rss6):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    tau = heave["tau"]
    assert np.max(np.ptp(tau, axis=1)) <= 1e-10 * np.abs(tau).max()  # pure heave: six equal torques
    oracle = PinocchioOracle(rss6)
    for k, z in ((0, 0.3), (-1, 0.4)):  # at rest both ends hold the statics of the independent twin
        static = oracle.statics(np.array([0, 0, z, 0, 0, 0.0]))
        assert np.allclose(tau[k], static, rtol=1e-7)
    assert np.isclose(heave.summary["peak_tau"], np.abs(tau).max())
    # power balance along the motion: d E / dt = tau . thetadot (energy from the model's own function)
    energy = np.array([rss6.energy(x, xd) for x, xd in zip(heave["x"], heave["xdot"])])
    de_dt = np.gradient(energy, heave.t, edge_order=2)
    assert np.max(np.abs(de_dt - heave["power"])[2:-2]) < 1e-3 * np.abs(heave["power"]).max()


def test_heave_cycloidal_option_and_limits(tmp_path):
    from srspm_ctrl.scenarios.base import load_scenario, scenario_from_dict
    from srspm_ctrl.spec import find_resource, load_yaml, scenario_search_path

    data = load_yaml(find_resource("heave_rss6", scenario_search_path(), "scenario"))
    data["trajectory"]["profile"] = "cycloidal"
    result = sc.run_scenario(scenario_from_dict(data), progress=False)
    # cycloidal u - sin(2 pi u) / (2 pi): s'' = 2 pi sin(2 pi u), peak 2 pi at u = 1/4
    assert np.isclose(result.summary["motion_duration_s"], np.sqrt(0.1 * 2 * np.pi / G_LIMIT), rtol=1e-12)
    assert G_LIMIT * (1 - 1e-3) <= result.summary["peak_acceleration_m_s2"] <= G_LIMIT * (1 + 1e-9)
    data["trajectory"]["duration"] = 0.2  # too short for 0.8 g: refused, naming the key
    with pytest.raises(sc.SpecError, match="trajectory.duration"):
        sc.run_scenario(scenario_from_dict(data, file=tmp_path / "h.yaml"), progress=False)
    del data["trajectory"]["duration"]
    del data["max_acceleration_g"]  # neither a duration nor a limit
    with pytest.raises(sc.SpecError, match="trajectory.duration"):
        sc.run_scenario(scenario_from_dict(data), progress=False)
    assert load_scenario("heave_rss6").kind == "inverse_dynamics"


def test_inverse_dynamics_stops_at_an_unreachable_pose(rss6):
    from srspm_ctrl.simulation.inverse_dynamics import inverse_dynamics_along

    from srspm_ctrl.trajectories import rest_to_rest

    traj = rest_to_rest([0, 0, 0.3, 0, 0, 0], [0, 0, 2.0, 0, 0, 0], 1.0)
    result = inverse_dynamics_along(rss6, traj, 1.0, samples=101)
    assert result.status == "failed" and "leg" in result.message and "t =" in result.message
    assert 0 < len(result.t) < 101 and np.all(np.isfinite(result["tau"]))


def test_heave_from_the_cli(tmp_path):
    from srspm_ctrl.cli import main

    assert main(["run", "heave_rss6", "--out", str(tmp_path), "--quiet"]) == 0
    import json

    summary = json.loads((tmp_path / "summary.json").read_text())
    api = sc.run_scenario("heave_rss6", progress=False).summary
    for key in ("peak_tau", "motion_duration_s", "peak_tau_time_s", "tau_start", "tau_end", "peak_acceleration_m_s2"):
        assert summary[key] == pytest.approx(api[key], rel=1e-14), key  # the CLI writes what the API computes
    data = np.load(tmp_path / "result.npz")
    assert list(data.keys())[0] == "t" and data["tau"].shape == (len(data["t"]), 6)
    assert data["x"].shape == (len(data["t"]), 6)
    assert (tmp_path / "torques.png").exists() and (tmp_path / "configurations.png").exists()
