"""How an FK-based controller finds the pose from its measured actuators: the root tracker it was given.

One object serves every controller that estimates the pose (:class:`PoseEstimator`): the compiled
update holds Newton steps from the warm start (``newton`` and ``newton_with_fallback``) or none
(``nearest_neighbour`` and ``first_order``, whose pose is found in Python before the update and
passed in as the warm start), and the update's ``ok`` tells whether the pose it used closes the
loops (``first_order`` accepts its estimate as it is: its drift is the point).
"""

import casadi as ca
import numpy as np

from ..dynamics.kinematics import PoseNewton
from ..dynamics.trackers import TRACKERS, FallbackTracker, FirstOrderPoseTracker, NearestBranchTracker

__all__ = ["PoseEstimator"]


class PoseEstimator:
    """The pose of a controller's model from its actuators, by one of the root trackers.

    Parameters
    ----------
    model : Model
    tracker : str
        One of :data:`~srspm_ctrl.dynamics.trackers.TRACKERS`.
    tol : float
        Newton (and branch search) tolerance on the actuator coordinates [m or rad].
    max_iter : int
        Newton iteration cap of the Python finish.

    Attributes
    ----------
    newton : PoseNewton
        The compiled steps and the finish of ``newton``.
    prior : NearestBranchTracker, FirstOrderPoseTracker or None
        What finds the pose before the update (None: the update's own Newton steps do).
    drift_max : float
        ``first_order``: the largest ``max |theta_IK(x) - theta|`` of an estimate so far [m or rad].
    """

    def __init__(self, model, tracker, tol, max_iter):
        if tracker not in TRACKERS:
            raise ValueError(f"tracker must be one of {TRACKERS}, got {tracker!r}")
        self.kind = tracker
        self.newton = PoseNewton(model, tol, max_iter)
        self.tol = self.newton.tol
        self.prior = None
        if tracker == "nearest_neighbour":
            self.prior = NearestBranchTracker(model, "pose", tol)
        elif tracker == "first_order":
            self.prior = FirstOrderPoseTracker(model)
        self._finish = (FallbackTracker(self.newton, NearestBranchTracker(model, "pose", tol))
                        if tracker == "newton_with_fallback" else self.newton)
        self.drift_max = 0.0

    @property
    def iterations(self):
        """Newton iterations of the last Python finish."""
        return self._finish.iterations

    def unrolled(self, theta, x_guess, steps):
        """The compiled part: ``(x, residual, iterations, converged)`` as MX.

        ``steps`` Newton steps from ``x_guess`` for the Newton trackers, none for the others (their
        pose is the guess); ``converged`` is ``residual <= tol``, always 1 for ``first_order``.
        """
        x, residual, iterations = self.newton.unrolled(theta, x_guess, steps if self.prior is None else 0)
        converged = ca.MX(1) if self.kind == "first_order" else residual <= self.tol
        return x, residual, iterations, converged

    def reset(self):
        """A new run: the counts start again and the first-order tracker forgets the last actuator values."""
        self.drift_max = 0.0
        for tracker in (self.prior, self._finish):
            if hasattr(tracker, "reset"):
                tracker.reset()

    def prior_pose(self, theta, x_guess, time=None):
        """The pose to pass the update as its warm start: the guess itself for the Newton trackers."""
        if self.prior is None:
            return x_guess
        x = self.prior.solve(theta, x_guess, time=time)
        if isinstance(self.prior, FirstOrderPoseTracker):
            self.drift_max = max(self.drift_max, self.prior.residual)
        return x

    def solve(self, theta, x_guess, time=None):
        """Finish a pose the compiled steps did not converge: Newton (re-seeded from the nearest branch with the fallback)."""
        return self._finish.solve(theta, x_guess, time=time)

    def update(self, evaluate, theta, memory, time, pose_of=None, with_pose=None):
        """One controller update whose pose the tracker provides: before it (``prior``), and after it when the
        compiled Newton steps did not converge (the update is then evaluated again from the finished pose).

        Parameters
        ----------
        evaluate : callable
            ``evaluate(memory) -> dict`` of the update's outputs (``UPDATE_OUTPUTS``).
        theta : (n_actuators,) array
            Measured actuator coordinates.
        memory : (n_memory,) array
            The controller's memory (not changed).
        time : float
            [s], for the errors' messages.
        pose_of, with_pose : callable, optional
            Where the memory holds the pose: ``pose_of(memory) -> x`` and ``with_pose(memory, x) -> memory``
            (default: the memory is the pose).

        Returns
        -------
        dict
            The outputs; ``work`` counts the compiled and the Python Newton iterations together.
        """
        pose_of = pose_of or (lambda m: m)
        with_pose = with_pose or (lambda m, x: x)
        if self.prior is not None:
            memory = with_pose(memory.copy(), self.prior_pose(theta, pose_of(memory).copy(), time=time))
        out = evaluate(memory)
        if not out["ok"][0]:  # more steps than compiled (or non-finite): Newton from where they stopped
            iterations = int(out["work"][0])
            x = self.solve(theta, pose_of(out["memory_next"]).copy(), time=time)
            out = evaluate(with_pose(memory.copy(), x))
            out["work"] = np.array([iterations + self.iterations])
        return out

    def summarise(self, out):
        """A controller's summary ``out`` with its work named as FK iterations and the tracker's entries added."""
        out["fk_iterations_mean"] = out.pop("work_mean")
        out["fk_iterations_max"] = out.pop("work_max")
        out.update(self.summary())
        return out

    def summary(self):
        """Summary entries of the run: the tracker and what it did."""
        out = {"tracker": self.kind}
        if isinstance(self._finish, FallbackTracker):
            out["branch_fallbacks"] = len(self._finish.fallbacks)
        if isinstance(self.prior, NearestBranchTracker):
            out["branch_searches"] = self.prior.calls
            out["ambiguous_branch_steps"] = self.prior.ambiguous
        if isinstance(self.prior, FirstOrderPoseTracker):
            out["fk_drift_max"] = float(self.drift_max)
        return out
