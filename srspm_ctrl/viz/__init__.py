"""Pictures of runs: figures (matplotlib, imported lazily), animations (MP4 or GIF) and a self-contained 3-D viewer.

Modules: :mod:`~srspm_ctrl.viz.plotting`, :mod:`~srspm_ctrl.viz.frames`,
:mod:`~srspm_ctrl.viz.animation`, :mod:`~srspm_ctrl.viz.viewer`, :mod:`~srspm_ctrl.viz.workspace_plots` (a workspace
map's slices and 3-D page).
"""

from .animation import notebook_animation, write_animation
from .frames import motion_frames
from .plotting import plot_result
from .viewer import write_viewer
from .workspace_plots import plot_slice, plot_workspace_slices, write_workspace_page

__all__ = ["plot_result", "motion_frames", "notebook_animation", "write_animation", "write_viewer", "plot_slice",
           "plot_workspace_slices", "write_workspace_page"]
