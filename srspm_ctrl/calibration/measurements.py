"""Calibration measurements: read from CSV or Parquet, written, and simulated with a tracker on a model.

A measurements table has one row per measured pose:

- ``reading_1 .. reading_m``: the actuators' encoder readings (leg lengths or slider travels [m],
  crank angles [rad]);
- for 6-D poses (a tracker with a 6-D probe): ``x, y, z`` and the orientation as a unit quaternion
  ``qw, qx, qy, qz`` or as ``roll, pitch, yaw`` (``R = R_z(yaw) R_y(pitch) R_x(roll)``);
- for 3-D positions: ``target_1_x, target_1_y, target_1_z``, then target 2, ... ;
- for self-calibration with a fixture (a spherical joint holding a platform point at a point of the
  base, no tracker): the readings alone, the metadata saying ``"kind": "fixture"`` and giving
  ``fixture_m``, the fixture's nominal centre (base frame) and the platform point it holds.

A column's unit may follow its name in brackets, ``x [mm]``, ``yaw [deg]``: ``m``, ``mm``, ``um``,
``rad``, ``mrad``, ``deg``; without one it is SI (m, rad). The table's metadata (a ``# srspm-ctrl:``
comment line of a CSV, the schema metadata of a Parquet file) may give the noise standard
deviations and, for 3-D positions, the targets' nominal points on the platform; what ``srspm-ctrl
measure`` writes carries both.
"""

import re
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from ..core.geometry import gibbs_to_quaternion, gibbs_to_rpy, rodrigues_matrix, rotation_to_gibbs, rpy_to_gibbs
from ..core.tables import read_columns, read_metadata, write_table
from ..errors import InputError, LogError
from ..mechanisms.attachments import leg_attachments, rate_points
from .model import KINDS

__all__ = ["Measurements", "read_measurements", "write_measurements", "simulate_measurements", "read_poses",
           "write_poses", "held_poses", "NOISE_DEFAULTS"]

NOISE_DEFAULTS = {"noise_std_m": 1e-5, "angle_noise_std_rad": 1e-4, "reading_noise_std": 1e-7}
"""Standard deviations assumed when neither the file nor the caller gives them: a 10 um tracker, a
0.1 mrad probe orientation, encoders read to 0.1 um (or 0.1 urad)."""

_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "rad": 1.0, "mrad": 1e-3, "deg": np.pi / 180}
_NAME = re.compile(r"^\s*([^\[\]]+?)\s*(?:\[\s*([^\]]*?)\s*\])?\s*$")


@dataclass
class Measurements:
    """Measured poses of a machine.

    Attributes
    ----------
    readings : (N, m) ndarray
        Encoder readings [m or rad].
    kind : {"pose", "targets"}
    observed : (N, 6) or (N, 3 T) ndarray
        6-D: position [m] and Gibbs vector of the measured frame in the tracker's frame; 3-D: the
        targets' positions [m].
    targets : (T, 3) ndarray
        3-D: the targets' nominal points on the platform [m] (empty for 6-D).
    noise_std_m, angle_noise_std_rad, reading_noise_std : float
        Standard deviations of the tracker's positions [m], the probe's orientation [rad] and the
        readings [m or rad].
    fixture : (2, 3) ndarray or None
        ``fixture`` (self-calibration, no tracker): the fixture's nominal centre in the base frame and the
        platform point it holds [m]; ``observed`` is then zeros (N, 3) and ``noise_std_m`` the fixture's play.
    source : str
        Where they came from.
    rows : (N,) int ndarray
        Each pose's row in the source (0 first; a subset keeps its rows' numbers).
    """

    readings: np.ndarray
    kind: str
    observed: np.ndarray
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    noise_std_m: float = NOISE_DEFAULTS["noise_std_m"]
    angle_noise_std_rad: float = NOISE_DEFAULTS["angle_noise_std_rad"]
    reading_noise_std: float = NOISE_DEFAULTS["reading_noise_std"]
    source: str = ""
    rows: np.ndarray = None
    fixture: np.ndarray = None

    def __post_init__(self):
        if self.rows is None:
            self.rows = np.arange(len(self.readings))

    def __len__(self):
        return len(self.readings)

    def sigma(self):
        """Each residual row's standard deviation, (m + n_obs,): readings, then the tracker's numbers."""
        m = self.readings.shape[1]
        if self.kind == "pose":
            tracker = [self.noise_std_m] * 3 + [self.angle_noise_std_rad] * 3
        else:
            tracker = [self.noise_std_m] * self.observed.shape[1]
        return np.array([self.reading_noise_std] * m + tracker, dtype=float)

    def subset(self, rows):
        """The measurements of some rows."""
        rows = np.asarray(rows)
        return Measurements(self.readings[rows], self.kind, self.observed[rows], self.targets, self.noise_std_m,
                            self.angle_noise_std_rad, self.reading_noise_std, self.source, self.rows[rows],
                            self.fixture)

    def with_noise(self, **stds):
        """A copy with other standard deviations (keys of :data:`NOISE_DEFAULTS`; None keeps one)."""
        unknown = set(stds) - set(NOISE_DEFAULTS)
        if unknown:
            raise InputError(f"expected one of {sorted(NOISE_DEFAULTS)}", argument=sorted(unknown)[0])
        noise = {k: float(stds[k]) if stds.get(k) is not None else getattr(self, k) for k in NOISE_DEFAULTS}
        return Measurements(self.readings, self.kind, self.observed, self.targets, source=self.source,
                            rows=self.rows, fixture=self.fixture, **noise)


