"""The root trackers of report section 3.1.2 (newton, first_order, nearest_neighbour, newton_with_fallback).

Answers known independently: Newton's loop-closure error is round-off; the first-order method's drift
scales with the integrator's tolerance (it is the integration error of the dependents); nearest-neighbour
lands on Newton's branch sample by sample and stops at the same singularity; the fallback recovers
runs in which Newton alone fails.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import InputError, SpecError
from srspm_ctrl.simulation.free_fall import simulate_free_fall
from srspm_ctrl.simulation.integrators import IntegratorSettings

HOME = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])


def fall(model, tracker, duration=0.6, output_steps=30, rtol=1e-8, **options):
    return simulate_free_fall(model, HOME, space="actuator", tracker=tracker, duration=duration,
                              output_steps=output_steps, integrator=IntegratorSettings(rtol=rtol, atol=rtol * 1e-2),
                              **options)


def test_first_order_drift_shrinks_with_the_integrator_tolerance(srspm):
    # sparse output so that the step-size controller, not the output grid, sets the steps
    drifts = [fall(srspm, "first_order", duration=0.5, output_steps=2, rtol=rtol).summary["e1_max"]
              for rtol in (1e-5, 5e-6, 1e-6)]
    assert drifts[0] > drifts[1] > drifts[2] > 1e-9  # halving the tolerance shrinks it; it is there
    assert 3.0 < drifts[0] / drifts[2] < 30.0  # about in proportion (measured: 10.2)


def test_nearest_neighbour_follows_newtons_branch_to_the_singularity(srspm):
    newton, nearest = fall(srspm, "newton"), fall(srspm, "nearest_neighbour")
    assert newton.summary["e1_max"] <= 1e-14
    assert nearest.summary["e1_max"] <= 1e-11  # the branch search closes the loops to its tolerance
    assert (newton.status, nearest.status) == ("stopped", "stopped")
    assert np.nanmax(np.abs(nearest.series["x"] - newton.series["x"])) <= 1e-9  # the same branch throughout
    assert abs(nearest.summary["stop"]["detected_at_s"] - newton.summary["stop"]["detected_at_s"]) <= 1e-5
    assert nearest.summary["branch_searches"] >= 6 * nearest.summary["steps"]  # every stage searched


def test_the_fallback_recovers_a_run_newton_alone_loses(srspm):
    # one Newton iteration allowed: a stage whose start is not within reach of one step fails
    crippled = {"fk_max_iter": 1, "fk_compiled": False}
    alone = fall(srspm, "newton", duration=0.05, output_steps=5, **crippled)
    rescued = fall(srspm, "newton_with_fallback", duration=0.05, output_steps=5, **crippled)
    reference = fall(srspm, "newton", duration=0.05, output_steps=5)
    assert alone.status == "failed" and "did not converge" in alone.message
    assert rescued.status == "completed" and rescued.summary["branch_fallbacks"] > 0
    assert np.max(np.abs(rescued.series["x"] - reference.series["x"])) <= 1e-9
    # with Newton working, the fallback is never needed and changes nothing
    plain = fall(srspm, "newton_with_fallback", duration=0.05, output_steps=5)
    assert plain.summary["branch_fallbacks"] == 0
    assert np.max(np.abs(plain.series["x"] - reference.series["x"])) == 0.0


def test_the_old_key_is_refused_with_its_new_name():
    spec = sc.load_scenario("freefall_actuator")
    with pytest.raises(SpecError) as info:
        spec.with_changes({"kinematics.method": "newton"})
    assert "tracker" in str(info.value)
    with pytest.raises(InputError, match="tracker"):
        simulate_free_fall(sc.load_model("srspm"), HOME, fk_method="newton")


@pytest.mark.parametrize("controller", ["computed_torque", "mpc"])
def test_controllers_take_any_tracker_and_the_estimates_agree(controller):
    spec = sc.load_scenario("circle").with_changes({"duration": 0.1, "controller.type": controller,
                                                   "outputs.plots": False})
    runs = {t: sc.run_scenario(spec.with_changes({"tracker": t}), progress=False)
            for t in ("newton", "newton_with_fallback", "nearest_neighbour", "first_order")}
    assert all(r.status == "completed" for r in runs.values())
    x = runs["newton"].series["x"]
    for exact in ("newton_with_fallback", "nearest_neighbour"):  # the same poses, so the same loop
        assert np.max(np.abs(runs[exact].series["x"] - x)) <= 1e-9
    assert runs["newton_with_fallback"].summary["branch_fallbacks"] == 0
    drift = runs["first_order"].summary["fk_drift_max"]
    assert 1e-8 < drift < 1e-2  # the Euler closure drifts, but stays an estimate
    assert runs["nearest_neighbour"].summary["tracker"] == "nearest_neighbour"


def test_tracking_tracker_keys_must_agree_and_need_an_fk_controller():
    spec = sc.load_scenario("circle")
    with pytest.raises(SpecError) as info:
        spec.with_changes({"tracker": "first_order", "controller.tracker": "newton"})
    assert info.value.key == "tracker"
    assert spec.with_changes({"controller.tracker": "first_order"}).parts["controller_settings"].tracker == "first_order"
