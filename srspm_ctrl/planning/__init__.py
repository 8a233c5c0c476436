"""Planning along a path: :mod:`~srspm_ctrl.planning.topp`, the time-optimal timing of any path under the
model's effort, current, speed and acceleration limits (the ``time_optimal`` trajectory type uses it)."""

from .topp import PathLimits, TimeOptimalPlan, plan_time_optimal

__all__ = ["plan_time_optimal", "PathLimits", "TimeOptimalPlan"]
