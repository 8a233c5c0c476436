"""srspm_ctrl: dynamics and trajectory-tracking control of parallel manipulators with CasADi.

Public names
------------
``load_model``, ``Model``, ``ModelSpec``, ``load_model_spec``; the scenario entry points
``load_scenario`` and ``run_scenario`` (a scenario varies by ``ScenarioSpec.with_changes``); any registered
trajectory type from Python, ``trajectory``; studies over many runs ``load_sweep`` and ``run_sweep``
(on Dask); identification from a machine's logs ``design_excitation``, ``excite``, ``identify``, ``read_log`` and
``export_bag``; kinematic calibration from measured poses ``calibrate``, ``calibration_poses``,
``simulate_measurements`` and ``read_measurements``; where a machine can go ``workspace`` (the atlas of its poses) and ``limit_margins`` (a path's
smallest margin to every limit); the plug-in registration functions
(``register_mechanism``, ``register_controller``, ``register_trajectory``,
``register_scenario_kind``); and the error classes. The layers, bottom up:
:mod:`~srspm_ctrl.spec`, :mod:`~srspm_ctrl.mechanisms`, :mod:`~srspm_ctrl.dynamics`,
:mod:`~srspm_ctrl.trajectories`, :mod:`~srspm_ctrl.control`, :mod:`~srspm_ctrl.simulation`,
:mod:`~srspm_ctrl.analysis`, :mod:`~srspm_ctrl.scenarios`, :mod:`~srspm_ctrl.studies`, :mod:`~srspm_ctrl.identification`,
:mod:`~srspm_ctrl.calibration`.
"""

from ._lazy import lazy_exports
from .errors import (ClusterError, InputError, InputTypeError, InstabilityError, KinematicsError, LimitError,
                     LogError, NumericalError, OutputError, PluginError, SingularityError, SpecError, SrspmError,
                     UnknownKeyError, WallTimeError)
from .plugins import register_controller, register_mechanism, register_scenario_kind, register_trajectory

# the rest imports on first use (CasADi, numpy and Dask load only when a model, a scenario or a study is used)
__getattr__, __dir__ = lazy_exports(__name__, {
    "Model": ".dynamics.model", "load_model": ".dynamics.model",
    "load_scenario": ".scenarios.base", "run_scenario": ".scenarios.base",
    "ModelSpec": ".spec.model_spec", "load_model_spec": ".spec.model_spec",
    "run_sweep": ".studies.sweep", "load_sweep": ".studies.sweep_spec",
    "trajectory": ".trajectories.base",
    "identify": ".identification.estimation", "IdentificationSettings": ".identification.estimation",
    "design_excitation": ".identification.excitation", "excite": ".identification.excitation",
    "ExcitationSettings": ".identification.excitation",
    "read_log": ".identification.logs", "export_bag": ".identification.logs",
    "workspace": ".analysis.workspace", "WorkspaceSettings": ".analysis.workspace",
    "limit_margins": ".analysis.margins",
    "calibrate": ".calibration.estimation", "CalibrationSettings": ".calibration.estimation",
    "calibration_poses": ".calibration.poses",
    "simulate_measurements": ".calibration.measurements", "read_measurements": ".calibration.measurements",
})

__version__ = "0.2.0"

__all__ = [
    "__version__",
    "load_model",
    "Model",
    "ModelSpec",
    "load_model_spec",
    "load_scenario",
    "run_scenario",
    "load_sweep",
    "run_sweep",
    "trajectory",
    "identify",
    "IdentificationSettings",
    "design_excitation",
    "excite",
    "ExcitationSettings",
    "read_log",
    "export_bag",
    "workspace",
    "WorkspaceSettings",
    "limit_margins",
    "calibrate",
    "CalibrationSettings",
    "calibration_poses",
    "simulate_measurements",
    "read_measurements",
    "register_mechanism",
    "register_controller",
    "register_trajectory",
    "register_scenario_kind",
    "SrspmError",
    "SpecError",
    "UnknownKeyError",
    "InputError",
    "InputTypeError",
    "OutputError",
    "LogError",
    "PluginError",
    "KinematicsError",
    "SingularityError",
    "LimitError",
    "NumericalError",
    "InstabilityError",
    "WallTimeError",
    "ClusterError",
]
