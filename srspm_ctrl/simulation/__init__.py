"""Simulations: the plant, integrators, free fall, closed loops, inverse dynamics along a motion, results.

Modules: :mod:`~srspm_ctrl.simulation.plant`, :mod:`~srspm_ctrl.simulation.integrators`,
:mod:`~srspm_ctrl.simulation.free_fall`, :mod:`~srspm_ctrl.simulation.actuator_fall`,
:mod:`~srspm_ctrl.simulation.closed_loop` (with its compiled periods in :mod:`~srspm_ctrl.simulation.chunk` and its
watch on itself in :mod:`~srspm_ctrl.simulation.loop_health`), :mod:`~srspm_ctrl.simulation.inverse_dynamics`,
:mod:`~srspm_ctrl.simulation.results`.
"""

from .closed_loop import ClosedLoopSettings, simulate_tracking
from .free_fall import FreeFallSettings, simulate_free_fall
from .integrators import IntegratorSettings, make_integrator
from .inverse_dynamics import inverse_dynamics_along
from .plant import Plant, plant_of
from .results import SimulationResult

__all__ = ["Plant", "plant_of", "IntegratorSettings", "make_integrator", "FreeFallSettings", "simulate_free_fall",
           "ClosedLoopSettings", "simulate_tracking", "inverse_dynamics_along", "SimulationResult"]
