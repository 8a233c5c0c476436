"""The ``tracking`` scenario kind: a controller of any registered type on a (possibly perturbed) plant."""

import dataclasses

import numpy as np

from ..dynamics.model import load_model
from ..dynamics.trackers import TRACKERS
from ..errors import InputError, SpecError
from ..plugins import controllers as controller_registry
from ..simulation.chunk import compiled_chunk
from ..simulation.closed_loop import ClosedLoopSettings, check_loop, simulate_tracking
from ..simulation.integrators import SteppingIntegratorSettings
from ..simulation.plant import plant_of
from ..spec.model_spec import DYNAMIC_PARAMETER_NAMES
from ..spec.schema import Field, validate
from ..trajectories.base import trajectory_from_dict
from ..analysis.margins import limit_margins
from .base import (HEADER, PreparedRuns, ScenarioKind, check_pose, merge_schemas, model_parameter, reference_margins,
                   resolve_model_spec, scenario_info, settings_from)

__all__ = ["TrackingKind", "TrackingRuns", "TRACKING", "controller_from_dict", "check_reference"]

REFERENCE_CHECKS = 4001  # reference poses checked for reach and limits over the run


def controller_from_dict(data, model, *, file=None, prefix="controller", tracker=None):
    """``(controller class, settings)`` of a ``controller`` section ``{type: NAME, ...}`` (default computed_torque).

    ``tracker`` (the scenario's top-level key) becomes the controller's ``tracker`` setting; a controller
    without one (it does not find its pose by FK) refuses it, naming the key ``tracker``.
    """
    data = dict(data)
    name = data.pop("type", "computed_torque")
    cls = controller_registry.for_file(name, file=file, key=f"{prefix}.type", label="controller type")
    if tracker is not None:
        if "tracker" not in {f.name for f in dataclasses.fields(cls.Settings)}:
            raise SpecError(f"controller {name!r} finds no pose by forward kinematics: it has no root tracker to "
                            f"choose", file=file, key="tracker")
        if data.get("tracker", tracker) != tracker:
            raise SpecError(f"tracker {tracker!r} and {prefix}.tracker {data['tracker']!r} disagree: give one",
                            file=file, key="tracker")
        data["tracker"] = tracker
    settings = cls.Settings.from_dict(data, file=file, prefix=prefix)

    def fail(key, reason):
        raise SpecError(reason, file=file, key=f"{prefix}.{key}")

    settings.check_axis_counts(model, fail)
    return cls, settings


def check_reference(model, trajectory, duration, *, file=None, key="trajectory"):
    """Refuse a reference that leaves the model's reach or limits within ``duration`` (names the time), or a
    run longer than a trajectory that means nothing beyond its own length (:attr:`Trajectory.extends`)."""
    if not trajectory.extends and duration > trajectory.duration * (1 + 1e-12):
        raise SpecError(f"the run lasts {duration:g} s, its trajectory {trajectory.name!r} {trajectory.duration:g} s "
                        "and it neither repeats nor holds its end: shorten the run to at most "
                        f"{trajectory.duration:g} s or lengthen the trajectory", file=file, key="duration")
    times = np.linspace(0.0, duration, REFERENCE_CHECKS)
    poses = trajectory.sample(times)[0]
    problem = model.pose_problems(poses)
    if problem is not None:
        row, _, message = problem
        raise SpecError(f"the reference leaves the model's workspace at t = {times[row]:.6g} s: {message}",
                        file=file, key=key)


def plant_spec_of(data, model, file=None):
    """The plant's model spec of a validated tracking scenario: ``plant.model`` (default the controller's model)
    with ``plant.model_overrides``; SpecError naming the key."""
    plant = data["plant"]
    base = model.spec
    if plant["model"] is not None:
        base = resolve_model_spec(plant["model"], {}, file=file, key="plant.model")
        if base.mechanism != model.spec.mechanism:
            raise SpecError(f"the plant is a {base.mechanism} mechanism, the controller's model a "
                            f"{model.spec.mechanism}: they must be the same machine", file=file, key="plant.model")
    return base.with_overrides(plant["model_overrides"], file=file, key="plant.model_overrides")


def _optional_duration(schema):
    """The loop's schema with ``duration`` optional: it defaults to the trajectory's natural length."""
    field = schema["duration"]
    return {**schema, "duration": dataclasses.replace(
        field, default=None, doc=field.doc + "; default the trajectory's natural length (a time_optimal one's "
                                             "planned duration)")}


