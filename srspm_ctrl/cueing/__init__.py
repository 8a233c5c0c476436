"""Motion cueing: a vehicle's motion at the driver's head in, a platform motion the machine can make out.

:mod:`~srspm_ctrl.cueing.telemetry` reads the vehicle's specific force and angular velocity (CSV, Parquet or
a ROS 2 bag of IMU messages), :mod:`~srspm_ctrl.cueing.manoeuvres` generates a small library of them from a
vehicle model, :mod:`~srspm_ctrl.cueing.vestibular` says what a driver perceives, and
:mod:`~srspm_ctrl.cueing.washout` turns the vehicle's motion into the platform's.
"""

__all__ = []  # the modules are the API