def _parse(columns, file):
    """{base name: (values in SI, unit given)} of a table's columns."""
    out = {}
    for name, values in columns.items():
        match = _NAME.match(name)
        base, unit = (match.group(1), match.group(2)) if match else (name, None)
        if unit is not None and unit not in _UNITS:
            raise LogError(f"unknown unit {unit!r} (use one of {', '.join(_UNITS)})", file=file, column=name)
        values = np.asarray(values, dtype=float)
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise LogError("not a finite number", file=file, column=name, row=int(bad[0]))
        out[base] = (values * (_UNITS[unit] if unit else 1.0), name)
    return out


def read_measurements(path, n_actuators):
    """Read a measurements table (``.csv`` or ``.parquet``, see the module's docs).

    Parameters
    ----------
    path : str or Path
    n_actuators : int
        The model's number of actuators (its ``reading_*`` columns).

    Returns
    -------
    Measurements

    Raises
    ------
    LogError
        Naming the file and the column (and the row of a bad value): a missing column, an unknown unit,
        a quaternion that is not unit, fewer than one row.
    """
    path = Path(path)
    cols = _parse(read_columns(path), path)
    meta = read_metadata(path)

    def need(name):
        if name not in cols:
            raise LogError("missing column", file=path, column=name)
        return cols[name][0]

    readings = np.column_stack([need(f"reading_{i + 1}") for i in range(n_actuators)])
    if not len(readings):
        raise LogError("the table has no rows", file=path)
    n_targets = 0
    while f"target_{n_targets + 1}_x" in cols:
        n_targets += 1
    fixture = None
    if meta.get("kind") == "fixture":
        kind, targets = "fixture", np.zeros((0, 3))
        observed = np.zeros((len(readings), 3))
        try:
            fixture = np.asarray(meta["fixture_m"], dtype=float).reshape(2, 3)
        except (KeyError, TypeError, ValueError):
            raise LogError("a fixture's measurements need its centre in the base and the platform point it holds "
                           "in the metadata (fixture_m: [[x, y, z], [x, y, z]])", file=path) from None
    elif n_targets:
        kind = "targets"
        observed = np.column_stack([need(f"target_{k + 1}_{a}") for k in range(n_targets) for a in "xyz"])
        targets = np.asarray(meta.get("targets_m", []), dtype=float).reshape(-1, 3)
        if len(targets) != n_targets:
            raise LogError(f"{n_targets} targets in the columns, {len(targets)} nominal points in the metadata "
                           "(targets_m): give each target's point on the platform", file=path)
    else:
        kind = "pose"
        observed = _pose_columns(cols, path)
        targets = np.zeros((0, 3))
    noise = {k: float(meta.get(k, v)) for k, v in NOISE_DEFAULTS.items()}
    return Measurements(readings, kind, observed, targets, source=str(path), fixture=fixture, **noise)


