"""Root tracking of the forward kinematics (report section 3.1.2).

Both are generic: :class:`NewtonTracker` works on any :class:`~srspm_ctrl.dynamics.reduction.ReducedModel`
and knows only its loop closures ``eta(s, d)``; :class:`PoseNewton` works on any model with a
closed-form IK.
"""

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..build.codegen import buffered
from ..errors import KinematicsError, SingularityError
from ..spec.schema import Settings, setting
from .checks import check_conditioning

__all__ = ["NewtonTracker", "PoseNewton", "unrolled_newton", "NewtonSettings", "NEWTON"]


@dataclass(frozen=True)
class NewtonSettings(Settings):
    """Newton-Raphson root tracking: the one place its defaults live.

    Every signature that takes a tolerance, an iteration cap or a number of compiled steps defaults
    to these (the controllers' and the free fall's settings, the :class:`~srspm_ctrl.dynamics.model.Model`
    methods, the exported C).
    """

    tol: float = setting(1e-12, "positive", "convergence when the largest residual is at most this [m or rad]: "
                                            "a few ulps of metre-sized coordinates", maximum=1e-2)
    max_iter: int = setting(25, "int", "iteration cap: quadratic convergence needs 5 to 8 from a guess in the "
                                       "basin, so 25 only stops an iteration that is not converging", minimum=0,
                            maximum=1000)
    warm_steps: int = setting(8, "int", "guarded Newton steps compiled into a loop that starts from the solution "
                                        "one step or control period earlier (it converges in 1 to 3; more "
                                        "continue in Python)", minimum=1, maximum=50)
    cold_steps: int = setting(12, "int", "guarded Newton steps compiled into the public forward kinematics, "
                                         "which starts from the caller's guess (more continue in Python)",
                              minimum=1, maximum=50)


NEWTON = NewtonSettings()
"""The default :class:`NewtonSettings`."""


def unrolled_newton(residual, step, tol, s, w, steps, cap=None):
    """At most ``steps`` guarded Newton steps as MX expressions: the one Newton unroll of every compiled loop.

    A step is taken only while ``residual > tol`` (and, with ``cap``, while fewer than ``cap``
    were taken), behind a short-circuit switch, so a converged warm start costs one residual
    evaluation.

    Parameters
    ----------
    residual : casadi.Function
        ``(s, w) -> max-norm residual``.
    step : casadi.Function
        ``(s, w) -> w_next``, one Newton step.
    tol : float or MX
        Convergence tolerance of the residual (a number, or a symbol of the caller's graph).
    s, w : MX
        Fixed coordinates and the warm start of the unknowns.
    steps : int
        Newton steps unrolled; a caller that needs more falls back to a Python ``solve``.
    cap : MX or float, optional
        A runtime iteration cap below ``steps`` (the public FK's ``max_iter`` input).

    Returns
    -------
    w : MX
        The last iterate.
    residual : MX
        At ``w``; above ``tol`` means not converged within ``steps``.
    iterations : MX
        Newton steps taken.
    """
    s_sym = ca.MX.sym("s", s.sparsity())
    w_sym = ca.MX.sym("w", w.sparsity())
    tol_sym, k_sym, cap_sym = ca.MX.sym("tol"), ca.MX.sym("k"), ca.MX.sym("cap")
    active = ca.logic_and(residual(s_sym, w_sym) > tol_sym, k_sym < cap_sym)
    # one Function per guarded step: its switch sees only its own inputs, not the earlier steps
    guarded = ca.Function(f"guarded_{step.name()}", [s_sym, w_sym, tol_sym, k_sym, cap_sym],
                          [ca.if_else(active, step(s_sym, w_sym), w_sym, True), active])
    cap = float(steps) if cap is None else cap
    iterations = 0
    for _ in range(steps):
        w, took = guarded(s, w, tol, iterations, cap)
        iterations = iterations + took
    return w, residual(s, w), iterations


