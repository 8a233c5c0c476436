"""The root trackers of report section 3.1.2 behind one interface: following the forward kinematics as the actuators move.

A tracker answers ``solve(theta, previous, time=None) -> unknowns``: the unknowns (the task pose
``x``, or the dependent coordinates ``d`` of the actuator-space model) that close the loops at the
actuator values ``theta``, on the branch of ``previous``. Three methods and a strategy:

- ``newton`` (report method 3, the default): Newton-Raphson warm-started from ``previous``
  (:class:`~srspm_ctrl.dynamics.kinematics.NewtonTracker` on ``d``,
  :class:`~srspm_ctrl.dynamics.kinematics.PoseNewton` on ``x``). It follows the branch it starts on;
  the loops close to its tolerance.
- ``nearest_neighbour`` (method 1, :class:`NearestBranchTracker`): every branch at every call
  (:meth:`~srspm_ctrl.dynamics.assembly.AssemblyModes.forward_kinematics_all`), keeping the one
  nearest ``previous``: the loops close to the search's tolerance, at the cost of the whole
  search each call.
- ``first_order`` (method 2): the dependents integrated from ``d_dot = J_d^-1 (...) theta_dot``
  with the dynamics, no solve at all; the loop-closure error grows with the integrator's
  error. It is a state of the integration, not a solve: the free fall integrates it
  (:mod:`~srspm_ctrl.simulation.free_fall`), a controller steps it from one update to the next
  (:class:`FirstOrderPoseTracker`).
- ``newton_with_fallback`` (:class:`FallbackTracker`): Newton, and when it fails to converge,
  re-seeded from the nearest branch of the full solution, then Newton again.
"""

import numpy as np

from ..errors import KinematicsError, SingularityError
from .kinematics import NEWTON

__all__ = ["TRACKERS", "NearestBranchTracker", "FallbackTracker", "FirstOrderPoseTracker", "branch_distance"]

TRACKERS = ("newton", "first_order", "nearest_neighbour", "newton_with_fallback")
"""The root trackers a scenario's ``tracker`` key chooses from (see the module docstring)."""


def branch_distance(a, b):
    """Distance between two solutions (max-norm of the difference, m and Gibbs or rad)."""
    return float(np.max(np.abs(np.asarray(a, float) - np.asarray(b, float))))


class NearestBranchTracker:
    """Report method 1: every assembly mode at each call, the one nearest the previous solution kept.

    Parameters
    ----------
    model : Model
        Its :meth:`~srspm_ctrl.dynamics.assembly.AssemblyModes.forward_kinematics_all` gives the branches.
    unknowns : {"pose", "dependents"}
        What :meth:`solve` returns: the task pose ``x`` (n_task,), or the actuator-space model's
        dependent coordinates ``q_e[model.actuator.dependent]``.
    tol : float
        The branch search's Newton tolerance [m or rad].
    max_starts : int, optional
        The search's start budget (default: the search's own).
    check : callable, optional
        ``check(theta, unknowns, time)`` called on the chosen branch; it raises to stop a run (the
        free fall's singularity check, which Newton does inside its own solve).

    Attributes
    ----------
    calls : int
        Solves so far.
    ambiguous : int
        Calls whose second-nearest branch was within twice the nearest one's distance: a step where
        the choice was not clear, the sign that branches are meeting.
    iterations : int
        Always 0 (no iteration from the previous solution); for the common interface.
    """

    name = "nearest_neighbour"

    def __init__(self, model, unknowns="dependents", tol=NEWTON.tol, max_starts=None, check=None):
        if unknowns not in ("pose", "dependents"):
            raise ValueError(f"unknowns must be 'pose' or 'dependents', got {unknowns!r}")
        self.model = model
        self.unknowns = unknowns
        self.tol = float(tol)
        self.max_starts = max_starts
        self.check = check
        self.calls = 0
        self.ambiguous = 0
        self.iterations = 0
        self.total_iterations = 0

    def reset(self):
        """A new run: the counts start again."""
        self.calls = self.ambiguous = 0

    def branches(self, theta):
        """Every branch's unknowns at ``theta``, (k, n) ndarray (k = 0 when no pose reaches)."""
        options = {} if self.max_starts is None else {"max_starts": self.max_starts}
        # every branch within reach: the run checks the limits itself, and stops at them
        modes = self.model.forward_kinematics_all(theta, tol=self.tol, limits=False, **options)
        if self.unknowns == "pose":
            rows = [m.x for m in modes]
        else:
            rows = [m.q_e[self.model.actuator.dependent] for m in modes]
        width = self.model.n_task if self.unknowns == "pose" else self.model.actuator.dependent.size
        return np.array(rows, dtype=float).reshape(len(rows), width)

    def solve(self, theta, previous, time=None):
        """The branch nearest ``previous`` at ``theta``.

        Raises
        ------
        KinematicsError
            No branch at all: the legs cannot meet at these actuator values.
        """
        self.calls += 1
        candidates = self.branches(theta)
        if not len(candidates):
            raise KinematicsError("nearest-neighbour FK: no assembly mode has these actuator values", time=time,
                                  pose=np.asarray(theta, float))
        distance = np.max(np.abs(candidates - np.asarray(previous, float)), axis=1)
        order = np.argsort(distance)
        if len(order) > 1 and distance[order[1]] <= 2.0 * distance[order[0]]:
            self.ambiguous += 1
        chosen = candidates[order[0]].copy()
        if self.check is not None:
            self.check(theta, chosen, time)
        return chosen