def _pose_columns(cols, path):
    """Poses (N, 6) [m, Gibbs] of parsed columns ``x, y, z`` and ``qw, qx, qy, qz`` or ``roll, pitch, yaw``."""
    def need(name):
        if name not in cols:
            raise LogError("missing column", file=path, column=name)
        return cols[name][0]

    position = np.column_stack([need(a) for a in "xyz"])
    if "qw" in cols:
        quat = np.column_stack([need(a) for a in ("qx", "qy", "qz", "qw")])
        norms = np.linalg.norm(quat, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1) > 1e-6)
        if bad.size:
            raise LogError(f"the quaternion's norm is {norms[bad[0]]:.9g}, not 1", file=path,
                           column=cols["qw"][1], row=int(bad[0]))
        if np.any(np.abs(quat[:, 3]) < 1e-9):
            raise LogError("a half-turn orientation has no Gibbs vector", file=path, column=cols["qw"][1],
                           row=int(np.flatnonzero(np.abs(quat[:, 3]) < 1e-9)[0]))
        gibbs = quat[:, :3] / quat[:, 3:4]
    else:
        angles = np.column_stack([need(a) for a in ("roll", "pitch", "yaw")])
        gibbs = np.array([rpy_to_gibbs(*row) for row in angles])
    return np.column_stack([position, gibbs])


def read_poses(path):
    """Poses (N, 6) [m, Gibbs] of a table with ``x, y, z`` and ``roll, pitch, yaw`` (or a quaternion) columns,
    units in brackets allowed (what ``srspm-ctrl calibration-poses`` writes)."""
    path = Path(path)
    poses = _pose_columns(_parse(read_columns(path), path), path)
    if not len(poses):
        raise LogError("the table has no rows", file=path)
    return poses