class TrackingKind(ScenarioKind):
    """Closed-loop tracking of a reference trajectory."""

    name = "tracking"
    schema = merge_schemas(_optional_duration(ClosedLoopSettings.schema()), {
        "trajectory": Field("mapping", "reference path: {type: circle | lissajous | rectangle | rest_to_rest | hold "
                                       "| sinusoid | waypoints | a plug-in's, ...}"),
        "initial": {
            "offset": Field("vector", "initial pose minus the reference's initial pose [m, Gibbs]: six numbers, "
                                      "or the task's own coordinates", default=[0.02, 0.02, 0.02, 0.0, 0.0, 0.0],
                            length=0, minimum=-100.0, maximum=100.0),
            "xdot": Field("vector", "initial task rates (rest by default): six numbers, or the task's own",
                          default=[0.0] * 6, length=0, minimum=-1e3, maximum=1e3),
        },
        "controller": Field("mapping", "{type: computed_torque (default) | gravity_pd | mpc | a plug-in's, "
                                       "then that type's settings}", default={}),
        "tracker": Field("choice", "root tracker of the controller's FK (its controller.tracker): newton, "
                                   "newton_with_fallback, nearest_neighbour or first_order; default the controller's",
                         default=None, choices=TRACKERS),
        "plant": {
            "model": Field("string", "the plant's own model, name or path (default the controller's model): the "
                                     "machine, when the controller's model is only a belief about it", default=None),
            "model_overrides": Field("mapping", "plant parameters that differ from the controller's model (or from "
                                                "plant.model)", default={}),
        },
        "integrator": SteppingIntegratorSettings.schema(),
        "outputs": {"plots": Field("bool", "write PNG figures", default=True)},
    })
    seed_key = "plant.noise_seed"
    table_columns = ("simulated_s", "wall_time_s", "realtime_factor", "max_error_m", "max_error_after_settle_m",
                     "rms_error_m", "clip_count", "peak_tau", "controller_update_us")

    def validate(self, data, model, file):
        integrator = settings_from(SteppingIntegratorSettings, data["integrator"], file=file, prefix="integrator")
        trajectory = trajectory_from_dict(data["trajectory"], file=file, model=model)
        if data["duration"] is None:  # the trajectory's natural length (a planned one's duration)
            if not (trajectory.duration > 0):
                raise SpecError("missing required key (this trajectory has no natural length)", file=file,
                                key="duration")
            data["duration"] = float(trajectory.duration)
        plant_spec = plant_spec_of(data, model, file)
        try:
            plant = load_model(plant_spec)
        except SpecError as exc:
            raise SpecError(exc.reason, file=file, key="plant.model_overrides") from None
        check_reference(model, trajectory, settings_from(ClosedLoopSettings, data, file=file).duration, file=file)
        parts = {"integrator": integrator, "trajectory": trajectory, "plant_spec": plant_spec}
        parts.update(self._point_parts(data, model, plant, trajectory, file))
        return parts

    @staticmethod
    def _point_parts(data, model, plant, trajectory, file):
        """The parts a study's point may change without building anything: loop and controller settings, start."""
        loop = settings_from(ClosedLoopSettings, data, file=file)
        cls, settings = controller_from_dict(data["controller"], model, file=file, tracker=data["tracker"])
        try:
            check_loop(loop, cls.control_rate(settings), plant)
        except InputError as exc:
            key = "controller.rate" if exc.argument == "rate" else loop.key_of(exc.argument)
            raise SpecError(exc.reason, file=file, key=key) from None
        x0 = trajectory(0.0)[0] + model.task_coordinates_of(data["initial"]["offset"], file=file,
                                                           key="initial.offset")
        check_pose(plant, x0, file=file, key="initial.offset")
        return {"loop": loop, "controller_class": cls, "controller_settings": settings, "x0": x0,
                "xdot0": model.task_coordinates_of(data["initial"]["xdot"], file=file, key="initial.xdot")}

    def runtime_keys(self, spec, keys):
        """Loop settings, the start, the controller's runtime settings and the plant's masses, inertias and COMs.

        ``duration`` is not one when the reference must be checked further than the group's.
        """
        runtime = spec.parts["controller_class"].RUNTIME_SETTINGS
        out = set()
        for key in keys:
            head, *rest = key.split(".")
            if (key in ("settle_time", "duration", "plant.noise_std", "plant.noise_seed", "max_wall_s",
                        "sensors.encoder_counts_per_rev")
                    or head in ("initial", "health")
                    or (head == "controller" and len(rest) == 1 and rest[0] in runtime)
                    or (rest[:1] == ["model_overrides"] and head == "plant" and len(rest) >= 3
                        and rest[-1] in DYNAMIC_PARAMETER_NAMES)):
                out.add(key)
        return out

    def prepare(self, spec, keys):
        return TrackingRuns(spec, keys)

    def extra_metrics(self, spec):
        """What the scenario's controller declares worth tabulating (:attr:`Controller.EXTRA_METRICS`)."""
        return tuple(spec.parts["controller_class"].EXTRA_METRICS)

    def base_value(self, spec, key):
        prefix = "plant.model_overrides."
        if key.startswith(prefix):
            return model_parameter(spec.parts["plant_spec"], key[len(prefix):])
        return super().base_value(spec, key)

    def run(self, spec, model, progress):
        p = spec.parts
        controller = p["controller_class"](p["controller_settings"]).setup(model, p["trajectory"])
        plant = load_model(p["plant_spec"])
        return simulate_tracking(controller, plant, p["x0"], p["xdot0"], p["loop"], integrator=p["integrator"].build(),
                                 progress=progress, name=spec.name,
                                 info={**scenario_info(spec), **p["trajectory"].summary()})

    @property
    def metrics(self):
        return ("max_error_after_settle_m", "max_error_m", "rms_error_m", "final_error_m",
                "max_orientation_error_after_settle_rad", "peak_tau", "clip_count", "fk_iterations_max")

    def duration(self, spec):
        return spec.parts["loop"].duration

    def reference(self, spec):
        return spec.parts["trajectory"], spec.parts["loop"].duration

    def plot(self, result, out_dir=None, show=False):
        from ..viz.plotting import plot_tracking

        return plot_tracking(result, out_dir, show) if len(result.t) else []


