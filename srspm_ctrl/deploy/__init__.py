"""Standalone C of controllers and models (``srspm-ctrl codegen``).

It reads controllers (:mod:`srspm_ctrl.control`) and writes their compiled updates as C a firmware project
can build: :mod:`~srspm_ctrl.deploy.library` (any set-up controller's update as a library with
``NAME_init``/``NAME_step``, no heap, a real-time harness, the Cortex-M7 cross-build) and
``srspm_ctrl.deploy.export`` (a model's computed-torque update and dynamics, with an example).
"""

from .export import export_c, export_model_c
from .library import build_library, cross_build, export_library, run_rt

__all__ = ["export_c", "export_model_c", "export_library", "build_library", "run_rt", "cross_build"]
