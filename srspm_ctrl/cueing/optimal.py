"""Optimal washout: a linear-quadratic design on the perceived-motion error (after Sivan, Ish-Shalom and Huang,
1982, and Telban and Cardullo's formulation, 2005), computed with python-control's ``lqr``.

Per channel pair, the platform's motion is the control: surge with pitch (``u = (x'', theta')``), sway with
roll (``u = (y'', phi')``), heave (``u = z''``), yaw (``u = psi'``). The vehicle's acceleration and angular
velocity are modelled as white noise through first-order filters of bandwidth ``input_bandwidth`` (their
states are, at run time, the telemetry's own values). The otolith and canal models
(:mod:`~srspm_ctrl.cueing.vestibular`) are driven by the *difference* of the vehicle's and the platform's
specific force and angular velocity (linearised: the platform's specific force along x is
``x'' - g theta``, along y ``y'' + g phi``), so their outputs are the perceived errors. The cost

``integral of  q_force e_f^2 + q_rate e_w^2 + q_position p^2 + q_velocity p'^2 + q_angle theta^2
+ r_acceleration p''^2 + r_rate theta'^2``

is minimised by ``u = -K x`` over the whole state (noise models, vestibular models, platform), ``K`` from the
algebraic Riccati equation. At run time the noise states are the measured inputs and the rest is simulated,
so the washout is a linear filter of the vehicle's motion, exact for inputs linear between samples.
Tilt is no separate channel: the design trades it against the canals' error (a fast tilt is felt as
rotation), which is what the classical washout's rate limit approximates.
"""

import dataclasses

import control
import numpy as np

from ..errors import InputError
from .telemetry import GRAVITY
from .vestibular import canal, otolith, state_space
from .washout import PlatformMotion, _positive, foh_simulate

__all__ = ["OptimalWashout", "channel_design"]


def channel_design(kind, settings):
    """One channel's plant, weights and gain.

    Parameters
    ----------
    kind : {"surge", "sway", "heave", "yaw"}
    settings : OptimalWashout

    Returns
    -------
    dict
        ``A, B, Q, R, N`` (the LQR problem), ``K`` (its gain), ``n_inputs`` (the exogenous states first: vehicle
        acceleration and/or angular velocity), ``layout`` (state names).
    """
    s = settings
    ao, bo, co, _ = state_space(otolith())
    ac, bc, cc, _ = state_space(canal())
    no, nc = ao.shape[0], ac.shape[0]
    w = s.input_bandwidth
    g = GRAVITY
    if kind in ("surge", "sway"):
        # state: [a_v, q_v, otolith (no), canal (nc), p, p', angle]; input: [p'', angle']
        sign = -1.0 if kind == "surge" else 1.0  # platform specific force: p'' + sign g angle
        n = 2 + no + nc + 3
        io, ic, ip = 2, 2 + no, 2 + no + nc
        a = np.zeros((n, n))
        b = np.zeros((n, 2))
        a[0, 0], a[1, 1] = -w, -w
        # otolith driven by a_v - (p'' + sign g angle)
        a[io:io + no, io:io + no] = ao
        a[io:io + no, 0] += bo[:, 0]
        a[io:io + no, ip + 2] += -sign * g * bo[:, 0]
        b[io:io + no, 0] = -bo[:, 0]
        # canal driven by q_v - angle'
        a[ic:ic + nc, ic:ic + nc] = ac
        a[ic:ic + nc, 1] += bc[:, 0]
        b[ic:ic + nc, 1] = -bc[:, 0]
        # platform
        a[ip, ip + 1] = 1.0
        b[ip + 1, 0] = 1.0
        b[ip + 2, 1] = 1.0
        outputs = np.zeros((5, n))
        outputs[0, io:io + no] = co[0]
        outputs[1, ic:ic + nc] = cc[0]
        outputs[2, ip], outputs[3, ip + 1], outputs[4, ip + 2] = 1.0, 1.0, 1.0
        weights = np.diag([s.q_force, s.q_rate, s.q_position, s.q_velocity, s.q_angle])
        r = np.diag([s.r_acceleration, s.r_rate])
        layout = ["a_v", "q_v", *[f"otolith{i}" for i in range(no)], *[f"canal{i}" for i in range(nc)], "p", "p'",
                  "angle"]
        n_inputs = 2
    elif kind == "heave":
        n = 1 + no + 2
        io, ip = 1, 1 + no
        a = np.zeros((n, n))
        b = np.zeros((n, 1))
        a[0, 0] = -w
        a[io:io + no, io:io + no] = ao
        a[io:io + no, 0] += bo[:, 0]
        b[io:io + no, 0] = -bo[:, 0]
        a[ip, ip + 1] = 1.0
        b[ip + 1, 0] = 1.0
        outputs = np.zeros((3, n))
        outputs[0, io:io + no] = co[0]
        outputs[1, ip], outputs[2, ip + 1] = 1.0, 1.0
        weights = np.diag([s.q_force, s.q_position, s.q_velocity])
        r = np.diag([s.r_acceleration])
        layout = ["a_v", *[f"otolith{i}" for i in range(no)], "p", "p'"]
        n_inputs = 1
    elif kind == "yaw":
        n = 1 + nc + 1
        ic, ip = 1, 1 + nc
        a = np.zeros((n, n))
        b = np.zeros((n, 1))
        a[0, 0] = -w
        a[ic:ic + nc, ic:ic + nc] = ac
        a[ic:ic + nc, 0] += bc[:, 0]
        b[ic:ic + nc, 0] = -bc[:, 0]
        b[ip, 0] = 1.0
        outputs = np.zeros((2, n))
        outputs[0, ic:ic + nc] = cc[0]
        outputs[1, ip] = 1.0
        weights = np.diag([s.q_rate, s.q_angle])
        r = np.diag([s.r_rate])
        layout = ["q_v", *[f"canal{i}" for i in range(nc)], "angle"]
        n_inputs = 1
    else:
        raise InputError(f"expected surge, sway, heave or yaw, got {kind!r}", argument="kind")
    q = outputs.T @ weights @ outputs
    gain, _, _ = control.lqr(a, b, q, r)
    return {"A": a, "B": b, "Q": q, "R": r, "N": np.zeros((a.shape[0], b.shape[1])), "K": np.asarray(gain),
            "n_inputs": n_inputs, "layout": layout}


