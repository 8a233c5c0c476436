"""Where a machine can go: the workspace atlas, limit margins along a path.

:mod:`~srspm_ctrl.analysis.atlas` (every constraint and index at a batch of poses, compiled),
:mod:`~srspm_ctrl.analysis.grids` (the pose grids of a map), :mod:`~srspm_ctrl.analysis.workspace`
(a map, its volumes, safe zone and files), :mod:`~srspm_ctrl.analysis.margins` (a reference's smallest
margin to every limit).
"""

__all__ = []  # the modules are the API
