"""Dynamics: the generic constrained-Lagrangian engine, its mappings, root tracking and the Model.

Modules: :mod:`~srspm_ctrl.dynamics.lagrangian` (the extended model of any mechanism),
:mod:`~srspm_ctrl.dynamics.reduction` (mappings to task or actuator space),
:mod:`~srspm_ctrl.dynamics.kinematics` (Newton-Raphson root tracking),
:mod:`~srspm_ctrl.dynamics.trackers` (the other root trackers, one interface),
:mod:`~srspm_ctrl.dynamics.regressor` (the inverse dynamics linear in the inertial parameters),
:mod:`~srspm_ctrl.dynamics.checks` (consistency and conditioning measures),
:mod:`~srspm_ctrl.dynamics.poses` (reach and joint limits of poses),
:mod:`~srspm_ctrl.dynamics.pivots` (the static pivot order of the actuator Jacobian),
:mod:`~srspm_ctrl.dynamics.assembly` (every branch of the forward kinematics),
:mod:`~srspm_ctrl.dynamics.api` (the checked, compiled numpy calls) and
:mod:`~srspm_ctrl.dynamics.model` (:class:`~srspm_ctrl.dynamics.model.Model`,
:func:`~srspm_ctrl.dynamics.model.load_model`).
"""

from .kinematics import NewtonTracker, PoseNewton
from .lagrangian import ConstrainedLagrangian
from .model import Model, load_model
from .reduction import ExplicitReduction, ReducedModel
from .trackers import TRACKERS, FallbackTracker, FirstOrderPoseTracker, NearestBranchTracker

__all__ = ["ConstrainedLagrangian", "ReducedModel", "ExplicitReduction", "NewtonTracker", "PoseNewton", "Model",
           "load_model", "TRACKERS", "NearestBranchTracker", "FallbackTracker", "FirstOrderPoseTracker"]
