"""What a driver perceives of a motion: the otoliths (specific force) and the semicircular canals (rotation).

The models are those the motion-cueing literature uses since Reid and Nahon (1985, "Flight simulation
motion-base drive algorithms", UTIAS Report 296), as collected by Telban and Cardullo (2005, NASA
CR-2005-213747), each axis alike:

- **otoliths** (Young and Meiry, 1968): perceived specific force per actual specific force
  ``K (tau_a s + 1) / ((tau_L s + 1)(tau_S s + 1))`` with ``K = 0.4``, ``tau_a = 13.2 s``,
  ``tau_L = 5.33 s``, ``tau_S = 0.66 s`` (``K`` about ``tau_L / tau_a``: a gain of 1 between about 0.2 and
  1.5 rad/s, where driving's cues live, 0.4 for sustained forces);
- **semicircular canals** (Young and Oman's torsion pendulum with Zacharias's adaptation, 1978):
  perceived angular velocity per actual ``tau_L tau_a s^2 / ((tau_L s + 1)(tau_S s + 1)(tau_a s + 1))``
  with ``tau_L = 5.73 s``, ``tau_S = 0.005 s``, ``tau_a = 80 s`` (gain 1 between about 0.03 and 30 rad/s);
- **thresholds** (Reid and Nahon): specific force 0.17 m/s^2 along x and y, 0.28 m/s^2 along z; angular
  velocity 3.0, 3.6 and 2.6 deg/s about x (roll), y (pitch) and z (yaw).

The transfer functions are python-control objects; :func:`perceive` runs any motion through them.
"""

import control
import numpy as np

__all__ = ["OTOLITH", "CANAL", "THRESHOLDS", "otolith", "canal", "perceive", "state_space"]

OTOLITH = {"K": 0.4, "tau_a": 13.2, "tau_L": 5.33, "tau_S": 0.66}
"""Otolith time constants [s] (Young and Meiry)."""
CANAL = {"tau_L": 5.73, "tau_S": 0.005, "tau_a": 80.0}
"""Semicircular-canal time constants [s] (Young and Oman, Zacharias)."""
THRESHOLDS = {"specific_force": np.array([0.17, 0.17, 0.28]),
              "angular_velocity": np.radians([3.0, 3.6, 2.6])}
"""Perception thresholds: specific force [m/s^2], angular velocity [rad/s], per axis x, y, z."""


def otolith():
    """The otoliths' transfer function, perceived per actual specific force (SISO, the same on every axis)."""
    p = OTOLITH
    return control.tf([p["K"] * p["tau_a"], p["K"]], np.polymul([p["tau_L"], 1.0], [p["tau_S"], 1.0]))


def canal():
    """The semicircular canals' transfer function, perceived per actual angular velocity (every axis)."""
    p = CANAL
    den = np.polymul(np.polymul([p["tau_L"], 1.0], [p["tau_S"], 1.0]), [p["tau_a"], 1.0])
    return control.tf([p["tau_L"] * p["tau_a"], 0.0, 0.0], den)


def state_space(tf):
    """``(A, B, C, D)`` float arrays of a SISO transfer function's state-space realisation (python-control's)."""
    sys = control.ss(tf)
    return tuple(np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))


def perceive(t, specific_force, angular_velocity, at_rest=True):
    """The perceived specific force and angular velocity of a motion, axis by axis.

    Parameters
    ----------
    t : (N,) array
        Uniformly or not, increasing [s].
    specific_force, angular_velocity : (N, 3) arrays
        At the head, in the head's frame [m/s^2, rad/s].
    at_rest : bool
        Start the models adapted to the first sample (a driver sitting still before the motion), else from zero.

    Returns
    -------
    (N, 3), (N, 3) ndarrays
        Perceived specific force [m/s^2] and angular velocity [rad/s].
    """
    t = np.asarray(t, dtype=float)
    out = []
    for model, signal in ((otolith(), specific_force), (canal(), angular_velocity)):
        signal = np.asarray(signal, dtype=float)
        sys = control.ss(model)
        columns = []
        for j in range(3):
            u = signal[:, j]
            x0 = _steady_state(sys, u[0]) if at_rest else 0.0
            columns.append(np.asarray(control.forced_response(sys, t, u, X0=x0).outputs).ravel())
        out.append(np.column_stack(columns))
    return out[0], out[1]


def _steady_state(sys, u0):
    """The state at rest under a constant input ``u0``: ``x = -A^-1 B u0``."""
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    return -np.linalg.solve(a, b[:, 0] * u0)
