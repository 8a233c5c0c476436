"""The shipped trajectory types: circle, lissajous, rectangle, rest_to_rest, hold and sinusoid.

Each is a Python function returning a :class:`~srspm_ctrl.trajectories.base.Trajectory` and a
registered :class:`~srspm_ctrl.trajectories.base.TrajectoryType` (the module constants) that reads
it from a scenario file.
"""

import casadi as ca
import numpy as np

from ..core.geometry import gibbs_to_rpy
from ..errors import SpecError
from ..spec.schema import Field
from .base import (ORIENTATION_SCHEMA, TrajectoryType, constant_orientation, make_trajectory,
                   rotation_gibbs_expression)

__all__ = [
    "circle",
    "lissajous",
    "rectangle",
    "rest_to_rest",
    "hold",
    "sinusoid",
    "rest_to_rest_min_duration",
    "PROFILES",
    "CIRCLE",
    "LISSAJOUS",
    "RECTANGLE",
    "REST_TO_REST",
    "HOLD",
    "SINUSOID",
]


def circle(centre=(0.0, 0.0, 1.0), radius=0.4, period=1.57, orientation=(0.0, 0.0, 0.0), phase=0.0):
    """Horizontal circle about ``centre`` [m], one turn per ``period`` [s], orientation (Gibbs) held."""
    t = ca.SX.sym("t")
    w = 2 * np.pi / period
    pos = ca.vertcat(centre[0] + radius * ca.cos(w * t + phase), centre[1] + radius * ca.sin(w * t + phase), centre[2])
    return make_trajectory("circle", ca.vertcat(pos, ca.DM(orientation)), t, period, extends=True)


def lissajous(amplitude=(0.4, 0.2, 0.133), frequency=(2.0, 8.0, 4.0), phase=(np.pi / 2, 0.0, np.pi / 2),
              centre=(0.0, 0.0, 1.0), orientation=(0.0, 0.0, 0.0), duration=3.14):
    """3-D Lissajous curve ``centre_i + A_i sin(w_i t - delta_i)`` (report Table A.2 by default)."""
    t = ca.SX.sym("t")
    pos = ca.vertcat(*[centre[i] + amplitude[i] * ca.sin(frequency[i] * t - phase[i]) for i in range(3)])
    return make_trajectory("lissajous", ca.vertcat(pos, ca.DM(orientation)), t, duration, extends=True)


def rectangle(centre=(0.0, 0.0, 1.0), size=(1.0, 0.5), period=4.0, orientation=(0.0, 0.0, 0.0)):
    """Rectangle ``size = (x, y)`` [m] at constant speed along the sides, once per ``period`` [s].

    Starts at the corner ``centre - size/2`` going along +x, counter-clockwise. The corners
    are velocity jumps on purpose (report section 7.3); the reference repeats after ``period``.
    """
    t = ca.SX.sym("t")
    a, b = size
    perimeter = 2 * (a + b)
    speed = perimeter / period
    s = ca.fmod(t * speed, perimeter)
    x0, y0 = centre[0] - a / 2, centre[1] - b / 2
    x = ca.if_else(s < a, x0 + s,
         ca.if_else(s < a + b, x0 + a,
          ca.if_else(s < 2 * a + b, x0 + a - (s - a - b), x0)))
    y = ca.if_else(s < a, y0,
         ca.if_else(s < a + b, y0 + (s - a),
          ca.if_else(s < 2 * a + b, y0 + b, y0 + b - (s - 2 * a - b))))
    return make_trajectory("rectangle", ca.vertcat(x, y, centre[2], ca.DM(orientation)), t, period, extends=True)


PROFILES = {
    # shape s(u) on u in [0, 1] and its peak |s''| (for the acceleration limit)
    "quintic": (lambda u: 10 * u**3 - 15 * u**4 + 6 * u**5, 10 / np.sqrt(3)),
    "cycloidal": (lambda u: u - ca.sin(2 * np.pi * u) / (2 * np.pi), 2 * np.pi),
}


def _pose_expression(pose, orientation_units):
    """A (6,) pose whose last three entries are Gibbs or, for ``rpy_deg``, roll/pitch/yaw [deg]."""
    if orientation_units == "gibbs":
        return pose
    angles = pose[3:6] * (np.pi / 180.0)
    return ca.vertcat(pose[0:3], rotation_gibbs_expression(angles[0], angles[1], angles[2]))


