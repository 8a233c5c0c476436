"""Vehicle motion at the driver's head: specific force and angular velocity against time.

A telemetry table (CSV or Parquet) has the columns ``t`` [s], ``f_x, f_y, f_z`` (the specific force at
the head in the vehicle frame, x forward, y left, z up [m/s^2]: ``(0, 0, 9.81)`` at rest) and
``omega_x, omega_y, omega_z`` (the vehicle's angular velocity in its own frame [rad/s]). A ROS 2 bag
of ``sensor_msgs/msg/Imu`` messages gives the same numbers (``linear_acceleration`` is what an IMU
measures, the specific force; ``angular_velocity``; the time from each header stamp), read with
``rosbags`` (no ROS installation). Refused, naming the file, the column and the row: time that does
not increase, a gap longer than :data:`MAX_GAP` times the median sample interval, non-finite values.
"""

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.bags import message_types, read_bag_messages, write_bag_messages
from ..core.tables import read_columns
from ..errors import InputError, LogError

__all__ = ["Telemetry", "read_telemetry", "write_telemetry", "write_imu_bag", "COLUMNS", "GRAVITY", "MAX_GAP",
           "DEFAULT_IMU_TOPIC"]

COLUMNS = ("t", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
GRAVITY = 9.81
"""[m/s^2]: the specific force at rest is ``(0, 0, GRAVITY)``."""
MAX_GAP = 5.0
"""A sample interval longer than this many times the median one is a gap in the recording."""
DEFAULT_IMU_TOPIC = "/imu"


@dataclass
class Telemetry:
    """A vehicle's motion at the driver's head.

    Attributes
    ----------
    t : (N,) ndarray
        Time [s] from the first sample, strictly increasing.
    specific_force : (N, 3) ndarray
        In the vehicle frame [m/s^2].
    angular_velocity : (N, 3) ndarray
        In the vehicle frame [rad/s].
    name : str
    source : str
    """

    t: np.ndarray
    specific_force: np.ndarray
    angular_velocity: np.ndarray
    name: str = "telemetry"
    source: str = ""

    @property
    def duration(self):
        return float(self.t[-1] - self.t[0])

    def held(self, seconds):
        """The telemetry with its last sample held for ``seconds`` more (at its own last interval)."""
        if seconds <= 0:
            return self
        dt = float(self.t[-1] - self.t[-2])
        extra = self.t[-1] + dt * np.arange(1, int(round(seconds / dt)) + 1)
        n = len(extra)
        return Telemetry(np.concatenate([self.t, extra]),
                         np.vstack([self.specific_force, np.repeat(self.specific_force[-1:], n, axis=0)]),
                         np.vstack([self.angular_velocity, np.repeat(self.angular_velocity[-1:], n, axis=0)]),
                         self.name, self.source)

    def resampled(self, rate):
        """The telemetry on a uniform grid at ``rate`` [Hz] (linear interpolation), from 0 to its duration."""
        t = np.arange(0.0, self.duration + 0.5 / rate, 1.0 / rate)
        t = t[t <= self.duration + 1e-12]
        interp = [np.column_stack([np.interp(t, self.t - self.t[0], a[:, j]) for j in range(3)])
                  for a in (self.specific_force, self.angular_velocity)]
        return Telemetry(t, interp[0], interp[1], self.name, self.source)


def _checked(t, f, w, file, names, name):
    t = np.asarray(t, dtype=float)
    f, w = np.asarray(f, dtype=float).reshape(-1, 3), np.asarray(w, dtype=float).reshape(-1, 3)
    if len(t) < 2:
        raise LogError(f"{len(t)} samples: a telemetry needs at least two", file=file)
    for values, columns in ((t[:, None], names[:1]), (f, names[1:4]), (w, names[4:7])):
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            row, col = (int(v) for v in bad[0])
            raise LogError("not a finite number", file=file, column=columns[col], row=row)
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0)
    if back.size:
        raise LogError(f"time does not increase ({t[back[0]]:.9g} s, then {t[back[0] + 1]:.9g} s)", file=file,
                       column=names[0], row=int(back[0]) + 1)
    typical = float(np.median(steps))
    gaps = np.flatnonzero(steps > MAX_GAP * typical)
    if gaps.size:
        k = int(gaps[0])
        raise LogError(f"a gap of {steps[k]:.4g} s after {t[k]:.6g} s (samples are {typical:.4g} s apart): the "
                       "recording is missing a stretch", file=file, column=names[0], row=k + 1)
    return Telemetry(t - t[0], f, w, name, "" if file is None else str(file))