class NewtonTracker:
    """Newton-Raphson root tracking of the dependent coordinates (report method 3).

    Warm-started from the previous solution, it follows the branch it starts on.

    Parameters
    ----------
    reduced : ReducedModel
        Supplies ``newton_step(s, d) -> (residual, J_d, d_next)``.
    tol : float
        Convergence when ``max|eta| <= tol`` [m].
    max_iter : int
        Iteration cap; exceeding it raises :class:`~srspm_ctrl.errors.KinematicsError`.
    singularity_measure : {"rcond", "det", "none"}
        Conditioning measure of ``J_d`` checked at the converged solution.
    singularity_threshold : float
        A measure below this raises :class:`~srspm_ctrl.errors.SingularityError`.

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
        self, reduced, tol=NEWTON.tol, max_iter=NEWTON.max_iter, singularity_measure="none", singularity_threshold=0.0
    ):
        self._step = buffered(reduced.newton_step, f"newton_step_{reduced.label}")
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
            res, jac, d_next = self._step(s, d)
            res = float(res[0])
            if not np.isfinite(res):
                raise KinematicsError(
                    "Newton-Raphson FK produced a non-finite residual", time=time, pose=s, residual=res
                )
            if res <= self.tol:
                self.iterations, self.residual = iteration, res
                self.total_iterations += iteration
                self.measure = check_conditioning(jac.reshape(d.size, d.size, order="F"), self.singularity_measure,
                                                  self.singularity_threshold, time=time, pose=s, residual=res)
                return d
            if iteration == self.max_iter:
                break
            if not np.all(np.isfinite(d_next)):
                raise SingularityError(
                    "Newton-Raphson FK met a singular constraint Jacobian J_d",
                    time=time, pose=s, residual=res,
                )
            d = d_next.copy()
        raise KinematicsError(
            f"Newton-Raphson FK did not converge to {self.tol:.1e} in {self.max_iter} iterations",
            time=time, pose=s, residual=res,
        )


class PoseNewton:
    """Forward kinematics by Newton-Raphson on the closed-form IK (the classical Stewart FK).

    Solves ``theta_IK(x) = theta`` for the pose: ``x <- x - (d theta/dx)^-1 (theta_IK(x) - theta)``.
    Every other coordinate then follows from the IK, so the loops close exactly and the
    branch is the model's IK branch. Six unknowns instead of the extended tracker's
    ``n - 6``: the step costs a fraction of :class:`NewtonTracker`'s (operation counts in
    ``srspm-ctrl info``), which is why the controller uses it.

    Parameters
    ----------
    model : Model
    tol : float
        Convergence when ``max|theta_IK(x) - theta| <= tol`` [m or rad].
    max_iter : int

    Attributes
    ----------
    iterations : int
        Newton iterations of the last :meth:`solve`.
    """

    def __init__(self, model, tol=NEWTON.tol, max_iter=NEWTON.max_iter):
        self.model = model
        self.tol = float(tol)
        self.max_iter = int(max_iter)
        self._residual = model.task_functions["fk_residual"]
        self._step = model.task_functions["fk_step"]
        self.iterations = 0

    def unrolled(self, theta, x, steps):
        """MX iteration for compiled loops (see :func:`unrolled_newton`)."""
        return unrolled_newton(self._residual, self._step, self.tol, theta, x, steps)

    def solve(self, theta, x_guess, time=None):
        """The pose ``x`` (6,) with ``theta_IK(x) = theta`` near ``x_guess``.

        Raises
        ------
        KinematicsError
            No convergence within ``max_iter`` or a non-finite iterate.
        """
        theta = np.asarray(theta, dtype=float)
        x = np.array(x_guess, dtype=float)
        for iteration in range(self.max_iter + 1):
            res = float(self._residual(theta, x))
            if not np.isfinite(res):
                raise KinematicsError("Newton-Raphson FK left the workspace (non-finite residual)",
                                      time=time, pose=theta, residual=res)
            if res <= self.tol:
                self.iterations = iteration
                return x
            if iteration == self.max_iter:
                break
            x = np.asarray(self._step(theta, x)).ravel()
        raise KinematicsError(
            f"Newton-Raphson FK did not converge to {self.tol:.1e} in {self.max_iter} iterations",
            time=time, pose=theta, residual=res,
        )