def rest_to_rest(start, end, duration, profile="quintic", t_start=0.0, orientation_units="gibbs"):
    """Rest-to-rest motion between two poses (any task coordinates), held after arriving.

    Parameters
    ----------
    start, end : (6,) array
        Poses [m, Gibbs] (or [m, deg] of roll/pitch/yaw with ``orientation_units="rpy_deg"``).
    duration : float
        Motion time [s].
    profile : {"quintic", "cycloidal"}
        Normalised shape with zero velocity (and acceleration for the quintic) at both ends.
    t_start : float
        Time the motion starts [s]; held at ``start`` before.
    orientation_units : {"gibbs", "rpy_deg"}
        How the last three entries of ``start`` and ``end`` are read; they are interpolated in
        those units.
    """
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {sorted(PROFILES)}")
    t = ca.SX.sym("t")
    u = ca.fmin(ca.fmax((t - t_start) / duration, 0), 1)
    shape = PROFILES[profile][0](u)
    start, end = ca.DM(start), ca.DM(end)
    pose = _pose_expression(start + (end - start) * shape, orientation_units)
    return make_trajectory(f"rest_to_rest_{profile}", pose, t, t_start + duration, extends=True)


def rest_to_rest_min_duration(distance, max_acceleration, profile="quintic"):
    """Shortest duration [s] of a rest-to-rest move of ``distance`` [m] within ``max_acceleration`` [m/s^2].

    Peak acceleration of ``d s(t/T)`` is ``d * max|s''| / T^2``.
    """
    return float(np.sqrt(abs(distance) * PROFILES[profile][1] / max_acceleration))


def hold(pose, orientation_units="gibbs"):
    """Constant pose [m, Gibbs] (or [m, deg] of roll/pitch/yaw with ``orientation_units="rpy_deg"``)."""
    t = ca.SX.sym("t")
    return make_trajectory("hold", _pose_expression(ca.DM(pose) + 0 * t, orientation_units), t, 0.0, extends=True)


def sinusoid(centre=(0.0, 0.0, 1.0), orientation_rpy_deg=(0.0, 0.0, 0.0), amplitude=(0.0,) * 6,
             frequency=(0.0,) * 6, phase=(0.0,) * 6, duration=None):
    """Independent sinusoids on all six task coordinates (motion cueing).

    Position ``centre + A sin(2 pi f t + phi)`` per axis; roll, pitch and yaw likewise about
    their means, composed as ``R = R_z(yaw) R_y(pitch) R_x(roll)`` and converted to the Gibbs
    vector (exact derivatives by AD).

    Parameters
    ----------
    centre : (3,) array
        Mean position [m].
    orientation_rpy_deg : (3,) array
        Mean roll, pitch, yaw [deg].
    amplitude : (6,) array
        [m, m, m, deg, deg, deg].
    frequency : (6,) array
        [Hz].
    phase : (6,) array
        [rad].
    duration : float, optional
        Natural length [s]; default the longest period among the moving axes (1 s if none moves).
    """
    t = ca.SX.sym("t")
    amp, freq, ph = (np.asarray(v, dtype=float) for v in (amplitude, frequency, phase))
    mean = np.concatenate([np.asarray(centre, dtype=float), np.asarray(orientation_rpy_deg, dtype=float)])
    axes = [mean[i] + amp[i] * ca.sin(2 * np.pi * freq[i] * t + ph[i]) for i in range(6)]
    angles = [a * (np.pi / 180.0) for a in axes[3:]]
    pose = ca.vertcat(*axes[:3], rotation_gibbs_expression(*angles))
    moving = freq[(amp != 0) & (freq > 0)]
    if duration is None:
        duration = float(1.0 / moving.min()) if moving.size else 1.0
    return make_trajectory("sinusoid", pose, t, duration, extends=True)


class FunctionTrajectory(TrajectoryType):
    """A trajectory type reading its schema's keys as the keyword arguments of a function.

    Parameters
    ----------
    name : str
    factory : callable
        ``factory(**params) -> Trajectory``.
    schema : dict
    held_orientation : bool
        The schema includes :data:`~srspm_ctrl.trajectories.base.ORIENTATION_SCHEMA`, read into the
        factory's ``orientation`` (Gibbs).
    """

    def __init__(self, name, factory, schema, held_orientation=True):
        self.name = name
        self.factory = factory
        self.held_orientation = held_orientation
        self.schema = {**schema, **(ORIENTATION_SCHEMA if held_orientation else {})}

    def build(self, params, *, file=None, prefix="trajectory", base=None):
        params = dict(params)
        if self.held_orientation:
            params["orientation"] = constant_orientation(params, file, prefix)
        self.check(params, file, prefix)
        return self.factory(**params)

    def check(self, params, file, prefix):
        """Checks across keys (default none)."""


_VEC3 = lambda doc, default, **kw: Field("vector", doc, default=list(default), length=3, **kw)  # noqa: E731
_POSITION = dict(minimum=-100.0, maximum=100.0)
_PERIOD = dict(minimum=1e-3, maximum=1e6)

