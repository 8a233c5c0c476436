"""Root tracking of the forward kinematics (report section 3.1.2).

Both trackers are generic: they work on any :class:`~srspm_ctrl.reduction.ReducedModel`
and know only its loop closures ``eta(s, d)``.
"""

import numpy as np

from .checks import check_conditioning
from .errors import KinematicsError, SingularityError

__all__ = ["NewtonTracker"]


class NewtonTracker:
    """Newton-Raphson root tracking of the dependent coordinates (report method 3).

    Warm-started from the previous solution, it follows the branch it starts on.

    Parameters
    ----------
    reduced : ReducedModel
        Supplies ``root_residual(s, d) -> (eta, J_d)``.
    tol : float
        Convergence when ``max|eta| <= tol`` [m].
    max_iter : int
        Iteration cap; exceeding it raises :class:`KinematicsError`.
    singularity_measure : {"rcond", "det", "none"}
        Conditioning measure of ``J_d`` checked at the converged solution.
    singularity_threshold : float
        A measure below this raises :class:`SingularityError`.

    Attributes
    ----------
    iterations : int
        Newton iterations used by the last call.
    residual : float
        ``max|eta|`` at the last call's solution [m].
    measure : float
        Conditioning measure at the last call's solution (nan when not checked).
    """

    def __init__(
        self, reduced, tol=1e-12, max_iter=25, singularity_measure="none", singularity_threshold=0.0
    ):
        self.reduced = reduced
        self._residual = reduced.root_residual
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self.singularity_measure = singularity_measure
        self.singularity_threshold = float(singularity_threshold)
        self.iterations = 0
        self.residual = np.nan
        self.measure = np.nan
        self.total_iterations = 0
        self.calls = 0

    def solve(self, s, d_guess, time=None):
        """Dependent coordinates ``d`` with ``eta(s, d) = 0`` near ``d_guess``.

        Parameters
        ----------
        s : (k,) array
            Independent coordinates (e.g. actuator positions [m or rad]).
        d_guess : (n-k,) array
            Warm start, normally the previous solution.
        time : float, optional
            Simulation time [s], only for error messages.

        Returns
        -------
        (n-k,) ndarray
            The tracked solution.

        Raises
        ------
        KinematicsError
            No convergence within ``max_iter`` or a non-finite iterate.
        SingularityError
            ``J_d`` is singular or its conditioning measure is below threshold.
        """
        s = np.asarray(s, dtype=float)
        d = np.array(d_guess, dtype=float)
        self.calls += 1
        for iteration in range(self.max_iter + 1):
            eta, jac = self._residual(s, d)
            eta = np.asarray(eta).ravel()
            jac = np.asarray(jac)
            res = float(np.max(np.abs(eta)))
            if not np.isfinite(res):
                raise KinematicsError(
                    "Newton-Raphson FK produced a non-finite residual", time=time, pose=s, residual=res
                )
            if res <= self.tol:
                self.iterations, self.residual = iteration, res
                self.total_iterations += iteration
                self.measure = check_conditioning(jac, self.singularity_measure, self.singularity_threshold,
                                                  time=time, pose=s, residual=res)
                return d
            if iteration == self.max_iter:
                break
            try:
                d = d - np.linalg.solve(jac, eta)
            except np.linalg.LinAlgError:
                raise SingularityError(
                    "Newton-Raphson FK met a singular constraint Jacobian J_d",
                    time=time, pose=s, residual=res,
                ) from None
        raise KinematicsError(
            f"Newton-Raphson FK did not converge to {self.tol:.1e} in {self.max_iter} iterations",
            time=time, pose=s, residual=res,
        )
