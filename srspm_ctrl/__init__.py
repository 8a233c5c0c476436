"""srspm_ctrl: dynamics and computed-torque control of parallel manipulators with CasADi.

Public names
------------
load_model, Model, ModelSpec, load_model_spec, the error classes, and the
scenario entry points ``load_scenario`` and ``run_scenario`` (see
:mod:`srspm_ctrl.scenario`; the simulations themselves are in :mod:`srspm_ctrl.simulate`,
:mod:`srspm_ctrl.tracking` and :mod:`srspm_ctrl.inverse_dynamics`).
"""

from .errors import KinematicsError, SingularityError, SpecError, SrspmError
from .model import Model, load_model
from .spec import ModelSpec, load_model_spec
from .scenario import load_scenario, run_scenario

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "load_model",
    "Model",
    "ModelSpec",
    "load_model_spec",
    "load_scenario",
    "run_scenario",
    "SrspmError",
    "SpecError",
    "KinematicsError",
    "SingularityError",
]
