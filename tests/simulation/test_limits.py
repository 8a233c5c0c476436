"""Every limit watched on every run kind: the ratios against numbers recomputed from the series and the model
file by hand, the status and the warning, and a fall that ends on its stroke."""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.simulation.limits import limits_status, watch_limits

SCREW_GAIN = 2 * np.pi * 1.0 / 0.010  # srspm_electric: ratio 1, lead 10 mm [rad/m]
TORQUE_CONSTANT, CURRENT_LIMIT, SPEED_LIMIT = 0.9, 20.0, 628.0  # srspm_electric's motor


def test_the_ratios_are_the_peaks_over_the_limits_written_in_the_model_file():
    model = sc.load_model("srspm_electric")
    times = np.linspace(0.0, 1.0, 5)
    thetadot = np.zeros((5, 6))
    thetadot[3, 4] = -1.2  # [m/s]: 1.2 G rad/s at the motor of actuator 5, at t = 0.75 s
    tau = np.zeros((5, 6))
    tau[1, 2] = 4000.0  # [N]
    watched = watch_limits(model, times, tau=tau, thetadot=thetadot, effort_limit=np.full(6, 5000.0))
    speed = watched["motor_speed_limit_ratio"]
    assert speed.ratio == pytest.approx(1.2 * SCREW_GAIN / SPEED_LIMIT, rel=1e-12)
    assert (speed.actuator, speed.time_s) == (5, 0.75) and speed.exceeded
    current = watched["current_limit_ratio"]
    assert current.ratio == pytest.approx(4000.0 / (SCREW_GAIN * TORQUE_CONSTANT) / CURRENT_LIMIT, rel=1e-12)
    assert not current.exceeded
    assert watched["effort_limit_ratio"].ratio == pytest.approx(0.8, rel=1e-12)
    assert "actuator_speed_limit_ratio" not in watched  # no plan: that limit does not apply
    summary, status, message = limits_status({}, "completed", "", watched)
    assert status == "limits_exceeded" and summary["exceeded_limits"] == [speed.sentence()]
    assert "motor speed" in message and f"{1.2 * SCREW_GAIN:.4g} rad/s against 628 rad/s" in message
    assert summary["actuator_speed_limit_ratio"] is None
    # a failed run keeps its status and its message; the exceeded limit is still listed
    summary, status, message = limits_status({}, "failed", "diverged", watched)
    assert (status, message) == ("failed", "diverged") and len(summary["exceeded_limits"]) == 1


def test_a_command_clipped_at_its_limit_is_not_exceeded():
    model = sc.load_model("srspm")
    watched = watch_limits(model, np.arange(3.0), tau=np.full((3, 6), 1000.0), effort_limit=1000.0)
    assert watched["effort_limit_ratio"].ratio == 1.0 and not watched["effort_limit_ratio"].exceeded
    assert "motor_speed_limit_ratio" not in watched and "current_limit_ratio" not in watched  # ideal actuators


def test_a_tracking_run_names_the_motor_speed_it_exceeded():
    result = sc.run_scenario(sc.load_scenario("circle_electric").with_changes({"duration": 0.1,
                                                                               "outputs.plots": False}),
                             progress=False)
    s = result.summary
    # the leg rates from the recorded leg lengths by differences (an independent estimate of theta_dot)
    rates = np.gradient(result.series["theta"], result.t, axis=0)
    by_hand = SCREW_GAIN * np.max(np.abs(rates)) / SPEED_LIMIT
    assert s["motor_speed_limit_ratio"] == pytest.approx(by_hand, rel=0.02)
    assert s["motor_speed_limit_ratio"] > 1.0 and result.status == "limits_exceeded" and result.completed
    assert any(line.startswith("motor speed") for line in s["exceeded_limits"])
    assert s["current_limit_ratio"] == pytest.approx(
        np.max(np.abs(result.series["tau"])) / (SCREW_GAIN * TORQUE_CONSTANT) / CURRENT_LIMIT, rel=1e-12)


