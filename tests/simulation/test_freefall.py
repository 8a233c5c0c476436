"""Free fall of the SRSPM (docs/conventions.md) in both mapped models, and the CLI end to end."""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.analysis.atlas import Atlas
from srspm_ctrl.cli import main
from srspm_ctrl.simulation.free_fall import simulate_free_fall
from srspm_ctrl.simulation.integrators import make_integrator
from support import HOME



@pytest.fixture(scope="module")
def task_fall(srspm):
    return simulate_free_fall(srspm, HOME, duration=1.0, output_steps=100)


def test_task_space_free_fall_is_consistent(task_fall):
    s = task_fall.summary
    assert task_fall.completed and len(task_fall.t) == 101
    # the task-space model closes the loops by IK: e1..e3 sit at round-off (measured 1e-15 .. 4e-14)
    assert s["e1_max"] < 1e-13 and s["e2_max"] < 1e-12 and s["e3_max"] < 1e-11
    # energy is conserved to the integrator's tolerance (rtol 1e-10; measured 2.5e-8 %)
    assert s["energy_drift_pct"] < 1e-6
    # it passes through the base plane (report Fig. 6.3)
    assert s["z_final_m"] < 0


def test_free_fall_xy_drift_comes_from_axial_inertia_only(srspm):
    """The mechanism is 3-fold symmetric except for the universal joints' axes, which enter
    only through the legs' axial inertia: the x, y excursion scales with it and vanishes with it."""
    spec = srspm.spec
    excursions = []
    for k in (1.0, 1e-6):
        ov = {part: {"inertia": list(spec.array(part, "inertia") * [1, 1, k])} for part in ("cylinder", "piston")}
        m = sc.load_model(spec, overrides=ov)
        r = simulate_free_fall(m, HOME, duration=0.4, output_steps=20)
        excursions.append(r.summary["xy_excursion_m"])
    assert excursions[0] > 1e-7  # measured 8.8e-6 m over 0.4 s
    assert excursions[1] == pytest.approx(1e-6 * excursions[0], rel=1e-2, abs=1e-15)


def test_actuator_space_stops_at_gain_singularity(srspm, tmp_path):
    r = simulate_free_fall(srspm, HOME, duration=1.0, output_steps=100, space="actuator",
                           singularity_measure="rcond", singularity_threshold=1e-3)
    assert r.status == "stopped" and "singularity" in r.message
    stop = r.summary["stop"]
    assert 0.4 < stop["detected_at_s"] < 0.7  # the platform nears the base plane
    assert stop["measure"] < 1e-3 and stop["pose_x"][2] < 0.1
    assert r.t[-1] <= stop["detected_at_s"] and len(r.t) > 40  # what was computed is kept
    assert r.summary["e1_max"] <= 1e-12 and r.summary["energy_drift_pct"] < 1e-6
    paths = r.save(tmp_path)
    saved = json.loads((tmp_path / "summary.json").read_text())
    assert saved["status"] == "stopped" and saved["stop"]["reason"] == "SingularityError"
    assert list(np.load(paths[1]).keys())[0] == "t"


def test_task_and_actuator_free_fall_agree_before_singularity(srspm, task_fall):
    r = simulate_free_fall(srspm, HOME, duration=0.3, output_steps=30, space="actuator")
    n = len(r.t)
    assert np.allclose(r.series["x"], task_fall.series["x"][:n], rtol=0, atol=1e-10)  # measured 1.8e-11 m


def test_cvodes_option(srspm, task_fall):
    r = simulate_free_fall(srspm, HOME, duration=0.5, output_steps=10,
                           integrator=make_integrator("cvodes", rtol=1e-10, atol=1e-12))
    assert np.allclose(r.series["x"][-1], task_fall.series["x"][50], rtol=0, atol=5e-9)  # measured 9.4e-10 m


def test_cli_runs_free_fall_end_to_end(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "freefall", "freefall_actuator", "--out", str(out), "--quiet"]) == 0
    for name in ("freefall", "freefall_actuator"):
        s = json.loads((out / name / "summary.json").read_text())
        for key in ("scenario", "model", "duration_s", "wall_time_s", "e1_max", "e2_max", "e3_max",
                    "energy_drift_pct"):
            assert key in s
        data = np.load(out / name / "result.npz")
        assert list(data.keys())[0] == "t" and data["x"].shape[1] == 6
        for key in ("e1", "e2", "e3", "e4"):
            assert data[key].shape == data["t"].shape
        assert (out / name / "checks.png").stat().st_size > 10_000
    table = capsys.readouterr().out
    assert "freefall_actuator" in table and "stopped" in table
    # the workspace atlas' gain-type measure at the pose where the root tracker stopped: the matrix the tracker
    # watches, its 2-norm rcond the tracker's (below the threshold), the Frobenius measure within its bounds
    stop = json.loads((out / "freefall_actuator" / "summary.json").read_text())["stop"]
    model = sc.load_model("srspm")
    x = np.array(stop["pose_x"])
    gain = Atlas(model).evaluate(x[None, :])["conditioning"][0, 0]
    q = np.asarray(model.task_functions["inverse_kinematics"](x), dtype=float).ravel()
    matrix = np.asarray(model.system.functions["constraint_jacobian"](q), dtype=float)[:, model.actuator.dependent]
    sv = np.linalg.svd(matrix, compute_uv=False)
    # the stop pose is the last accepted step's, just before the measure crossed the threshold (measured 1.011e-3)
    assert stop["measure"] <= sv[-1] / sv[0] <= stop["threshold"] * 1.05
    assert sv[-1] / sv[0] <= gain <= len(sv) * sv[-1] / sv[0]
    assert gain <= 0.02 < Atlas(model).evaluate(HOME[None, :])["conditioning"][0, 0]  # 0.45 at home