TRACKING = TrackingKind()


class TrackingRuns(PreparedRuns):
    """Tracking runs that share one controller model, set-up controller, plant and compiled loop.

    The plant keeps the varied ``plant.model_overrides`` masses, inertias and COMs as runtime
    parameters (one compiled plant for all their values); the controller is copied with each
    point's runtime settings (:meth:`~srspm_ctrl.control.base.Controller.with_settings`). The
    compiled closed loop is built (or loaded) here, before any point runs.

    Parameters
    ----------
    spec : ScenarioSpec
        The group's representative.
    keys : iterable of str
        The runtime keys (:meth:`TrackingKind.runtime_keys`) its points vary.
    """

    def __init__(self, spec, keys):
        super().__init__(spec)
        p = spec.parts
        self.model = spec.model()
        self.plant_reach = load_model(p["plant_spec"])  # numeric twin: reach and limits of start poses
        prefix = "plant.model_overrides."
        self.plant_keys = tuple(sorted(k[len(prefix):] for k in keys if k.startswith(prefix)))
        try:
            self.plant = load_model(p["plant_spec"], parameters=self.plant_keys)
        except SpecError as exc:  # a key that is not the model's, named as the scenario spells it
            raise type(exc)(exc.reason, file=spec.file, key=f"{prefix}{exc.key}" if exc.key else None) from None
        self.controller = p["controller_class"](p["controller_settings"]).setup(self.model, p["trajectory"])
        self.integrator = p["integrator"].build()
        self.duration = p["loop"].duration
        self.schema = merge_schemas(HEADER, TRACKING.schema)  # a point's whole mapping is checked against it
        if self.controller.update is not None:
            compiled_chunk(self.controller, plant_of(self.plant), self.integrator, p["loop"].delay_periods)
        self.margins = reference_margins(spec, self.model)  # one reference for the group's points

    def check(self, data, file=None):
        checked = validate(data, self.schema, file=file)
        parts = TRACKING._point_parts(checked, self.model, self.plant_reach, self.spec.parts["trajectory"], file)
        if parts["loop"].duration > self.duration:  # the reference was checked up to the group's duration
            check_reference(self.model, self.spec.parts["trajectory"], parts["loop"].duration, file=file)
        plant_spec = plant_spec_of(checked, self.model, file)
        parts["plant_parameters"] = self.plant.parameter_values_of(plant_spec)
        parts["plant_spec"] = plant_spec
        return parts

    def run(self, checked, progress=None):
        spec = self.spec
        controller = self.controller.with_settings(checked["controller_settings"])
        margins = self.margins if checked["loop"].duration <= self.duration else \
            limit_margins(self.model, spec.parts["trajectory"], checked["loop"].duration)
        return simulate_tracking(controller, self.plant, checked["x0"], checked["xdot0"], checked["loop"],
                                 integrator=self.integrator, progress=progress, name=spec.name,
                                 info={**scenario_info(spec), **spec.parts["trajectory"].summary(),
                                       "limit_margins": margins},
                                 plant_parameters=checked["plant_parameters"])
