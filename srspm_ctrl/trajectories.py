"""Reference trajectories ``x_d(t)`` of the task pose with exact derivatives.

Each trajectory is a CasADi SX expression of time; ``x_dot_d`` and ``x_ddot_d`` come from
algorithmic differentiation, so they are exact (no finite differences), including the
velocity jumps of the rectangle's corners (piecewise expressions).
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import SpecError
from .spec import Field, validate

__all__ = [
    "Trajectory",
    "circle",
    "lissajous",
    "rectangle",
    "rest_to_rest",
    "hold",
    "TRAJECTORY_SCHEMAS",
    "trajectory_from_dict",
    "rest_to_rest_min_duration",
]


@dataclass(frozen=True)
class Trajectory:
    """A task-space reference with exact derivatives.

    Attributes
    ----------
    name : str
    function : casadi.Function
        ``t -> (x_d (6,), xdot_d (6,), xddot_d (6,))`` [m, Gibbs; per s; per s^2].
    duration : float
        Natural length of the trajectory [s] (it may be evaluated beyond).
    """

    name: str
    function: ca.Function
    duration: float

    def __call__(self, t):
        """``(x_d, xdot_d, xddot_d)`` at time ``t`` [s], numpy (6,) each."""
        return tuple(np.asarray(v).ravel() for v in self.function(t))

    def sample(self, times):
        """Arrays (N, 6) of ``x_d, xdot_d, xddot_d`` at each of ``times``."""
        mapped = self.function.map(len(times))
        return tuple(np.asarray(v).T for v in mapped(np.asarray(times, dtype=float).reshape(1, -1)))


def _make(name, pose_of_t, t, duration):
    xd = ca.jacobian(pose_of_t, t)
    xdd = ca.jacobian(xd, t)
    fn = ca.Function(name, [t], [pose_of_t, xd, xdd], ["t"], ["x_d", "xdot_d", "xddot_d"])
    return Trajectory(name, fn, float(duration))


def circle(centre=(0.0, 0.0, 1.0), radius=0.4, period=1.57, orientation=(0.0, 0.0, 0.0), phase=0.0):
    """Horizontal circle about ``centre`` [m], one turn per ``period`` [s], orientation held."""
    t = ca.SX.sym("t")
    w = 2 * np.pi / period
    pos = ca.vertcat(centre[0] + radius * ca.cos(w * t + phase), centre[1] + radius * ca.sin(w * t + phase), centre[2])
    return _make("circle", ca.vertcat(pos, ca.DM(orientation)), t, period)


def lissajous(amplitude=(0.4, 0.2, 0.133), frequency=(2.0, 8.0, 4.0), phase=(np.pi / 2, 0.0, np.pi / 2),
              centre=(0.0, 0.0, 1.0), orientation=(0.0, 0.0, 0.0), duration=3.14):
    """3-D Lissajous curve ``centre_i + A_i sin(w_i t - delta_i)`` (report Table A.2 by default)."""
    t = ca.SX.sym("t")
    pos = ca.vertcat(*[centre[i] + amplitude[i] * ca.sin(frequency[i] * t - phase[i]) for i in range(3)])
    return _make("lissajous", ca.vertcat(pos, ca.DM(orientation)), t, duration)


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
    return _make("rectangle", ca.vertcat(x, y, centre[2], ca.DM(orientation)), t, period)


_PROFILES = {
    # shape s(u) on u in [0, 1] and its peak |s''| (for the acceleration limit)
    "quintic": (lambda u: 10 * u**3 - 15 * u**4 + 6 * u**5, 10 / np.sqrt(3)),
    "cycloidal": (lambda u: u - ca.sin(2 * np.pi * u) / (2 * np.pi), 2 * np.pi),
}


def rest_to_rest(start, end, duration, profile="quintic", t_start=0.0):
    """Rest-to-rest motion between two poses (any task coordinates), held after arriving.

    Parameters
    ----------
    start, end : (6,) array
        Poses [m, Gibbs].
    duration : float
        Motion time [s].
    profile : {"quintic", "cycloidal"}
        Normalised shape with zero velocity (and acceleration for the quintic) at both ends.
    t_start : float
        Time the motion starts [s]; held at ``start`` before.
    """
    if profile not in _PROFILES:
        raise ValueError(f"profile must be one of {sorted(_PROFILES)}")
    t = ca.SX.sym("t")
    u = ca.fmin(ca.fmax((t - t_start) / duration, 0), 1)
    shape = _PROFILES[profile][0](u)
    start, end = ca.DM(start), ca.DM(end)
    return _make(f"rest_to_rest_{profile}", start + (end - start) * shape, t, t_start + duration)


def rest_to_rest_min_duration(distance, max_acceleration, profile="quintic"):
    """Shortest duration [s] of a rest-to-rest move of ``distance`` [m] within ``max_acceleration`` [m/s^2].

    Peak acceleration of ``d s(t/T)`` is ``d * max|s''| / T^2``.
    """
    return float(np.sqrt(abs(distance) * _PROFILES[profile][1] / max_acceleration))


def hold(pose):
    """Constant pose."""
    t = ca.SX.sym("t")
    return _make("hold", ca.DM(pose) + 0 * t, t, 0.0)


_VEC3 = lambda doc, default: Field("vector", doc, default=list(default), length=3)  # noqa: E731
_ORIENT = _VEC3("Gibbs vector held along the path", (0.0, 0.0, 0.0))
TRAJECTORY_SCHEMAS = {
    "circle": (circle, {
        "type": Field("string", "circle"),
        "centre": _VEC3("centre [m]", (0.0, 0.0, 1.0)),
        "radius": Field("positive", "radius [m]", default=0.4),
        "period": Field("positive", "time of one turn [s]", default=1.57),
        "phase": Field("real", "starting angle [rad]", default=0.0),
        "orientation": _ORIENT,
    }),
    "lissajous": (lissajous, {
        "type": Field("string", "lissajous"),
        "amplitude": _VEC3("amplitudes [m]", (0.4, 0.2, 0.133)),
        "frequency": _VEC3("angular frequencies [rad/s]", (2.0, 8.0, 4.0)),
        "phase": _VEC3("phase lags delta [rad]", (np.pi / 2, 0.0, np.pi / 2)),
        "centre": _VEC3("centre [m]", (0.0, 0.0, 1.0)),
        "orientation": _ORIENT,
        "duration": Field("positive", "natural duration [s]", default=3.14),
    }),
    "rectangle": (rectangle, {
        "type": Field("string", "rectangle"),
        "centre": _VEC3("centre [m]", (0.0, 0.0, 1.0)),
        "size": Field("vector", "side lengths along x and y [m]", default=[1.0, 0.5], length=2),
        "period": Field("positive", "time of one lap [s]", default=4.0),
        "orientation": _ORIENT,
    }),
    "rest_to_rest": (rest_to_rest, {
        "type": Field("string", "rest_to_rest"),
        "start": Field("vector", "start pose [m, Gibbs]", length=6),
        "end": Field("vector", "end pose [m, Gibbs]", length=6),
        "duration": Field("positive", "motion time [s]"),
        "profile": Field("choice", "quintic or cycloidal", default="quintic", choices=("quintic", "cycloidal")),
        "t_start": Field("nonnegative", "time the motion starts [s]", default=0.0),
    }),
    "hold": (hold, {
        "type": Field("string", "hold"),
        "pose": Field("vector", "pose held [m, Gibbs]", length=6),
    }),
}


def trajectory_from_dict(data, *, file=None, prefix="trajectory"):
    """Build a trajectory from a validated-on-the-way mapping with a ``type`` key."""
    if not isinstance(data, dict) or "type" not in data:
        raise SpecError("needs a 'type'", file=file, key=f"{prefix}.type")
    kind = data["type"]
    if kind not in TRAJECTORY_SCHEMAS:
        raise SpecError(f"unknown trajectory type {kind!r}; known: {sorted(TRAJECTORY_SCHEMAS)}",
                        file=file, key=f"{prefix}.type")
    factory, schema = TRAJECTORY_SCHEMAS[kind]
    args = validate(data, schema, file=file, prefix=prefix)
    args.pop("type")
    return factory(**args)
