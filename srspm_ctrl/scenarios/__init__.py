"""Scenarios: the kind contract, the shipped kinds, loading, running and output folders.

The contract is :class:`~srspm_ctrl.scenarios.base.ScenarioKind`; the shipped kinds are
``free_fall``, ``tracking`` and ``inverse_dynamics``; others register through :mod:`srspm_ctrl.plugins`.
"""

from .base import ScenarioKind, ScenarioSpec, load_scenario, run_scenario, scenario_from_dict

__all__ = ["ScenarioKind", "ScenarioSpec", "load_scenario", "run_scenario", "scenario_from_dict"]
