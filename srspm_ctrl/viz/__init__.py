"""Pictures of runs: figures (matplotlib, imported lazily), animations (MP4 or GIF) and a self-contained 3-D viewer.

Modules: :mod:`~srspm_ctrl.viz.plotting`, :mod:`~srspm_ctrl.viz.frames`,
:mod:`~srspm_ctrl.viz.animation`, :mod:`~srspm_ctrl.viz.viewer`.
"""

from .animation import notebook_animation, write_animation
from .frames import motion_frames
from .plotting import plot_result
from .viewer import write_viewer

__all__ = ["plot_result", "motion_frames", "notebook_animation", "write_animation", "write_viewer"]
