"""The Delta robot: a task of three translations, its parallelograms against a twin that may turn its plate.

The shared physics tests (test_mechanisms.py) hold its forward dynamics, mass matrix, energy and statics
against the Pinocchio twin. Here: that the twin's plate, free to turn, does not (the parallelograms keep
it level, which the model builds in), the pick-and-place stroke planned within the motors' limits and
tracked, and a reference that turns the plate refused. Measured worst cases (this machine) in comments.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import SpecError
from support import workspace_poses


@pytest.fixture(scope="module")
def model():
    return sc.load_model("delta")


def test_the_task_is_the_plates_position(model):
    assert model.mechanism.task_names == ("x", "y", "z") and (model.n_task, model.n_actuators, model.n_q) == (3, 3, 12)
    assert len(model.mechanism.bodies) == 1 + 3 + 6  # the plate, the arms, every rod a body of its own


def test_the_parallelograms_keep_the_twins_free_plate_level(model):
    """The twin's plate is a free flyer: only its six rods hold its orientation. Under any efforts and rates
    it does not turn, which is what the model assumes by having no orientation coordinates."""
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import twin_of

    twin = twin_of(model)
    rng = np.random.default_rng(1)
    for x in workspace_poses(model, 6, seed=1):
        p_ddot, w_dot = twin.plate_accelerations(x, rng.normal(size=3) * 0.5, rng.normal(size=3) * 5.0)
        assert np.max(np.abs(w_dot)) <= 1e-8 * np.max(np.abs(p_ddot))  # measured 1.3e-11 (the solver's accuracy)


def test_the_pick_and_place_stroke_is_planned_within_the_motors_and_tracked_to_a_tenth_of_a_millimetre(model):
    result = sc.run_scenario("pick_place_delta", progress=False)
    assert result.status == "completed", result.message  # no limit exceeded: the feedback fits in the headroom
    summary = result.summary
    # the plan on a grid ten times the planner's (400 points): within 0.5 % of the 95 % of 20 N m and 10 rad/s
    # it was planned under (the scenario's headroom of 5 % left to the feedback)
    reference = sc.load_scenario("pick_place_delta").parts["trajectory"]
    times = np.linspace(0.0, reference.duration, 4001)
    x, xd, xdd = reference.sample(times)
    tau = model.inverse_dynamics(x, xd, xdd)
    jac = np.asarray(model.task_functions["actuator_jacobian"].map(len(x))(x.T)).reshape(3, len(x), 3)
    speed = np.einsum("inj,nj->ni", jac, xd)
    assert np.max(np.abs(tau)) <= 19.0 * 1.005 and np.max(np.abs(speed)) <= 9.5 * 1.005  # measured 0.09 %
    assert np.max(np.abs(tau)) >= 18.9  # time-optimal: at the planned limit
    assert summary["topp"]["topp_headroom"] == 0.05
    assert 0.15 < summary["topp_duration_s"] < 0.25  # measured 0.196 s for the stroke one way (0.191 s at 20 N m)
    # measured 0.017 mm (0.18 mm with the plan at the motors' whole 20 N m, where the clipped feedback has
    # nothing left)
    assert summary["max_error_m"] <= 1e-4
    assert np.max(np.abs(result.series["tau"])) <= 20.0
    assert summary["effort_limit_ratio"] <= 1.0  # against the motors' 20 N m, not the planned 19


def test_a_plan_with_headroom_is_the_plan_within_the_scaled_limits(model):
    # the headroom scales every limit before planning and nothing else: the same path planned at 95 % of the
    # limits directly gives the same timing, and the reference keeps the limits themselves for the runs
    from srspm_ctrl.trajectories.base import trajectory as make

    section = dict(sc.load_scenario("pick_place_delta").source["trajectory"])
    with_headroom = make("time_optimal", model=model, **{k: v for k, v in section.items() if k != "type"})
    scaled = dict(section, limits={"tau": 19.0, "actuator_speed": 9.5}, headroom=0.0)
    direct = make("time_optimal", model=model, **{k: v for k, v in scaled.items() if k != "type"})
    assert with_headroom.duration == pytest.approx(direct.duration, rel=1e-12)
    times = np.linspace(0.0, direct.duration, 101)
    np.testing.assert_allclose(with_headroom.sample(times)[0], direct.sample(times)[0], rtol=0, atol=1e-12)
    assert with_headroom.info["limits"].tau == 20.0 and direct.info["limits"].tau == 19.0
    with pytest.raises(SpecError, match="must be <= 0.5, got 0.6") as info:
        sc.load_scenario("pick_place_delta").with_changes({"trajectory.headroom": 0.6})
    assert info.value.key == "trajectory.headroom"


def test_a_reference_that_turns_the_plate_is_refused(tmp_path):
    path = tmp_path / "roll.yaml"
    path.write_text("name: roll\nkind: tracking\nmodel: delta\nduration: 1.0\n"
                    "trajectory: {type: sinusoid, centre: [0.0, 0.0, -0.8], amplitude: [0, 0, 0, 5.0, 0, 0], "
                    "frequency: [0, 0, 0, 1.0, 0, 0]}\n")
    with pytest.raises(SpecError, match="moves c1.*holds at 0.*x, y, z") as info:
        sc.load_scenario(path)
    assert info.value.key == "trajectory"


def test_a_rod_that_could_spin_with_inertia_is_refused():
    with pytest.raises(SpecError, match="axial inertia") as info:
        sc.load_model("delta", {"rod": {"inertia": [5e-3, 5e-3, 1e-5]}})
    assert info.value.key == "overrides.rod.inertia"


@pytest.mark.parametrize("family, task, message", [
    ("delta", ["x", "y", "z", "c1"], "holds c1 at 0"),  # a Delta asked for roll: its parallelograms keep it level
    ("prs3", ["x", "z", "c1"], "closures determine x"),  # a 3-PRS's x is a parasitic motion
    ("delta", ["z", "x", "y"], "in this order"),
    ("five_bar", ["x", "roll"], "not a pose coordinate"),
])
def test_a_task_the_mechanism_cannot_hold_is_refused_with_the_reason(family, task, message):
    with pytest.raises(SpecError, match=message) as info:
        sc.load_model(family, {"task": task})
    assert info.value.key == "task"


def test_the_drawing_shows_each_parallelograms_two_rods_each_a_rods_length_and_parallel(model):
    # what the viewer and the animation draw: two rows per leg, one per rod, from the arm's motor through its
    # elbow and the rod's ball on the axle to its ball on the plate
    from srspm_ctrl.viz.plotting import skeleton_points

    x = np.array([0.1, -0.05, -0.75])
    q_e = np.asarray(model.task_functions["inverse_kinematics"](x), float).ravel()
    parts = skeleton_points(model, q_e)
    assert list(parts) == ["base", "elbow", "axle", "platform"] and all(p.shape == (6, 3) for p in parts.values())
    rods = parts["platform"] - parts["axle"]
    np.testing.assert_allclose(np.linalg.norm(rods, axis=1), model.spec.value("rod", "length"), rtol=1e-12)
    np.testing.assert_allclose(rods[0::2], rods[1::2], atol=1e-12)  # a parallelogram's rods are parallel
    spacing = np.linalg.norm(parts["platform"][0::2] - parts["platform"][1::2], axis=1)
    np.testing.assert_allclose(spacing, model.spec.value("rod", "spacing"), rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(parts["elbow"] - parts["base"], axis=1), model.spec.value("arm", "length"),
                               rtol=1e-12)
