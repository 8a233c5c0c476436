"""Identification of a machine from its own logs: excitation design, log reading, estimation.

:mod:`~srspm_ctrl.identification.excitation` designs the motion, :mod:`~srspm_ctrl.identification.logs`
reads what the machine recorded (a run folder, CSV, Parquet or a ROS 2 bag) and writes bags, and
:mod:`~srspm_ctrl.identification.estimation` turns a log into base parameters and a model file.
"""

__all__ = []  # the modules are the API
