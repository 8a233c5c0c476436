"""Washout filters: a vehicle's motion at the head in, the platform's motion out.

**Classical washout** (Reid and Nahon's three channels, 1985), each axis alike:

- *translational*: the vehicle's acceleration (the specific force less gravity) scaled by ``scale_force``,
  high-passed by ``s^2 / (s^2 + 2 zeta w s + w^2) * s / (s + w_b)`` (third order: the platform's position,
  its double integral, returns to neutral) and integrated twice: position per acceleration
  ``scale_force * s / ((s^2 + 2 zeta w s + w^2)(s + w_b))`` [m per m/s^2];
- *tilt coordination*: the sustained part of the specific force along x and y, low-passed by
  ``w_t^2 / (s^2 + 2 zeta_t w_t s + w_t^2)`` and rendered by tilting the platform so that gravity gives it:
  pitch ``-asin(f_x / g)``, roll ``asin(f_y / g)``, at most ``tilt_limit``, the tilt's rate at most
  ``tilt_rate_limit`` (below the canals' threshold, so the tilt is felt as force, not rotation);
- *rotational*: the vehicle's angular velocity scaled by ``scale_rotation``, high-passed by
  ``s^2 / (s^2 + 2 zeta_r w_r s + w_r^2)`` and integrated: angle per angular velocity
  ``scale_rotation * s / (s^2 + 2 zeta_r w_r s + w_r^2)`` [rad per rad/s] (small angles: the Euler rates are
  the body rates).

The platform's pose is the neutral pose plus the translations, with roll, pitch and yaw the rotational
angles plus the tilts (``R = R_z(yaw) R_y(pitch) R_x(roll)``). The linear filters are simulated exactly
for inputs linear between samples (first-order hold, the matrix exponential of each filter's state
space), so a filter's output equals its transfer function's response (python-control's
``forced_response``) to rounding; :meth:`ClassicalWashout.transfer_functions` gives them.
"""

import dataclasses

import control
import numpy as np
import scipy.linalg

from ..errors import InputError
from .telemetry import GRAVITY

__all__ = ["ClassicalWashout", "PlatformMotion", "foh_response", "foh_simulate"]


@dataclasses.dataclass(frozen=True)
class PlatformMotion:
    """A platform motion a cueing algorithm computed.

    Attributes
    ----------
    t : (N,) ndarray
        [s].
    position : (N, 3) ndarray
        Displacement from the neutral pose [m], base frame.
    angles : (N, 3) ndarray
        Roll, pitch, yaw from the neutral orientation [rad].
    tilt : (N, 3) ndarray
        The tilt coordination's share of the angles [rad] (roll, pitch, 0).
    algorithm : str
    info : dict
        What the algorithm reports of its run (an MPC's solve times), possibly empty.
    """

    t: np.ndarray
    position: np.ndarray
    angles: np.ndarray
    tilt: np.ndarray
    algorithm: str
    info: dict = dataclasses.field(default_factory=dict)

    def rows(self, neutral=(0.0, 0.0, 0.0)):
        """Waypoint rows ``t, x, y, z [m], roll, pitch, yaw [deg]`` about the neutral position (level)."""
        return np.column_stack([self.t, self.position + np.asarray(neutral, dtype=float),
                                np.degrees(self.angles)])


def foh_simulate(a, b, c, d, t, u, x0=None):
    """The response of ``x' = A x + B u, y = C x + D u`` to inputs linear between samples (exact).

    Parameters
    ----------
    a, b, c, d : arrays
        (n, n), (n, m), (p, n), (p, m).
    t : (N,) array
        Uniform sample times [s].
    u : (N, m) array
    x0 : (n,) array, optional
        The initial state (default rest).

    Returns
    -------
    (N, p) ndarray
    """
    a, b, c, d = (np.atleast_2d(np.asarray(m_, dtype=float)) for m_ in (a, b, c, d))
    n, m = b.shape
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float).reshape(len(t), m)
    dt = float(t[1] - t[0])
    if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
        raise InputError("the filters need uniformly sampled input (resample the telemetry)", argument="t")
    # [x; u; du/dt] evolves by [[A, B, 0], [0, 0, I], [0, 0, 0]]: its exponential over one step
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n], big[:n, n:n + m], big[n:n + m, n + m:] = a, b, np.eye(m)
    e = scipy.linalg.expm(big * dt)
    phi, gamma0, gamma1 = e[:n, :n], e[:n, n:n + m], e[:n, n + m:] / dt
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    states = np.empty((len(t), n))
    for k in range(len(t)):
        states[k] = x
        if k + 1 < len(t):
            x = phi @ x + gamma0 @ u[k] + gamma1 @ (u[k + 1] - u[k])
    return states @ c.T + u @ d.T


