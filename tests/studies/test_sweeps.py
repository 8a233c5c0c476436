"""Studies over many runs: the same rows on a Dask cluster as one by one, resume, a killed worker, bad files.

The physics of a point is the scenario's (tested elsewhere); here: a point's row does not depend on
where or with what it ran, nothing is lost, every refusal names the key, the parametric plant
equals the folded one, the sampled-data prediction bounds what the simulations show, and a new
parameter value compiles nothing.
"""

import json
import os
import signal
import threading
import time

import numpy as np
import pytest
import yaml

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.errors import OutputError, SpecError, UnknownKeyError
from srspm_ctrl.studies import sweep as engine
from srspm_ctrl.studies.sweep import read_table, run_sweep
from srspm_ctrl.studies.sweep_spec import sweep_from_dict

PHYSICS = ("max_error_after_settle_m", "max_error_m", "rms_error_m", "final_error_m", "peak_tau", "clip_count",
           "fk_iterations_max", "predicted_spectral_radius")
SHORT = {"duration": 0.4, "trajectory.period": 0.4, "settle_time": 0.2}


def write(tmp_path, name, data):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def gains_study(tmp_path, **extra):
    data = {"name": "gains", "base": "circle", "set": {"controller.kd": None, **SHORT},
            "grid": {"controller.kp": [1000.0, 4000.0, 16000.0], "controller.rate": [250.0, 1000.0]},
            "metrics": ["max_error_after_settle_m", "peak_tau"]}
    data.update(extra)
    return write(tmp_path, data["name"], data)


def rows_by_point(result):
    return {r["point"]: r for r in result.rows}


def test_a_two_worker_cluster_gives_the_in_process_rows_bit_for_bit(tmp_path):
    study = gains_study(tmp_path, task_points=1)  # one point per task: the grouping changes, the rows do not
    serial = run_sweep(study, tmp_path / "serial", workers=0, progress=False, plots=False)
    cluster = run_sweep(study, tmp_path / "cluster", workers=2, progress=False, plots=False)
    assert serial.counts["completed"] == cluster.counts["completed"] == 6
    a, b = rows_by_point(serial), rows_by_point(cluster)
    assert sorted(a) == sorted(b) == list(range(6))
    for i in a:
        for column in ("controller.kp", "controller.rate", "max_error_after_settle_m", "peak_tau", "seed", "status",
                       "final_error_m", "predicted_spectral_radius"):
            assert a[i][column] == b[i][column], (i, column)
    # the written table holds the same values (full precision), and every point its summary
    table = {r["point"]: r for r in read_table(tmp_path / "cluster" / "sweep.csv")}
    assert [table[i]["max_error_after_settle_m"] for i in range(6)] == [a[i]["max_error_after_settle_m"]
                                                                         for i in range(6)]
    for i in range(6):
        summary = json.loads((tmp_path / "cluster" / "points" / f"{i:06d}" / "summary.json").read_text())
        assert summary["max_error_after_settle_m"] == a[i]["max_error_after_settle_m"]


def test_a_point_equals_its_scenario_run_alone(tmp_path):
    """The shared controller and compiled loop give what a fresh run_scenario of the point's mapping gives."""
    study = sweep_from_dict(yaml.safe_load(gains_study(tmp_path).read_text()), file=gains_study(tmp_path))
    result = run_sweep(study, tmp_path / "out", workers=0, progress=False, plots=False)
    point = study.points()[3]
    alone = sc.run_scenario(sc.scenarios.base.scenario_from_dict(study.point_data(point[1], point[2]),
                                                                 file=study.base_file), progress=False)
    row = rows_by_point(result)[3]
    for metric in ("max_error_after_settle_m", "peak_tau", "final_error_m"):
        assert row[metric] == pytest.approx(alone.summary[metric], rel=1e-12, abs=0)


