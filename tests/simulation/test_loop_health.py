"""A closed loop that has gone unstable stops as failed, early, with the cause in words; a budget bounds every run.

The case: a PD with inverse-dynamics feed-forward whose damping is far too high for its 1 kHz rate
(``K_d T / m`` near 1 on the legs): bounded but violent chattering with efforts in the MN that, before
the health watch, ran 26 s of wall time and reported ``completed``.
"""

import json
from dataclasses import dataclass

import numpy as np
import pytest
import yaml

from srspm_ctrl.control import ComputedTorque
from srspm_ctrl.control.pose_feedback import PoseFeedback, PoseFeedbackSettings
from srspm_ctrl.simulation.closed_loop import simulate_tracking
from srspm_ctrl.simulation.loop_health import stability_growth_rate
from srspm_ctrl.spec import setting
from srspm_ctrl.studies.sweep import run_sweep
from srspm_ctrl.trajectories import circle

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


@dataclass(frozen=True)
class _FeedforwardPDSettings(PoseFeedbackSettings):
    kp: float = setting(2.0e5, "positive", "stiffness [N/m]")
    kd: float = setting(7.0e3, "positive", "damping [N s/m]")


class _FeedforwardPD(PoseFeedback):
    name = "test_feedforward_pd"
    Settings = _FeedforwardPDSettings

    def parameter_values(self):
        return [self.settings.kp, self.settings.kd]

    def law(self, reference, x, theta, thetadot, params):
        tf = self.model.task_functions
        x_d, xdot_d, xddot_d = reference
        return (tf["inverse_dynamics"](x_d, xdot_d, xddot_d) + params[0] * (tf["actuator_coordinates"](x_d) - theta)
                + params[1] * (tf["actuator_jacobian"](x_d) @ xdot_d - thetadot))


def _run(srspm, kd, **options):
    ref = circle(radius=0.4, period=1.57)
    ctrl = _FeedforwardPD(kd=kd).setup(srspm, ref)
    return simulate_tracking(ctrl, srspm, ref(0.0)[0] + np.r_[0.005, 0, 0, 0, 0, 0], duration=1.57, **options)


def test_a_loop_whose_efforts_leave_every_physical_scale_stops_as_unstable(srspm):
    result = _run(srspm, kd=7.0e3)
    assert result.status == "failed" and "closed loop unstable" in result.message and "error grew" in result.message
    stop = result.summary["stop"]
    assert stop["reason"] == "InstabilityError" and stop["cause"] == "effort"
    assert stop["detected_at_s"] < 0.05 and result.summary["simulated_s"] < 0.2  # long before the 1.57 s end
    statics = np.max(np.abs(srspm.inverse_dynamics(srspm.mechanism.home, np.zeros(6), np.zeros(6))))
    assert result.summary["peak_tau"] > 1e4 * statics  # the bound it crossed, 30 N x 1e4
    assert len(result.t) > 10 and result.summary["stability_growth_rate"] > 0  # what it computed is kept
    assert stop["last_accepted_s"] == pytest.approx(result.t[-1]) and stop["last_accepted_s"] <= stop["detected_at_s"]
    # one stop record for every kind of run: a free fall that stops has the same keys (and its pose)
    import srspm_ctrl as sc

    fall = sc.run_scenario(sc.load_scenario("freefall_actuator").with_changes({"outputs.plots": False}), progress=False)
    assert set(fall.summary["stop"]) - set(stop) == {"pose_x", "actuators"}
    fell = fall.summary["stop"]
    assert fall.t[-1] <= fell["last_accepted_s"] <= fell["detected_at_s"]  # the output grid stops before the step
    sane = _run(srspm, kd=1.0e3)
    assert sane.completed and sane.summary["stability_growth_rate"] < 0  # the start error decays


def test_the_integration_work_per_period_is_watched_too(srspm):
    result = _run(srspm, kd=7.0e3, effort_factor=1e12, error_growth=1e12, max_steps_per_period=10)
    assert result.status == "failed" and result.summary["stop"]["cause"] == "steps"
    assert "integration steps in the control period" in result.message


def test_a_run_stops_at_its_wall_clock_budget_keeping_what_it_computed(srspm):
    ref = circle(radius=0.4, period=1.57)
    result = simulate_tracking(ComputedTorque().setup(srspm, ref), srspm, ref(0.0)[0], duration=1.57,
                               max_wall_s=1e-6)
    assert result.status == "failed" and result.summary["stop"]["reason"] == "WallTimeError"
    budget = "max_wall_s = 1e-06 s"  # the message names the budget it met (no time is asserted)
    assert budget in result.message and result.summary["simulated_s"] < 1.57
    assert len(result.t) >= 1


def test_the_growth_rate_is_the_slope_of_the_error_envelope():
    t = np.linspace(0.0, 2.0, 2001)
    for rate in (-3.0, 0.0, 2.5):
        error = 0.01 * np.exp(rate * t) * (1.5 + np.sin(40 * t))  # an oscillation under an exponential envelope
        assert stability_growth_rate(t, error) == pytest.approx(rate, abs=0.25)
    assert stability_growth_rate(t[:2], t[:2]) is None


def test_a_study_gives_each_point_its_wall_clock_budget(tmp_path):
    data = {"name": "budget", "base": "circle", "set": {"duration": 0.4}, "max_wall_s": 1e-6,
            "grid": {"controller.kp": [1000.0, 2000.0]}}
    path = tmp_path / "budget.yaml"
    path.write_text(yaml.safe_dump(data))
    result = run_sweep(path, tmp_path / "out", workers=0, progress=False, plots=False)
    assert [r["status"] for r in result.rows] == ["failed", "failed"]
    key = "max_wall_s"
    assert all(key in r["message"] for r in result.rows)
    summary = json.loads((tmp_path / "out" / "points" / "000000" / "summary.json").read_text())
    assert summary["stop"]["reason"] == "WallTimeError" and summary[key] == 1e-6