def test_an_inverse_dynamics_run_against_a_lowered_speed_limit():
    spec = sc.load_scenario("heave_rss6_electric").with_changes({"outputs.plots": False})
    base = sc.run_scenario(spec, progress=False)
    peak = 50.0 * np.max(np.abs(base.series["thetadot"]))  # gear ratio 50 (rss6_electric)
    assert base.status == "completed" and base.summary["motor_speed_limit_ratio"] < 1.0
    speed_limit = sc.load_model("rss6_electric").actuation.speed_limit
    assert base.summary["motor_speed_limit_ratio"] == pytest.approx(peak / speed_limit, rel=1e-12)
    slow = spec.with_changes({"model_overrides": {"actuators": {"motor": {"speed_limit": peak / 1.49}}}})
    result = sc.run_scenario(slow, progress=False)
    assert result.status == "limits_exceeded" and result.summary["motor_speed_limit_ratio"] == pytest.approx(1.49)
    # the currents through the gear, friction included, against the drives' limit
    current = np.max(np.abs(result.series["tau_drive"])) / 50.0 / 0.9
    assert result.summary["current_limit_ratio"] == pytest.approx(current / result.summary["current_limit_A"])


def test_tracking_a_time_optimal_plan_is_watched_against_the_limits_it_was_planned_under(monkeypatch):
    monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "off")  # 0.1 s on the virtual machine: no loop to compile for it
    spec = sc.load_scenario("lissajous_time_optimal").with_changes({"duration": 0.1, "outputs.plots": False,
                                                                    "trajectory.grid": 100})
    result = sc.run_scenario(spec, progress=False)
    by_hand = np.max(np.abs(result.series["tau"])) / 1000.0  # limits: {tau: 1000.0}
    assert result.summary["effort_limit_ratio"] == pytest.approx(by_hand, rel=1e-12)
    assert (result.status == "limits_exceeded") == (by_hand > 1 + 1e-9)


def test_the_cli_warns_and_strict_limits_fails(tmp_path, capsys):
    scenario = tmp_path / "fast.yaml"
    scenario.write_text("name: fast\nkind: inverse_dynamics\ndescription: too fast for the motors\n"
                        "model: rss6_electric\nmodel_overrides: {actuators: {motor: {speed_limit: 10.0}}}\n"
                        "trajectory: {type: rest_to_rest, start: [0, 0, 0.3, 0, 0, 0], end: [0, 0, 0.4, 0, 0, 0],"
                        " profile: quintic}\nmax_acceleration_g: 0.8\noutputs: {plots: false}\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "warning: fast: motor speed (the drives' speed_limit)" in err and "against 10 rad/s" in err
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["status"] == "limits_exceeded"
    assert main(["run", str(scenario), "--out", str(tmp_path / "b"), "--quiet", "--strict-limits"]) == 1


def test_a_free_fall_that_ends_on_its_stroke_is_stopped_not_failed(tmp_path, monkeypatch):
    # the reference free fall reaches 0.599 m of leg: a stroke that starts at 0.8 m is met on the way down
    monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "off")  # a model of its own: nothing worth compiling for one fall
    spec = sc.load_scenario("freefall").with_changes({"model_overrides": {"limits": {"actuator": [0.8, 5.0]}},
                                                      "outputs.plots": False})
    result = sc.run_scenario(spec, progress=False)
    assert result.status == "stopped" and "leg" in result.message
    assert result.summary["stop"]["reason"] == "LimitError"
    assert np.min(result.series["theta"]) >= 0.8 - 1e-9
    scenario = tmp_path / "stroke.yaml"
    scenario.write_text(spec.file.read_text() + "\nmodel_overrides: {limits: {actuator: [0.8, 5.0]}}\n")
    assert main(["run", str(scenario), "--out", str(tmp_path / "x"), "--quiet", "--no-plots"]) == 0
    assert json.loads((tmp_path / "x" / "summary.json").read_text())["status"] == "stopped"


def test_actuator_rates_are_the_jacobian_times_the_pose_rates():
    from srspm_ctrl.simulation.limits import actuator_rates

    model = sc.load_model("srspm")
    rng = np.random.default_rng(3)
    x = model.mechanism.home + rng.uniform(-0.05, 0.05, (4, 6))
    xdot = rng.normal(size=(4, 6))
    by_jacobian = np.array([np.asarray(model.task_functions["actuator_jacobian"](p), float) @ v
                            for p, v in zip(x, xdot)])
    assert np.abs(actuator_rates(model, x, xdot) - by_jacobian).max() <= 1e-12
    assert actuator_rates(model, np.zeros((0, 6)), np.zeros((0, 6))).shape == (0, 6)
