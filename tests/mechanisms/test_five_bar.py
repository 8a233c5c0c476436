"""The planar five-bar: a task of two pose coordinates (x, z), checked against geometry, its twin and SciPy.

The shared physics tests (test_mechanisms.py) already hold its forward dynamics, mass matrix, energy and
statics against the Pinocchio twin; here: its closed-form inverse kinematics against the geometry, a free
fall against the twin's own dynamics integrated by SciPy, tracking and timing in the task's two coordinates,
and the refusals of a lower-mobility task. Measured worst cases (this machine) in comments.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import SpecError
from support import REPO, workspace_poses


@pytest.fixture(scope="module")
def model():
    return sc.load_model("five_bar")


def poses(model, n, seed):
    return workspace_poses(model, n, seed, fraction=0.8)


def test_the_task_is_two_pose_coordinates(model):
    assert model.mechanism.task_names == ("x", "z") and (model.n_task, model.n_actuators, model.n_q) == (2, 2, 6)
    assert not model.full_pose and model.mechanism.pose_indices.tolist() == [0, 2]
    q_e = model.inverse_kinematics(model.mechanism.home)
    assert model.whole_poses(q_e).tolist() == [0.0, 0.0, 0.35, 0.0, 0.0, 0.0]


def test_the_inverse_kinematics_closes_both_chains_in_their_working_modes(model):
    spec = model.spec
    base = np.array(spec.value("base", "points"), float)
    l1, l2 = spec.value("crank", "length"), spec.value("distal", "length")
    for x in poses(model, 20, seed=1):
        _, _, t1, t2, b1, b2 = model.inverse_kinematics(x)
        p = np.array([x[0], 0.0, x[1]])
        for i, (theta, beta) in enumerate(((t1, b1), (t2, b2))):
            elbow = base[i] + l1 * np.array([np.cos(theta), 0.0, np.sin(theta)])
            tip = elbow + l2 * np.array([np.cos(beta), 0.0, np.sin(beta)])
            assert np.max(np.abs(tip - p)) <= 1e-14  # measured 6e-17
            d, e = p - base[i], elbow - base[i]
            turn = d[0] * e[2] - d[2] * e[0]  # the turn from A_i -> P to the crank, positive towards +z
            assert np.sign(turn) == spec.value("ik_branch")[i]


def test_a_free_fall_follows_the_twins_own_dynamics(model):
    """Our task-space free fall against the twin's accelerations integrated by SciPy (independent paths)."""
    pytest.importorskip("pinocchio")
    from scipy.integrate import solve_ivp

    from srspm_ctrl.simulation.free_fall import simulate_free_fall
    from srspm_ctrl.simulation.integrators import AdaptiveRK
    from srspm_ctrl.testing.pinocchio_twins import twin_of

    twin = twin_of(model)
    x0, v0 = np.array([0.02, 0.36]), np.array([0.1, 0.0])
    ours = simulate_free_fall(model, x0, v0, duration=0.1, output_steps=10,
                              integrator=AdaptiveRK("rkf45", rtol=1e-11, atol=1e-13))
    assert ours.completed
    theirs = solve_ivp(lambda t, y: np.concatenate([y[2:], twin.task_accelerations(y[:2], y[2:], np.zeros(2))]),
                       (0.0, 0.1), np.concatenate([x0, v0]), t_eval=ours.t, rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(ours.series["x"] - theirs.y[:2].T)) <= 1e-9  # measured 4.4e-13 m
    assert ours.summary["energy_drift_pct"] <= 1e-8
    # the summary's height and sideways excursion are the whole pose's: z is the task's second coordinate, y is 0
    assert ours.summary["z_final_m"] == ours.series["x"][-1, 1] < 0.36
    assert ours.summary["xy_excursion_m"] == np.max(np.abs(ours.series["x"][:, 0]))


def test_computed_torque_tracks_a_circle_in_the_vertical_plane():
    result = sc.run_scenario("circle_five_bar", progress=False)
    assert result.completed
    assert result.series["x_ref"].shape[1] == 2  # the reference in the task's coordinates
    assert result.summary["max_error_after_settle_m"] <= 5e-5  # measured 5.9e-6 m
    assert result.summary["max_error_m"] == pytest.approx(np.hypot(0.005, 0.005), rel=1e-9)  # the start offset
    assert result.summary["max_orientation_error_rad"] == 0.0  # the task holds no orientation


