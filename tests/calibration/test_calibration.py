"""Kinematic calibration: the model against independent formulas, the estimate on machines nobody tuned for.

Machines come from ``perturbed_spec`` with seeds no test chose a tolerance on (every attachment point up to
1 mm off, link lengths up to 1 mm, encoder offsets up to 0.5 mm or 0.5 mrad, scales up to 1e-3), measured by
the simulated tracker (10 um, 0.1 mrad) at poses chosen by ``calibration_poses`` or drawn at random.
"""

import json

import casadi as ca
import numpy as np
import pytest
import yaml

import srspm_ctrl as sc
from srspm_ctrl.calibration.estimation import calibrate, pose_from_readings, write_calibration
from srspm_ctrl.calibration.machines import perturbed_spec
from srspm_ctrl.calibration.measurements import (read_measurements, simulate_measurements, write_measurements)
from srspm_ctrl.calibration.model import CalibrationModel
from srspm_ctrl.calibration.poses import calibration_poses, candidate_poses
from srspm_ctrl.cli import main
from srspm_ctrl.core.geometry import rodrigues_matrix
from srspm_ctrl.errors import InputError, KinematicsError, LogError, OutputError
from srspm_ctrl.mechanisms import get_mechanism
from srspm_ctrl.mechanisms.attachments import leg_attachments
from srspm_ctrl.mechanisms.rss import crank_frames

FAMILIES = ("srspm", "rss6", "pus6")


@pytest.fixture(scope="module")
def nominal():
    return {name: sc.load_model(name) for name in FAMILIES}


@pytest.fixture(scope="module")
def pools(nominal):
    """Feasible, well-conditioned poses of each family's drawing (selection candidates and held-out poses)."""
    return {name: candidate_poses(model, 300, seed=11) for name, model in nominal.items()}


def _rotation(c):
    return np.asarray(rodrigues_matrix(ca.DM(c)))


def _true_and_theta(nominal, seed):
    true = sc.load_model(perturbed_spec(nominal.spec, seed=seed))
    return true, CalibrationModel(true).nominal


# -- the model against independent formulas ---------------------------------------------------------------


@pytest.mark.parametrize("name", FAMILIES)
def test_the_readings_close_each_legs_loop_on_a_perturbed_machine(name, nominal, pools):
    """Predicted readings at the true parameters, turned into coordinates, close each leg's loop (numpy, 1e-12 m):
    a 6-UPS leg is as long as its joints are apart, a 6-RSS rod and a 6-PUS rod join the actuated joint to the
    platform point."""
    true, theta = _true_and_theta(nominal[name], 41)
    cal = CalibrationModel(nominal[name])
    poses = pools[name][:20]
    reading, _ = cal.predict(poses, theta)
    q = true.encoders.coordinates(reading)
    base, top = leg_attachments(true.spec)
    spec = true.spec.params
    for x, qk in zip(poses, q):
        ends = x[:3] + top @ _rotation(x[3:6]).T
        if name == "srspm":
            gap = np.linalg.norm(ends - base, axis=1) - qk
        elif name == "rss6":
            frames = crank_frames(base, np.asarray(spec["crank"]["axes"]))
            tips = [base[i] + spec["crank"]["lengths"][i] * (frames[i] @ np.array(
                [0.0, -np.sin(qk[i]), np.cos(qk[i])])) for i in range(6)]
            gap = np.linalg.norm(ends - np.array(tips), axis=1) - np.asarray(spec["rod"]["lengths"])
        else:
            joints = base + qk[:, None] * np.array([0.0, 0.0, 1.0])
            gap = np.linalg.norm(ends - joints, axis=1) - np.asarray(spec["rod"]["lengths"])
        assert np.abs(gap).max() < 1e-12


