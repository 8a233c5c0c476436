"""Timed poses (recorded motion, waypoints) interpolated C2-smoothly with exact derivatives.

Rows ``t, x, y, z, roll_deg, pitch_deg, yaw_deg`` come inline (``points:``) or from a CSV file
(``file:``, with that header, relative to the scenario file). Each of the six columns is a cubic
spline in time (scipy's ``CubicSpline``; ``boundary: clamped`` starts and ends at rest,
``natural`` has zero curvature at the ends), so position, velocity and acceleration are
continuous; the spline becomes a piecewise-polynomial CasADi expression, so ``xdot_d`` and
``xddot_d`` are exact. Roll, pitch and yaw compose as ``R = R_z(yaw) R_y(pitch) R_x(roll)`` and
are converted to the Gibbs vector. Before the first and after the last time the first and last
pose are held.

The expression costs a few operations per segment and axis at every evaluation: thousands of
rows work, but resample long recordings to the rate the motion needs.
"""

from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import SpecError, short
from ..spec.schema import Field
from .base import TrajectoryType, make_trajectory, rotation_gibbs_expression

__all__ = ["waypoints", "WAYPOINTS", "COLUMNS", "read_waypoints_csv", "MAX_ROWS"]

COLUMNS = ("t", "x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg")
MAX_ROWS = 20_000
BOUNDARIES = ("clamped", "natural")


def _piecewise(t, knots, coefficients, first, last):
    """SX of a piecewise cubic: ``coefficients`` (4, n-1) in the local power basis of each segment."""
    expr = ca.SX(last)
    for k in reversed(range(len(knots) - 1)):
        dt = t - knots[k]
        c3, c2, c1, c0 = coefficients[:, k]
        poly = ((c3 * dt + c2) * dt + c1) * dt + c0
        expr = ca.if_else(t < knots[k + 1], poly, expr)
    return ca.if_else(t < knots[0], first, expr)


def waypoints(rows, boundary="clamped"):
    """A trajectory through timed poses.

    Parameters
    ----------
    rows : (N, 7) array
        ``t [s], x, y, z [m], roll, pitch, yaw [deg]``, times strictly increasing, N >= 2.
    boundary : {"clamped", "natural"}
        End conditions of the splines: zero velocity, or zero curvature.

    Returns
    -------
    Trajectory
        Natural length: the last time.
    """
    from scipy.interpolate import CubicSpline

    rows = np.asarray(rows, dtype=float)
    times = rows[:, 0]
    spline = CubicSpline(times, rows[:, 1:], bc_type=boundary, axis=0)
    t = ca.SX.sym("t")
    axes = [_piecewise(t, times, spline.c[:, :, j], rows[0, j + 1], rows[-1, j + 1]) for j in range(6)]
    angles = [a * (np.pi / 180.0) for a in axes[3:]]
    pose = ca.vertcat(*axes[:3], rotation_gibbs_expression(*angles))
    return make_trajectory("waypoints", pose, t, float(times[-1]), extends=True)  # holds the last pose


def read_waypoints_csv(path, file=None, key="trajectory.file"):
    """Rows (N, 7) of a waypoint CSV with the header ``t, x, y, z, roll_deg, pitch_deg, yaw_deg``.

    Raises
    ------
    SpecError
        Unreadable file, another header, a row that is not seven numbers (named by its line).
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read waypoint file {short(str(path), 120)}: {exc.strerror or exc}", file=file,
                        key=key) from None
    except UnicodeDecodeError:
        raise SpecError(f"waypoint file {short(str(path), 120)} is not UTF-8 text", file=file, key=key) from None
    lines = [(n + 1, line.strip()) for n, line in enumerate(text.splitlines())]
    lines = [(n, line) for n, line in lines if line and not line.startswith("#")]
    if not lines:
        raise SpecError(f"waypoint file {short(str(path), 120)} is empty", file=file, key=key)
    header = tuple(h.strip() for h in lines[0][1].split(","))
    if header != COLUMNS:
        raise SpecError(f"waypoint file {short(str(path), 120)}: the header must be {','.join(COLUMNS)}, "
                        f"got {short(lines[0][1])}", file=file, key=key)
    if len(lines) - 1 > MAX_ROWS:
        raise SpecError(f"waypoint file has {len(lines) - 1} rows, more than the {MAX_ROWS} allowed: resample it",
                        file=file, key=key)
    rows = []
    for n, line in lines[1:]:
        parts = line.split(",")
        try:
            values = [float(v) for v in parts]
        except ValueError:
            values = None
        if values is None or len(values) != len(COLUMNS):
            raise SpecError(f"waypoint file {short(str(path), 120)} line {n}: expected {len(COLUMNS)} numbers, "
                            f"got {short(line)}", file=file, key=key)
        rows.append(values)
    return np.array(rows)


def check_rows(rows, file=None, key="trajectory.points"):
    """Refuse rows that are not finite, too few, too many, or not increasing in time."""
    rows = np.asarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != len(COLUMNS) or len(rows) < 2:
        raise SpecError(f"expected at least two rows of {len(COLUMNS)} numbers ({', '.join(COLUMNS)})",
                        file=file, key=key)
    if len(rows) > MAX_ROWS:
        raise SpecError(f"{len(rows)} rows, more than the {MAX_ROWS} allowed: resample", file=file, key=key)
    if not np.all(np.isfinite(rows)):
        row = int(np.flatnonzero(~np.all(np.isfinite(rows), axis=1))[0])
        raise SpecError(f"row {row} is not finite: {short(rows[row].tolist())}", file=file, key=key)
    steps = np.diff(rows[:, 0])
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise SpecError(f"times must increase strictly: row {row} has t = {rows[row, 0]:g} after "
                        f"{rows[row - 1, 0]:g}", file=file, key=key)
    if np.any(np.abs(rows[:, 1:4]) > 1e3) or np.any(np.abs(rows[:, 4:]) > 360):
        raise SpecError("positions must lie within 1000 m and angles within 360 deg", file=file, key=key)
    return rows


class _Waypoints(TrajectoryType):
    name = "waypoints"
    schema = {
        "file": Field("string", "CSV file of rows t, x, y, z, roll_deg, pitch_deg, yaw_deg (relative to the "
                                "scenario file); or give points", default=None),
        "points": Field("list", "rows [t, x, y, z, roll_deg, pitch_deg, yaw_deg] [s, m, deg]; or give file",
                        default=None),
        "boundary": Field("choice", "spline end conditions: clamped (start and end at rest) or natural",
                          default="clamped", choices=BOUNDARIES),
    }

    def build(self, params, *, file=None, prefix="trajectory", base=None):
        source, points = params["file"], params["points"]
        if (source is None) == (points is None):
            raise SpecError("give either file or points", file=file, key=f"{prefix}.points")
        if source is not None:
            path = Path(source).expanduser()
            if not path.is_absolute() and base is not None:
                path = Path(base) / path
            rows = read_waypoints_csv(path, file=file, key=f"{prefix}.file")
            key = f"{prefix}.file"
        else:
            if not all(isinstance(r, list) and len(r) == len(COLUMNS) and
                       all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in r) for r in points):
                raise SpecError(f"each row must be a list of {len(COLUMNS)} numbers ({', '.join(COLUMNS)})",
                                file=file, key=f"{prefix}.points")
            rows, key = points, f"{prefix}.points"
        try:
            rows = check_rows(rows, file=file, key=key)
        except OverflowError:
            raise SpecError("a number is too large", file=file, key=key) from None
        return waypoints(rows, params["boundary"])


WAYPOINTS = _Waypoints()
