"""Standalone C of controllers and models (``srspm-ctrl codegen``).

It reads controllers (:mod:`srspm_ctrl.control`) and writes their compiled updates as C a firmware project
can build: :mod:`~srspm_ctrl.deploy.library` (any set-up controller's update as a library with
``NAME_init``/``NAME_step``, no heap), :mod:`~srspm_ctrl.deploy.harness` (its 1 kHz real-time harness),
:mod:`~srspm_ctrl.deploy.targets` (building it for the host and cross-building it for a Cortex-M7), and
``srspm_ctrl.deploy.export`` (a model's computed-torque update and dynamics, with an example). What they share,
the C templates among it, is in :mod:`~srspm_ctrl.deploy.c_code`.
"""

from .export import export_c, export_model_c
from .harness import run_rt
from .library import export_library
from .targets import build_library, cross_build

__all__ = ["export_c", "export_model_c", "export_library", "build_library", "run_rt", "cross_build"]