CIRCLE = FunctionTrajectory("circle", circle, {
    "centre": _VEC3("centre [m]", (0.0, 0.0, 1.0), **_POSITION),
    "radius": Field("positive", "radius [m]", default=0.4, maximum=100.0, unit="m"),
    "period": Field("positive", "time of one turn [s]", default=1.57, unit="s", **_PERIOD),
    "phase": Field("real", "starting angle [rad]", default=0.0, minimum=-1e3, maximum=1e3),
})
LISSAJOUS = FunctionTrajectory("lissajous", lissajous, {
    "amplitude": _VEC3("amplitudes [m]", (0.4, 0.2, 0.133), minimum=-100.0, maximum=100.0),
    "frequency": _VEC3("angular frequencies [rad/s]", (2.0, 8.0, 4.0), minimum=-1e4, maximum=1e4),
    "phase": _VEC3("phase lags delta [rad]", (np.pi / 2, 0.0, np.pi / 2), minimum=-1e3, maximum=1e3),
    "centre": _VEC3("centre [m]", (0.0, 0.0, 1.0), **_POSITION),
    "duration": Field("positive", "natural duration [s]", default=3.14, unit="s", **_PERIOD),
})
RECTANGLE = FunctionTrajectory("rectangle", rectangle, {
    "centre": _VEC3("centre [m]", (0.0, 0.0, 1.0), **_POSITION),
    "size": Field("vector", "side lengths along x and y [m]", default=[1.0, 0.5], length=2, minimum=1e-6,
                  maximum=100.0),
    "period": Field("positive", "time of one lap [s]", default=4.0, unit="s", **_PERIOD),
})

_UNITS = Field("choice", "how the last three entries of each pose are read: gibbs (Gibbs vector) or rpy_deg "
                         "(roll, pitch, yaw [deg], R = Rz(yaw) Ry(pitch) Rx(roll))", default="gibbs",
               choices=("gibbs", "rpy_deg"))
_POSE6 = dict(length=6, minimum=-1e3, maximum=1e3)


REST_TO_REST = FunctionTrajectory("rest_to_rest", rest_to_rest, {
    "start": Field("vector", "start pose [m, Gibbs or deg]", **_POSE6),
    "end": Field("vector", "end pose [m, Gibbs or deg]", **_POSE6),
    "duration": Field("positive", "motion time [s] (a scenario may instead pick the shortest within an "
                                  "acceleration limit)", unit="s", minimum=1e-4, maximum=1e6),
    "profile": Field("choice", "quintic or cycloidal", default="quintic", choices=tuple(PROFILES)),
    "t_start": Field("nonnegative", "time the motion starts [s]", default=0.0, maximum=1e6),
    "orientation_units": _UNITS,
}, held_orientation=False)
HOLD = FunctionTrajectory("hold", hold, {
    "pose": Field("vector", "pose held [m, Gibbs or deg]", **_POSE6),
    "orientation_units": _UNITS,
}, held_orientation=False)


class _Sinusoid(FunctionTrajectory):
    def build(self, params, *, file=None, prefix="trajectory", base=None):
        params = dict(params)
        gibbs = params.pop("orientation")
        if gibbs is not None:
            if params["orientation_rpy_deg"] is not None:
                raise SpecError("give orientation or orientation_rpy_deg, not both", file=file,
                                key=f"{prefix}.orientation_rpy_deg")
            params["orientation_rpy_deg"] = np.degrees(gibbs_to_rpy(gibbs))
        elif params["orientation_rpy_deg"] is None:
            params["orientation_rpy_deg"] = [0.0, 0.0, 0.0]
        return self.factory(**params)


SINUSOID = _Sinusoid("sinusoid", sinusoid, {
    "centre": _VEC3("mean position [m]", (0.0, 0.0, 1.0), **_POSITION),
    "amplitude": Field("vector", "amplitudes [m, m, m, deg, deg, deg]", default=[0.0] * 6, length=6,
                       minimum=-1e3, maximum=1e3),
    "frequency": Field("vector", "frequencies [Hz]", default=[0.0] * 6, length=6, minimum=0.0, maximum=1e3),
    "phase": Field("vector", "phases [rad]", default=[0.0] * 6, length=6, minimum=-1e3, maximum=1e3),
    "duration": Field("positive", "natural length [s]; default the longest period of a moving axis", default=None,
                      unit="s", **_PERIOD),
    "orientation": Field("vector", "mean orientation as a Gibbs vector (or give orientation_rpy_deg)",
                         default=None, length=3),
    "orientation_rpy_deg": Field("vector", "mean roll, pitch, yaw [deg]", default=None, length=3,
                                 minimum=-360.0, maximum=360.0),
}, held_orientation=False)
