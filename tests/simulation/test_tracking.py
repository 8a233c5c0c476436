"""Computed-torque tracking: analytic error dynamics, sampled control, mismatch, failures."""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.control import ComputedTorque, Gains
from srspm_ctrl.errors import KinematicsError
from srspm_ctrl.simulation.integrators import make_integrator
from srspm_ctrl.scenarios.base import load_scenario, run_scenario, scenario_from_dict
from srspm_ctrl.spec import list_resources, scenario_search_path
from srspm_ctrl.simulation.closed_loop import simulate_tracking
from srspm_ctrl.trajectories import circle, lissajous, rectangle

OFFSET = np.array([0.02, -0.01, 0.015, 0.01, -0.01, 0.02])


def _pd_solution(e0, ed0, kp, kd, t):
    """Free response of e'' + kd e' + kp e = 0 per axis (any damping), (N, n)."""
    out = np.empty((len(t), len(e0)))
    for j in range(len(e0)):
        a = np.array([[0.0, 1.0], [-kp[j], -kd[j]]])
        w, v = np.linalg.eig(a)
        coef = np.linalg.solve(v, [e0[j], ed0[j]])
        out[:, j] = np.real((v[0] * coef) @ np.exp(np.outer(w, t)))
    return out


@pytest.mark.parametrize("space", ["task", "actuator"])
def test_continuous_control_error_follows_pd_solution(srspm, space):
    """Exact model, continuous control: the error in the controller's space solves the PD ODE.

    Tolerance 1e-7 of the initial error: the integrator runs at rtol 1e-11 and the FK at 1e-13,
    so the linear error dynamics are reproduced to well below that.
    """
    traj = circle()
    gains = Gains.from_values(kp=[2000, 1500, 2500, 1800, 2200, 1000], kd=[60, 90, 120, 80, 100, 70])
    ctrl = ComputedTorque(kp=list(gains.kp), kd=list(gains.kd), space=space, fk_tol=1e-13, rate=0).setup(srspm, traj)
    x0 = traj(0.0)[0] + OFFSET
    r = simulate_tracking(ctrl, srspm, x0, duration=0.08, integrator=make_integrator("dopri5", rtol=1e-11, atol=1e-13))
    assert r.completed
    if space == "task":
        err = r.series["x_ref"] - r.series["x"]
        xd_ref = np.array([traj(t)[1] for t in r.t])
        ed0 = xd_ref[0] - r.series["xdot"][0]
    else:
        err = r.series["error_theta"]
        vm = srspm.task_functions["velocity_map"]
        act = srspm.mechanism.actuators
        xr, xdr, _ = traj(0.0)
        ed0 = (np.asarray(vm(xr)) @ xdr)[act] - (np.asarray(vm(x0)) @ np.zeros(6))[act]
    expected = _pd_solution(err[0], ed0, gains.kp, gains.kd, r.t)
    assert np.max(np.abs(err - expected)) <= 1e-7 * np.max(np.abs(err[0]))


@pytest.mark.parametrize("make, duration", [(circle, 0.6), (lissajous, 0.6)])
def test_sampled_control_tracks_below_1e4_after_settling(srspm, make, duration):
    traj = make()
    ctrl = ComputedTorque().setup(srspm, traj)
    r = simulate_tracking(ctrl, srspm, traj(0.0)[0] + [0.02, 0.02, 0.02, 0, 0, 0], duration=duration)
    assert r.summary["max_error_after_settle_m"] < 1e-4
    assert r.summary["max_error_m"] == pytest.approx(np.sqrt(3) * 0.02, rel=1e-9)  # at t = 0


def test_gain_report_matches_closed_form():
    rep = Gains.from_values().report()
    wn = np.sqrt(2000.0)
    assert rep["axes"][0]["damping"] == pytest.approx(1.0, abs=1e-6)
    assert rep["axes"][0]["natural_frequency"] == pytest.approx(wn, rel=1e-6)
    assert all(abs(re + wn) < 1e-3 * wn and im == 0 for re, im in rep["poles"])
    # 2 % settling of a critically damped step response: (1 + wn t) e^(-wn t) = 0.02 -> wn t = 5.834
    assert rep["settling_time_s"] == pytest.approx(5.834 / wn, rel=2e-2)
    assert rep["settling_time_s"] < 0.2


