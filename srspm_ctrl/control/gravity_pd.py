"""PD with gravity compensation in actuator space: the classical baseline.

``tau = K_p (theta_d - theta) + K_d (thetadot_d - thetadot) + g(x)`` with ``theta_d``,
``thetadot_d`` from the exact IK of the reference and ``g(x)`` the efforts that hold the
estimated pose still (the task-space inverse dynamics at rest). It cancels gravity only, not
inertia or Coriolis forces, so its error grows with speed: the report's literature review says
it fails above about 0.1 m/s, which the shipped ``*_gravity_pd`` scenarios let you see beside
computed torque.

Its gains are a stiffness and a damping coefficient in actuator units, named for what they are:
``stiffness`` [N/m or N m/rad] and ``damping_coefficient`` [N s/m or N m s/rad] (not ``kp``/``kd``,
which are computed torque's acceleration gains [1/s^2, 1/s]). Like every tracking controller it
also takes ``natural_frequency`` [rad/s] and ``damping`` [-], the default: ``stiffness = m_i
omega_n^2``, ``damping_coefficient = 2 zeta omega_n m_i`` with ``m_i`` the diagonal of the
actuator-space mass matrix ``J^-T M_x J^-1`` at the model's home pose, matched by default to
computed torque's critically damped ``omega_n = sqrt(2000)`` rad/s.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import SpecError
from ..spec.schema import setting
from .gains import DEFAULT_NATURAL_FREQUENCY, actuator_masses, gain_layout
from .pose_feedback import PoseFeedback, PoseFeedbackSettings

__all__ = ["GravityPD", "GravityPDSettings"]


@dataclass(frozen=True)
class GravityPDSettings(PoseFeedbackSettings):
    """Settings of :class:`GravityPD` (YAML: ``controller: {type: gravity_pd, ...}``)."""

    stiffness: object = setting(None, "gain", "stiffness per actuator [N/m or N m/rad]; default from "
                                              "natural_frequency", per="actuator", maximum=1e12)
    damping_coefficient: object = setting(None, "gain", "damping coefficient per actuator [N s/m or N m s/rad]; "
                                                        "default 2 sqrt(stiffness m_i) (critical for the "
                                                        "actuator's own mass m_i)", per="actuator",
                                  maximum=1e12)
    natural_frequency: object = setting(None, "gain", f"omega_n [rad/s] the gains are matched to, with the "
                                                      f"actuator-space mass at home (default "
                                                      f"{DEFAULT_NATURAL_FREQUENCY:.4f}, computed torque's)",
                                        per="actuator", maximum=1e4)
    damping: object = setting(None, "gain", "with natural_frequency: damping ratio zeta [-] (default 1)",
                              per="actuator", maximum=1e3)

    MISNAMED = {
        "kp": "gravity_pd's gain is stiffness [N/m or N m/rad]; kp is computed torque's acceleration gain [1/s^2], "
              "a different quantity",
        "kd": "gravity_pd's gain is damping_coefficient [N s/m or N m s/rad]; kd is computed torque's rate "
              "gain [1/s], a different quantity",
    }

    def check(self, file=None, prefix=""):
        if self.natural_frequency is not None and (self.stiffness is not None
                                                   or self.damping_coefficient is not None):
            raise SpecError("give stiffness/damping_coefficient or natural_frequency/damping, not both", file=file,
                            key=self.key_of("natural_frequency", prefix))
        if self.damping is not None and self.stiffness is not None:
            raise SpecError("damping goes with natural_frequency (with stiffness, give damping_coefficient)",
                            file=file, key=self.key_of("damping", prefix))


class GravityPD(PoseFeedback):
    """PD in actuator space plus gravity compensation at the FK pose (see the module docstring).

    Parameters
    ----------
    settings : GravityPDSettings, optional
    **options
        Fields of :class:`GravityPDSettings`.
    """

    name = "gravity_pd"
    label = "PD + gravity"
    Settings = GravityPDSettings
    RUNTIME_SETTINGS = ("rate", "tau_limit", "stiffness", "damping_coefficient", "natural_frequency", "damping")

    def actuator_masses(self):
        """Diagonal of the actuator-space mass matrix ``J^-T M_x J^-1`` at the home pose [kg or kg m^2]."""
        return actuator_masses(self.model)

    def gain_values(self):
        """``(stiffness, damping coefficient)`` per actuator in actuator units [N/m, N s/m or N m/rad, N m s/rad]."""
        s, m = self.settings, self.model.n_actuators
        if s.stiffness is not None:
            kp = np.broadcast_to(np.asarray(s.stiffness, float), (m,)).copy()
            masses = self.actuator_masses()
            kd = 2 * np.sqrt(kp * masses) if s.damping_coefficient is None else \
                np.broadcast_to(np.asarray(s.damping_coefficient, float), (m,)).copy()
            return kp, kd
        wn = np.broadcast_to(np.asarray(DEFAULT_NATURAL_FREQUENCY if s.natural_frequency is None
                                        else s.natural_frequency, float), (m,))
        zeta = np.broadcast_to(np.asarray(1.0 if s.damping is None else s.damping, float), (m,))
        masses = self.actuator_masses()
        return masses * wn**2, 2 * zeta * wn * masses

    def parameter_values(self):
        kp, kd = self.gain_values()
        return gain_layout(self.model.n_actuators).pack(kp=kp, kd=kd)

    def law_parts(self):
        return []

    def law(self, reference, x, theta, thetadot, params):
        tf = self.model.task_functions
        m = self.model.n_actuators
        x_d, xd_d, _ = reference
        theta_d = tf["actuator_coordinates"](x_d)
        thetadot_d = tf["actuator_jacobian"](x_d) @ xd_d
        zero = ca.DM.zeros(self.model.n_task)
        gravity = tf["inverse_dynamics"](x, zero, zero)
        gains = gain_layout(m)
        return gains.get(params, "kp") * (theta_d - theta) + gains.get(params, "kd") * (thetadot_d - thetadot) + gravity

    def summary(self, data):
        out = super().summary(data)
        kp, kd = self.gain_values()
        out["controller_space"] = "actuator"
        out["controller"] = {
            "type": self.name,
            "stiffness": kp.tolist(),
            "damping_coefficient": kd.tolist(),
            "actuator_mass": self.actuator_masses().tolist(),
            "unit_stiffness": f"{self.model.mechanism.actuator_unit}/{'m' if self.model.mechanism.actuator_kind == 'prismatic' else 'rad'}",
        }
        return out