def write_poses(poses, path, metadata=None):
    """Write poses (N, 6) [m, Gibbs] as ``x, y, z, roll, pitch, yaw`` [m, rad] (CSV or Parquet by the suffix)."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    rpy = gibbs_to_rpy(poses[:, 3:6])
    cols = {"x": poses[:, 0], "y": poses[:, 1], "z": poses[:, 2], "roll": rpy[:, 0], "pitch": rpy[:, 1],
            "yaw": rpy[:, 2]}
    return write_table(path, cols, metadata)


def write_measurements(measurements, path, extra=None):
    """Write measurements as CSV or Parquet (by the suffix), SI units, with their noise and targets as metadata."""
    meas = measurements
    cols = {f"reading_{i + 1}": meas.readings[:, i] for i in range(meas.readings.shape[1])}
    if meas.kind == "fixture":
        pass  # the readings alone: the fixture holds the platform point at its centre
    elif meas.kind == "pose":
        quat = np.array([gibbs_to_quaternion(c) for c in meas.observed[:, 3:6]])
        for j, a in enumerate("xyz"):
            cols[a] = meas.observed[:, j]
        for j, a in zip((3, 0, 1, 2), ("qw", "qx", "qy", "qz")):
            cols[a] = quat[:, j]
    else:
        for k in range(len(meas.targets)):
            for j, a in enumerate("xyz"):
                cols[f"target_{k + 1}_{a}"] = meas.observed[:, 3 * k + j]
    meta = {"kind": meas.kind, **{k: getattr(meas, k) for k in NOISE_DEFAULTS}, **(extra or {})}
    if meas.kind == "targets":
        meta["targets_m"] = meas.targets.tolist()
    if meas.kind == "fixture":
        meta["fixture_m"] = np.asarray(meas.fixture).tolist()
    return write_table(path, cols, meta)


def _check_poses(model, poses, argument):
    poses = np.atleast_2d(np.asarray(poses, dtype=float))
    if poses.ndim != 2 or poses.shape[1] != 6:
        raise InputError(f"expected (N, 6) poses, got shape {poses.shape}", argument=argument)
    model.check_poses(poses, argument=argument, single=False)
    return poses


def simulate_measurements(model, poses, *, kind="pose", targets=None, fixture=None,
                          noise_std_m=NOISE_DEFAULTS["noise_std_m"], angle_noise_std_rad=None,
                          reading_noise_std=NOISE_DEFAULTS["reading_noise_std"], outliers=0.0, outlier_size_m=1e-3,
                          seed=0):
    """What a tracker and the encoders show of a machine at some poses (the whole loop without hardware).

    Parameters
    ----------
    model : Model
        The machine as it really is (its geometry and encoders make the readings).
    poses : (N, 6) array
        The platform frame's true poses [m, Gibbs].
    kind : {"pose", "targets"}
    targets : (T, 3) array, optional
        ``targets``: the targets' true points on the platform [m] (default: three platform joints).
    fixture : (2, 3) array, optional
        ``fixture``: the fixture's true centre in the base frame and the platform point it holds [m]; each pose's
        position is then the one that puts the point at the centre (its orientation as given).
    noise_std_m : float
        The tracker's position noise [m] (a fixture: its play, a random offset of the held point per pose).
    angle_noise_std_rad : float, optional
        ``pose``: the probe's orientation noise [rad] (default ``noise_std_m / 0.1 m``: a probe whose
        targets are 10 cm apart).
    reading_noise_std : float
        Encoder noise [m or rad].
    outliers : float
        Fraction of the poses whose tracker numbers are off by ``outlier_size_m`` in a random direction.
    seed : int

    Returns
    -------
    Measurements
    """
    if kind not in KINDS:
        raise InputError(f"expected one of {list(KINDS)}, got {kind!r}", argument="kind")
    rng = np.random.default_rng(seed)
    if kind == "fixture":
        if fixture is None or np.shape(fixture) != (2, 3):
            raise InputError("expected the fixture's centre and the platform point it holds, (2, 3) [m]",
                             argument="fixture")
        fixture = np.asarray(fixture, dtype=float)
        poses = held_poses(poses, fixture, rng.normal(scale=noise_std_m, size=np.shape(np.atleast_2d(poses))[:1]
                                                      + (3,)))
    poses = _check_poses(model, poses, "poses")
    if not 0.0 <= outliers < 0.5:
        raise InputError(f"expected a fraction in [0, 0.5), got {outliers}", argument="outliers")
    angle_std = noise_std_m / 0.1 if angle_noise_std_rad is None else float(angle_noise_std_rad)
    n = len(poses)
    theta = _actuators(model, poses)
    readings = model.encoders.reading(theta) + rng.normal(scale=reading_noise_std, size=theta.shape)
    if kind == "fixture":
        return Measurements(readings, kind, np.zeros((n, 3)), np.zeros((0, 3)), noise_std_m, angle_std,
                            reading_noise_std, source=f"simulated on {model.spec.name}", fixture=fixture)
    if kind == "pose":
        position = poses[:, :3] + rng.normal(scale=noise_std_m, size=(n, 3))
        gibbs = [rotation_to_gibbs(_rotation(c) @ _rotation(_gibbs_of_angle(rng.normal(scale=angle_std, size=3))))
                 for c in poses[:, 3:6]]
        observed = np.column_stack([position, np.array(gibbs)])
        targets_out = np.zeros((0, 3))
    else:
        targets_out = (rate_points(leg_attachments(model.spec)[1]) if targets is None
                       else np.atleast_2d(np.asarray(targets, dtype=float)))
        seen = []
        for x in poses:
            rot = np.asarray(rodrigues_matrix(ca.DM(x[3:6])))
            seen.append(np.concatenate([x[:3] + rot @ t for t in targets_out]))
        observed = np.array(seen) + rng.normal(scale=noise_std_m, size=(n, 3 * len(targets_out)))
    bad = rng.choice(n, size=int(round(outliers * n)), replace=False) if outliers else []
    for k in bad:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        for j in range(observed.shape[1] // 3 if kind == "targets" else 1):
            observed[k, 3 * j:3 * j + 3] += outlier_size_m * direction
    return Measurements(readings, kind, observed, targets_out, noise_std_m, angle_std, reading_noise_std,
                        source=f"simulated on {model.spec.name}")


def held_poses(poses, fixture, play=None):
    """Poses (N, 6) with the orientations of ``poses`` and the positions that put the fixture's platform point at
    its centre (``p = c - R a``, plus ``play`` (N, 3) [m] if given)."""
    poses = np.atleast_2d(np.asarray(poses, dtype=float)).copy()
    centre, held = np.asarray(fixture, dtype=float)
    for k, c in enumerate(poses[:, 3:6]):
        poses[k, :3] = centre - _rotation(c) @ held + (0.0 if play is None else play[k])
    return poses


def _rotation(gibbs):
    return np.asarray(rodrigues_matrix(ca.DM(gibbs)))


def _gibbs_of_angle(vector):
    """The Gibbs vector of the rotation by ``|vector|`` [rad] about ``vector``."""
    angle = np.linalg.norm(vector)
    return np.tan(0.5 * angle) * vector / angle if angle > 0 else np.zeros(3)


def _actuators(model, poses):
    """The actuator coordinates (N, m) of poses by the model's closed-form inverse kinematics."""
    x = ca.SX.sym("x", 6)
    mech = model.mechanism
    ik = ca.Function("actuators", [x], [mech.inverse_kinematics(x)[mech.actuators.tolist()]])
    return np.asarray(ik.map(len(poses))(poses.T)).T