def test_cli_validate_and_list(tmp_path, capsys):
    assert main(["list"]) == 0
    listing = capsys.readouterr().out
    assert "srspm" in listing and "freefall_actuator" in listing
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nmechanism: ups\n")
    assert main(["validate", str(bad)]) == 2
    assert "platform.mass" in capsys.readouterr().err  # the first required key missing (base has two forms)
    assert main(["validate", "scenarios/freefall.yaml", "models/srspm.yaml"]) == 0


def test_cli_failed_run_writes_partial_result(tmp_path, capsys):
    """A Newton tracker that cannot converge stops the run; what was computed is written, exit 1."""
    scen = tmp_path / "s.yaml"
    scen.write_text(
        "name: starved\nkind: free_fall\nmodel: srspm\nspace: actuator\nduration: 0.3\noutput_steps: 30\n"
        "initial: {x: [0, 0, 1.1, 0, 0, 0]}\nkinematics: {tol: 1.0e-15, max_iter: 1}\n"
    )
    out = tmp_path / "o"
    assert main(["run", str(scen), "--out", str(out), "--quiet", "--no-plots"]) == 1
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["stop"]["reason"] == "KinematicsError"
    assert "did not converge" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["srspm", "rss6", "pus6"])
def test_free_fall_matches_pinocchio_plus_scipy(name):
    """The whole pose over the whole motion against an independent simulation (Pinocchio's constraintDynamics in
    SciPy's RK45), from an off-centre, tilted start with rates so that every coordinate moves."""
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    unlimited = {"srspm": {"actuator": None}, "rss6": {"actuator": None, "tip_cone": None, "platform_cone": None},
                 "pus6": {"actuator": None, "base_cone": None, "platform_cone": None}}
    model = sc.load_model(name, overrides={"limits": unlimited[name]})  # the tilted fall would cross the strokes
    x0 = model.mechanism.home + np.r_[0.03, -0.02, 0.01, 0.04, -0.03, 0.05]
    xd0 = np.r_[0.1, -0.05, 0.0, 0.2, 0.1, -0.15]
    duration = {"srspm": 1.0, "rss6": 0.3, "pus6": 0.3}[name]
    theirs = PinocchioOracle(model).simulate_free_fall(x0, xd0, duration=duration, outputs=20)
    ours = simulate_free_fall(model, x0, xd0, duration=duration, output_steps=20)
    assert ours.completed
    assert np.max(np.abs(ours["x"] - theirs["x"])) < 1e-9  # every coordinate, every output (measured 7e-11, 2e-12,
    # 7e-13)
    assert abs(np.ptp(ours["x"][:, 0])) > 1e-3  # the motion is not a pure heave


def test_conditioning_of_a_stack_equals_one_by_one():
    from srspm_ctrl.dynamics.checks import conditioning

    rng = np.random.default_rng(4)
    stack = rng.normal(size=(5, 4, 4))
    stack[2, 0, 0] = np.nan
    for measure in ("rcond", "det"):
        whole = conditioning(stack, measure)
        for i, matrix in enumerate(stack):
            if i == 2:
                assert np.isnan(whole[i])
            else:
                assert whole[i] == pytest.approx(conditioning(matrix, measure), rel=1e-12)
    assert conditioning(np.zeros((3, 3))) == 0.0


def test_progress_bar_waits_a_second_from_the_first_report(monkeypatch):
    # the bar is made before the run (its start-up stays out of the timed run) but its
    # one-second delay counts from the first report, not from its making
    import io
    import sys
    import time

    from srspm_ctrl.scenarios.base import Progress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    bar = Progress(2.0, "demo")
    time.sleep(1.2)  # building and compiling
    bar(0.0)
    bar(0.3)
    assert "demo" not in term.getvalue()
    time.sleep(1.1)
    bar(1.0)
    bar.close()
    assert "demo" in term.getvalue()


def test_compiled_actuator_fall_equals_the_python_root_tracker(srspm):
    """The compiled loop (pose Newton inside the stages, rcond checked stage by stage near the threshold)
    against the Python root tracker it replaces: the same stop, the same samples."""
    common = dict(space="actuator", duration=1.0, output_steps=100, singularity_threshold=1e-3)
    compiled = simulate_free_fall(srspm, HOME, **common)
    python = simulate_free_fall(srspm, HOME, fk_compiled=False, **common)
    assert compiled.status == python.status == "stopped"
    stop_c, stop_p = compiled.summary["stop"], python.summary["stop"]
    assert abs(stop_c["detected_at_s"] - stop_p["detected_at_s"]) < 1e-7  # measured 2.5e-9 s
    assert stop_c["measure"] == pytest.approx(stop_p["measure"], rel=1e-6)
    assert compiled.summary["steps"] == python.summary["steps"]
    assert len(compiled.t) == len(python.t)
    assert np.max(np.abs(compiled["x"] - python["x"])) < 1e-10  # measured 2.3e-12 m
    assert compiled.summary["e1_max"] < 1e-14  # the pose Newton closes the loops exactly (Python tracker: 8e-13)
