"""Standalone C of a model's controller and dynamics (``srspm-ctrl codegen``).

The top of the layers below the scenarios: it reads controllers (:mod:`srspm_ctrl.control`) and
writes their compiled updates as C a firmware project can build.
"""

from .export import export_c, export_model_c

__all__ = ["export_c", "export_model_c"]
