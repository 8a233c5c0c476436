"""The pose grids of a workspace map: positions at one orientation, orientations at one position, a 6-D box,
or a lower-mobility model's task coordinates.

A grid holds the cell centres of a box divided into ``resolution`` cells per varied axis, so that the
volume within the limits is the count of feasible centres times the cell's volume. Orientations are
roll, pitch and yaw in degrees (``R = R_z(yaw) R_y(pitch) R_x(roll)``); the poses the model sees are
Gibbs vectors of them. A task of fewer than six coordinates (a Delta's ``x, y, z``, a 3-PRS's
``z, c1, c2``) is mapped in those coordinates alone: positions [m], and each Gibbs component ``c_i`` as
the angle ``2 atan(c_i)`` [deg] (:data:`TASK_ANGLES`: the rotation angle of a rotation about that axis
alone, so a planar 3-RRR's ``c3`` is its yaw exactly).
"""

import dataclasses

import numpy as np

from ..core.geometry import rpy_to_gibbs
from ..core.geometry import gibbs_to_rpy
from ..core.memory import available_memory, check_memory
from ..errors import InputError

__all__ = ["PoseGrid", "pose_grid", "poses_of", "gibbs_of_rpy_deg", "rpy_deg_of_gibbs", "home_coordinates",
           "coordinate_names",
           "COORDINATES", "TASK_ANGLES", "DEFAULT_RESOLUTION", "BYTES_PER_POINT", "available_memory"]

COORDINATES = ("x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg")
"""The grid's coordinates: position [m], then roll, pitch, yaw [deg]."""

TASK_ANGLES = ("c1_angle_deg", "c2_angle_deg", "c3_angle_deg")
"""A lower-mobility task grid's orientation coordinates: ``2 atan(c_i)`` of the Gibbs components [deg]."""

DEFAULT_RESOLUTION = {3: 64, 6: 10}
"""Cells per varied axis by default: 64 for a 3-D map (262,144 poses), 10 for a 6-D one (a million); a map of
another size as many as make about 262,144 poses in all (512 per axis in 2-D)."""

BYTES_PER_POINT = 160
"""What one grid point costs in memory while a map is summarised (its classification and indices)."""


def coordinate_names(kind):
    """A grid's six coordinates: :data:`COORDINATES`, or for a task grid the positions and :data:`TASK_ANGLES`."""
    return COORDINATES[:3] + TASK_ANGLES if kind == "task" else COORDINATES


@dataclasses.dataclass(frozen=True)
class PoseGrid:
    """Cell centres of a box of poses.

    Attributes
    ----------
    kind : str
        ``"position"`` (x, y, z at a fixed orientation), ``"orientation"`` (roll, pitch, yaw at a fixed
        position), ``"full"`` (all six) or ``"task"`` (a lower-mobility model's task coordinates).
    varied : tuple of int
        Which coordinates (:attr:`names`) vary, in grid order (the last varies fastest).
    axes : tuple of (n,) ndarray
        The cell centres along each varied coordinate [m or deg].
    fixed : (6,) ndarray
        The coordinates that do not vary (the varied ones are ignored) [m, deg].
    """

    kind: str
    varied: tuple
    axes: tuple
    fixed: np.ndarray

    @property
    def names(self):
        """The six coordinates' names (:func:`coordinate_names` of the kind)."""
        return coordinate_names(self.kind)

    @property
    def varied_names(self):
        return tuple(self.names[v] for v in self.varied)

    @property
    def mixed(self):
        """Positions and angles both vary (a 6-D map, a task such as ``x, y, c3``): a ball counts an angle as
        the arc it sweeps at the characteristic length."""
        return any(v < 3 for v in self.varied) and any(v >= 3 for v in self.varied)

    @property
    def ball_unit(self):
        """The unit of the safe ball's radius: ``deg`` when only angles vary, else ``m``."""
        return "deg" if all(v >= 3 for v in self.varied) else "m"

    @property
    def shape(self):
        return tuple(len(a) for a in self.axes)

    @property
    def size(self):
        return int(np.prod(self.shape))

    @property
    def spacing(self):
        """Cell size along each varied axis [m or deg]."""
        return tuple(float(a[1] - a[0]) if len(a) > 1 else 0.0 for a in self.axes)

    @property
    def cell_volume(self):
        """Volume of one cell, angles in radians [m^3, rad^3, or m^3 rad^3]."""
        sizes = [s if COORDINATES[v][0] in "xyz" and len(COORDINATES[v]) == 1 else np.radians(s)
                 for s, v in zip(self.spacing, self.varied)]
        return float(np.prod(sizes))

    @property
    def volume_unit(self):
        metres, radians = sum(v < 3 for v in self.varied), sum(v >= 3 for v in self.varied)
        return " ".join(f"{unit}^{k}" if k > 1 else unit for unit, k in (("m", metres), ("rad", radians)) if k)

    def coordinates(self, start=0, stop=None):
        """The coordinates of points ``start .. stop`` (flat, C order), (k, 6) [m, deg]."""
        stop = self.size if stop is None else min(stop, self.size)
        return self.coordinates_of(np.arange(start, stop))

    def coordinates_of(self, rows):
        """The coordinates of the points of flat indices ``rows`` (k,), (k, 6) [m, deg]."""
        rows = np.asarray(rows, dtype=np.int64)
        index = np.unravel_index(rows, self.shape)
        out = np.tile(self.fixed, (len(rows), 1))
        for axis, (coordinate, centres) in enumerate(zip(self.varied, self.axes)):
            out[:, coordinate] = centres[index[axis]]
        return out

    def poses(self, start=0, stop=None):
        """The task poses of points ``start .. stop``, (k, 6) [m, Gibbs], or for a task grid (k, n_task) in the
        task's coordinates (the varied ones, in pose order)."""
        coordinates = self.coordinates(start, stop)
        if self.kind != "task":
            return poses_of(coordinates)
        pose = coordinates.copy()
        pose[:, 3:6] = np.tan(np.radians(coordinates[:, 3:6]) / 2)
        return pose[:, sorted(self.varied)]

    def to_dict(self):
        return {"kind": self.kind, "varied": list(self.varied_names),
                "min": [float(a[0] - s / 2) for a, s in zip(self.axes, self.spacing)],
                "max": [float(a[-1] + s / 2) for a, s in zip(self.axes, self.spacing)],
                "resolution": list(self.shape), "fixed": dict(zip(self.names, map(float, self.fixed)))}