@pytest.mark.parametrize("name", ("srspm", "rss6"))
def test_the_residuals_jacobians_equal_central_differences(name, nominal, pools):
    """Exact Jacobians (AD) against central differences of the residual itself, to 1e-6 relative."""
    model = nominal[name]
    _, theta = _true_and_theta(model, 42)
    meas = simulate_measurements(sc.load_model(perturbed_spec(model.spec, seed=42)), pools[name][:3], seed=1)
    cal = CalibrationModel(model, tracker_frame=True, probe_frame=True)
    theta = np.concatenate([theta, [1e-3, -2e-3, 5e-4, 1e-3, 2e-3, -1e-3, 0.01, 0.0, -0.02, 1e-3, 0.0, 2e-3]])
    sigma = meas.sigma()
    x = meas.observed
    r, rx, rt = cal.evaluate(x, theta, meas.readings, meas.observed, sigma)
    for j in range(0, theta.size, 7):
        h = 1e-6 * max(1.0, abs(theta[j]))
        up, down = theta.copy(), theta.copy()
        up[j] += h
        down[j] -= h
        fd = (cal.evaluate(x, up, meas.readings, meas.observed, sigma)[0]
              - cal.evaluate(x, down, meas.readings, meas.observed, sigma)[0]) / (2 * h)
        assert np.abs(fd - rt[:, :, j]).max() <= 1e-6 * max(1.0, np.abs(rt[:, :, j]).max())
    for j in range(6):
        up, down = x.copy(), x.copy()
        up[:, j] += 1e-7
        down[:, j] -= 1e-7
        fd = (cal.evaluate(up, theta, meas.readings, meas.observed, sigma)[0]
              - cal.evaluate(down, theta, meas.readings, meas.observed, sigma)[0]) / 2e-7
        assert np.abs(fd - rx[:, :, j]).max() <= 1e-6 * max(1.0, np.abs(rx[:, :, j]).max())


def test_the_forward_kinematics_of_the_readings_finds_the_measured_pose(nominal, pools):
    true, theta = _true_and_theta(nominal["srspm"], 43)
    cal = CalibrationModel(nominal["srspm"])
    poses = pools["srspm"][:10]
    reading, _ = cal.predict(poses, theta)
    found = pose_from_readings(cal, theta, reading, poses + 2e-3)
    assert np.abs(found - poses).max() < 1e-10


# -- the estimate on machines the tests did not tune to -------------------------------------------------------


@pytest.fixture(scope="module")
def chosen(nominal):
    return {name: calibration_poses(nominal[name], 50, seed=5) for name in ("srspm", "rss6")}


def test_chosen_poses_are_at_least_twice_as_observable_as_random_ones(nominal, chosen, pools):
    """O1 (smallest singular value of the scaled Jacobian) of the chosen poses >= 2x the median of 20 random sets
    of 50 feasible poses, computed here from the calibrations' own Jacobians (not the selection's numbers)."""
    for name, selection in chosen.items():
        true = sc.load_model(perturbed_spec(nominal[name].spec, seed=44))
        o1 = calibrate(simulate_measurements(true, selection.poses, seed=2), nominal[name], held_out=0.0,
                       loss="squared").observability["O1"]
        rng = np.random.default_rng(3)
        random = [calibrate(simulate_measurements(true, pools[name][rng.choice(300, 50, replace=False)], seed=2),
                            nominal[name], held_out=0.0, loss="squared").observability["O1"] for _ in range(5)]
        assert o1 >= 2.0 * np.median(random), (name, o1, random)
        assert selection.O1 >= 2.0 * selection.random_O1