def foh_response(sys, t, u):
    """The response of a SISO continuous-time system (python-control) to an input linear between samples, from rest.

    Parameters
    ----------
    sys : control.StateSpace or control.TransferFunction
    t : (N,) array
        Uniform sample times [s].
    u : (N,) array

    Returns
    -------
    (N,) ndarray
    """
    ss = control.ss(sys)
    return foh_simulate(ss.A, ss.B, ss.C, ss.D, t, np.asarray(u, dtype=float)[:, None])[:, 0]


def _positive(name, value, prefix, lower=0.0):
    if not (np.isfinite(value) and value > lower):
        raise InputError(f"must be > {lower:g} (else the washout is not a stable filter), got {value!r}",
                         argument=f"{prefix}{name}")


@dataclasses.dataclass(frozen=True)
class ClassicalWashout:
    """Classical washout (the module's docs); frequencies [rad/s], limits [rad] and [rad/s].

    The defaults keep the shipped manoeuvres within about 0.4 m of displacement (a hexapod of a metre's
    stroke) at half the vehicle's cues; the tilt rate stays at Reid and Nahon's 3 deg/s, below the
    canals' pitch threshold.
    """

    scale_force: float = 0.5
    scale_rotation: float = 0.5
    translation_frequency: float = 2.5
    translation_damping: float = 1.0
    translation_break: float = 0.25
    tilt_frequency: float = 1.0
    tilt_damping: float = 1.0
    tilt_limit: float = np.radians(15.0)
    tilt_rate_limit: float = np.radians(3.0)
    rotation_frequency: float = 1.0
    rotation_damping: float = 1.0
    name = "classical_washout"

    def __post_init__(self):
        prefix = "algorithm."
        for field in ("translation_frequency", "translation_damping", "translation_break", "tilt_frequency",
                      "tilt_damping", "rotation_frequency", "rotation_damping", "tilt_rate_limit"):
            _positive(field, getattr(self, field), prefix)
        for field in ("scale_force", "scale_rotation"):
            value = getattr(self, field)
            if not (np.isfinite(value) and 0.0 <= value <= 2.0):
                raise InputError(f"a scale in [0, 2], got {value!r}", argument=f"{prefix}{field}")
        if not (np.isfinite(self.tilt_limit) and 0.0 <= self.tilt_limit < np.pi / 2):
            raise InputError(f"a tilt in [0, pi/2) rad, got {self.tilt_limit!r}", argument=f"{prefix}tilt_limit")

    def transfer_functions(self):
        """The linear channels: ``translation`` [m per m/s^2], ``tilt`` (the low-pass before the arcsine) and
        ``rotation`` [rad per rad/s], python-control transfer functions."""
        w, z, wb = self.translation_frequency, self.translation_damping, self.translation_break
        wt, zt = self.tilt_frequency, self.tilt_damping
        wr, zr = self.rotation_frequency, self.rotation_damping
        return {
            "translation": control.tf([self.scale_force, 0.0], np.polymul([1.0, 2 * z * w, w * w], [1.0, wb])),
            "tilt": control.tf([self.scale_force * wt * wt], [1.0, 2 * zt * wt, wt * wt]),
            "rotation": control.tf([self.scale_rotation, 0.0], [1.0, 2 * zr * wr, wr * wr]),
        }

    def run(self, telemetry):
        """The platform motion of a (uniformly sampled) telemetry.

        Returns
        -------
        PlatformMotion
        """
        tel = telemetry
        t = tel.t
        tfs = self.transfer_functions()
        acceleration = tel.specific_force - np.array([0.0, 0.0, GRAVITY])
        # the high-passes start in their steady state (a constant acceleration gives no displacement)
        acceleration = acceleration - acceleration[0]
        position = np.column_stack([foh_response(tfs["translation"], t, acceleration[:, j]) for j in range(3)])
        # the sustained force is rendered from a level platform: a telemetry that starts mid-manoeuvre tilts first
        force = tel.specific_force[:, :2]
        sustained = np.column_stack([foh_response(tfs["tilt"], t, force[:, j]) for j in range(2)])
        limit = np.sin(self.tilt_limit)
        target = np.column_stack([np.arcsin(np.clip(sustained[:, 1] / GRAVITY, -limit, limit)),
                                  -np.arcsin(np.clip(sustained[:, 0] / GRAVITY, -limit, limit))])  # roll, pitch
        tilt = np.zeros((len(t), 3))
        step = self.tilt_rate_limit * float(t[1] - t[0])
        for k in range(1, len(t)):
            tilt[k, :2] = tilt[k - 1, :2] + np.clip(target[k] - tilt[k - 1, :2], -step, step)
        rates = tel.angular_velocity - tel.angular_velocity[0]  # likewise for the rotational high-pass
        rotation = np.column_stack([foh_response(tfs["rotation"], t, rates[:, j]) for j in range(3)])
        return PlatformMotion(t, position, rotation + tilt, tilt, self.name)
