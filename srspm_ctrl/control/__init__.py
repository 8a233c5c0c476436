"""Controllers: the protocol (:mod:`~srspm_ctrl.control.base`) and the registered types.

``computed_torque`` (:class:`~srspm_ctrl.control.computed_torque.ComputedTorque`, the report's),
``gravity_pd`` (:class:`~srspm_ctrl.control.gravity_pd.GravityPD`,
the classical baseline) and ``mpc`` (:class:`~srspm_ctrl.control.mpc.MPC`, model-predictive control within hard effort
limits); others register through :mod:`srspm_ctrl.plugins`.
:class:`~srspm_ctrl.control.pose_feedback.PoseFeedback` is the base of a
controller that closes its loop on the pose (forward kinematics, then a law), and
:class:`~srspm_ctrl.control.pose_estimate.PoseEstimator` how it finds that pose (its root tracker).
"""

from .base import Controller, ControllerData, ControllerSettings
from .computed_torque import ComputedTorque, ComputedTorqueSettings
from .gains import Gains
from .gravity_pd import GravityPD, GravityPDSettings
from .mpc import MPC, MPCSettings
from .pose_estimate import PoseEstimator
from .pose_feedback import PoseFeedback, PoseFeedbackSettings

__all__ = [
    "Controller",
    "ControllerSettings",
    "ControllerData",
    "PoseFeedback",
    "PoseFeedbackSettings",
    "PoseEstimator",
    "ComputedTorque",
    "ComputedTorqueSettings",
    "GravityPD",
    "GravityPDSettings",
    "Gains",
    "MPC",
    "MPCSettings",
]