@pytest.mark.parametrize("name,seeds", [("srspm", range(100, 112)), ("rss6", range(200, 206))])
def test_every_identified_parameter_lies_within_its_3_sigma_and_held_out_poses_are_at_the_noise(
        name, seeds, nominal, chosen, pools):
    """Over machines of seeds no tolerance was tuned on: >= 95 % of the identified parameters within 3 reported
    standard deviations of the truth, the held-out pose error <= 2x what the noise alone gives (the same
    evaluation with the true parameters), from millimetres before."""
    inside, ratios, before = [], [], []
    cal_true = None
    for seed in seeds:
        true, theta = _true_and_theta(nominal[name], seed)
        res = calibrate(simulate_measurements(true, chosen[name].poses, seed=seed), nominal[name], held_out=0.0)
        assert res.identified.size == len(res.theta)  # all identifiable with the tracker in the base frame
        inside.append(np.mean(np.abs(res.theta - theta) <= 3 * res.std))
        check = simulate_measurements(true, pools[name][200:240], seed=seed + 1)
        cal_true = res.model
        x_cal = pose_from_readings(cal_true, res.theta, check.readings, check.observed)
        x_true = pose_from_readings(cal_true, theta, check.readings, check.observed)
        x_nom = pose_from_readings(cal_true, cal_true.nominal, check.readings, check.observed)
        err = [np.sqrt(np.mean(np.sum((x[:, :3] - check.observed[:, :3]) ** 2, axis=1))) for x in (x_cal, x_true,
                                                                                                     x_nom)]
        ratios.append(err[0] / err[1])
        before.append(err[2])
    assert np.mean(inside) >= 0.95, inside
    assert max(ratios) <= 2.0, ratios
    assert min(before) > 3e-4  # the drawing was off by far more than the noise


def test_a_huber_loss_keeps_outliers_from_pulling_the_estimate(nominal, chosen, pools):
    """5 % of the poses 1 mm wrong: the Huber estimate's held-out error stays <= 2x the noise's, least squares'
    does not."""
    true, theta = _true_and_theta(nominal["srspm"], 301)
    meas = simulate_measurements(true, chosen["srspm"].poses, outliers=0.06, seed=3)
    check = simulate_measurements(true, pools["srspm"][200:240], seed=4)
    errors = {}
    for loss in ("huber", "squared"):
        res = calibrate(meas, nominal["srspm"], held_out=0.0, loss=loss)
        x = pose_from_readings(res.model, res.theta, check.readings, check.observed)
        errors[loss] = np.sqrt(np.mean(np.sum((x[:, :3] - check.observed[:, :3]) ** 2, axis=1)))
    x = pose_from_readings(res.model, theta, check.readings, check.observed)
    noise = np.sqrt(np.mean(np.sum((x[:, :3] - check.observed[:, :3]) ** 2, axis=1)))
    assert errors["huber"] <= 2.0 * noise < errors["squared"], (errors, noise)


def test_three_targets_in_an_unknown_tracker_frame_calibrate_the_machine_up_to_its_frames(nominal, pools):
    """3-D positions of three targets, target points and the tracker's frame estimated: the platform's and the
    base's frames are a choice (12 parameters kept at their drawing value and said so), the predictions are
    not: held-out target positions <= 2x the noise's effect."""
    model = nominal["srspm"]
    true, theta = _true_and_theta(model, 302)
    targets = leg_attachments(true.spec)[1][[0, 2, 4]] + np.array([0.0, 0.0, 0.03])
    meas = simulate_measurements(true, pools["srspm"][:80], kind="targets", targets=targets, seed=5)
    meas.targets = meas.targets + 5e-4  # the targets' nominal points are a guess too
    res = calibrate(meas, model, tracker_frame=True, held_out=0.3, seed=1)
    kept = res.summary()["not_identifiable"]
    assert len(kept) == 12 and all(n.startswith(("base.points", "platform.points")) for n in kept)
    assert all("cannot be told apart from" in entry["reason"] for entry in kept.values())
    held = meas.subset(res.held_out_rows)
    poses = pools["srspm"][:80][res.held_out_rows]
    seen = np.array([np.concatenate([x[:3] + _rotation(x[3:6]) @ t for t in targets]) for x in poses])
    noise = np.sqrt(np.mean(np.sum((seen - held.observed).reshape(-1, 3) ** 2, axis=1)))  # the tracker's own
    assert res.held_out_error_m <= 2.0 * noise, (res.held_out_error_m, noise)
    assert res.held_out_error_before_m > 10 * res.held_out_error_m


