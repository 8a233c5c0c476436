"""The ``tracking`` scenario kind: a controller of any registered type on a (possibly perturbed) plant."""

import numpy as np

from ..dynamics.model import load_model
from ..errors import PluginError, SpecError, short
from ..plugins import controllers as controller_registry
from ..simulation.closed_loop import MAX_PERIODS, ClosedLoopSettings, record_bytes, simulate_tracking
from ..simulation.integrators import SteppingIntegratorSettings
from ..spec.schema import Field
from ..trajectories.base import trajectory_from_dict
from .base import ScenarioKind, check_pose, merge_schemas, scenario_info, settings_from

__all__ = ["TrackingKind", "TRACKING", "controller_from_dict", "check_reference"]

REFERENCE_CHECKS = 4001  # reference poses checked for reach and limits over the run


def controller_from_dict(data, model, *, file=None, prefix="controller"):
    """``(controller class, settings)`` of a ``controller`` section ``{type: NAME, ...}`` (default computed_torque)."""
    data = dict(data)
    name = data.pop("type", "computed_torque")
    try:
        cls = controller_registry.get(name)
    except KeyError:
        raise SpecError(f"unknown controller type {short(name)}; known: {controller_registry.names()}", file=file,
                        key=f"{prefix}.type") from None
    except PluginError as exc:
        raise SpecError(str(exc), file=file, key=f"{prefix}.type") from None
    settings = cls.Settings.from_dict(data, file=file, prefix=prefix)
    limit = getattr(settings, "tau_limit", None)
    if limit is not None and not np.isscalar(limit) and len(limit) not in (1, model.n_actuators):
        raise SpecError(f"expected one value or {model.n_actuators} (one per actuator), got {len(limit)}", file=file,
                        key=f"{prefix}.tau_limit")
    return cls, settings


def check_reference(model, trajectory, duration, *, file=None, key="trajectory"):
    """Refuse a reference that leaves the model's reach or limits within ``duration`` (names the time)."""
    times = np.linspace(0.0, duration, REFERENCE_CHECKS)
    poses = trajectory.sample(times)[0]
    problem = model.pose_problems(poses)
    if problem is not None:
        row, _, message = problem
        raise SpecError(f"the reference leaves the model's workspace at t = {times[row]:.6g} s: {message}",
                        file=file, key=key)


class TrackingKind(ScenarioKind):
    """Closed-loop tracking of a reference trajectory."""

    name = "tracking"
    schema = merge_schemas(ClosedLoopSettings.schema(), {
        "trajectory": Field("mapping", "reference path: {type: circle | lissajous | rectangle | rest_to_rest | hold "
                                       "| sinusoid | waypoints | a plug-in's, ...}"),
        "initial": {
            "offset": Field("vector", "initial pose minus the reference's initial pose [m, Gibbs]",
                            default=[0.02, 0.02, 0.02, 0.0, 0.0, 0.0], length=6, minimum=-100.0, maximum=100.0),
            "xdot": Field("vector", "initial task rates (rest by default)", default=[0.0] * 6, length=6,
                          minimum=-1e3, maximum=1e3),
        },
        "controller": Field("mapping", "{type: computed_torque (default) | gravity_pd | mpc | a plug-in's, "
                                       "then that type's settings}", default={}),
        "plant": {
            "model_overrides": Field("mapping", "plant parameters that differ from the controller's model",
                                     default={}),
        },
        "integrator": SteppingIntegratorSettings.schema(),
        "outputs": {"plots": Field("bool", "write PNG figures", default=True)},
    })
    table_columns = ("simulated_s", "wall_time_s", "realtime_factor", "max_error_m", "max_error_after_settle_m",
                     "rms_error_m", "clip_count", "peak_tau", "controller_update_us")

    def validate(self, data, model, file):
        loop = settings_from(ClosedLoopSettings, data, file=file)
        integrator = settings_from(SteppingIntegratorSettings, data["integrator"], file=file, prefix="integrator")
        trajectory = trajectory_from_dict(data["trajectory"], file=file)
        cls, settings = controller_from_dict(data["controller"], model, file=file)
        rate = settings.rate or 1000.0  # continuous control records every 1 ms
        periods = int(round(loop.duration * rate))
        if periods > MAX_PERIODS:
            raise SpecError(f"{loop.duration:g} s at {rate:g} Hz is {periods} control periods; their records would "
                            f"need {periods * record_bytes(model) / 1e9:.1f} GB (the limit is {MAX_PERIODS} periods)",
                            file=file, key="duration")
        plant_spec = model.spec.with_overrides(data["plant"]["model_overrides"], file=file,
                                               key="plant.model_overrides")
        try:
            plant = load_model(plant_spec)
        except SpecError as exc:
            raise SpecError(exc.reason, file=file, key="plant.model_overrides") from None
        check_reference(model, trajectory, loop.duration, file=file)
        x0 = trajectory(0.0)[0] + np.asarray(data["initial"]["offset"], dtype=float)
        check_pose(plant, x0, file=file, key="initial.offset")
        return {"loop": loop, "integrator": integrator, "trajectory": trajectory, "controller_class": cls,
                "controller_settings": settings, "plant_spec": plant_spec, "x0": x0,
                "xdot0": np.asarray(data["initial"]["xdot"], dtype=float)}

    def run(self, spec, model, progress):
        p = spec.parts
        controller = p["controller_class"](p["controller_settings"]).setup(model, p["trajectory"])
        plant = load_model(p["plant_spec"])
        return simulate_tracking(controller, plant, p["x0"], p["xdot0"], p["loop"], integrator=p["integrator"].build(),
                                 progress=progress, name=spec.name, info=scenario_info(spec))

    def duration(self, spec):
        return spec.parts["loop"].duration

    def plot(self, result, out_dir=None, show=False):
        from ..plotting import plot_tracking

        return plot_tracking(result, out_dir, show) if len(result.t) else []


TRACKING = TrackingKind()
