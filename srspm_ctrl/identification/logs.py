"""Machine logs for identification: read a run folder, a CSV or Parquet table or a ROS 2 bag; write bags.

What identification needs of a log is the actuator positions the machine measured and the efforts
(or motor currents) it commanded, against time:

- a **run folder** written by ``srspm-ctrl run``: the measured leg lengths or crank angles (with the
  encoder quantisation, noise and delay the scenario's sensors give them) and the commanded efforts;
- a **CSV** or **Parquet** table with the columns ``t, theta_1 .. theta_m`` and ``tau_1 .. tau_m`` (or
  ``current_1 .. current_m``, converted by the model's ``G K_t``), SI units;
- a **ROS 2 bag** (a folder with ``metadata.yaml`` and MCAP or SQLite storage, or one of its storage
  files) of ``sensor_msgs/msg/JointState`` messages: ``position`` and ``effort`` of the joints named
  by ``joints`` (in actuator order; default the names of the first message), the time from each
  message's header stamp. It is read with ``rosbags``, in pure Python: no ROS installation.

:func:`export_bag` writes any run folder as such a bag (MCAP storage by default), so the whole
identification loop runs without hardware and a user's own bag goes the same way.

Every refusal is a :class:`~srspm_ctrl.errors.LogError` naming the file, the column and the row:
a missing column or joint, a non-finite value, time that does not increase.
"""

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.bags import BAG_STORAGES, message_types, read_bag_messages, write_bag_messages
from ..core.tables import read_csv_columns, read_parquet_columns
from ..errors import InputError, LogError, short

__all__ = ["Log", "read_log", "export_bag", "DEFAULT_TOPIC", "BAG_STORAGES"]

DEFAULT_TOPIC = "/joint_states"
"""The topic a bag's joint states are read from and written to, unless told otherwise."""

@dataclass
class Log:
    """A machine log in actuator space.

    Attributes
    ----------
    t : (N,) ndarray
        Time [s] from the first sample, strictly increasing.
    theta : (N, m) ndarray
        Measured actuator positions [m or rad].
    effort : (N, m) ndarray or None
        Commanded efforts [N or N m].
    current : (N, m) ndarray or None
        Commanded motor currents [A] (when the log has currents instead of efforts).
    source : str
        The file or folder read.
    kind : str
        ``run``, ``csv``, ``parquet`` or ``bag``.
    model : str or None
        The model a run folder names (its ``plant_model``, the machine that made the log), if any.
    """

    t: np.ndarray
    theta: np.ndarray
    effort: np.ndarray = None
    current: np.ndarray = None
    source: str = ""
    kind: str = ""
    model: str = None

    @property
    def rate(self):
        """The median sampling rate [Hz]."""
        return float(1.0 / np.median(np.diff(self.t)))

    def efforts(self, model):
        """The commanded efforts (N, m) [N or N m]: the log's own, or its currents times the model's ``G K_t``."""
        if self.effort is not None:
            return self.effort
        per_amp = model.actuation.effort_per_amp
        if per_amp is None:
            raise LogError(f"the log gives motor currents and model {model.spec.name!r} has no motor "
                           "(actuators.motor.torque_constant) to turn them into efforts", file=self.source,
                           column="current_1")
        return self.current * per_amp


MAX_MAGNITUDE = 1e9
"""The largest position [m or rad], effort [N or N m] or current [A] a log may hold: beyond it a unit or scale error."""


def _checked(file, kind, t, theta, effort=None, current=None, names=None, model=None):
    """A :class:`Log` of arrays, every value finite and the time strictly increasing (LogError otherwise)."""
    names = names or {}
    t = np.asarray(t, dtype=float).ravel()
    arrays = {"t": t[:, None], "theta": theta, "tau": effort, "current": current}
    for stem, values in arrays.items():
        if values is None:
            continue
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            row, col = (int(v) for v in bad[0])
            column = names.get(stem, [f"{stem}_{j + 1}" for j in range(values.shape[1])] if stem != "t" else ["t"])
            raise LogError(f"{values[row, col]} is not a finite number", file=file, column=column[col], row=row)
        huge = np.argwhere(np.abs(values) > MAX_MAGNITUDE) if stem != "t" else np.zeros((0, 2))
        if huge.size:
            row, col = (int(v) for v in huge[0])
            column = names.get(stem, [f"{stem}_{j + 1}" for j in range(values.shape[1])])
            raise LogError(f"{values[row, col]:.3g} is beyond any machine's {stem} (more than {MAX_MAGNITUDE:g} in "
                           "SI units): a unit or scale error?", file=file, column=column[col], row=row)
    if len(t) < 2:
        raise LogError(f"{len(t)} sample(s): a log needs many", file=file, column="t")
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise LogError(f"time does not increase ({t[row - 1]:.9g} s, then {t[row]:.9g} s)", file=file,
                       column=names.get("t", ["t"])[0], row=row)
    return Log(t - t[0], np.asarray(theta, dtype=float), None if effort is None else np.asarray(effort, float),
               None if current is None else np.asarray(current, float), str(file), kind, model)


