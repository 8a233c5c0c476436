"""`compare` on the lower-mobility families: the extended model's two mappings side by side, and every root
tracker, each stopping where the machine does (its limit), none failing."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.dynamics.checks import energy_drift_pct
from srspm_ctrl.studies.formulations import available_formulations, compare
from srspm_ctrl.studies.root_tracking import compare_root_tracking


def test_a_deltas_fall_in_its_two_mappings_stops_at_the_same_arm_limit_on_the_same_path(tmp_path):
    model = sc.load_model("delta")
    assert available_formulations(model) == ("extended_task", "extended_actuator")
    runs = compare(model, tmp_path / "c", duration=0.4, output_steps=40, plots=False)
    task, actuator = (r.entry for r in runs)
    assert task["coordinates"] == 3 and task["constraints"] == 0
    assert actuator["coordinates"] == 3 and actuator["constraints"] == model.n_q - 3
    for entry in (task, actuator):  # the plate falls until arm 1 passes 1.5 rad (measured 0.2592 s both)
        assert entry["status"] == "stopped" and "arm 1 angle" in entry["message"]
        assert entry["energy_drift_pct"] < 1e-6  # measured 2.4e-8 %
    assert abs(task["simulated_s"] - actuator["simulated_s"]) < 1e-3
    both = min(len(runs[0].t), len(runs[1].t))
    np.testing.assert_allclose(runs[0].series["x"][:both], runs[1].series["x"][:both], rtol=0, atol=1e-8)
    with pytest.raises(sc.InputError, match="configuration: not for this model") as info:
        compare(model, formulations=["configuration"])
    assert info.value.argument == "formulations"
    assert available_formulations(sc.load_model("ups8")) == ("extended_task",)  # its actuators are redundant


def test_the_nearest_branch_tracker_stops_at_the_stroke_with_newton_instead_of_failing_there():
    entries = compare_root_tracking(sc.load_model("delta"), trackers=("newton", "nearest_neighbour"), duration=0.4,
                                    output_steps=20, angular_velocity=True, drift_study=False, plots=False)
    newton, nearest = entries["newton"], entries["nearest_neighbour"]
    assert newton["status"] == nearest["status"] == "stopped"
    assert nearest["max_pose_difference_from_newton"] <= 1e-9  # measured 4e-13
    assert set(entries) == {"newton", "nearest_neighbour"}  # no body of a Delta declares three points


def test_an_energy_that_starts_at_zero_drifts_against_its_largest_value_and_a_still_one_not_at_all():
    np.testing.assert_array_equal(energy_drift_pct([0.0, 0.0, 0.0]), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(energy_drift_pct([0.0, 1e-3, -2e-3]), [0.0, 50.0, -100.0])
    np.testing.assert_allclose(energy_drift_pct([2.0, 2.02]), [0.0, 1.0])
