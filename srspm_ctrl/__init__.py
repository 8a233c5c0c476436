"""srspm_ctrl: dynamics and trajectory-tracking control of parallel manipulators with CasADi.

Public names
------------
``load_model``, ``Model``, ``ModelSpec``, ``load_model_spec``; the scenario entry points
``load_scenario`` and ``run_scenario`` (a scenario varies by ``ScenarioSpec.with_changes``); any registered
trajectory type from Python, ``trajectory``; studies over many runs ``load_sweep`` and ``run_sweep``
(on Dask); the plug-in registration functions
(``register_mechanism``, ``register_controller``, ``register_trajectory``,
``register_scenario_kind``); and the error classes. The layers, bottom up:
:mod:`~srspm_ctrl.spec`, :mod:`~srspm_ctrl.mechanisms`, :mod:`~srspm_ctrl.dynamics`,
:mod:`~srspm_ctrl.trajectories`, :mod:`~srspm_ctrl.control`, :mod:`~srspm_ctrl.simulation`,
:mod:`~srspm_ctrl.scenarios`, :mod:`~srspm_ctrl.studies`.
"""

from .dynamics.model import Model, load_model
from .errors import (ClusterError, InputError, InputTypeError, KinematicsError, LimitError, NumericalError, OutputError,
                     PluginError, SingularityError, SpecError, SrspmError, UnknownKeyError)
from .plugins import register_controller, register_mechanism, register_scenario_kind, register_trajectory
from .scenarios.base import load_scenario, run_scenario
from .spec.model_spec import ModelSpec, load_model_spec
from .studies.sweep import run_sweep
from .studies.sweep_spec import load_sweep
from .trajectories.base import trajectory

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
    "PluginError",
    "KinematicsError",
    "SingularityError",
    "LimitError",
    "NumericalError",
    "ClusterError",
]
