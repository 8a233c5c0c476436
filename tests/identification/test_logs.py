"""Machine logs: CSV, Parquet, run folders and ROS 2 bags read back what was written; bad logs are named."""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.errors import LogError, OutputError
from srspm_ctrl.identification.logs import export_bag, read_log

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


def fake_run(folder, n=200, m=6, seed=0):
    """A run folder as ``srspm-ctrl run`` writes it (the series identification reads)."""
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True)
    t = np.arange(n) * 1e-3
    measured = np.hstack([1.5 + 0.01 * rng.normal(size=(n, m)), rng.normal(size=(n, m))])
    np.savez(folder / "result.npz", t=t, tau=rng.normal(size=(n, m)) * 100, measured=measured, theta=measured[:, :m])
    (folder / "summary.json").write_text(json.dumps({"model": "srspm", "plant_model": "srspm"}))
    return t, measured, np.load(folder / "result.npz")["tau"]


def table(t, theta, tau):
    columns = {"t": t}
    columns.update({f"theta_{i + 1}": theta[:, i] for i in range(theta.shape[1])})
    columns.update({f"tau_{i + 1}": tau[:, i] for i in range(tau.shape[1])})
    return columns


def write_csv(path, columns):
    names = list(columns)
    rows = np.column_stack([columns[n] for n in names])
    path.write_text(",".join(names) + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in rows) + "\n")


def test_a_run_folder_reads_its_measured_positions_and_commanded_efforts(tmp_path):
    t, measured, tau = fake_run(tmp_path / "run")
    log = read_log(tmp_path / "run", 6)
    assert log.kind == "run" and log.model == "srspm"
    assert np.array_equal(log.t, t) and np.array_equal(log.theta, measured[:, :6]) and np.array_equal(log.effort, tau)


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_bag_written_from_a_run_reads_back_the_same_numbers(tmp_path, storage):
    t, measured, tau = fake_run(tmp_path / "run")
    bag = export_bag(tmp_path / "run", tmp_path / "bag", storage=storage)
    for path in (bag, next(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))):
        log = read_log(path, 6)
        assert log.kind == "bag"
        assert np.max(np.abs(log.t - t)) < 1e-9  # nanosecond stamps
        assert np.array_equal(log.theta, measured[:, :6]) and np.array_equal(log.effort, tau)


def test_a_bag_with_joints_in_another_order(tmp_path):
    _, measured, tau = fake_run(tmp_path / "run")
    names = [f"leg{i}" for i in range(1, 7)]
    export_bag(tmp_path / "run", tmp_path / "bag", joint_names=names, topic="/hexapod/joint_states")
    order = [5, 4, 3, 2, 1, 0]
    log = read_log(tmp_path / "bag", 6, topic="/hexapod/joint_states", joints=[names[i] for i in order])
    assert np.array_equal(log.theta, measured[:, order]) and np.array_equal(log.effort, tau[:, order])
    with pytest.raises(LogError, match=r"column '/joint_states'.*no topic '/joint_states'.*--topic"):
        read_log(tmp_path / "bag", 6)
    with pytest.raises(LogError, match=r"joint 'leg7' is not in the messages"):
        read_log(tmp_path / "bag", 6, topic="/hexapod/joint_states", joints=names[:5] + ["leg7"])
    with pytest.raises(OutputError, match="exists already"):
        export_bag(tmp_path / "run", tmp_path / "bag")