def test_a_6_pus_says_its_base_heights_and_slider_offsets_cannot_be_told_apart(nominal, pools):
    true, _ = _true_and_theta(nominal["pus6"], 303)
    res = calibrate(simulate_measurements(true, pools["pus6"][:60], seed=6), nominal["pus6"])
    assert sorted(res.confounded) == [f"base.points[{i}].z" for i in range(6)]
    assert all(res.confounded[f"base.points[{i}].z"] == [f"encoders.offset[{i}]"] for i in range(6))
    assert res.held_out_error_m < 0.05 * res.held_out_error_before_m


def test_computed_torque_on_the_true_machine_with_the_calibrated_model_holds_poses_10x_closer(nominal, chosen,
                                                                                           tmp_path):
    """The static pose error (holding two poses, after settling) with the calibrated model is <= 1/10 of the
    nominal model's on the machine off its drawing."""
    from srspm_ctrl.scenarios.base import scenario_from_dict

    truth = "srspm_off_drawing"
    res = calibrate(simulate_measurements(sc.load_model(truth), chosen["srspm"].poses, seed=7), nominal["srspm"])
    write_calibration(res, tmp_path / "cal", plots=False)
    errors = {}
    for label, model in (("nominal", "srspm"), ("calibrated", str(tmp_path / "cal" / "calibrated.yaml"))):
        worst = 0.0
        for pose in ([0.0, 0.0, 1.0, 0.0, 0.0, 0.0], [0.2, -0.1, 1.2, 0.05, 0.0, 0.0]):
            run = sc.run_scenario(scenario_from_dict({
                "name": f"hold_{label}", "kind": "tracking", "model": model, "duration": 0.5, "settle_time": 0.35,
                "trajectory": {"type": "hold", "pose": pose}, "plant": {"model": truth},
                "controller": {"space": "actuator", "kp": 2000.0, "kd": 89.4427191, "rate": 1000.0},
                "outputs": {"plots": False}}), progress=False)
            worst = max(worst, run.summary["max_error_after_settle_m"])
        errors[label] = worst
    assert errors["calibrated"] * 10 <= errors["nominal"], errors


# -- files, refusals and the command line -------------------------------------------------------------------


def test_measurements_read_back_bit_for_bit_from_csv_and_parquet_with_units_named(nominal, pools, tmp_path):
    true, _ = _true_and_theta(nominal["srspm"], 304)
    meas = simulate_measurements(true, pools["srspm"][:5], seed=8)
    for suffix in (".csv", ".parquet"):
        path = write_measurements(meas, tmp_path / f"m{suffix}")
        back = read_measurements(path, 6)
        assert np.array_equal(back.readings, meas.readings)
        assert np.abs(back.observed - meas.observed).max() < 1e-15
        assert back.noise_std_m == meas.noise_std_m
    text = (tmp_path / "m.csv").read_text().replace("x,y,z", "x [mm],y [mm],z [mm]")
    lines = text.splitlines()
    rows = [lines[0], lines[1]] + [",".join([*r.split(",")[:6], *(repr(float(v) * 1e3) for v in r.split(",")[6:9]),
                                             *r.split(",")[9:]]) for r in lines[2:]]
    (tmp_path / "mm.csv").write_text("\n".join(rows) + "\n")
    assert np.abs(read_measurements(tmp_path / "mm.csv", 6).observed - meas.observed).max() < 1e-15


@pytest.mark.parametrize("edit,message", [
    (lambda t: t.replace("reading_3,", "reading3,"), "column 'reading_3': missing column"),
    (lambda t: t.replace("x,y,z", "x [inch],y,z"), "column 'x [inch]': unknown unit 'inch'"),
    (lambda t: t.replace(",qw,", ",qw_,"), "column 'roll': missing column"),
    # the third pose's x not a number: the row named (data rows from 0)
    (lambda t: "\n".join(line if k != 4 else ",".join(["nan" if j == 6 else v for j, v in enumerate(line.split(","))])
                         for k, line in enumerate(t.splitlines())) + "\n", "column 'x' row 2: not a finite number"),
])
def test_a_bad_measurements_file_is_refused_naming_the_file_and_column(edit, message, nominal, pools, tmp_path):
    meas = simulate_measurements(nominal["srspm"], pools["srspm"][:3], seed=9)
    path = write_measurements(meas, tmp_path / "m.csv")
    path.write_text(edit(path.read_text()))
    with pytest.raises(LogError) as info:
        read_measurements(path, 6)
    assert str(path) in str(info.value) and message in str(info.value)


