"""Rotations, Gibbs vectors, CasADi helpers and input checks used by every layer (no model knowledge).

Modules: :mod:`~srspm_ctrl.core.geometry` (rotations, Gibbs vectors, hexagons),
:mod:`~srspm_ctrl.core.casadi_tools` (named, lazy and buffered Functions, static-pivot solves),
:mod:`~srspm_ctrl.core.layout` (named layouts of packed vectors),
:mod:`~srspm_ctrl.core.inputs` (checks of numpy arguments).
"""

from .casadi_tools import BufferedFunction, LazyFunctions, named_function, operation_count
from .inputs import as_count, as_points, as_positive, broadcast_points
from .layout import Layout

__all__ = ["BufferedFunction", "LazyFunctions", "Layout", "named_function", "operation_count", "as_count",
           "as_points", "as_positive", "broadcast_points"]
