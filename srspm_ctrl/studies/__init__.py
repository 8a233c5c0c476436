"""Studies over many runs or formulations: the formulation comparison and parameter sweeps (on Dask).

Modules: :mod:`~srspm_ctrl.studies.formulations` (the five formulations side by side),
:mod:`~srspm_ctrl.studies.root_tracking` (the root trackers and angular-velocity formulations side by side),
:mod:`~srspm_ctrl.studies.sweep_spec` (sweep files and their points),
:mod:`~srspm_ctrl.studies.sweep` (the engine), :mod:`~srspm_ctrl.studies.sweep_report` (tables, plots).
"""

from .formulations import ConfigurationSpace, compare, comparison_markdown
from .root_tracking import compare_root_tracking, root_tracking_markdown
from .sweep import run_sweep
from .sweep_spec import load_sweep

__all__ = ["ConfigurationSpace", "compare", "comparison_markdown", "compare_root_tracking", "root_tracking_markdown",
           "load_sweep", "run_sweep"]