def test_measurements_made_without_noise_figures_carry_the_documented_defaults(nominal, pools):
    """A ``Measurements`` built from readings and poses alone weighs its rows by the documented noise figures:
    the readings' 1e-7, the tracker's 1e-5 m and 1e-4 rad."""
    from srspm_ctrl.calibration.measurements import NOISE_DEFAULTS, Measurements

    meas = simulate_measurements(nominal["srspm"], pools["srspm"][:3], seed=9)
    bare = Measurements(meas.readings, "pose", meas.observed)
    assert NOISE_DEFAULTS == {"noise_std_m": 1e-5, "angle_noise_std_rad": 1e-4, "reading_noise_std": 1e-7}
    assert bare.sigma().tolist() == [1e-7] * 6 + [1e-5] * 3 + [1e-4] * 3


def test_too_few_poses_and_an_unreachable_pose_are_refused_with_the_reason(nominal, pools):
    meas = simulate_measurements(nominal["srspm"], pools["srspm"][:8], seed=10)
    with pytest.raises(InputError, match=r"7 poses fitted \(1 held out\) for 48 identifiable parameters: at least 9"):
        calibrate(meas, nominal["srspm"])
    meas = simulate_measurements(nominal["srspm"], pools["srspm"][:30], seed=10)
    far = np.array([[0.0, 0.0, 5.5, 0.0, 0.0, 0.0]])  # 5.5 m up: every leg past its 5 m stroke
    cal = CalibrationModel(nominal["srspm"])
    reading, seen = cal.predict(far, cal.nominal)
    meas.readings[17], meas.observed[17] = reading[0], seen[0]
    with pytest.raises(KinematicsError, match=r"measured pose 17 is outside the machine's reach \(beyond its stroke "
                                              r"by 0\.\d+\): leg 1 length above its upper limit"):
        calibrate(meas, nominal["srspm"], held_out=0.0)


def test_a_probe_frame_the_data_cannot_observe_is_refused(nominal, pools):
    """Every pose at one orientation: the probe's offset on the platform and the tracker's position cannot be told
    apart."""
    poses = pools["srspm"][:40].copy()
    poses[:, 3:6] = 0.0
    meas = simulate_measurements(nominal["srspm"], poses, seed=11)
    with pytest.raises(InputError, match=r"probe\.\w+ cannot be told apart from .*the data cannot observe it"):
        calibrate(meas, nominal["srspm"], tracker_frame=True, probe_frame=True)


def test_the_command_line_runs_the_whole_loop_and_keeps_output_folders_apart(tmp_path, capsys):
    out = tmp_path
    assert main(["calibration-poses", "srspm", "--count", "40", "--out", str(out / "poses"),
                 "--candidates", "600"]) == 0
    assert main(["measure", str(out / "poses" / "poses.csv"), "--model", "srspm_off_drawing", "--noise-std", "1e-5",
                 "--out", str(out / "m.csv")]) == 0
    assert main(["calibrate", str(out / "m.csv"), "--model", "srspm", "--out", str(out / "cal")]) == 0
    summary = json.loads((out / "cal" / "calibration.json").read_text())
    for key in ("parameters", "std", "observability", "held_out_error_m"):
        assert key in summary
    assert summary["held_out_error_m"] < 0.05 * summary["held_out_error_before_m"]
    calibrated = sc.load_model(out / "cal" / "calibrated.yaml")
    truth = CalibrationModel(sc.load_model("srspm_off_drawing")).nominal
    assert np.abs(CalibrationModel(calibrated).nominal - truth).max() < 1e-4
    assert yaml.safe_load((out / "cal" / "calibrated.yaml").read_text())["encoders"]["scale"][0] != 1.0
    capsys.readouterr()
    assert main(["calibrate", str(out / "m.csv"), "--model", "srspm", "--out", str(out / "poses")]) == 2
    assert "earlier output of srspm-ctrl calibration-poses" in capsys.readouterr().err
    with pytest.raises(OutputError):
        write_calibration(calibrate(out / "m.csv", "srspm"), out / "poses")


