"""``motion_cueing``: the platform motion a cueing algorithm makes of a vehicle's motion, as a reference.

``trajectory: {type: motion_cueing, input: lane_change, algorithm: {name: classical_washout, ...}}`` runs the
cueing (:mod:`srspm_ctrl.cueing`) on a shipped manoeuvre or a telemetry file (relative to the scenario
file) about the model's home position, and hands on its motion as clamped cubic splines of its rows
(:func:`~srspm_ctrl.trajectories.waypoints.waypoints`), so every controller tracks it and every tool sees
it. Its ``info`` holds the cueing's summary (perceived-motion error, false cues, workspace used).
"""

from dataclasses import replace

from ..cueing.cue import DEFAULT_RATE, cue
from ..errors import InputError, LogError, SpecError
from ..spec.schema import Field
from .base import TrajectoryType
from .waypoints import waypoints

__all__ = ["MOTION_CUEING"]


class _MotionCueing(TrajectoryType):
    name = "motion_cueing"
    needs_model = True
    schema = {
        "input": Field("string", "a shipped manoeuvre (lane_change, braking, slalom, take_off) or a telemetry "
                                 "file (CSV or Parquet with t, f_x, f_y, f_z, omega_x, omega_y, omega_z, or a ROS 2 "
                                 "bag of sensor_msgs/msg/Imu), relative to the scenario file"),
        "algorithm": Field("mapping", "{name: classical_washout (default), optimal_washout or mpc_cueing, then its "
                                      "settings}", default={}),
        "head": Field("vector", "the driver's head in the platform frame [m] (default the model file's cueing.head, "
                                "else the platform frame's origin)", default=None, length=3, minimum=-2.0,
                      maximum=2.0, unit="m"),
        "rate": Field("positive", f"cueing rate [Hz] (default {DEFAULT_RATE:g})", default=DEFAULT_RATE,
                      minimum=1.0, maximum=2000.0, unit="Hz"),
        "topic": Field("string", "a bag's Imu topic", default="/imu"),
    }

    def build(self, params, *, file=None, prefix="trajectory", base=None, model=None):
        from ..cueing.cue import telemetry_of

        try:
            telemetry = telemetry_of(params["input"], base=base, topic=params["topic"])
        except LogError as exc:
            raise SpecError(str(exc), file=file, key=f"{prefix}.input") from None
        except InputError as exc:
            raise SpecError(exc.reason, file=file, key=f"{prefix}.input") from None
        try:
            result = cue(telemetry, params["algorithm"], head=params["head"], rate=params["rate"], model=model)
        except InputError as exc:
            raise SpecError(exc.reason, file=file, key=f"{prefix}.{exc.argument or 'algorithm'}") from None
        traj = waypoints(result.rows, "clamped")
        return replace(traj, name=self.name, info={"cueing": result.summary()})


MOTION_CUEING = _MotionCueing()
