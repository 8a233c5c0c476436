"""Pictures of runs: figures (matplotlib, imported lazily), animations (MP4 or GIF) and a self-contained 3-D viewer.

Modules: :mod:`~srspm_ctrl.viz.plotting`, :mod:`~srspm_ctrl.viz.frames`,
:mod:`~srspm_ctrl.viz.animation`, :mod:`~srspm_ctrl.viz.viewer`, :mod:`~srspm_ctrl.viz.workspace_plots` (a workspace
map's slices and 3-D page), :mod:`~srspm_ctrl.viz.figure_process` (figures drawn by a process of their own).
The public names and the modules import on first use: ``srspm-ctrl run`` forks its figure process before CasADi
is imported.
"""

import importlib

from .._lazy import lazy_exports

_EXPORTS = {
    "plot_result": ".plotting", "motion_frames": ".frames", "notebook_animation": ".animation",
    "write_animation": ".animation", "write_viewer": ".viewer", "plot_slice": ".workspace_plots",
    "plot_workspace_slices": ".workspace_plots", "write_workspace_page": ".workspace_plots",
}
_MODULES = ("plotting", "frames", "animation", "viewer", "workspace_plots", "figure_process")
__all__ = list(_EXPORTS)
_exported, _listed = lazy_exports(__name__, _EXPORTS)


def __getattr__(name):
    if name in _MODULES:  # a module of the package, as after ``import srspm_ctrl.viz.NAME``
        return importlib.import_module(f"{__name__}.{name}")
    return _exported(name)


def __dir__():
    return sorted(set(_listed()) | set(_MODULES))
