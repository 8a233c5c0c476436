"""srspm_ctrl: dynamics and computed-torque control of parallel manipulators with CasADi.

Public names
------------
load_model, Model, ModelSpec, load_model_spec, the error classes, and the
simulation entry points (see :mod:`srspm_ctrl.simulate`).
"""

from .errors import KinematicsError, SingularityError, SpecError, SrspmError
from .model import Model, load_model
from .spec import ModelSpec, load_model_spec

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "load_model",
    "Model",
    "ModelSpec",
    "load_model_spec",
    "SrspmError",
    "SpecError",
    "KinematicsError",
    "SingularityError",
]
