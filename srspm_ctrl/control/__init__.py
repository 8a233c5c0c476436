"""Controllers: the protocol (:mod:`~srspm_ctrl.control.base`) and the registered types.

``computed_torque`` (:class:`ComputedTorque`, the report's), ``gravity_pd`` (:class:`GravityPD`,
the classical baseline) and ``mpc`` (:class:`MPC`, model-predictive control within hard effort
limits); others register through :mod:`srspm_ctrl.plugins`. :class:`PoseFeedback` is the base of a
controller that closes its loop on the pose (forward kinematics, then a law).
"""

from .base import Controller, ControllerData, ControllerSettings
from .computed_torque import ComputedTorque, ComputedTorqueSettings
from .gains import Gains
from .gravity_pd import GravityPD, GravityPDSettings
from .mpc import MPC, MPCSettings
from .pose_feedback import PoseFeedback, PoseFeedbackSettings

__all__ = [
    "Controller",
    "ControllerSettings",
    "ControllerData",
    "PoseFeedback",
    "PoseFeedbackSettings",
    "ComputedTorque",
    "ComputedTorqueSettings",
    "GravityPD",
    "GravityPDSettings",
    "Gains",
    "MPC",
    "MPCSettings",
]