def test_the_parametric_plant_equals_the_folded_plant(tmp_path):
    """Masses as runtime parameters of one compiled plant: the same run as a plant built with those numbers."""
    data = {"name": "payload", "base": "circle_payload_mismatch", "set": SHORT,
            "random": {"samples": 3, "seed": 11, "keys": {
                "plant.model_overrides.platform.mass": {"distribution": "uniform", "low": -0.3, "high": 0.3,
                                                        "relative": True},
                "plant.model_overrides.cylinder.mass": {"distribution": "normal", "mean": 0.0, "std": 0.05,
                                                        "relative": True, "truncate": [-0.1, 0.1]}}}}
    study = sweep_from_dict(data, file=tmp_path / "payload.yaml")
    result = run_sweep(study, tmp_path / "out", workers=0, progress=False, plots=False)
    assert result.counts["completed"] == 3
    masses = [r["plant.model_overrides.platform.mass"] for r in result.rows]
    assert len(set(masses)) == 3 and all(0.244068 * 0.7 <= m <= 0.244068 * 1.3 for m in masses)
    for index, values, seed in study.points():
        alone = sc.run_scenario(sc.scenarios.base.scenario_from_dict(study.point_data(values, seed)), progress=False)
        assert alone.summary["plant_parameters"] is None  # folded numbers
        row = rows_by_point(result)[index]
        # the same arithmetic up to the order of operations: far below the 1e-4 m the mismatch causes
        assert row["max_error_after_settle_m"] == pytest.approx(alone.summary["max_error_after_settle_m"], rel=1e-9)
        assert alone.summary["max_error_after_settle_m"] > 1e-5


def test_a_new_parameter_value_compiles_nothing(tmp_path, monkeypatch):
    study = sweep_from_dict(yaml.safe_load(gains_study(tmp_path).read_text()), file=gains_study(tmp_path))
    plan = engine.plan_sweep(study)  # builds (or loads) what the study needs
    from srspm_ctrl.build import codegen

    calls = {"compile_functions": 0, "build": 0}
    real_compile, real_build = codegen.compile_functions, codegen._build

    def counting_compile(*args, **kwargs):
        calls["compile_functions"] += 1
        return real_compile(*args, **kwargs)

    def counting_build(*args, **kwargs):
        calls["build"] += 1
        return real_build(*args, **kwargs)

    monkeypatch.setattr(codegen, "compile_functions", counting_compile)
    monkeypatch.setattr(codegen, "_build", counting_build)
    for module in ("srspm_ctrl.control.base", "srspm_ctrl.simulation.chunk"):
        monkeypatch.setattr(f"{module}.compile_functions", counting_compile)
    group = next(iter(plan.groups.values()))
    for kp in (1234.5, 7777.0, 31000.0):  # values no study above used
        data = study.point_data({"controller.kp": kp, "controller.rate": 500.0}, 0)
        result = group.prepared.run(group.prepared.check(data))
        assert result.completed and result.summary["compiled_code"] == bool(codegen.find_compiler())
    assert calls == {"compile_functions": 0, "build": 0}


