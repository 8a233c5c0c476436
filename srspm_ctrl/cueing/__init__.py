"""Motion cueing: a vehicle's motion at the driver's head in, a platform motion the machine can make out.

:mod:`~srspm_ctrl.cueing.telemetry` reads the vehicle's specific force and angular velocity (CSV, Parquet or
a ROS 2 bag of IMU messages), :mod:`~srspm_ctrl.cueing.manoeuvres` generates a small library of them from a
vehicle model, :mod:`~srspm_ctrl.cueing.vestibular` says what a driver perceives,
:mod:`~srspm_ctrl.cueing.washout`, :mod:`~srspm_ctrl.cueing.optimal` and :mod:`~srspm_ctrl.cueing.mpc` turn
the vehicle's motion into the platform's (:mod:`~srspm_ctrl.cueing.algorithms` names them),
:mod:`~srspm_ctrl.cueing.metrics` compares the perceptions, :mod:`~srspm_ctrl.cueing.cue` runs it all and
:mod:`~srspm_ctrl.cueing.tuning` tunes the classical washout for a fair comparison.
"""

from .algorithms import ALGORITHMS, algorithm_from_dict
from .cue import CueingResult, cue, telemetry_of
from .manoeuvres import MANOEUVRES, manoeuvre
from .telemetry import Telemetry, read_telemetry, write_imu_bag, write_telemetry
from .tuning import tune_classical

__all__ = ["ALGORITHMS", "CueingResult", "MANOEUVRES", "Telemetry", "algorithm_from_dict", "cue", "manoeuvre",
           "read_telemetry", "telemetry_of", "tune_classical", "write_imu_bag", "write_telemetry"]