def test_a_time_optimal_move_keeps_the_motors_within_their_torque():
    from srspm_ctrl.trajectories import trajectory_from_dict

    model = sc.load_model("five_bar")
    planned = trajectory_from_dict({"type": "time_optimal", "limits": {"tau": 1.0}, "grid": 200,
                                    "path": {"type": "rest_to_rest", "start": [-0.05, 0, 0.33, 0, 0, 0],
                                             "end": [0.05, 0, 0.38, 0, 0, 0], "duration": 1.0}}, model=model)
    times = np.linspace(0.0, planned.duration, 2001)  # ten times the plan's grid
    x, xd, xdd = planned.sample(times)
    peak = np.max(np.abs(model.inverse_dynamics(x, xd, xdd)))
    # the plan says how far it exceeds the limit between its grid points, and says it truly: measured
    # 2.65 % here (at the stop, where the deceleration turns), reported 2.86 % on the planner's own dense check
    assert x.shape[1] == 2 and peak <= 1.03
    assert 100 * (peak - 1.0) <= planned.info["topp_max_violation_pct"] + 0.1
    assert peak >= 0.99  # at the limit somewhere: it is time-optimal, not merely feasible
    assert 0.1 < planned.duration < 1.0  # measured 0.219 s


def test_a_reference_that_moves_a_coordinate_the_task_does_not_hold_is_refused(tmp_path):
    text = ("name: bad\nkind: tracking\nmodel: five_bar\nduration: 1.0\n"
            "trajectory: {type: circle, centre: [0.0, 0.0, 0.35], radius: 0.05, period: 1.0}\n")
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SpecError, match="moves y.*holds at 0") as info:
        sc.load_scenario(path)
    assert info.value.key == "trajectory"
    path.write_text(text.replace("circle, centre: [0.0, 0.0, 0.35], radius: 0.05, period: 1.0",
                                 "hold, pose: [0.0, 0.0, 0.35, 0.0, 0.0, 0.0]") + "initial: {offset: [0.01, 0.0, 0.01]}\n")
    with pytest.raises(SpecError, match="2 task coordinates \\(x, z\\) or a whole pose of six") as info:
        sc.load_scenario(path)
    assert info.value.key == "initial.offset"


def test_a_mechanism_must_name_its_task_among_the_pose_coordinates(model):
    import dataclasses

    mech = model.mechanism
    with pytest.raises(ValueError, match="must be pose coordinates"):
        dataclasses.replace(mech, coordinate_names=("z", "x") + mech.coordinate_names[2:])
    with pytest.raises(ValueError, match="needs the whole pose"):
        dataclasses.replace(mech, pose=None)


def test_its_frames_draw_the_effector_in_three_dimensions():
    from srspm_ctrl.viz.frames import motion_frames

    result = sc.run_scenario("circle_five_bar", progress=False)
    frames = motion_frames(result, sc.load_model("five_bar"), max_frames=20)
    assert frames.path.shape[1] == 3 and frames.reference.shape[1] == 3
    assert np.max(np.abs(frames.path[:, 1])) == 0.0  # in its plane: y = 0
    assert np.ptp(frames.reference[:, 2]) == pytest.approx(0.1, rel=1e-3)  # the 5 cm circle's height
    tips = frames.chain[-1]  # (frames, 2, 3): the effector, where both chains end
    assert np.max(np.abs(tips[:, 0] - tips[:, 1])) <= 1e-12


def test_closures_that_tie_the_task_coordinates_together_are_refused(tmp_path):
    """A plug-in whose closures fix x to z leaves the task (x, z) dependent: refused naming the key task."""
    import dataclasses

    import casadi as ca
    import yaml

    from srspm_ctrl.mechanisms.five_bar import FiveBar
    from srspm_ctrl.plugins import register_mechanism

    class Tied(FiveBar):
        name = "five_bar_tied"

        def build(self, spec):
            mech = super().build(spec)
            return dataclasses.replace(mech, constraints=ca.vertcat(mech.constraints[0:3], mech.q[0] - mech.q[1]))

    from srspm_ctrl import plugins

    register_mechanism("five_bar_tied", Tied(), replace=True)
    try:
        data = yaml.safe_load((REPO / "models" / "five_bar.yaml").read_text())
        data.update(name="tied", mechanism="five_bar_tied")
        path = tmp_path / "tied.yaml"
        path.write_text(yaml.safe_dump(data))
        with pytest.raises(SpecError, match="do not determine the coordinates outside the task") as info:
            sc.load_model(path)
        assert info.value.key == "task"
    finally:
        plugins.mechanisms.unregister("five_bar_tied")


def test_a_whole_pose_in_a_scenario_gives_its_task_coordinates(tmp_path):
    """An offset of six numbers: the task reads x and z (entries 0 and 2) and not the y (or the turn) it holds."""
    path = tmp_path / "whole.yaml"
    path.write_text((REPO / "scenarios" / "circle_five_bar.yaml").read_text().replace(
        "initial: {offset: [0.005, 0.005]}", "initial: {offset: [0.004, 0.7, 0.003, 0.2, 0.0, 0.0]}"))
    spec = sc.load_scenario(path)
    start = spec.parts["trajectory"](0.0)[0]
    assert np.max(np.abs(spec.parts["x0"] - start - [0.004, 0.003])) <= 1e-15