def poses_of(coordinates):
    """Task poses (k, 6) [m, Gibbs] of grid coordinates (k, 6) [m, deg]."""
    coordinates = np.asarray(coordinates, dtype=float)
    out = np.empty_like(coordinates)
    out[:, 0:3] = coordinates[:, 0:3]
    roll, pitch, yaw = np.radians(coordinates[:, 3:6]).T / 2  # half angles of the quaternion
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    # quaternion of R_z(yaw) R_y(pitch) R_x(roll); the Gibbs vector is its vector part over its scalar part
    w = cr * cp * cy + sr * sp * sy
    vx = sr * cp * cy - cr * sp * sy
    vy = cr * sp * cy + sr * cp * sy
    vz = cr * cp * sy - sr * sp * cy
    with np.errstate(divide="ignore", invalid="ignore"):
        out[:, 3], out[:, 4], out[:, 5] = vx / w, vy / w, vz / w
    return out


def _vector(value, length, flag):
    if value is None:
        return None
    try:
        out = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"expected {length} numbers, got {value!r}", argument=flag) from None
    if out.shape != (length,):
        raise InputError(f"expected {length} numbers, got {out.size}", argument=flag)
    if not np.isfinite(out).all():
        raise InputError("the values must be finite", argument=flag)
    return out


def _task_grid_coordinates(pose):
    """A whole pose (6,) [m, Gibbs] as a task grid's coordinates [m, deg]: each ``c_i`` as ``2 atan(c_i)``."""
    pose = np.asarray(pose, dtype=float)
    return np.concatenate([pose[0:3], np.degrees(2 * np.arctan(pose[3:6]))])


def home_coordinates(model):
    """The model's home in the six coordinates of its grids [m, deg]: the safe zone's centre.

    A lower-mobility model's (a task grid's): the task coordinates at home, the held ones' values, and 0 for
    those the closures determine (a task grid neither varies nor reads them).
    """
    mech = model.mechanism
    if model.full_pose:
        return np.concatenate([mech.home[0:3], rpy_deg_of_gibbs(mech.home[3:6])])
    pose = np.zeros(6)
    for index, value in mech.held_pose.items():
        pose[index] = value
    pose[mech.pose_indices] = mech.home
    return _task_grid_coordinates(pose)


def _default_box(model, varied):
    """The model file's ``workspace`` box as grid coordinates: positions as they are, the Gibbs half widths as
    roll, pitch and yaw ranges of the same rotation angle ``2 atan(half width)`` (a task's: its own
    coordinates, each ``c_i`` as ``2 atan(c_i)`` with the half width's angle about it)."""
    centre, half = model.mechanism.workspace
    if not model.full_pose:
        rows = model.mechanism.pose_indices
        low, high = np.empty(len(rows)), np.empty(len(rows))
        for k, row in enumerate(rows):
            if row < 3:
                low[k], high[k] = centre[k] - half[k], centre[k] + half[k]
            else:
                mid, width = np.degrees(2 * np.arctan(centre[k])), np.degrees(2 * np.arctan(half[k]))
                low[k], high[k] = mid - width, mid + width
        return low, high
    centre_rpy = np.degrees(gibbs_to_rpy(centre[3:6]))
    low = np.concatenate([centre[0:3] - half[0:3], centre_rpy - np.degrees(2 * np.arctan(half[3:6]))])
    high = np.concatenate([centre[0:3] + half[0:3], centre_rpy + np.degrees(2 * np.arctan(half[3:6]))])
    return low[list(varied)], high[list(varied)]



