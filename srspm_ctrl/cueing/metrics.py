"""How good a cue is: what the platform's motion makes the driver feel, against what the vehicle would.

The platform's specific force and angular velocity at the head come from the motion exactly as it is
handed on (the waypoint splines a controller tracks: clamped cubic splines of ``x, y, z, roll, pitch,
yaw``): with ``R`` the platform's rotation, ``omega`` and ``alpha`` its angular velocity and acceleration
(world frame) and ``r = R h`` the head's offset ``h`` from the platform frame's origin,

``a_head = p'' + alpha x r + omega x (omega x r)``,  ``f = R' (a_head + (0, 0, g))``,  ``omega_head = R' omega``.

Both that and the vehicle's motion go through the vestibular models
(:mod:`~srspm_ctrl.cueing.vestibular`); the metrics compare the two perceptions per axis:

- ``perceived_error_rms``: RMS of the difference (specific force [m/s^2], angular velocity [rad/s]) per axis and
  in total, and ``in_thresholds``: the perceived-motion error as one number, every axis's difference of both
  senses in units of its perception threshold (:data:`~srspm_ctrl.cueing.vestibular.THRESHOLDS`), the RMS over
  time of their Euclidean norm (1: on average a just-noticeable error; what the fair comparison scores);
- ``correlation``: the Pearson correlation of the two (1: the same shape);
- ``false_cues``: the time [s] during which the platform's perceived motion exceeds its threshold in the
  direction opposite to the vehicle's (``opposite``), or while the vehicle's stays below threshold
  (``spurious``).
"""

import numpy as np
from scipy.interpolate import CubicSpline

from ..core.geometry import rpy_matrix
from .telemetry import GRAVITY
from .vestibular import THRESHOLDS, perceive

__all__ = ["platform_cues", "cueing_metrics", "euler_rates_to_body"]


def euler_rates_to_body(angles, rates):
    """Body angular velocity (N, 3) of roll/pitch/yaw angles and their rates (N, 3), ``R = R_z R_y R_x``."""
    roll, pitch = angles[:, 0], angles[:, 1]
    dr, dp, dy = rates[:, 0], rates[:, 1], rates[:, 2]
    return np.column_stack([dr - dy * np.sin(pitch),
                            dp * np.cos(roll) + dy * np.sin(roll) * np.cos(pitch),
                            -dp * np.sin(roll) + dy * np.cos(roll) * np.cos(pitch)])


def platform_cues(rows, head=(0.0, 0.0, 0.0), times=None):
    """The specific force and angular velocity at the head of a platform motion given as waypoint rows.

    Parameters
    ----------
    rows : (N, 7) array
        ``t, x, y, z [m], roll, pitch, yaw [deg]``.
    head : (3,) array
        The head's point in the platform frame [m].
    times : (M,) array, optional
        Where to evaluate (default the rows' times).

    Returns
    -------
    t, specific_force (M, 3), angular_velocity (M, 3)
        In the head's (the platform's) frame [s, m/s^2, rad/s].
    """
    rows = np.asarray(rows, dtype=float)
    t = rows[:, 0] if times is None else np.asarray(times, dtype=float)
    spline = CubicSpline(rows[:, 0], rows[:, 1:], bc_type="clamped", axis=0)
    pose, rate, accel = spline(t), spline(t, 1), spline(t, 2)
    angles, angle_rates = np.radians(pose[:, 3:]), np.radians(rate[:, 3:])
    rotations = np.array([np.asarray(rpy_matrix(*a)) for a in angles], dtype=float)
    body = euler_rates_to_body(angles, angle_rates)
    world = np.einsum("nij,nj->ni", rotations, body)
    alpha = np.gradient(world, t, axis=0)
    r = rotations @ np.asarray(head, dtype=float)
    a_head = accel[:, :3] + np.cross(alpha, r) + np.cross(world, np.cross(world, r))
    force = np.einsum("nji,nj->ni", rotations, a_head + np.array([0.0, 0.0, GRAVITY]))
    return t, force, body


def cueing_metrics(t, vehicle_force, vehicle_rate, platform_force, platform_rate):
    """The perceived-motion comparison of the module's docs, per axis and in total.

    Parameters
    ----------
    t : (N,) array
        [s], uniform.
    vehicle_force, vehicle_rate, platform_force, platform_rate : (N, 3) arrays
        At the head [m/s^2, rad/s].

    Returns
    -------
    dict
        ``perceived_error_rms`` {``specific_force``: (3,) list, ``angular_velocity``: (3,),
        ``total_specific_force``, ``total_angular_velocity``, ``in_thresholds``}, ``correlation`` {same keys, per axis}, ``false_cues`` {``opposite_s``, ``spurious_s``
        per axis for each}, ``perceived`` (the four perceived series, for figures).
    """
    vf, vw = perceive(t, vehicle_force, vehicle_rate)
    pf, pw = perceive(t, platform_force, platform_rate)
    dt = float(np.median(np.diff(t)))
    out = {"perceived_error_rms": {}, "correlation": {}, "false_cues": {}}
    scaled = 0.0
    for key, v, p in (("specific_force", vf, pf), ("angular_velocity", vw, pw)):
        err = p - v
        scaled = scaled + np.sum((err / THRESHOLDS[key]) ** 2, axis=1)
        out["perceived_error_rms"][key] = np.sqrt(np.mean(err ** 2, axis=0)).tolist()
        out["perceived_error_rms"][f"total_{key}"] = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))
        corr = []
        for j in range(3):
            a, b = v[:, j] - v[:, j].mean(), p[:, j] - p[:, j].mean()
            scale = np.sqrt(np.sum(a * a) * np.sum(b * b))
            corr.append(float(np.sum(a * b) / scale) if scale > 0 else None)
        out["correlation"][key] = corr
        threshold = THRESHOLDS[key]
        # the motion's own offset (gravity along z) is not a cue: deviations from the first sample
        dv, dp = v - v[0], p - p[0]
        felt = np.abs(dp) > threshold
        opposite = felt & (np.abs(dv) > threshold) & (np.sign(dp) != np.sign(dv))
        spurious = felt & (np.abs(dv) <= threshold)
        out["false_cues"][key] = {"opposite_s": (opposite.sum(axis=0) * dt).tolist(),
                                  "spurious_s": (spurious.sum(axis=0) * dt).tolist()}
    out["perceived_error_rms"]["in_thresholds"] = float(np.sqrt(np.mean(scaled)))
    out["perceived"] = {"vehicle_force": vf, "vehicle_rate": vw, "platform_force": pf, "platform_rate": pw}
    return out
