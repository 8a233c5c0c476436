"""Kinematic calibration: a machine's true geometry and encoders from measured poses.

:mod:`~srspm_ctrl.calibration.model` states the parameters and what a measured pose predicts,
:mod:`~srspm_ctrl.calibration.measurements` reads, writes and simulates measurements,
:mod:`~srspm_ctrl.calibration.poses` chooses where to measure,
:mod:`~srspm_ctrl.calibration.estimation` estimates the parameters with their uncertainty and writes a
calibrated model file, and :mod:`~srspm_ctrl.calibration.machines` makes machines off their drawing to
try it on.
"""

from .estimation import (CalibrationResult, CalibrationSettings, calibrate, calibrated_spec, pose_from_readings,
                         write_calibration)
from .machines import perturbed_spec
from .measurements import Measurements, read_measurements, read_poses, simulate_measurements, write_measurements
from .model import CalibrationModel
from .poses import PoseSelection, calibration_poses, candidate_poses

__all__ = ["CalibrationModel", "CalibrationResult", "CalibrationSettings", "Measurements", "PoseSelection",
           "calibrate", "calibrated_spec", "calibration_poses", "candidate_poses", "perturbed_spec",
           "pose_from_readings", "read_measurements", "read_poses", "simulate_measurements", "write_calibration",
           "write_measurements"]