def test_resume_finishes_an_interrupted_study_without_rerunning_its_rows(tmp_path, monkeypatch):
    study = gains_study(tmp_path)
    out = tmp_path / "out"
    real_add = engine.TableWriter.add
    written = []

    def add_then_interrupt(self, row, summary, flush=True):
        real_add(self, row, summary, flush)
        written.append(row["point"])
        if len(written) == 4:
            raise KeyboardInterrupt

    monkeypatch.setattr(engine.TableWriter, "add", add_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(study, out, workers=0, progress=False, plots=False)
    monkeypatch.setattr(engine.TableWriter, "add", real_add)
    assert len(read_table(out / "sweep.csv")) == 4
    assert json.loads((out / "sweep.json").read_text())["state"] == "interrupted"
    with pytest.raises(OutputError, match="--resume"):  # never mixed with a new run by accident
        run_sweep(study, out, workers=0, progress=False, plots=False)
    resumed = run_sweep(study, out, workers=0, progress=False, plots=False, resume=True)
    assert resumed.timings["points_run"] == 2
    assert [r["point"] for r in resumed.rows] == list(range(6))
    fresh = run_sweep(study, tmp_path / "fresh", workers=0, progress=False, plots=False)
    for a, b in zip(resumed.rows, fresh.rows):
        assert a["max_error_after_settle_m"] == b["max_error_after_settle_m"]
    assert json.loads((out / "sweep.json").read_text())["state"] == "finished"
    other = gains_study(tmp_path, name="other", grid={"controller.kp": [500.0]})
    with pytest.raises(OutputError, match="different study"):
        run_sweep(other, out, workers=0, progress=False, plots=False, resume=True)


def test_a_worker_killed_mid_study_still_yields_every_row(tmp_path):
    from dask.distributed import Client, LocalCluster

    data = {"name": "kill", "base": "circle", "set": {"controller.kd": None},
            "grid": {"controller.kp": np.linspace(1000.0, 9000.0, 16).tolist(), "controller.rate": [500.0, 1000.0]},
            "metrics": ["max_error_after_settle_m"], "task_points": 2}
    study = write(tmp_path, "kill", data)
    out = tmp_path / "out"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        pids = client.run(os.getpid)
        killed = {}

        def kill_when_rows_arrive():
            table = out / "sweep.csv"
            deadline = time.time() + 120
            while time.time() < deadline:
                if table.is_file() and len(read_table(table)) >= 3:
                    pid = next(iter(pids.values()))
                    killed["rows_before"] = len(read_table(table))
                    os.kill(pid, signal.SIGKILL)
                    killed["pid"] = pid
                    return
                time.sleep(0.005)

        thread = threading.Thread(target=kill_when_rows_arrive)
        thread.start()
        result = run_sweep(study, out, scheduler=client, progress=False, plots=False)
        thread.join()
        assert "pid" in killed and killed["rows_before"] < 32  # the kill came mid-study
        assert killed["pid"] not in client.run(os.getpid).values()
    assert [r["point"] for r in result.rows] == list(range(32))
    assert result.counts["completed"] == 32, [r["message"] for r in result.rows if r["status"] != "completed"]


def test_the_prediction_bounds_what_the_simulations_show(tmp_path):
    """Away from the boundary the linear sampled-data model and the nonlinear runs agree point by point."""
    data = {"name": "boundary", "base": "circle", "set": {"controller.kd": None, "duration": 0.6},
            "grid": {"controller.kp": [2000.0, 64000.0], "controller.rate": [100.0, 1000.0]}}
    result = run_sweep(write(tmp_path, "boundary", data), tmp_path / "out", workers=0, progress=False)
    rows = rows_by_point(result)
    # kp = 64000 at 100 Hz: omega_n T = 2.5, the sampled loop's poles leave the unit circle
    assert rows[2]["predicted_stable"] is False and rows[2]["status"] == "failed"
    for i in (0, 1, 3):
        assert rows[i]["predicted_stable"] is True and rows[i]["status"] == "completed"
        assert rows[i]["final_error_m"] < 0.1 * np.linalg.norm([0.02, 0.02, 0.02])  # the start error decayed
    agreement = json.loads((tmp_path / "out" / "prediction.json").read_text())
    assert agreement["agree"] == 1.0 and agreement["table"]["unstable_diverged"] == 1
    assert (tmp_path / "out" / "heatmap.png").stat().st_size > 10_000
    assert "agree on 100.0 %" in (tmp_path / "out" / "sweep.md").read_text()


def test_random_points_are_reproducible_and_independent_of_the_grid(tmp_path):
    base = {"name": "mc", "base": "circle", "set": SHORT, "random": {"samples": 4, "seed": 3, "keys": {
        "plant.noise_std": {"distribution": "lognormal", "mean": -12.0, "sigma": 0.5}}}}
    alone = sweep_from_dict(base, file=tmp_path / "mc.yaml").points()
    gridded = sweep_from_dict({**base, "grid": {"controller.rate": [500.0, 1000.0]}}, file=tmp_path / "mc.yaml")
    both = gridded.points()
    assert len(both) == 8
    for (i, values, seed) in alone:
        for g in range(2):
            _, values_g, seed_g = both[g * 4 + i]
            assert seed_g == seed and values_g["plant.noise_std"] == values["plant.noise_std"]
    assert len({s for _, _, s in alone}) == 4
    assert sweep_from_dict(base, file=tmp_path / "mc.yaml").points() == alone


@pytest.mark.parametrize("change,key,match", [
    ({"grid": {"controller.kpp": [1.0]}}, "grid.controller.kpp", "unknown key"),
    ({"grid": {"plant.model_overrides.platfrom.mass": [1.0]}}, "grid.plant.model_overrides.platfrom.mass",
     "not a (model )?key"),
    ({"grid": {"controller.kp": {"logspace": [0, 10, 3]}}}, "grid.controller.kp.logspace", "start and stop > 0"),
    ({"grid": {"controller.kp": []}}, "grid.controller.kp", "at least one value"),
    ({"grid": {}}, "grid", "nothing varies"),
    ({"random": {"samples": 3, "keys": {"plant.noise_std": {"distribution": "uniform", "low": 1.0}}}},
     "random.keys.plant.noise_std.high", "needs low and high"),
    ({"random": {"samples": 3, "keys": {"plant.noise_std": {"distribution": "cauchy"}}}},
     "random.keys.plant.noise_std.distribution", "expected one of"),
    ({"random": {"samples": 3, "keys": {"controller.tau_limit": {"distribution": "uniform", "low": 0, "high": 1,
                                                                 "relative": True}}}},
     "random.keys.controller.tau_limit.relative", "needs a value in the base"),
    ({"random": {"samples": 3, "keys": {"controller.kp": {"distribution": "uniform", "low": 0, "high": 1}}}},
     "random.keys.controller.kp", "varied by the grid and at random"),
    ({"metrics": ["max_error_m", "no_such_metric"]}, "metrics", "not in a run's summary"),
    ({"set": {"controller.kpp": 3.0}}, "set.controller.kpp", "unknown key"),
    ({"base": "no_such_scenario"}, "base", "no_such_scenario"),
    ({"sede": 3}, "sede", "unknown key"),
])
def test_bad_study_files_are_refused_naming_the_key(tmp_path, change, key, match):
    data = {"name": "bad", "base": "circle", "grid": {"controller.kp": [1000.0]}, **change}
    path = write(tmp_path, "bad", data)
    with pytest.raises(SpecError, match=match) as info:
        run_sweep(path, tmp_path / "out", workers=0, progress=False, plots=False)
    assert info.value.key == key
    assert str(path) in str(info.value)
    assert not (tmp_path / "out").exists()  # refused before anything was written
    code = main(["sweep", str(path), "--out", str(tmp_path / "cli"), "--workers", "0", "--quiet"])
    assert code == 2 and not (tmp_path / "cli").exists()


def test_a_misspelt_key_is_an_unknown_key_error_and_a_bad_value_an_invalid_row(tmp_path):
    path = write(tmp_path, "values", {"name": "values", "base": "circle", "set": SHORT,
                                      "grid": {"controller.kp": [2000.0, -5.0, "fast"]}})
    result = run_sweep(path, tmp_path / "out", workers=0, progress=False, plots=False)
    rows = rows_by_point(result)
    assert rows[0]["status"] == "completed"
    for i in (1, 2):
        assert rows[i]["status"] == "invalid" and "key 'controller.kp'" in rows[i]["message"]
    with pytest.raises(UnknownKeyError):
        run_sweep(write(tmp_path, "typo", {"name": "typo", "base": "circle", "grid": {"initial.ofset": [[0.0] * 6]}}),
                  tmp_path / "typo", workers=0, progress=False)


def test_the_output_folder_is_never_mixed(tmp_path):
    study = gains_study(tmp_path)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not a srspm-ctrl study"):
        run_sweep(study, foreign, workers=0, progress=False)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        run_sweep(study, tmp_path / "file" / "out", workers=0, progress=False)


def test_the_cli_runs_a_study_and_reports_where_its_files_are(tmp_path, capsys):
    study = gains_study(tmp_path, grid={"controller.kp": [1000.0, 2000.0]})
    code = main(["sweep", str(study), "--out", str(tmp_path / "out"), "--workers", "0", "--quiet"])
    assert code == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "2 points (2 completed)" in line and "sweep.csv" in line
    header = (tmp_path / "out" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["point", "controller.kp"] and "status" in header and "max_error_after_settle_m" in header
    assert (tmp_path / "out" / "metrics_vs_controller_kp.png").is_file()
    assert main(["sweep", str(study), "--out", str(tmp_path / "out2"), "--workers", "-1", "--quiet"]) == 2


@pytest.mark.parametrize("name", ["gains_vs_rate", "payload_montecarlo", "rss6_payload_rate"])
def test_the_shipped_studies_are_valid(name):
    study = sc.load_sweep(name)
    plan = engine.plan_sweep(study, prepare=False)
    assert not plan.invalid
    assert study.n_points >= {"gains_vs_rate": 36, "payload_montecarlo": 200, "rss6_payload_rate": 60}[name]
    assert len(plan.groups) == 1  # every point varies runtime keys only: one build serves the study


def test_the_table_is_written_as_parquet_too_where_pyarrow_is_installed(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    data = {"name": "pq", "base": "circle", "set": SHORT,
            "random": {"samples": 3, "seed": 5, "keys": {
                "plant.model_overrides.platform.inertia": {"distribution": "uniform", "low": -0.2, "high": 0.2,
                                                           "relative": True}}}}
    result = run_sweep(write(tmp_path, "pq", data), tmp_path / "out", workers=0, progress=False, plots=False)
    table = pq.read_table(tmp_path / "out" / "sweep.parquet").to_pydict()
    assert table["point"] == [0, 1, 2] and table["status"] == ["completed"] * 3
    assert table["max_error_after_settle_m"] == [r["max_error_after_settle_m"] for r in result.rows]
    inertia = [json.loads(v) for v in table["plant.model_overrides.platform.inertia"]]  # vectors as JSON
    assert inertia == [r["plant.model_overrides.platform.inertia"] for r in result.rows]


def test_the_report_picks_the_best_median_and_worst_rows_of_the_table(tmp_path):
    """sweep.md's three rows are the completed points of least, middle and largest metric in sweep.csv."""
    result = run_sweep(gains_study(tmp_path), tmp_path / "out", workers=0, progress=False, plots=False)
    table = [r for r in read_table(tmp_path / "out" / "sweep.csv") if r["status"] == "completed"]
    metric = "max_error_after_settle_m"
    ranked = sorted(table, key=lambda r: r[metric])
    expected = {"best": ranked[0]["point"], "median": ranked[len(ranked) // 2]["point"],
                "worst": ranked[-1]["point"]}
    assert len(set(expected.values())) == 3 and result.counts["completed"] == len(table) == 6
    report = (tmp_path / "out" / "sweep.md").read_text()
    found = {}
    for line in report.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells and cells[0] in expected:
            found[cells[0]] = int(cells[1])
    assert found == expected


def test_a_study_may_give_its_points_another_controller_type(tmp_path):
    """set: controller.type starts the section afresh (the base's computed-torque kp/kd go), as with_changes does."""
    data = {"name": "pd", "base": "circle", "set": {"controller.type": "gravity_pd", "duration": 0.2},
            "grid": {"controller.stiffness": [5.0e4, 1.0e5]}}
    result = run_sweep(write(tmp_path, "pd", data), tmp_path / "out", workers=0, progress=False, plots=False)
    assert [r["status"] for r in result.rows] == ["completed", "completed"]
    summary = json.loads((tmp_path / "out" / "points" / "000001" / "summary.json").read_text())
    assert summary["controller_type"] == "gravity_pd" and summary["controller"]["stiffness"] == [1.0e5] * 6