def _table_log(file, kind, columns, n_actuators):
    """A log from a table's columns by name (``t``, ``theta_i``, ``tau_i`` or ``current_i``)."""
    def need(stem):
        names = [f"{stem}_{j + 1}" for j in range(n_actuators)]
        missing = [n for n in names if n not in columns]
        return names, missing

    if "t" not in columns:
        raise LogError(f"no time column 't' (columns: {short(list(columns))})", file=file, column="t")
    theta_names, missing = need("theta")
    if missing:
        raise LogError(f"missing (columns: {short(list(columns))})", file=file, column=missing[0])
    tau_names, tau_missing = need("tau")
    current_names, current_missing = need("current")
    if tau_missing and current_missing:
        first = tau_missing[0] if len(tau_missing) <= len(current_missing) else current_missing[0]
        raise LogError(f"missing: give tau_1..tau_{n_actuators} [N or N m] or current_1..current_{n_actuators} [A]",
                       file=file, column=first)

    def stack(names):
        try:
            return np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
        except (TypeError, ValueError):
            for n in names:
                try:
                    np.asarray(columns[n], dtype=float)
                except (TypeError, ValueError):
                    raise LogError("holds values that are not numbers", file=file, column=n) from None
            raise

    effort = None if tau_missing else stack(tau_names)
    current = None if effort is not None else stack(current_names)
    return _checked(file, kind, stack(["t"])[:, 0], stack(theta_names), effort, current)


def _read_csv(path, n_actuators):
    return _table_log(path, "csv", read_csv_columns(path), n_actuators)


def _read_parquet(path, n_actuators):
    return _table_log(path, "parquet", read_parquet_columns(path), n_actuators)


