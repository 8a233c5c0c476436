"""Reference trajectories of the task pose with exact derivatives (registered trajectory types).

The contract is :class:`~srspm_ctrl.trajectories.base.TrajectoryType`; the shipped types are
in :mod:`~srspm_ctrl.trajectories.builtin`, :mod:`~srspm_ctrl.trajectories.waypoints` and
:mod:`~srspm_ctrl.trajectories.fourier`; :mod:`~srspm_ctrl.trajectories.time_optimal` times any of them as
fast as a model's limits allow.
"""

from .base import Trajectory, TrajectoryType, make_trajectory, trajectory, trajectory_from_dict
from .builtin import circle, hold, lissajous, rectangle, rest_to_rest, rest_to_rest_min_duration, sinusoid
from .fourier import fourier
from .time_optimal import path_of, time_optimal
from .waypoints import waypoints

__all__ = [
    "Trajectory",
    "TrajectoryType",
    "make_trajectory",
    "trajectory_from_dict",
    "trajectory",
    "circle",
    "lissajous",
    "rectangle",
    "rest_to_rest",
    "rest_to_rest_min_duration",
    "hold",
    "sinusoid",
    "waypoints",
    "fourier",
    "time_optimal",
    "path_of",
]
