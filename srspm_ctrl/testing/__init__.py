"""Independent oracles for checking a mechanism: not used by any computation of the toolkit.

:mod:`~srspm_ctrl.testing.pinocchio_twins` builds the same mechanism as a Pinocchio open tree plus
loop closures from a model's numbers alone (``pip install "srspm_ctrl[testing]"`` brings ``pin``).
A mechanism family of your own registers its twin with
:func:`~srspm_ctrl.testing.pinocchio_twins.register_twin`; the shared physics tests then check it
like the shipped ones, and skip it, saying why, while it has none.

:mod:`~srspm_ctrl.testing.gough_stewart` finds every forward-kinematics solution of a 6-6 Gough-Stewart
platform by homotopy continuation (numpy only): the branch search's independent check.
"""

from . import gough_stewart

__all__ = ["gough_stewart"]