def _read_run(path, n_actuators):
    path = Path(path)
    try:
        data = np.load(path / "result.npz", allow_pickle=False)
        summary = json.loads((path / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        raise LogError(f"not a readable run folder (summary.json and result.npz): {exc}", file=path) from None
    if "tau" not in data or "t" not in data:
        raise LogError("the run recorded no efforts: identification needs a tracking run", file=path,
                       column="tau")
    measured = data["measured"][:, :n_actuators] if "measured" in data else data["theta"]
    if measured.shape[1] != n_actuators or data["tau"].shape[1] != n_actuators:
        raise LogError(f"{measured.shape[1]} actuators in the run, {n_actuators} in the model", file=path,
                       column="theta")
    return _checked(path, "run", data["t"], measured, data["tau"],
                    names={"theta": [f"measured[{j}]" for j in range(n_actuators)],
                           "tau": [f"tau[{j}]" for j in range(n_actuators)]},
                    model=summary.get("plant_model") or summary.get("model"))


def _read_bag(path, n_actuators, topic=DEFAULT_TOPIC, joints=None):
    folder, messages = read_bag_messages(path, topic, "sensor_msgs/msg/JointState")
    stamps, positions, efforts, order = [], [], [], None
    for k, msg in enumerate(messages):
        names = list(msg.name)
        if order is None:
            wanted = list(joints) if joints else names
            if len(wanted) != n_actuators:
                raise LogError(f"{len(wanted)} joints ({short(wanted)}) for a model of {n_actuators} "
                               "actuators: --joints names them in actuator order", file=folder, column=topic, row=k)
            missing = [j for j in wanted if j not in names]
            if missing:
                raise LogError(f"joint {missing[0]!r} is not in the messages (they name {short(names)})",
                               file=folder, column=topic, row=k)
            order = [names.index(j) for j in wanted]
            index_names = names
        elif names != index_names:
            raise LogError(f"the joint names change (now {short(names)})", file=folder, column=topic, row=k)
        if len(msg.effort) != len(names) or len(msg.position) != len(names):
            raise LogError("a message without a position and an effort per joint", file=folder, column=topic, row=k)
        stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
        positions.append(np.asarray(msg.position, dtype=float)[order])
        efforts.append(np.asarray(msg.effort, dtype=float)[order])
    wanted = list(joints) if joints else [index_names[i] for i in order]
    return _checked(folder, "bag", stamps, np.array(positions), np.array(efforts),
                    names={"theta": [f"{topic} position {j}" for j in wanted],
                           "tau": [f"{topic} effort {j}" for j in wanted], "t": [f"{topic} header.stamp"]})


def read_log(path, n_actuators, topic=DEFAULT_TOPIC, joints=None):
    """Read a machine log (module docstring), its kind told by what ``path`` is.

    Parameters
    ----------
    path : str or Path
        A run folder (``summary.json`` and ``result.npz``), a ``.csv`` or ``.parquet`` file, or a ROS 2 bag
        (its folder, or a ``.mcap`` / ``.db3`` file in it).
    n_actuators : int
        The model's actuators (the columns or joints expected).
    topic : str
        A bag's JointState topic.
    joints : sequence of str, optional
        A bag's joint names in actuator order (default the first message's names).

    Returns
    -------
    Log

    Raises
    ------
    LogError
    """
    path = Path(path)
    if not path.exists():
        raise LogError("no such file or folder", file=path)
    if path.is_dir() and (path / "result.npz").is_file():
        return _read_run(path, n_actuators)
    if path.is_dir() and (path / "metadata.yaml").is_file() or path.suffix in (".mcap", ".db3"):
        return _read_bag(path, n_actuators, topic, joints)
    if path.suffix.lower() == ".csv":
        return _read_csv(path, n_actuators)
    if path.suffix.lower() in (".parquet", ".pq"):
        return _read_parquet(path, n_actuators)
    raise LogError("not a log this toolkit reads: a run folder, a .csv or .parquet table, or a ROS 2 bag", file=path)


def _run_series(run_dir):
    """A tracking run's ``t``, ``tau`` (N, m) and ``measured`` (N, 2 m) positions and rates, checked (LogError)."""
    try:
        with np.load(run_dir / "result.npz", allow_pickle=False) as npz:
            data = {key: npz[key] for key in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else short(str(exc), 100)
        raise LogError(f"not a readable run folder (result.npz: {why})", file=run_dir) from None
    if "tau" not in data or "t" not in data:
        raise LogError("the run recorded no efforts: export a tracking run", file=run_dir, column="tau")
    tau, t = np.asarray(data["tau"]), np.asarray(data["t"])
    if tau.ndim != 2 or t.ndim != 1 or len(t) != len(tau) or not len(t):
        raise LogError(f"result.npz is incomplete (t {t.shape}, tau {tau.shape})", file=run_dir, column="tau")
    m = tau.shape[1]
    if "measured" in data:
        measured = np.asarray(data["measured"])
    elif "theta" in data and "thetadot" in data:
        measured = np.hstack([data["theta"], data["thetadot"]])
    else:
        raise LogError("the run recorded no measured positions", file=run_dir, column="measured")
    if measured.ndim != 2 or measured.shape != (len(t), 2 * m):
        raise LogError(f"result.npz is incomplete (measured {measured.shape} for {len(t)} samples of {m} actuators)",
                       file=run_dir, column="measured")
    return {"t": t, "tau": tau, "measured": measured}


def export_bag(run_dir, out, topic=DEFAULT_TOPIC, storage="mcap", joint_names=None):
    """Write a run folder's measured positions and rates and commanded efforts as a ROS 2 bag.

    One ``sensor_msgs/msg/JointState`` per recorded sample on ``topic``: ``position`` the measured
    actuator positions, ``velocity`` the measured rates, ``effort`` the commanded efforts, the header
    stamp the run's time (from 0 s).

    Parameters
    ----------
    run_dir : str or Path
        A folder written by ``srspm-ctrl run`` (a tracking run).
    out : str or Path
        The bag to create: a folder (ROS 2's layout: ``metadata.yaml`` and ``NAME_0.mcap`` or ``.db3``),
        which must not exist.
    storage : {"mcap", "sqlite3"}
    joint_names : sequence of str, optional
        Default ``actuator1 .. actuatorM``.

    Returns
    -------
    Path
        The bag folder.
    """
    from ..errors import OutputError

    run_dir, out = Path(run_dir), Path(out)
    if storage not in BAG_STORAGES:
        raise LogError(f"unknown storage {storage!r}; known: {list(BAG_STORAGES)}")
    if out.exists():
        raise OutputError("exists already: a bag is written into a new folder", path=out)
    data = _run_series(run_dir)
    m = data["tau"].shape[1]
    measured = data["measured"]
    names = list(joint_names) if joint_names else [f"actuator{i + 1}" for i in range(m)]
    if len(names) != m:
        raise InputError(f"{len(names)} joint names for the run's {m} actuators: give {m}", argument="--joints")
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise InputError(f"joint {twice!r} named more than once", argument="--joints")
    store = message_types()
    joint_state = store.types["sensor_msgs/msg/JointState"]
    header, stamp = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]

    def messages():
        for k, t in enumerate(data["t"]):
            ns = int(round(float(t) * 1e9))
            yield ns, joint_state(header=header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                                  name=names, position=measured[k, :m].astype(float),
                                  velocity=measured[k, m:2 * m].astype(float), effort=data["tau"][k].astype(float))

    return write_bag_messages(out, topic, joint_state.__msgtype__, messages(), storage)
