"""Every controller on every lower-mobility family: the loop closes in the task's own coordinates.

Each family's shipped tracking scenario, run again (shortened) with each controller in its place: the
reference is the scenario's, the plant the model itself, so a law that is right for a task of fewer than
six coordinates tracks it; computed torque's figures are the scenarios' own tests'. Measured worst cases
(this machine) in comments.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.control import ComputedTorque
from srspm_ctrl.scenarios.base import scenario_from_dict
from srspm_ctrl.trajectories.builtin import hold

SCENARIOS = {"five_bar": "circle_five_bar", "delta": "pick_place_delta", "prs3": "heave_tilt_prs3",
             "rrr3_planar": "circle_rrr3_planar"}
# the largest error after the settle time each controller is held to (measured in comments); gravity-PD
# cancels gravity only, so it lags by millimetres where computed torque and the MPC track to microns
BOUNDS = {
    ("five_bar", "mpc"): 5e-5,  # measured 6.7e-6 m
    ("five_bar", "gravity_pd"): 5e-3,  # 1.4e-3 m
    ("five_bar", "computed_torque"): 5e-5,  # 5.7e-6 m (in task space: the scenario's own is in actuator space)
    ("prs3", "mpc"): 5e-5,  # 5.8e-6 m
    ("prs3", "gravity_pd"): 5e-3,  # 7.2e-4 m
    ("prs3", "computed_torque"): 5e-5,  # 1.8e-6 m
    ("rrr3_planar", "mpc"): 5e-5,  # 6.1e-6 m
    ("rrr3_planar", "gravity_pd"): 5e-3,  # 9.3e-4 m
    ("rrr3_planar", "computed_torque"): 5e-5,  # 4.0e-6 m
}


@pytest.mark.parametrize("family, controller", sorted(BOUNDS))
def test_each_controller_tracks_a_lower_mobility_task(family, controller):
    base = sc.load_scenario(SCENARIOS[family])
    data = dict(base.source)
    data["controller"] = {"type": controller, "rate": 1000.0, **({"space": "task"} if controller == "computed_torque"
                                                                  else {})}
    result = sc.run_scenario(scenario_from_dict(data), progress=False)
    assert result.completed, result.message
    assert result.summary["max_error_after_settle_m"] <= BOUNDS[(family, controller)]
    if controller == "mpc":
        assert result.summary["mpc_fallbacks"] == 0


def test_the_mpc_plans_the_deltas_stroke_within_its_motors():
    base = sc.load_scenario("pick_place_delta")
    data = dict(base.source)
    data["trajectory"] = dict(data["trajectory"], headroom=0.0)  # planned at the motors' whole torque
    data["controller"] = {"type": "mpc", "rate": 2000.0, "tau_limit": 20.0, "horizon": 20, "step": 0.002}
    result = sc.run_scenario(scenario_from_dict(data), progress=False)
    assert result.completed and result.summary["mpc_fallbacks"] == 0
    assert result.summary["mpc_effort_violation"] == 0.0 and result.summary["clip_count"] > 0  # at the motors' limit
    assert result.summary["max_error_m"] <= 1.5e-3  # measured 0.78 mm at 2 kHz (computed torque at 5 kHz: 0.18 mm)
    # (with the scenario's 5 % headroom: the MPC 0.62 mm, computed torque 0.017 mm)


def test_per_axis_gains_of_a_two_coordinate_task_give_each_axis_its_own_closed_form_error():
    # continuous task-space computed torque on the exact model: e'' + kd e' + kp e = 0 on each axis, so
    # from an offset at rest about a held pose each error is e0 (1 + w t) exp(-w t) with its own w = sqrt(kp)
    # (measured 2.5e-13 m; the gains exchanged between the axes: 1.4e-3 m)
    kp, offset = np.array([400.0, 1600.0]), np.array([0.004, -0.003])
    scenario = sc.load_scenario("circle_five_bar").with_changes({
        "trajectory": {"type": "hold", "pose": [0.0, 0.0, 0.35, 0.0, 0.0, 0.0]}, "duration": 0.4,
        "controller": {"type": "computed_torque", "space": "task", "kp": kp.tolist(), "rate": 0.0},
        "initial.offset": offset.tolist()})
    result = sc.run_scenario(scenario, progress=False)
    assert result.completed, result.message
    w, t = np.sqrt(kp), result.t[:, None]
    expected = offset * (1 + w * t) * np.exp(-w * t)
    np.testing.assert_allclose(result["x"] - result["x_ref"], expected, rtol=0, atol=1e-9)
    assert result.summary["controller"]["kd"] == pytest.approx(2 * w)


@pytest.mark.parametrize("scenario, changes, key, message", [
    ("circle_five_bar", {"controller.kp": [2000.0] * 6}, "controller.kp", "expected one value or 2 (one per actuator)"),
    ("circle_five_bar", {"controller.space": "task", "controller.kp": [1.0, 2.0, 3.0]}, "controller.kp",
     "expected one value or 2 (one per task coordinate (x, z))"),
    ("pick_place_delta", {"controller": {"type": "mpc", "pose_weight": [1.0] * 6}}, "controller.pose_weight",
     "(one per task coordinate (x, y, z)), got 6"),
    ("circle_ups8", {"controller": {"type": "gravity_pd", "stiffness": [1e5] * 6}}, "controller.stiffness",
     "expected one value or 8 (one per actuator), got 6"),
])
def test_a_per_axis_list_of_the_wrong_length_is_refused_naming_the_file_key_and_count(scenario, changes, key, message):
    with pytest.raises(sc.SpecError) as caught:
        sc.load_scenario(scenario).with_changes(changes)
    assert caught.value.key == key and message in str(caught.value) and scenario in str(caught.value)


def test_the_python_api_refuses_a_gain_list_sized_for_another_model_naming_the_argument():
    model = sc.load_model("five_bar")
    reference = hold([0.0, 0.0, 0.35, 0.0, 0.0, 0.0])
    with pytest.raises(sc.InputError, match="one per actuator") as caught:
        ComputedTorque(kp=[2000.0] * 6).setup(model, reference, period=1e-3)
    assert caught.value.argument == "kp"
    controller = ComputedTorque(kp=[2000.0, 3000.0]).setup(model, reference, period=1e-3)
    np.testing.assert_array_equal(controller.gains.kp, [2000.0, 3000.0])
    with pytest.raises(sc.InputError, match="got 3") as caught:
        controller.with_settings(kd=[10.0, 20.0, 30.0])
    assert caught.value.argument == "kd"
    with pytest.raises(sc.InputError, match="puts y at 0.1, which the model holds at 0") as caught:
        ComputedTorque().setup(model, hold([0.0, 0.1, 0.35, 0.0, 0.0, 0.0]), period=1e-3)
    assert caught.value.argument == "reference"
    assert controller.reference.size == 2  # the whole-pose hold, selected: x and z