def read_telemetry(path, topic=DEFAULT_IMU_TOPIC):
    """Read a telemetry table (``.csv``, ``.parquet``) or a ROS 2 bag of ``sensor_msgs/msg/Imu``.

    Parameters
    ----------
    path : str or Path
    topic : str
        A bag's Imu topic.

    Returns
    -------
    Telemetry

    Raises
    ------
    LogError
        Naming the file, the column (or topic) and the row.
    """
    path = Path(path)
    if path.is_dir() or path.suffix in (".mcap", ".db3"):
        return _read_bag(path, topic)
    columns = read_columns(path)
    missing = [c for c in COLUMNS if c not in columns]
    if missing:
        raise LogError(f"missing column (a telemetry has {', '.join(COLUMNS)})", file=path, column=missing[0])
    return _checked(columns["t"], np.column_stack([columns[c] for c in COLUMNS[1:4]]),
                    np.column_stack([columns[c] for c in COLUMNS[4:7]]), path, COLUMNS, path.stem)


def _read_bag(path, topic):
    folder, messages = read_bag_messages(path, topic, "sensor_msgs/msg/Imu")
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in messages]
    forces = [(m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) for m in messages]
    rates = [(m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) for m in messages]
    names = [f"{topic} header.stamp"] + [f"{topic} linear_acceleration.{a}" for a in "xyz"] + [
        f"{topic} angular_velocity.{a}" for a in "xyz"]
    return _checked(stamps, forces, rates, folder, names, folder.name)


def write_telemetry(telemetry, path):
    """Write a telemetry as a CSV or Parquet table (by the suffix) with the columns ``t, f_x, ..., omega_z``."""
    from ..core.tables import write_table

    tel = telemetry
    columns = {"t": tel.t, **{c: tel.specific_force[:, j] for j, c in enumerate(COLUMNS[1:4])},
               **{c: tel.angular_velocity[:, j] for j, c in enumerate(COLUMNS[4:7])}}
    return write_table(path, columns)


def write_imu_bag(telemetry, out, topic=DEFAULT_IMU_TOPIC):
    """Write a telemetry as a ROS 2 bag (MCAP storage) of ``sensor_msgs/msg/Imu`` in the new folder ``out``."""
    if not str(topic).startswith("/"):
        raise InputError(f"a topic starts with '/', got {topic!r}", argument="topic")
    store = message_types()
    imu, vector = store.types["sensor_msgs/msg/Imu"], store.types["geometry_msgs/msg/Vector3"]
    quaternion = store.types["geometry_msgs/msg/Quaternion"]
    header, stamp = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    unknown = np.zeros(9)
    unknown[0] = -1.0  # covariance[0] = -1: the orientation is not given

    def messages():
        for k, t in enumerate(telemetry.t):
            ns = int(round(float(t) * 1e9))
            f, w = telemetry.specific_force[k], telemetry.angular_velocity[k]
            yield ns, imu(header=header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="head"),
                          orientation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0), orientation_covariance=unknown,
                          angular_velocity=vector(x=float(w[0]), y=float(w[1]), z=float(w[2])),
                          angular_velocity_covariance=np.zeros(9),
                          linear_acceleration=vector(x=float(f[0]), y=float(f[1]), z=float(f[2])),
                          linear_acceleration_covariance=np.zeros(9))

    return write_bag_messages(out, topic, imu.__msgtype__, messages())