def test_csv_and_parquet_tables_read_the_same(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    import pyarrow as pa

    t, measured, tau = fake_run(tmp_path / "run")
    columns = table(t, measured[:, :6], tau)
    write_csv(tmp_path / "log.csv", columns)
    pq.write_table(pa.table(columns), tmp_path / "log.parquet")
    for name in ("log.csv", "log.parquet"):
        log = read_log(tmp_path / name, 6)
        assert np.max(np.abs(log.theta - measured[:, :6])) == 0 and np.max(np.abs(log.effort - tau)) == 0


@pytest.mark.parametrize("change, message", [
    (lambda c: c.pop("theta_3"), r"column 'theta_3': missing"),
    (lambda c: c.pop("t"), r"column 't': no time column"),
    (lambda c: [c.pop(f"tau_{i}") for i in range(1, 7)], r"column 'tau_1': missing: give tau_1..tau_6"),
    (lambda c: c["tau_2"].__setitem__(17, np.nan), r"column 'tau_2' row 17: nan is not a finite number"),
    (lambda c: c["t"].__setitem__(40, c["t"][39]), r"column 't' row 40: time does not increase"),
])
def test_a_bad_table_is_refused_naming_the_file_column_and_row(tmp_path, change, message):
    t, measured, tau = fake_run(tmp_path / "run")
    columns = {k: np.array(v, dtype=float) for k, v in table(t, measured[:, :6], tau).items()}
    change(columns)
    write_csv(tmp_path / "bad.csv", columns)
    with pytest.raises(LogError, match=r"bad\.csv: " + message):
        read_log(tmp_path / "bad.csv", 6)


def test_a_csv_cell_that_is_not_a_number(tmp_path):
    (tmp_path / "x.csv").write_text("t,theta_1\n0.0,1.0\n0.001,abc\n")
    with pytest.raises(LogError, match=r"x\.csv: column 'theta_1' row 1: 'abc' is not a number"):
        read_log(tmp_path / "x.csv", 1)


def test_the_cli_refuses_bad_logs_in_one_line(tmp_path, capsys):
    (tmp_path / "x.csv").write_text("t,theta_1\n0.0,1.0\n")
    assert main(["identify", str(tmp_path / "x.csv"), "--model", "srspm", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "column 'theta_2': missing" in err[0]
    assert main(["identify", str(tmp_path / "nothing"), "--model", "srspm", "--out", str(tmp_path / "o")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    assert main(["export-bag", str(tmp_path), "--out", str(tmp_path / "b")]) == 2
    assert "not a readable run folder" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "b").exists()


def test_the_public_names():
    assert sc.read_log is read_log and sc.export_bag is export_bag and callable(sc.identify)


@pytest.mark.parametrize("short_field", ["effort", "position"])
def test_a_bag_message_missing_an_effort_or_a_position_is_refused_naming_its_row(tmp_path, short_field):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    joint_state = store.types["sensor_msgs/msg/JointState"]
    header, stamp = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    names = [f"actuator{i + 1}" for i in range(6)]
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection("/joint_states", joint_state.__msgtype__, typestore=store)
        for k in range(50):
            six = np.full(6, 1.0 + 1e-3 * k)
            fields = {"position": six, "effort": six * 100}
            if k == 7:  # one message with a joint short in one field only
                fields[short_field] = fields[short_field][:5]
            msg = joint_state(header=header(stamp=stamp(sec=0, nanosec=k * 1_000_000), frame_id=""), name=names,
                              velocity=np.zeros(6), **fields)
            writer.write(connection, k * 1_000_000, store.serialize_cdr(msg, joint_state.__msgtype__))
    with pytest.raises(LogError, match=r"row 7.*without a position and an effort per joint|"
                                       r"without a position and an effort per joint.*row 7") as info:
        read_log(tmp_path / "bag", 6)
    assert "/joint_states" in str(info.value)


def test_a_log_shorter_than_the_filter_is_refused_saying_how_many_samples_it_has():
    from srspm_ctrl.identification.filtering import prepare
    from srspm_ctrl.identification.logs import Log

    # a 4th-order Butterworth (5 coefficients) filtered forwards and backwards needs more than 15 samples
    t = np.arange(12) * 1e-3
    log = Log(t, np.full((12, 6), 1.25), effort=np.zeros((12, 6)), source="short.csv")
    with pytest.raises(LogError, match=r"short\.csv: column 't'.*12 samples are too few to filter"):
        prepare(log, sc.load_model("srspm"), cutoff=50.0)


def _cli_refusal(capsys, *args):
    code = main([str(a) for a in args])
    err = [line for line in capsys.readouterr().err.strip().splitlines() if line.startswith("error:")]
    assert code == 2 and len(err) == 1 and "internal error" not in err[0], err  # progress lines may come before
    return err[0]


@pytest.mark.parametrize("content, message", [
    (b"t,theta_1\n\xe9\xe9,1\n", "not UTF-8 text (byte 0xe9 on line 2)"),
    (b"\x00\x01\x02binary", "not a text file (it holds NUL bytes)"),
    (None, "is a folder, not a CSV file"),
])
def test_a_file_that_is_not_a_utf8_csv_is_refused_by_name(tmp_path, capsys, content, message):
    path = tmp_path / "log.csv"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    assert message in _cli_refusal(capsys, "identify", path, "--model", "srspm", "--out", tmp_path / "o")
    assert not (tmp_path / "o").exists()


def _synthetic_csv(path, theta_scale=1.0, effort_scale=1.0, duration=10.0, still=False):
    from synthetic import random_excitation, synthetic_log

    machine = sc.load_model("srspm")
    log, _ = synthetic_log(machine, random_excitation(machine, duration=duration), rate=200.0)
    theta = np.tile(log.theta[:1], (len(log.t), 1)) if still else log.theta
    effort = np.tile(log.effort[:1], (len(log.t), 1)) if still else log.effort
    write_csv(path, table(log.t, theta * theta_scale, effort * effort_scale))
    return path


@pytest.mark.parametrize("change, message", [
    ({"theta_scale": 1000.0}, "are no pose of model 'srspm' (its forward kinematics finds none near its home): "
                              "positions in m"),
    ({"duration": 2.0}, "2 s of log: the filter leaves 1 s out at each end"),
    ({"still": True}, "srspm-ctrl excite"),  # no motion: no parameter is excited
    ({"effort_scale": -1.0}, "no physical machine makes these efforts from these positions; the efforts do not "
                             "fit the positions (efforts of the wrong sign"),
    ({"effort_scale": 1e300}, "is beyond any machine's tau"),
])
def test_a_log_that_cannot_give_a_model_is_refused_and_nothing_is_written(tmp_path, capsys, change, message):
    path = _synthetic_csv(tmp_path / "log.csv", **change)
    assert message in _cli_refusal(capsys, "identify", path, "--model", "srspm", "--out", tmp_path / "o",
                                   "--no-plots")
    assert not (tmp_path / "o").exists()  # no identified.yaml to be used by mistake


def test_export_bag_refuses_a_damaged_run_and_joint_names_that_do_not_fit(tmp_path, capsys):
    run = tmp_path / "run"
    fake_run(run)
    message = _cli_refusal(capsys, "export-bag", run, "--out", tmp_path / "b", "--joints", "a,b")
    assert "2 joint names for the run's 6 actuators" in message
    (run / "result.npz").write_bytes(b"PK\x03\x04 not a zip")
    assert "not a readable run folder (result.npz" in _cli_refusal(capsys, "export-bag", run, "--out", tmp_path / "b")
    np.savez(run / "result.npz", t=np.arange(3.0), tau=np.zeros((2, 6)))
    assert "result.npz is incomplete" in _cli_refusal(capsys, "export-bag", run, "--out", tmp_path / "b")
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("flags, message", [
    (["--estimator", "magic"], "argument '--estimator': expected one of ['ols', 'wls', 'idim_iv', 'didim'], got 'magic'"),
    (["--estimator", "didim"], "give the scenario it was taken with (scenario=..., --scenario FILE)"),
    (["--stribeck-velocity", "-0.01"], "--stribeck-velocity"),
    (["--estimator", "idim_iv"], "give the scenario it was taken with (scenario=..., --scenario FILE)"),
])
def test_the_estimators_flags_are_refused_in_one_line_naming_the_flag(tmp_path, capsys, flags, message):
    path = _synthetic_csv(tmp_path / "log.csv")
    assert message in _cli_refusal(capsys, "identify", path, "--model", "srspm", "--out", tmp_path / "o",
                                   "--no-plots", *flags)
    assert not (tmp_path / "o").exists()


def test_a_bounds_file_is_refused_naming_the_file_and_key(tmp_path, capsys):
    path = _synthetic_csv(tmp_path / "log.csv")
    (tmp_path / "bounds.yaml").write_text("platform: {mass: [5.0, 1.0]}\n")
    message = _cli_refusal(capsys, "identify", path, "--model", "srspm", "--out", tmp_path / "o", "--no-plots",
                           "--bounds", tmp_path / "bounds.yaml")
    assert "bounds.yaml" in message and "platform.mass" in message and "expected 0 < lo < hi" in message