def pose_grid(model, *, orientation_rpy_deg=None, position=None, box_min=None, box_max=None, resolution=None,
              max_bytes=None):
    """The grid of a workspace map, its arguments checked.

    Parameters
    ----------
    model : Model
    orientation_rpy_deg : (3,) sequence, optional
        A constant-orientation map at this roll, pitch, yaw [deg] (the default: level, positions vary).
    position : (3,) sequence, optional
        An orientation map at this position [m] (roll, pitch, yaw vary).
    box_min, box_max : sequence, optional
        The box of the varied coordinates: three values (positions [m] or angles [deg]) for a 3-D map,
        six (x, y, z [m], roll, pitch, yaw [deg]) for a 6-D map (neither orientation nor position given).
        Default: the model file's ``workspace`` box.
    resolution : int or sequence of int, optional
        Cells per varied axis (at least 2; default :data:`DEFAULT_RESOLUTION`).
    max_bytes : float, optional
        Memory the map may use (default half of what is available): a finer grid is refused.

    Returns
    -------
    PoseGrid

    Raises
    ------
    InputError
        Naming the argument: both an orientation and a position, a box of the wrong length, empty or
        inverted, a resolution below 2, or more points than fit in memory.
    """
    if orientation_rpy_deg is not None and position is not None:
        raise InputError("give an orientation (a map of positions) or a position (a map of orientations), not both",
                         argument="position")
    six = position is None and orientation_rpy_deg is None and box_min is not None and np.size(box_min) == 6
    if not model.full_pose:
        if orientation_rpy_deg is not None or position is not None:
            raise InputError(f"a lower-mobility model is mapped in its task coordinates "
                             f"({', '.join(model.mechanism.task_names)}), the others at what the mechanism holds or "
                             "its closures determine: give a box of those, not a fixed "
                             f"{'orientation' if position is None else 'position'}",
                             argument="orientation_rpy_deg" if position is None else "position")
        kind, varied = "task", tuple(int(i) for i in model.mechanism.pose_indices)
    elif six:
        kind, varied = "full", (0, 1, 2, 3, 4, 5)
    elif position is not None:
        kind, varied = "orientation", (3, 4, 5)
    else:
        kind, varied = "position", (0, 1, 2)
    fixed = np.zeros(6)
    if kind == "task":
        fixed = home_coordinates(model)
    elif kind == "position":
        fixed[3:6] = _vector(orientation_rpy_deg, 3, "orientation_rpy_deg") if orientation_rpy_deg is not None \
            else np.degrees(gibbs_to_rpy(model.mechanism.home[3:6]))
    elif kind == "orientation":
        fixed[0:3] = _vector(position, 3, "position")
    n = len(varied)
    names = coordinate_names(kind)
    low_default, high_default = _default_box(model, varied)
    low = _vector(box_min, n, "box_min") if box_min is not None else low_default
    high = _vector(box_max, n, "box_max") if box_max is not None else high_default
    if not np.all(high > low):
        bad = int(np.flatnonzero(~(high > low))[0])
        what = "empty" if high[bad] == low[bad] else "inverted"
        raise InputError(f"the box is {what} along {names[varied[bad]]}: min {low[bad]:g}, max {high[bad]:g}",
                         argument="box_max")
    if resolution is None:
        cells = np.full(n, DEFAULT_RESOLUTION.get(n, round(2 ** (18 / n))))
    else:
        try:
            cells = np.broadcast_to(np.asarray(resolution), (n,)).astype(float)
        except (ValueError, TypeError):
            raise InputError(f"expected one or {n} cell counts, got {resolution!r}", argument="resolution") from None
        if not np.all(np.isfinite(cells)) or np.any(cells != np.round(cells)) or np.any(cells < 2):
            raise InputError(f"the resolution is a whole number of cells per axis, at least 2, got {resolution!r}",
                             argument="resolution")
        cells = cells.astype(int)
    points = int(np.prod(cells.astype(float)))
    check_memory(points * BYTES_PER_POINT, f"{points:,} poses", "resolution",
                 "lower the resolution, or split the box into parts (each a map of its own, on a cluster with "
                 "--workers or --scheduler)", max_bytes)
    axes = tuple(lo + (np.arange(k) + 0.5) * (hi - lo) / k for lo, hi, k in zip(low, high, cells))
    return PoseGrid(kind, varied, axes, fixed)


def gibbs_of_rpy_deg(rpy):
    """The Gibbs vector (3,) of roll, pitch, yaw [deg]."""
    return np.asarray(rpy_to_gibbs(*np.radians(np.asarray(rpy, dtype=float))), dtype=float).ravel()


def rpy_deg_of_gibbs(c):
    """Roll, pitch, yaw [deg] (3,) of a Gibbs vector."""
    return np.degrees(gibbs_to_rpy(c))

