"""Hostile but realistic input: every row of the input-handling issue's table, refused cleanly or run correctly.

Each refusal must be one line naming the file and the key (or the argument / flag), exit 2, no
traceback; ``validate`` and ``run`` must agree; output folders never mix two runs.
"""

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.errors import (InputError, InputTypeError, KinematicsError, LimitError, NumericalError, SpecError)
from srspm_ctrl.spec import find_resource, load_yaml, model_search_path, scenario_search_path
from support import HOME, REPO

SCENARIOS = REPO / "scenarios"


def cli(*args):
    """``(exit status, stdout, stderr)`` of ``srspm-ctrl ARGS`` run in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def refused(code, err, *words):
    """Exit 2, one line, no traceback, naming each of ``words``."""
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    for word in words:
        assert word in err, (word, err)


def scenario(name):
    return load_yaml(find_resource(name, scenario_search_path(), "scenario"))


def model_data(name):
    return load_yaml(find_resource(name, model_search_path(), "model"))


def write(tmp_path, data, name="s.yaml"):
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def mutate(data, dotted, value):
    data = json.loads(json.dumps(data))
    *parents, leaf = dotted.split(".")
    node = data
    for part in parents:
        node = node.setdefault(part, {})
    if value is KeyError:
        node.pop(leaf, None)
    else:
        node[leaf] = value
    return data


# -- validate says valid, run refuses: now both refuse, with the same key --------------------------
@pytest.mark.parametrize("base, dotted, value, key", [
    ("circle", "trajectory", {"type": "spiral"}, "trajectory.type"),
    ("circle", "trajectory.centre", [0, 0, float("inf")], "trajectory.centre"),
    ("circle", "controller.kd", float("inf"), "controller.kd"),
    ("circle", "integrator", {"method": "cvodes"}, "integrator.method"),
    ("heave_rss6", "max_acceleration_g", 1e300, "max_acceleration_g"),
    ("heave_rss6", "max_acceleration_g", KeyError, "trajectory.duration"),
    ("circle", "plant", {"model_overrides": {"name": ""}}, "plant.model_overrides.name"),
    ("circle", "plant", {"model_overrides": {"cylinder": {"inertia": [1, 1, 2.5]}}},
     "plant.model_overrides.cylinder.inertia"),
    ("circle", "model_overrides", {"limits": {"actuator": [1.3, 5.0]}}, "model_overrides"),  # home out of limits
    ("circle", "duration", 10**400, "duration"),
    ("freefall", "output_steps", 10**12, "output_steps"),
    ("heave_rss6", "samples", 10**12, "samples"),
    ("heave_rss6", "outputs", {"configurations": 10**9}, "outputs.configurations"),
    ("circle", "controller.rate", 1e12, "controller.rate"),
    ("circle", "duration", 1e6, "duration"),  # 1e9 control periods: refused with the memory it needs
    ("circle", "controller.kp", 1e300, "controller.kp"),
    ("heave_rss6", "trajectory.profile", "bogus", "trajectory.profile"),
    ("circle", "kind", ["tracking"], "kind"),
    ("circle", "trajectory.type", {"a": 1}, "trajectory.type"),
    ("heave_rss6", "trajectory.profile", ["quintic"], "trajectory.profile"),
    ("circle", "model", "no_such_dir/srspm.yaml", "model"),
    ("circle", "initial.offset", [0.0, 0.0, 5.0, 0.0, 0.0, 0.0], "initial.offset"),
    ("freefall", "initial.x", [0.0, 0.0, 9.0, 0.0, 0.0, 0.0], "initial.x"),
    ("circle", "trajectory.radius", 6.0, "trajectory"),  # the reference leaves the legs' stroke
    ("circle", "controller.type", "no_such_controller", "controller.type"),
    ("circle", "controller.tau_limit", [1.0, 2.0], "controller.tau_limit"),
    ("circle", "controller.rate", 1e-9, "controller.rate"),  # a period longer than the run: no update at all
    ("freefall_actuator", "initial.x", [0.0] * 6, "initial.x"),  # at the base plane: a gain-type singular start
])
def test_validate_and_run_refuse_alike(tmp_path, base, dotted, value, key):
    path = write(tmp_path, mutate(scenario(base), dotted, value))
    refused(*cli("validate", path)[::2], f"key '{key}'", str(path))
    code, _, err = cli("run", path, "--out", tmp_path / "out", "--quiet")
    refused(code, err, f"key '{key}'")
    assert not (tmp_path / "out").exists()  # nothing ran, nothing was written


@pytest.mark.parametrize("dotted, value", [("ik_branch", True), ("ik_branch", 0), ("crank.inertia", [1, 1, 2.5]),
                                           ("rod.inertia", [0.0283, 0.0283, 0.1]), ("limits.actuator", [1.0, 0.0]),
                                           ("home", [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]), ("gravity", 10**400)])
def test_invalid_model_files_are_refused_by_key(tmp_path, dotted, value):
    path = write(tmp_path, mutate(model_data("rss6"), dotted, value), "m.yaml")
    refused(*cli("validate", path)[::2], f"key '{dotted}'")


def test_a_model_path_relative_to_the_scenario_in_a_sub_folder(tmp_path):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "mine.yaml").write_text(yaml.safe_dump(model_data("srspm")))
    data = mutate(scenario("freefall"), "model", "../models/mine.yaml")
    path = write(tmp_path, mutate(data, "duration", 0.05), "runs/fall.yaml")
    code, out, err = cli("validate", path)
    assert code == 0, err
    code, _, err = cli("run", path, "--out", tmp_path / "out", "--quiet", "--no-plots")
    assert code == 0, err


# -- files no parser should choke on ---------------------------------------------------------------
@pytest.mark.parametrize("text, words", [
    (b"name: x\nkind: \xff\xfe tracking\n", ["not UTF-8"]),
    ("a: " + "[" * 400 + "]" * 400 + "\n", ["nested"]),
    ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\nc: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n"
     "d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\ne: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\n"
     "f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\ng: [*f, *f, *f, *f, *f, *f, *f, *f, *f]\n", ["aliases expand"]),
    ("? [a, b]\n: 1\n", ["key must be a plain value"]),
    ("name: a\nname: b\n", ["duplicated key"]),
    ("- just\n- a list\n", ["mapping at the top level"]),
    ("", ["empty"]),
    ("name: [unclosed\n", ["malformed YAML", "line"]),
    ("\x00\x01binary", ["not a text file"]),
])
def test_files_that_are_not_plain_yaml_mappings(tmp_path, text, words):
    path = tmp_path / "bad.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = cli("validate", path)
    refused(code, err, *words)
    assert len(err) < 400  # a bomb's content is not echoed


def test_long_values_are_echoed_short(tmp_path):
    path = write(tmp_path, mutate(scenario("circle"), "controller.space", "x" * 5000))
    code, _, err = cli("validate", path)
    refused(code, err, "controller.space")
    assert len(err) < 500


# -- runs that used to "succeed" wrongly ----------------------------------------------------------
def test_an_undamped_loop_is_reported_not_hidden(tmp_path):
    """Near-zero damping: whatever happens is reported with finite numbers, or the run fails naming why."""
    data = mutate(mutate(scenario("circle"), "controller.kd", 1e-12), "duration", 0.5)
    code, _, err = cli("run", write(tmp_path, data), "--out", tmp_path / "o", "--quiet", "--no-plots")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    if summary["status"] == "completed":
        assert code == 0 and not summary.get("non_finite")
        assert all(v is not None for k, v in summary.items() if k.endswith("_error_m"))
    else:
        assert code == 1 and summary["message"]


def test_a_diverging_loop_fails_with_the_time_and_keeps_what_it_computed(tmp_path):
    """A 50 Hz loop cannot hold omega_n = 141 rad/s: it diverges, and the run says when instead of writing nulls."""
    data = mutate(mutate(scenario("circle"), "controller.kp", 2.0e4), "controller.rate", 50.0)
    code, _, err = cli("run", write(tmp_path, data), "--out", tmp_path / "o", "--quiet", "--no-plots")
    assert code == 1 and "failed part-way" in err and "t =" in err and len(err.strip().splitlines()) == 1
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["status"] == "failed" and summary["stop"]["detected_at_s"] > 0
    assert np.load(tmp_path / "o" / "result.npz")["t"].size > 1  # what it computed is written


def test_crossing_a_joint_limit_stops_the_run_naming_the_joint_time_and_value():
    model = sc.load_model("srspm", overrides={"limits": {"actuator": [0.9, 5.0]}})
    from srspm_ctrl.simulation.free_fall import simulate_free_fall

    r = simulate_free_fall(model, model.mechanism.home, duration=1.0)
    # a leg on its stroke is the expected end of a fall: stopped, as an approached singularity is
    assert r.status == "stopped" and "length" in r.message and "below its lower limit 0.9 m" in r.message
    stop = r.summary["stop"]
    assert stop["reason"] == "LimitError" and 0.2 < stop["detected_at_s"] < 0.5
    assert 0.89 < stop["value"] < 0.9 and stop["limit"].startswith("leg ")
    assert r.t[-1] <= stop["detected_at_s"]


# -- output folders -------------------------------------------------------------------------------
def short_fall(tmp_path, name="fall", **changes):
    data = mutate(mutate(scenario("freefall"), "duration", 0.02), "name", name)
    for k, v in changes.items():
        data = mutate(data, k, v)
    return write(tmp_path, data, f"{name}.yaml")


def test_a_failed_run_over_an_earlier_run_replaces_it_whole(tmp_path):
    out = tmp_path / "out"
    assert cli("run", short_fall(tmp_path), "--out", out, "--quiet")[0] == 0
    assert (out / "checks.png").exists()
    failing = short_fall(tmp_path, "fall", **{"integrator.max_steps": 1})  # the integrator gives up at once
    code, _, err = cli("run", failing, "--out", out, "--quiet", "--no-plots")
    assert code == 1
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"
    assert not (out / "checks.png").exists()  # no figure of the earlier run next to this run's summary
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left behind


def test_no_plots_over_an_earlier_run_leaves_no_stale_figures(tmp_path):
    out = tmp_path / "out"
    cli("run", short_fall(tmp_path), "--out", out, "--quiet")
    assert (out / "motion.png").exists()
    assert cli("run", short_fall(tmp_path), "--out", out, "--quiet", "--no-plots")[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.npz", "summary.json"]


@pytest.mark.parametrize("make", ["file", "below_file", "foreign_folder"])
def test_unusable_out_folders_are_refused(tmp_path, make):
    target = tmp_path / "target"
    if make == "file":
        target.write_text("x")
    elif make == "below_file":
        (tmp_path / "f").write_text("x")
        target = tmp_path / "f" / "sub"
    else:
        target.mkdir()
        (target / "notes.txt").write_text("mine")
    code, _, err = cli("run", short_fall(tmp_path), "--out", target, "--quiet")
    refused(code, err, str(target))
    if make == "foreign_folder":
        assert (target / "notes.txt").read_text() == "mine"


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}


def test_no_command_replaces_another_commands_output_or_the_log_it_reads(tmp_path):
    run = tmp_path / "run"
    assert cli("run", short_fall(tmp_path), "--out", run, "--quiet", "--no-plots")[0] == 0
    before = _snapshot(run)
    code, _, err = cli("identify", run, "--model", "srspm", "--out", run)
    refused(code, err, "earlier output of srspm-ctrl run, not of identify", str(run))
    code, _, err = cli("workspace", "srspm", "--out", run, "--quiet", "--no-plots", "--resolution", "2")
    refused(code, err, "earlier output of srspm-ctrl run, not of workspace")
    code, _, err = cli("codegen", "srspm", "--out", run)
    refused(code, err, "earlier output of srspm-ctrl run, not of codegen MODEL")
    assert _snapshot(run) == before  # the run is whole, byte for byte


def test_a_model_export_never_overwrites_or_mixes_with_a_users_files(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "example.c").write_text("/* my own program */\n")
    code, _, err = cli("codegen", "srspm", "--out", mine)
    refused(code, err, "no model_export.json")
    assert _snapshot(mine) == {"example.c": b"/* my own program */\n"}
    export = tmp_path / "export"
    assert cli("codegen", "srspm", "--out", export)[0] == 0
    first = _snapshot(export)
    assert "model_export.json" in first and "srspm.c" in first  # named after the model
    assert cli("codegen", "srspm", "--out", export)[0] == 0  # an earlier model export is replaced whole
    assert sorted(_snapshot(export)) == sorted(first)


def test_scenario_names_cannot_escape_the_out_folder_and_must_differ(tmp_path):
    out = tmp_path / "out"
    a = short_fall(tmp_path, "../../escape")
    b = short_fall(tmp_path, "/abs/olute")
    assert cli("run", a, b, "--out", out, "--quiet", "--no-plots")[0] == 0
    assert sorted(p.name for p in out.iterdir()) == ["abs_olute", "escape"]
    assert not (tmp_path.parent / "escape").exists()
    code, _, err = cli("run", a, short_fall(tmp_path, "escape"), "--out", tmp_path / "o2", "--quiet")
    refused(code, err, "share the folder")


def test_bad_flags_are_one_line():
    refused(*cli("run")[::2], "scenarios")
    refused(*cli("run", "circle", "--bogus")[::2], "--bogus")
    refused(*cli("codegen", "srspm", "--out", "x", "--fk-steps", "0")[::2], "--fk-steps")
    refused(*cli("compare", "srspm", "--out", "x", "--duration", "nan")[::2], "--duration")


# -- the Python API ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def srspm_model():
    return sc.load_model("srspm")




@pytest.mark.parametrize("method", ["forward_dynamics", "inverse_dynamics", "energy"])
@pytest.mark.parametrize("bad, error", [
    (np.r_[0, 0, np.nan, 0, 0, 0], InputError), (np.r_[0, 0, np.inf, 0, 0, 0], InputError),
    ("0 0 1 0 0 0", InputTypeError), ({"x": 1}, InputTypeError), (None, InputTypeError),
    (HOME + 1j, InputTypeError), (np.zeros(5), InputError), (np.zeros((2, 3)), InputError),
    ([True] * 6, InputTypeError),
])
def test_bad_arguments_name_themselves(srspm_model, method, bad, error):
    args = {"forward_dynamics": (HOME, np.zeros(6), np.zeros(6)), "inverse_dynamics": (HOME, np.zeros(6), np.zeros(6)),
            "energy": (HOME, np.zeros(6))}[method]
    names = {"forward_dynamics": ("x", "xdot", "tau"), "inverse_dynamics": ("x", "xdot", "xddot"),
             "energy": ("x", "xdot")}[method]
    for position in range(len(args)):
        call = list(args)
        call[position] = bad
        with pytest.raises(error) as exc:
            getattr(srspm_model, method)(*call)
        assert f"argument '{names[position]}'" in str(exc.value)
        assert isinstance(exc.value, ValueError if error is InputError else TypeError)


def test_overflowing_results_are_errors_not_nan(srspm_model):
    with pytest.raises(NumericalError, match="non-finite"):
        srspm_model.forward_dynamics(HOME, np.full(6, 1e155), np.zeros(6))
    with pytest.raises(NumericalError):
        srspm_model.energy(HOME, np.full(6, 1e200))


def test_unreachable_or_limit_crossing_poses_are_named(srspm_model):
    with pytest.raises(LimitError, match="leg 1 length .* above its upper limit 5 m"):
        srspm_model.inverse_kinematics([0, 0, 10.0, 0, 0, 0])
    with pytest.raises(KinematicsError, match="row 1"):
        srspm_model.inverse_kinematics(np.vstack([HOME, [0, 0, 10.0, 0, 0, 0]]))
    with pytest.raises(InputError, match="max_iter"):
        srspm_model.forward_kinematics(np.full(6, 1.25), HOME, max_iter=-1)
    with pytest.raises(InputTypeError, match="tol"):
        srspm_model.forward_kinematics(np.full(6, 1.25), HOME, tol="small")


@pytest.mark.parametrize("call, error, word", [
    (lambda: sc.load_model(None), InputTypeError, "name_or_spec"),
    (lambda: sc.load_model(5), InputTypeError, "name_or_spec"),
    (lambda: sc.load_model("srspm", overrides=0), InputTypeError, "overrides"),
    (lambda: sc.load_model("srspm", overrides=False), InputTypeError, "overrides"),
    (lambda: sc.load_model("srspm", overrides=""), InputTypeError, "overrides"),
    (lambda: sc.load_model("srspm", overrides=[]), InputTypeError, "overrides"),
    (lambda: sc.load_model("srspm", overrides={"platform": {"mass": -1}}), SpecError, "platform.mass"),
    (lambda: sc.load_model("no_such_model"), SpecError, "no model named"),
    (lambda: sc.run_scenario(5), InputTypeError, "spec"),
    (lambda: sc.run_scenario(None), InputTypeError, "spec"),
])
def test_api_entry_points_refuse_bad_arguments_by_name(call, error, word):
    with pytest.raises(error, match=word):
        call()


def test_a_hand_made_scenario_spec_is_validated(srspm_model):
    from srspm_ctrl.scenarios.base import ScenarioSpec

    with pytest.raises(SpecError, match="kind"):
        sc.run_scenario(ScenarioSpec(name="x", kind="no_such_kind", data={}))
    spec = ScenarioSpec(name="x", kind="free_fall", data=mutate(scenario("freefall"), "duration", 0.01))
    assert sc.run_scenario(spec, progress=False).completed


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_reader_that_goes_away_ends_the_command_quietly(monkeypatch, capsys):
    monkeypatch.setattr("sys.stdout", _ClosedPipe())  # ``srspm-ctrl info srspm | head -1``
    assert main(["info", "srspm"]) == 0
    assert capsys.readouterr().err == ""  # no "internal error BrokenPipeError"


def test_info_states_the_drives_as_the_model_file_gives_them():
    code, out, _ = cli("info", "srspm_electric")
    drives = json.loads(out)["drives"]
    gain = 2 * np.pi * 1.0 / 0.010  # ratio 1, lead 10 mm
    assert code == 0 and drives["gain"] == pytest.approx(gain, rel=1e-14)
    assert drives["reflected_inertia"] == pytest.approx(1.5e-4 * gain ** 2, rel=1e-14)  # J G^2: 59.2 kg
    assert drives["peak_effort"] == pytest.approx(gain * 0.9 * 20.0, rel=1e-14)  # G K_t i_max
    assert drives["holding_current_A"] == pytest.approx(drives["holding_effort"] / (gain * 0.9), rel=1e-14)
    assert drives["actuator_speed_limit"] == pytest.approx(628.0 / gain, rel=1e-14)  # 6000 rpm: 1 m/s of leg
    assert json.loads(cli("info", "srspm")[1])["drives"] is None  # ideal actuators


# -- what the fuzzer found on the newer surfaces ----------------------------------------------------------
def test_an_excitation_that_cannot_tell_the_parameters_apart_is_refused_and_not_written(tmp_path):
    code, _, err = cli("excite", "srspm", "--harmonics", "1", "--nodes", "10", "--no-plots", "--out", tmp_path / "e")
    assert code == 1 and "condition number inf" in err and not (tmp_path / "e").exists()


def test_an_excitation_whose_check_would_not_fit_in_memory_is_refused_before_it_starts(monkeypatch):
    from srspm_ctrl.identification.excitation import DENSE_BYTES_PER_SAMPLE, design_excitation

    monkeypatch.setattr("srspm_ctrl.core.memory.available_memory", lambda: 2 * 1000 * DENSE_BYTES_PER_SAMPLE * 99)
    with pytest.raises(InputError, match=r"a design over one 100 s period .* needs about 0.2 GB") as info:
        design_excitation(sc.load_model("srspm"), duration=100.0)  # 100,000 samples at 1 kHz, 99 s fit
    assert info.value.argument == "duration"


def test_fourier_amplitudes_must_be_numbers_not_booleans():
    row = [True, 0.0]
    with pytest.raises(InputError, match="expected numbers") as info:
        sc.trajectory("fourier", start=list(HOME), base_frequency=0.1, sine=[row] * 6, cosine=[[0.0, 0.0]] * 6)
    assert info.value.argument == "sine"


def test_the_wrench_transformation_of_a_pose_out_of_reach_or_beyond_a_stroke_is_refused(srspm_model):
    with pytest.raises(KinematicsError):
        srspm_model.wrench_transformation([0.0, 0.0, 9.0, 0.0, 0.0, 0.0])  # no leg reaches 9 m
    bounded = sc.load_model("srspm", overrides={"limits": {"actuator": [0.5, 1.4]}})  # home's legs: 1.25 m
    with pytest.raises(LimitError, match="x row 1"):
        bounded.wrench_transformation([HOME, [0.0, 0.0, 1.6, 0.0, 0.0, 0.0]])
    assert np.all(np.isfinite(srspm_model.wrench_transformation(HOME)))


@pytest.mark.parametrize("key, value, message", [
    ("actuators.transmission.lead", 1e-300, "must be >= 1e-05 m"),
    ("base.radius", 1e-300, "singular at every sampled pose"),
])
def test_model_numbers_that_make_no_machine_are_refused_at_their_key(tmp_path, key, value, message):
    data = mutate(model_data("srspm_electric"), key, value)
    code, _, err = cli("validate", write(tmp_path, data, "m.yaml"))
    refused(code, err, message, "key 'actuators.transmission.lead'" if "lead" in key else "key 'workspace'")


def test_flags_the_fuzzer_tripped_on(tmp_path):
    code, _, err = cli("workspace", "srspm", "--out", tmp_path / "w", "--wrench", "0", "0", "-1e3", "0", "0", "0",
                       "--resolution", "2", "--quiet", "--no-plots")
    assert code == 0, err  # a negative number in exponent notation is a number
    refused(*cli("workspace", "srspm", "--out", tmp_path / "w2", "--leg-diameter", "0.5")[::2],
            "argument '--leg-diameter': with legs 0.5 m thick")
    refused(*cli("sweep", REPO / "scenarios" / "sweeps" / "gains_vs_rate.yaml", "--out", tmp_path / "s",
                 "--scheduler", "bogus")[::2], "argument '--scheduler'")
    refused(*cli("codegen", "circle", "--out", tmp_path / "c", "--fk-steps", "0")[::2], "argument '--fk-steps'")
    assert not (tmp_path / "s").exists() and not (tmp_path / "c").exists()


def test_a_run_shorter_than_its_settle_time_says_why_its_after_settle_metrics_are_null(tmp_path):
    data = mutate(mutate(scenario("circle"), "duration", 0.05), "outputs", {"plots": False})
    code, _, err = cli("run", write(tmp_path, data), "--out", tmp_path / "o", "--quiet")
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert code == 0 and summary["max_error_after_settle_m"] is None
    assert "ends before its settle_time (0.2 s)" in summary["notes"][0] and "note: circle: the run" in err