class FallbackTracker:
    """Newton, re-seeded from the nearest branch of the full solution when it fails (``newton_with_fallback``).

    Parameters
    ----------
    newton : NewtonTracker or PoseNewton
        Tried first at every call.
    nearest : NearestBranchTracker
        On the same unknowns; gives the new start when Newton does not converge.

    Attributes
    ----------
    fallbacks : list of float
        The times (or call numbers, without a time) at which Newton failed and the branch search
        re-seeded it.

    Notes
    -----
    A singularity found by the Newton tracker's conditioning check is not a failure to track: it
    is raised as it is (the run stops there, as with plain Newton).
    """

    name = "newton_with_fallback"

    def __init__(self, newton, nearest):
        self.newton = newton
        self.nearest = nearest
        self.fallbacks = []

    def reset(self):
        """A new run: no fallbacks yet."""
        self.fallbacks = []
        self.nearest.reset()

    @property
    def tol(self):
        return self.newton.tol

    @property
    def iterations(self):
        return self.newton.iterations

    @property
    def total_iterations(self):
        return getattr(self.newton, "total_iterations", 0)

    @property
    def calls(self):
        return getattr(self.newton, "calls", 0)

    def solve(self, theta, previous, time=None):
        """Newton from ``previous``; on a failure to converge, Newton from the nearest branch."""
        try:
            return self.newton.solve(theta, previous, time=time)
        except SingularityError as exc:
            if getattr(exc, "measure", None) is not None:  # the conditioning check: a real stop
                raise
        except KinematicsError:
            pass
        self.fallbacks.append(float(time) if time is not None else float(len(self.fallbacks)))
        seed = self.nearest.solve(theta, previous, time=time)
        return self.newton.solve(theta, seed, time=time)


class FirstOrderPoseTracker:
    """Report method 2 for a controller: the pose stepped by ``x <- x + (d theta/dx)^-1 (theta - theta_prev)``.

    The first-order closure ``theta_dot = J x_dot`` integrated by explicit Euler over the actuator
    increments between calls, with no correction: the loop-closure error
    ``|theta_IK(x) - theta|`` grows with the square of the increments, call after call (the
    drift the report warns of).

    Parameters
    ----------
    model : Model

    Attributes
    ----------
    residual : float
        ``max |theta_IK(x) - theta|`` after the last call [m or rad]: the drift.
    """

    name = "first_order"
    iterations = 0

    def __init__(self, model):
        self.model = model
        self._jacobian = model.task_functions["actuator_jacobian"]
        self._coordinates = model.task_functions["actuator_coordinates"]
        self._theta = None
        self.residual = 0.0
        self.tol = np.inf  # it never solves: every estimate is accepted

    def reset(self, theta=None):
        """Forget the last actuator values (a new run); the first call then only records ``theta``."""
        self._theta = None if theta is None else np.array(theta, dtype=float)

    def solve(self, theta, previous, time=None):
        """The pose one Euler step of the first-order closure from ``previous``."""
        theta = np.asarray(theta, dtype=float)
        x = np.array(previous, dtype=float)
        if self._theta is not None:
            x = x + np.linalg.solve(np.asarray(self._jacobian(x), float), theta - self._theta)
        self._theta = theta.copy()
        self.residual = float(np.max(np.abs(np.asarray(self._coordinates(x), float).ravel() - theta)))
        return x