def test_rectangle_corners_and_speed(srspm):
    """Corner errors exceed the side errors; halving the lap time increases them (report 7.3)."""
    peaks = []
    for period in (4.0, 2.0):
        traj = rectangle(period=period)
        ctrl = ComputedTorque().setup(srspm, traj)
        corner = 1.0 * period / 3.0  # first corner after 1.0 m of the 3 m lap
        r = simulate_tracking(ctrl, srspm, traj(0.0)[0], duration=corner + 0.25)
        err = r.series["error_m"]
        before = err[(r.t > 0.3) & (r.t < corner - 0.01)]
        after = err[r.t > corner]
        assert np.max(after) > 100 * np.max(before)  # the corner shows
        assert err[-1] < 0.1 * np.max(after)  # and the error recovers along the side
        peaks.append(np.max(after))
    assert peaks[1] > 1.5 * peaks[0]


def test_clipping_is_respected_and_counted(srspm):
    traj = circle()
    limit = 200.0
    ctrl = ComputedTorque(tau_limit=limit).setup(srspm, traj)
    r = simulate_tracking(ctrl, srspm, traj(0.0)[0] + [0.02, 0.02, 0.02, 0, 0, 0], duration=0.05)
    assert np.max(np.abs(r.series["tau"])) <= limit
    assert r.summary["clip_count"] > 0


def test_the_plant_overrides_are_the_plant_the_run_simulated(srspm):
    """Model mismatch: the recorded motion obeys the heavier plant's dynamics, not the controller's model.

    Between control samples the efforts are held, so the velocity change over a period is the
    integral of the plant's forward dynamics under those efforts. Evaluated at the period's
    midpoint with each model, only the overridden (heavier) plant reproduces it.
    """
    scen = load_scenario("circle_payload_mismatch")
    r = run_scenario(scenario_from_dict(dict(scen.data, duration=0.4), file=scen.file), progress=False)
    assert r.completed and r.summary["plant_overrides"]
    plant = sc.load_model(scen.parts["plant_spec"])
    assert plant.spec.value("platform", "mass") == pytest.approx(1.2 * srspm.spec.value("platform", "mass"))
    exact = run_scenario(scenario_from_dict(dict(scen.data, duration=0.4, plant={}), file=scen.file), progress=False)
    gap = np.max(np.abs(r["x"] - exact["x"]))
    assert gap > 1e-6  # the mismatch changes the motion (measured 1.5e-5 m)
    period = 1e-3
    errors = {"plant": [], "model": []}
    for k in range(250, 390, 7):
        x_mid = 0.5 * (r["x"][k] + r["x"][k + 1])
        xd_mid = 0.5 * (r["xdot"][k] + r["xdot"][k + 1])
        dv = (r["xdot"][k + 1] - r["xdot"][k]) / period
        for label, model in (("plant", plant), ("model", srspm)):
            errors[label].append(np.max(np.abs(model.forward_dynamics(x_mid, xd_mid, r["tau"][k]) - dv)))
    assert max(errors["plant"]) < 1e-3 * max(errors["model"])  # midpoint rule O(T^2): measured 7e-6 against 2.4e-2


def test_fk_failure_stops_run_and_keeps_partial(srspm, tmp_path):
    traj = circle()
    ctrl = ComputedTorque(fk_tol=1e-15, fk_max_iter=1).setup(srspm, traj)
    r = simulate_tracking(ctrl, srspm, traj(0.0)[0] + [0.05, 0.05, 0.05, 0, 0, 0], duration=0.2)
    assert r.status == "failed" and "did not converge" in r.message
    assert r.summary["stop"]["reason"] == "KinematicsError"
    r.save(tmp_path)
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "failed"


def test_controller_raises_named_error_directly(srspm):
    traj = circle()
    ctrl = ComputedTorque(fk_tol=1e-15, fk_max_iter=1).setup(srspm, traj)  # one step cannot reach 1e-15 from 5 cm
    theta = srspm.inverse_kinematics(traj(0.0)[0] + 0.05 * np.r_[1, 1, 1, 0, 0, 0])[6:12]
    with pytest.raises(KinematicsError, match="t = 0.25"):
        ctrl.step(ctrl.create_data(), 0.25, theta, np.zeros(6))


