"""Every assembly mode of actuator values: all real forward-kinematics solutions, for any mechanism.

The method: Newton-Raphson on the closed-form inverse kinematics (``theta_IK(x) = theta``, six
unknowns) from a fixed covering set of starting poses -- positions over a box twice the size of
the workspace box and through the base plane (where the mirror modes lie), orientations spread
over rotations of up to 150 degrees -- all in one compiled, mapped call of the public forward
kinematics (:mod:`~srspm_ctrl.dynamics.frontend`), then the converged, valid poses told apart to
``1e-7``. It needs nothing of a mechanism but its IK, so a plug-in mechanism has it too. It finds
the modes its starts reach: the tests hold it against poses built from known modes (each pose
and its mirror through the base plane) and against the count staying the same as the starts
grow; orientations of 180 degrees (which a Gibbs vector cannot describe) are out of its reach.

:class:`AssemblyModes` is part of :class:`~srspm_ctrl.dynamics.model.Model`.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..core.inputs import as_points
from ..errors import InputError
from .kinematics import NEWTON

__all__ = ["AssemblyMode", "AssemblyModes", "DEFAULT_STARTS"]

DEFAULT_STARTS = 1000  # covering starts (measured: the same modes as with 8 times more on every test pose, 6-8 ms)
_DISTINCT = 1e-7  # two converged poses closer than this (max-norm, m and Gibbs) are one mode
_MAX_ANGLE = np.radians(150.0)


@dataclass(frozen=True)
class AssemblyMode:
    """One real solution of the forward kinematics.

    Attributes
    ----------
    x : (n_task,) ndarray
        The task pose [m, Gibbs].
    q_e : (n_q,) ndarray
        Its extended coordinates (closed-form IK).
    residual : float
        ``max |theta_IK(x) - theta|`` [m or rad].
    """

    x: np.ndarray
    q_e: np.ndarray
    residual: float


class AssemblyModes:
    """The forward kinematics' every branch (:meth:`forward_kinematics_all`)."""

    def covering_starts(self, count=DEFAULT_STARTS, seed=0):
        """The fixed set of starting poses (count, n_task) the branch search begins from (deterministic)."""
        rng = np.random.default_rng(seed)
        centre, half = self.mechanism.workspace
        n = self.n_task
        starts = np.tile(centre, (count, 1)).astype(float)
        reach = np.maximum(np.abs(half[:3]), 0.25 * max(abs(centre[2]), 1.0))
        starts[:, :3] = centre[:3] + rng.uniform(-2.0, 2.0, (count, 3)) * reach
        height = abs(centre[2]) + 2.0 * abs(half[2])
        starts[:, 2] = rng.uniform(-1.0, 1.0, count) * height  # above and below the base plane
        if n >= 6:
            axis = rng.normal(size=(count, 3))
            axis /= np.linalg.norm(axis, axis=1)[:, None]
            angle = np.arccos(1.0 - rng.uniform(0.0, 1.0, count) * (1.0 - np.cos(_MAX_ANGLE)))
            starts[:, 3:6] = axis * np.tan(angle / 2)[:, None]
        return starts

    @cached_property
    def actuator_limits(self):
        """``(actuator, lower, upper, name)`` of the limits that bound an actuator coordinate itself."""
        values = self.task_functions["limits"]
        coordinates = self.task_functions["actuator_coordinates"]
        poses = [self.mechanism.home, self.mechanism.home + 0.05 * self.mechanism.workspace[1]]
        found = []
        limits = [np.asarray(values(x), float).ravel() for x in poses]
        thetas = [np.asarray(coordinates(x), float).ravel() for x in poses]
        for k, (name, lower, upper, _) in enumerate(self.limit_table):
            for i in range(self.n_actuators):
                if all(abs(lim[k] - th[i]) <= 1e-12 * max(1.0, abs(th[i])) for lim, th in zip(limits, thetas)):
                    found.append((i, lower, upper, name))
                    break
        return tuple(found)

    def forward_kinematics_all(self, theta, starts=DEFAULT_STARTS, tol=NEWTON.tol):
        """Every real assembly mode (task pose) of the actuator values ``theta``, within the model's reach and limits.

        Parameters
        ----------
        theta : (n_actuators,) array
            Actuator coordinates [m or rad].
        starts : int
            How many covering starts the search takes (see the module docstring).
        tol : float
            Newton convergence on the actuator coordinates [m or rad]; each mode's residual is at most this.

        Returns
        -------
        list of AssemblyMode
            Distinct modes, highest platform first; empty when no pose has these actuator values (the
            legs cannot meet), never an error.

        Raises
        ------
        InputError
            ``theta`` of the wrong shape, not finite, or outside an actuator's stroke (naming the leg).
        """
        theta = as_points(theta, self.n_actuators, "theta", batch=False)[0][0]
        if not np.all(np.isfinite(theta)):
            raise InputError("expected finite actuator values", argument="theta")
        for i, lower, upper, name in self.actuator_limits:
            if (lower is not None and theta[i] < lower) or (upper is not None and theta[i] > upper):
                raise InputError(f"{name} {theta[i]:.6g} is outside its stroke [{lower}, {upper}]",
                                 argument="theta")
        count = int(starts)
        if count < 1:
            raise InputError(f"expected at least one start, got {starts}", argument="starts")
        x0 = self.covering_starts(count)
        call = self._calls["forward_kinematics"]
        rows = np.ascontiguousarray(np.broadcast_to(theta, (count, self.n_actuators)))
        x, residual, _, ok = call.batch(rows, x0, np.full((count, 1), float(tol)),
                                        np.full((count, 1), float(NEWTON.cold_steps)))
        converged = x[(ok == 1) & (residual[:, 0] <= tol)]
        modes = []
        for pose in converged[np.argsort(-converged[:, 2], kind="stable")]:
            if not any(np.max(np.abs(pose - m)) < _DISTINCT for m in modes):
                modes.append(pose)
        coordinates = self.task_functions["inverse_kinematics"]
        act = self.mechanism.actuators
        out = []
        for pose in modes:
            q_e = np.asarray(coordinates(pose), float).ravel()
            out.append(AssemblyMode(x=pose.copy(), q_e=q_e, residual=float(np.max(np.abs(q_e[act] - theta)))))
        return out
