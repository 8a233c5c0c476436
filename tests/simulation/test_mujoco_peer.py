"""The MuJoCo peer of the benchmarks: its translation of the mechanism checked against ours and Pinocchio's.

MuJoCo closes loops with soft equality constraints, so its accelerations differ from the exact ones by the
constraints' regularisation: with an impedance of 0.9999 (the largest MuJoCo accepts) about 1e-4 of each
constraint force's share, more where the constraint forces dominate (the SRSPM's 0.2 kg platform between
legs of 12 kg: measured up to 0.4 %, 0.9 % on the eight-legged one, 0.02 % on the 6-RSS and the 6-PUS over
twenty states), hence the 1e-2 tolerance. Its mass matrix carries no softness and must equal the tree's to
rounding, which checks every body, joint axis and armature.
"""

import numpy as np
import pytest

import srspm_ctrl as sc

pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

from srspm_ctrl.testing.mujoco_twin import MUJOCO_DEFAULT_CONSTRAINTS, MujocoTwin, stiff_constraints  # noqa: E402

from support import workspace_poses  # noqa: E402


def states(model, n, seed):
    """``n`` reachable poses in the middle of the workspace box with random rates and actuator efforts."""
    rng = np.random.default_rng(seed + 500)
    return [(x, rng.normal(size=6) * 0.2, rng.normal(size=model.n_actuators) * 50.0)
            for x in workspace_poses(model, n, seed)]


def _relative(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))


@pytest.mark.parametrize("name", ["srspm", "rss6", "pus6", "ups8", "srspm_electric"])
def test_mass_matrix_is_the_trees(name):
    """Bodies, joint axes, frames and the rotors' armature: MuJoCo's joint-space mass matrix is Pinocchio's
    CRBA of the same tree (the free joint's linear velocity taken in the world, Pinocchio's in the platform)."""
    model = sc.load_model(name)
    twin = MujocoTwin(model, constraints=stiff_constraints(1e-3))
    oracle = twin.oracle
    for x, _, _ in states(model, 3, seed=2):
        twin.set_state(x)
        ours = np.zeros((twin.mj_model.nv, twin.mj_model.nv))
        mujoco.mj_fullM(twin.mj_model, twin.mj_data, ours)
        q = oracle.configuration(x)
        tree = oracle.pin.crba(oracle.pin_model, oracle.pin_model.createData(), q)
        tree = np.triu(tree) + np.triu(tree, 1).T
        to_tree = np.eye(len(tree))
        to_tree[0:3, 0:3] = oracle.pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix().T
        assert _relative(ours, to_tree.T @ tree @ to_tree) <= 1e-12
        assert twin.closure_gap() <= 1e-12  # the closure sites sit where the oracle closed each leg


@pytest.mark.parametrize("name", ["srspm", "rss6", "pus6", "ups8"])
def test_state_round_trip_and_drive_readings(name):
    """Task state in, the same out; the drives read our actuator coordinates and J x_dot."""
    model = sc.load_model(name)
    twin = MujocoTwin(model)
    for x, xd, _ in states(model, 3, seed=3):
        twin.set_state(x, xd)
        x_back, xd_back = twin.task_state()
        assert np.max(np.abs(x_back - x)) <= 1e-12 and np.max(np.abs(xd_back - xd)) <= 1e-10
        theta, thetadot = twin.actuators()
        expected = np.asarray(model.task_functions["actuator_coordinates"](x), float).ravel()
        rates = np.asarray(model.task_functions["actuator_jacobian"](x) @ xd, float).ravel()
        assert np.max(np.abs(theta - expected)) <= 1e-10
        assert np.max(np.abs(thetadot - rates)) <= 1e-8 * max(1.0, np.max(np.abs(rates)))


@pytest.mark.parametrize("name", ["srspm", "rss6", "pus6", "ups8"])
def test_accelerations_are_ours_within_the_closures_softness(name):
    """Stiff closures: within 1e-2 of our exact forward dynamics; MuJoCo's default softness: visibly not (the
    constraint settings reach the model), the error then at least twenty times the stiff one's (measured 95 to
    880 times)."""
    model = sc.load_model(name)
    stiff = MujocoTwin(model, constraints=stiff_constraints(1e-3))
    soft = MujocoTwin(model, constraints=MUJOCO_DEFAULT_CONSTRAINTS)
    for x, xd, tau in states(model, 4, seed=7):
        exact = np.asarray(model.forward_dynamics(x, xd, tau), float).ravel()
        error = _relative(stiff.task_accelerations(x, xd, tau), exact)
        assert error <= 1e-2
        assert _relative(soft.task_accelerations(x, xd, tau), exact) >= max(20 * error, 1e-2)


def test_free_fall_follows_ours_and_its_closure_opens_with_default_softness():
    """0.5 s of the SRSPM's fall from x = (0, 0, 1.1, 0, 0, 0): with stiff closures at 1 ms MuJoCo stays within
    1e-6 m of our trajectory (measured 5e-8 m) with its loops open by under 1e-5 m (measured 9e-7 m); MuJoCo's
    defaults open them by millimetres."""
    spec = sc.load_scenario("freefall").with_changes({"duration": 0.5, "output_steps": 50, "outputs.plots": False})
    ours = sc.run_scenario(spec, progress=False)
    model = spec.model()
    stiff = MujocoTwin(model, constraints=stiff_constraints(1e-3)).simulate_free_fall(ours["x"][0], 0.5, 50)
    assert np.allclose(stiff["t"], ours["t"], atol=1e-12)
    assert np.max(np.linalg.norm(stiff["x"][:, :3] - ours["x"][:, :3], axis=1)) <= 1e-6
    assert np.max(stiff["closure_gap_m"]) <= 1e-5
    assert stiff["steps"] == 500
    assert ours["x"][0, 2] - ours["x"][-1, 2] > 0.5  # it did fall (0.91 m)
    soft = MujocoTwin(model).simulate_free_fall(ours["x"][0], 0.5, 50)
    assert np.max(soft["closure_gap_m"]) >= 1e-3


def test_tracked_circle_matches_our_closed_loop():
    """Our computed torque (1 kHz, reading the drives' joints) on MuJoCo's SRSPM: after the 0.2 s settle its
    tracking error is ours to within 10 % (the same controller, a plant closed to 5e-6 m), and the period's
    efforts are held over five MuJoCo steps of 0.2 ms."""
    spec = sc.load_scenario("circle").with_changes({"duration": 0.4, "outputs.plots": False})
    ours = sc.run_scenario(spec, progress=False).summary["max_error_after_settle_m"]
    parts, model = spec.parts, spec.model()
    controller = parts["controller_class"](parts["controller_settings"]).setup(model, parts["trajectory"])
    twin = MujocoTwin(model, timestep=2e-4, constraints=stiff_constraints(2e-4))
    run = twin.simulate_tracking(controller, parts["x0"], 0.4, parts["xdot0"])
    assert run["steps"] == 2000 and len(run["t"]) == 401
    theirs = float(np.max(run["error_m"][run["t"] >= 0.2]))
    assert abs(theirs - ours) <= 0.1 * ours
    assert run["error_m"][0] > 0.03  # it started 2 cm off in x, y and z


def test_a_period_that_is_not_whole_steps_is_refused():
    twin = MujocoTwin(sc.load_model("srspm"), timestep=3e-4)
    with pytest.raises(ValueError, match="whole number of MuJoCo steps"):
        twin.simulate_free_fall(np.array([0, 0, 1.1, 0, 0, 0.0]), duration=0.01, outputs=10)