@pytest.mark.parametrize("name", sorted(list_resources(scenario_search_path())))
def test_every_shipped_scenario_validates_and_runs_briefly(name, tmp_path):
    scen = load_scenario(name)
    short = dict(scen.data, duration=min(scen.data["duration"] or 0.05, 0.05))
    if scen.kind == "free_fall":
        short["output_steps"] = 5
    r = run_scenario(scenario_from_dict(short, file=scen.file), progress=False)
    assert r.status in ("completed", "limits_exceeded", "stopped")
    assert (r.status == "limits_exceeded") == bool(r.summary.get("exceeded_limits"))
    r.save(tmp_path)
    assert (tmp_path / "summary.json").exists()


@pytest.mark.parametrize(
    "patch, key",
    [
        ({"trajectory": {"type": "spiral"}}, "trajectory.type"),
        ({"trajectory": {"type": "circle", "radius": -1}}, "trajectory.radius"),
        ({"controller": {"kp": [1, 2]}}, "controller.kp"),
        ({"controller": {"space": "joint"}}, "controller.space"),
        ({"plant": {"model_overrides": {"platform": {"mass": 0}}}}, "plant.model_overrides"),
    ],
)
def test_malformed_tracking_scenarios_name_the_key(tmp_path, patch, key):
    base = load_scenario("circle").data
    data = json.loads(json.dumps({k: v for k, v in base.items()}))
    for k, v in patch.items():
        if isinstance(v, dict) and k != "trajectory":
            data[k] = {**data[k], **v}
        else:
            data[k] = v
    data["duration"] = 0.01
    path = tmp_path / "s.yaml"
    import yaml

    path.write_text(yaml.safe_dump(data))
    with pytest.raises(sc.SpecError) as info:
        run_scenario(path, progress=False)
    assert key in str(info.value) and str(path) in str(info.value)


def test_cli_runs_several_tracking_scenarios(tmp_path, capsys):
    files = []
    for name in ("circle", "rectangle_2s"):
        data = dict(load_scenario(name).data, duration=0.05)
        p = tmp_path / f"{name}.yaml"
        import yaml

        p.write_text(yaml.safe_dump(data))
        files.append(str(p))
    assert main(["run", *files, "--out", str(tmp_path / "o"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "max_error_after_settle_m" in out and "rectangle_2s" in out
    s = json.loads((tmp_path / "o" / "circle" / "summary.json").read_text())
    for key in ("scenario", "model", "duration_s", "wall_time_s", "max_error_m", "rms_error_m",
                "max_error_after_settle_m", "controller", "clip_count", "fk_iterations_mean"):
        assert key in s
    api = run_scenario(files[0], progress=False)  # the CLI wrote what the API computes
    for key in ("max_error_m", "rms_error_m", "peak_tau", "final_error_m", "clip_count", "simulated_s"):
        assert s[key] == pytest.approx(api.summary[key], rel=1e-12), key
    assert s["max_error_after_settle_m"] is None  # 0.05 s ends before the 0.2 s settle time: no value, said so
    data = np.load(tmp_path / "o" / "circle" / "result.npz")
    assert list(data.keys())[0] == "t"
    for key in ("x", "x_ref", "tau", "theta"):
        assert data[key].shape[0] == data["t"].shape[0]
    assert (tmp_path / "o" / "circle" / "path.png").exists()


def test_measurement_noise_is_seeded_and_the_same_in_compiled_and_python_periods(srspm):
    # one draw per control sample: the compiled chunks and the Python redo of a period
    # (forced by a single compiled Newton step) read the same stream
    from srspm_ctrl.control import ComputedTorque
    from srspm_ctrl.simulation.closed_loop import simulate_tracking
    from srspm_ctrl.trajectories import circle

    ref = circle(period=1.57)
    x0 = ref(0.0)[0] + [0.02, 0.02, 0.02, 0, 0, 0]

    def run(seed, fk_steps=8, noise=1e-5):
        ctrl = ComputedTorque(fk_steps=fk_steps).setup(srspm, ref)
        return simulate_tracking(ctrl, srspm, x0, duration=0.03, noise_std=noise, noise_seed=seed)

    a, again, other, redone, clean = run(3), run(3), run(4), run(3, fk_steps=1), run(3, noise=0.0)
    assert np.array_equal(a["tau"], again["tau"])
    assert np.max(np.abs(a["tau"] - other["tau"])) > 1e-6 * np.abs(a["tau"]).max()
    assert np.allclose(redone["tau"], a["tau"], rtol=0, atol=1e-8 * np.abs(a["tau"]).max())
    assert np.max(np.abs(a["tau"] - clean["tau"])) > 1e-6 * np.abs(a["tau"]).max()