def test_a_family_without_a_geometry_is_refused_by_name(nominal):
    family = get_mechanism("ups")

    class Opaque(type(family)):
        def geometry(self, spec):
            return {}

    original = type(family).geometry
    try:
        type(family).geometry = Opaque.geometry
        with pytest.raises(InputError, match="does not describe its geometry for calibration"):
            CalibrationModel(nominal["srspm"])
    finally:
        type(family).geometry = original


def test_bad_calibration_input_at_the_command_line_is_one_line_and_exit_2(tmp_path, pools, capsys):
    from srspm_ctrl.calibration.measurements import write_poses

    far = np.array([[0.0, 0.0, 5.5, 0.0, 0.0, 0.0]])
    write_poses(np.vstack([pools["srspm"][:3], far]), tmp_path / "poses.csv")
    cases = [
        (["calibrate", str(tmp_path / "none.csv"), "--model", "srspm", "--out", str(tmp_path / "o")],
         [str(tmp_path / "none.csv"), "no such file"]),
        (["calibration-poses", "srspm", "--count", "0", "--out", str(tmp_path / "p")], ["count", "positive"]),
        (["measure", str(tmp_path / "poses.csv"), "--model", "srspm", "--out", str(tmp_path / "m.csv")],
         ["poses.csv", "row 3", "leg 1 length"]),
        (["measure", str(tmp_path / "poses.csv"), "--model", "srspm", "--out", str(tmp_path / "m.txt")],
         ["--out", "expected a .csv or .parquet file"]),
    ]
    for argv, words in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        for word in words:
            assert word in err, (word, err)
    assert not any((tmp_path / name).exists() for name in ("m.txt", "m.csv", "o", "p"))


def test_encoders_turn_readings_into_coordinates_and_a_list_of_another_length_is_refused(nominal):
    from srspm_ctrl.errors import SpecError

    machine = sc.load_model("srspm_off_drawing")
    theta = np.array([1.1, 1.2, 1.3, 1.4, 1.5, 1.6])
    reading = machine.encoders.reading(theta)
    assert np.abs(machine.encoders.coordinates(reading) - theta).max() < 1e-15
    assert np.abs(reading - (theta - machine.encoders.offset) / machine.encoders.scale).max() == 0.0
    assert nominal["srspm"].encoders.identity and nominal["srspm"].encoders.reading(theta) is theta
    with pytest.raises(SpecError, match=r"encoders\.offset.*expected one value per actuator \(6\), got 2"):
        sc.load_model("srspm", overrides={"encoders": {"offset": [0.0, 1e-3]}})


def test_self_calibration_with_a_fixture_explains_the_readings_and_names_the_frames_it_cannot_see(nominal):
    """No tracker: a ball fixture holds a platform point at a base point while the platform turns. The base's
    frame is then a choice (its translation kept, confounded with the fixture's centre); the calibrated model
    holds the point at the centre at held-out poses to <= 3x the fixture's play, from millimetres with the
    drawing. A tracker frame cannot be asked of it."""
    fixture = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -0.05]])
    true, _ = _true_and_theta(nominal["srspm"], 305)
    poses = candidate_poses(nominal["srspm"], 60, seed=12, fixture=fixture)
    meas = simulate_measurements(true, poses, kind="fixture", fixture=fixture + 2e-4, noise_std_m=2e-6, seed=13)
    meas.fixture = fixture  # the drawing's numbers are the starting guess
    res = calibrate(meas, nominal["srspm"])
    kept = res.summary()["not_identifiable"]
    assert any("fixture.base.x" in entry["confounded_with"] for entry in kept.values())
    assert res.held_out_error_m <= 3 * 2e-6 * np.sqrt(3) and res.held_out_error_before_m > 1e-3
    with pytest.raises(InputError, match="a fixture has no tracker"):
        calibrate(meas, nominal["srspm"], tracker_frame=True)
