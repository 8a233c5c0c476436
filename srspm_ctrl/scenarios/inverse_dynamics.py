"""The ``inverse_dynamics`` scenario kind: the actuator efforts along a motion (report section 6.3)."""

import numpy as np

from ..errors import SpecError
from ..simulation.inverse_dynamics import MAX_SAMPLES, inverse_dynamics_along, peak_linear_acceleration
from ..spec.schema import Field
from ..trajectories.base import trajectory_from_dict
from ..trajectories.builtin import rest_to_rest_min_duration
from .base import ScenarioKind, scenario_info
from .tracking import check_reference

__all__ = ["InverseDynamicsKind", "INVERSE_DYNAMICS", "G0"]

G0 = 9.80665  # standard gravity [m/s^2], the unit of accelerations given in g
_SHORTEST = 1e-4  # s: a shorter rest-to-rest move is refused (its accelerations overflow nothing, but mean nothing)


def _rest_to_rest_shortest(traj, limit, file):
    """The duration of a rest-to-rest move that has none: the shortest within ``limit`` [m/s^2]."""
    if limit is None:
        raise SpecError("give the trajectory a duration, or max_acceleration_g to pick the shortest",
                        file=file, key="trajectory.duration")
    for key in ("start", "end"):
        if key not in traj:
            raise SpecError("missing required key", file=file, key=f"trajectory.{key}")
    try:
        distance = float(np.linalg.norm(np.subtract(traj["end"], traj["start"], dtype=float)[0:3]))
    except (TypeError, ValueError):
        raise SpecError("start and end must be lists of 6 numbers", file=file, key="trajectory.start") from None
    if not np.isfinite(distance):
        raise SpecError("start and end must be finite", file=file, key="trajectory.start")
    if distance == 0.0:
        raise SpecError("the acceleration limit bounds translation; this move has none: give a duration",
                        file=file, key="trajectory.duration")
    profile = traj.get("profile", "quintic")
    if profile not in ("quintic", "cycloidal"):
        raise SpecError(f"expected one of ['quintic', 'cycloidal'], got {profile!r}", file=file,
                        key="trajectory.profile")
    duration = rest_to_rest_min_duration(distance, limit, profile)
    if duration < _SHORTEST:
        raise SpecError(f"the shortest move within the limit lasts {duration:.3g} s, less than {_SHORTEST:g} s: "
                        "lower max_acceleration_g or give a duration", file=file, key="max_acceleration_g")
    return duration


class InverseDynamicsKind(ScenarioKind):
    """Actuator efforts along a reference motion, one mapped call over every sample."""

    name = "inverse_dynamics"
    schema = {
        "trajectory": Field("mapping", "reference motion {type: ..., ...}; a rest_to_rest without 'duration' "
                                       "takes the shortest that keeps within max_acceleration_g"),
        "max_acceleration_g": Field("positive", "limit on the peak linear acceleration of the platform [g]",
                                    default=None, maximum=1000.0),
        "duration": Field("positive", "horizon [s]; default the trajectory's own duration", default=None,
                          maximum=1e6),
        "samples": Field("int", "number of equally spaced samples, both ends included", default=301, minimum=2,
                         maximum=MAX_SAMPLES),
        "outputs": {
            "plots": Field("bool", "write PNG figures", default=True),
            "configurations": Field("int", "manipulator configurations drawn along the motion", default=4,
                                    maximum=12),
        },
    }
    table_columns = ("motion_duration_s", "wall_time_s", "peak_tau", "peak_tau_time_s", "peak_acceleration_m_s2",
                     "fd_id_residual_max")

    def validate(self, data, model, file):
        traj_data = dict(data["trajectory"])
        limit = None if data["max_acceleration_g"] is None else data["max_acceleration_g"] * G0
        chosen = traj_data.get("type") == "rest_to_rest" and "duration" not in traj_data
        if chosen:
            traj_data["duration"] = _rest_to_rest_shortest(traj_data, limit, file)
        trajectory = trajectory_from_dict(traj_data, file=file, model=model)
        horizon = data["duration"] or trajectory.duration
        if horizon <= 0:
            raise SpecError("this trajectory has no natural length: give a duration", file=file, key="duration")
        if limit is not None:
            peak, t_peak = peak_linear_acceleration(trajectory, horizon)
            if peak > limit * (1 + 1e-6):
                raise SpecError(f"the motion peaks at {peak:.4g} m/s^2 ({peak / G0:.3f} g) at t = {t_peak:.4g} s, "
                                f"above the limit of {data['max_acceleration_g']} g: lengthen the duration",
                                file=file, key="trajectory.duration")
        check_reference(model, trajectory, horizon, file=file)
        info = {
            "motion_duration_s": float(traj_data.get("duration", horizon)),
            "duration_chosen": "shortest within max_acceleration_g" if chosen else "given",
            "max_acceleration_g": data["max_acceleration_g"],
            "profile": traj_data.get("profile"),
            **trajectory.summary(),
        }
        return {"trajectory": trajectory, "horizon": float(horizon), "limit": limit, "info": info}

    def run(self, spec, model, progress):
        p = spec.parts
        result = inverse_dynamics_along(model, p["trajectory"], p["horizon"], samples=spec.data["samples"],
                                        name=spec.name, acceleration_limit=p["limit"],
                                        info={**scenario_info(spec), **p["info"]},
                                        meta={"configurations": spec.data["outputs"]["configurations"]})
        progress(p["horizon"])
        return result

    def reference(self, spec):
        return spec.parts["trajectory"], spec.parts["horizon"]

    def plot(self, result, out_dir=None, show=False):
        from ..viz.plotting import plot_configurations, plot_efforts

        if not len(result.t):
            return []
        paths = plot_efforts(result, out_dir, show)
        if "model" in result.meta:
            paths += plot_configurations(result, result.meta["model"], result.meta.get("configurations", 4),
                                         out_dir, show)
        return paths


INVERSE_DYNAMICS = InverseDynamicsKind()