@dataclasses.dataclass(frozen=True)
class OptimalWashout:
    """Optimal (LQ) washout (the module's docs); weights in SI units of the penalised quantities."""

    q_force: float = 1.0
    q_rate: float = 300.0
    q_position: float = 4.0
    q_velocity: float = 1.0
    q_angle: float = 3.0
    r_acceleration: float = 0.1
    r_rate: float = 1.0
    input_bandwidth: float = 1.0
    name = "optimal_washout"

    def __post_init__(self):
        for field in dataclasses.fields(self):
            _positive(field.name, getattr(self, field.name), "algorithm.")

    def run(self, telemetry):
        """The platform motion of a (uniformly sampled) telemetry (:class:`~srspm_ctrl.cueing.washout.PlatformMotion`)."""
        tel = telemetry
        t = tel.t
        # the specific force less gravity as it is (a telemetry that starts mid-manoeuvre starts the design from a
        # level platform at rest, like the classical tilt); the angular velocity from its first value
        acceleration = tel.specific_force - np.array([0.0, 0.0, GRAVITY])
        rates = tel.angular_velocity - tel.angular_velocity[0]
        position, angles = np.zeros((len(t), 3)), np.zeros((len(t), 3))
        for kind, inputs, axis, angle_axis in (("surge", (acceleration[:, 0], rates[:, 1]), 0, 1),
                                               ("sway", (acceleration[:, 1], rates[:, 0]), 1, 0),
                                               ("heave", (acceleration[:, 2],), 2, None),
                                               ("yaw", (rates[:, 2],), None, 2)):
            design = channel_design(kind, self)
            out = self._simulate(design, t, np.column_stack(inputs))
            names = design["layout"]
            if axis is not None:
                position[:, axis] = out[:, names.index("p")]
            if angle_axis is not None:
                angles[:, angle_axis] = out[:, names.index("angle")]
        return PlatformMotion(t, position, angles, np.zeros((len(t), 3)), self.name)

    @staticmethod
    def _simulate(design, t, exogenous):
        """The internal states under ``u = -K x`` with the exogenous states (the first ones) given: every state."""
        a, b, k, m = design["A"], design["B"], design["K"], design["n_inputs"]
        closed = a - b @ k
        internal = closed[m:, m:]
        drive = closed[m:, :m]
        n = a.shape[0]
        c = np.vstack([np.zeros((m, n - m)), np.eye(n - m)])
        d = np.vstack([np.eye(m), np.zeros((n - m, m))])
        return foh_simulate(internal, drive, c, d, t, exogenous)
