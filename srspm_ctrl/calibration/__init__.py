"""Kinematic calibration: a machine's true geometry and encoders from measured poses.

:mod:`~srspm_ctrl.calibration.model` states the parameters and what a measured pose predicts,
:mod:`~srspm_ctrl.calibration.measurements` reads, writes and simulates measurements,
:mod:`~srspm_ctrl.calibration.poses` chooses where to measure, and
:mod:`~srspm_ctrl.calibration.estimation` estimates the parameters with their uncertainty and writes a
calibrated model file.
"""

__all__ = []  # the modules are the API
