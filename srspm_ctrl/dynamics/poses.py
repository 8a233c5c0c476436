"""Reach and joint limits of task poses: margins as SX expressions, and the named errors of invalid poses.

:class:`PoseChecks` is part of :class:`~srspm_ctrl.dynamics.model.Model`: it needs the model's
``mechanism`` and ``task_symbols``.
"""

from functools import cached_property

import casadi as ca
import numpy as np

from ..core.geometry import segment_distance
from ..errors import KinematicsError, LimitError
from ..mechanisms.base import Limit

__all__ = ["PoseChecks", "clearance_limits"]

TOUCHING = 1e-9
"""Segments of two legs closer than this [m] at the home pose share a joint: their distance is no clearance."""


def clearance_limits(mechanism, x, q_of_x):
    """One clearance :class:`~srspm_ctrl.mechanisms.base.Limit` per pair of legs, or none without a leg diameter.

    The value is the closest distance between the two legs' centre lines
    (:meth:`~srspm_ctrl.mechanisms.base.Mechanism.leg_lines`, segment by segment,
    :func:`~srspm_ctrl.core.geometry.segment_distance`), its lower bound the legs' diameter. Segments that
    touch at the home pose (legs sharing a joint) are left out.

    Parameters
    ----------
    mechanism : Mechanism
    x : (n_task,) SX
        Pose symbol.
    q_of_x : (n_q,) SX
        The extended coordinates by the inverse kinematics.

    Returns
    -------
    list of Limit
    """
    if mechanism.leg_diameter is None:
        return []
    lines = mechanism.leg_lines(q_of_x)
    segments = [[(line[k], line[k + 1]) for k in range(len(line) - 1)] for line in lines]
    pairs = [(i, j, [segment_distance(a0, a1, b0, b1) for a0, a1 in segments[i] for b0, b1 in segments[j]])
             for i in range(len(segments)) for j in range(i + 1, len(segments))]
    # every segment pair's distance at home in one evaluation: the ones that touch there share a joint
    at_home = ca.Function("clearance_at_home", [x], [ca.vertcat(*[d for _, _, ds in pairs for d in ds])])
    home = iter(np.asarray(at_home(mechanism.home), dtype=float).ravel())
    out = []
    for i, j, distances in pairs:
        kept = [d for d in distances if next(home) > TOUCHING]
        if kept:
            value = kept[0]
            for d in kept[1:]:
                value = ca.fmin(value, d)
            out.append(Limit(f"legs {i + 1} and {j + 1} clearance", value, float(mechanism.leg_diameter), None,
                             "m", kind="clearance"))
    return out


class PoseChecks:
    """Pose validity of a model: reach margins, joint limits, and which one a pose breaks."""

    @cached_property
    def _limits(self):
        x, q_of_x = self.task_symbols
        return list(self.mechanism.limits(x)) + clearance_limits(self.mechanism, x, q_of_x)

    @cached_property
    def limit_table(self):
        """The model's joint limits: tuple of ``(name, lower, upper, unit)`` (bounds may be None)."""
        return tuple((lim.name, lim.lower, lim.upper, lim.unit) for lim in self._limits)

    @cached_property
    def limit_kinds(self):
        """What sort each limit of :attr:`limit_table` is: ``"stroke"``, ``"cone"``, ``"clearance"`` or ``"joint"``."""
        return tuple(lim.kind for lim in self._limits)

    @cached_property
    def _limit_values(self):
        return ca.vertcat(*[lim.value for lim in self._limits]) if self._limits else ca.SX(0, 1)

    def pose_margins_expression(self, x):
        """Reach margins, then each limit's distance to its lower and upper bound, (k,) SX of ``x``.

        All entries are > 0 (reach) and >= 0 (limits) exactly on a valid pose. Which entry is
        which is :attr:`margin_names`.
        """
        x_sym, _ = self.task_symbols
        parts = [self.mechanism.reach(x_sym)]
        for lim in self._limits:
            if lim.lower is not None:
                parts.append(lim.value - lim.lower)
            if lim.upper is not None:
                parts.append(lim.upper - lim.value)
        margins = ca.vertcat(*parts)
        return ca.substitute(margins, x_sym, x) if x is not x_sym else margins

    def pose_ok_expression(self, x):
        """SX scalar, 1 exactly on a valid pose ``x``: every reach margin > 0 and every limit margin >= 0."""
        margins = self.pose_margins_expression(x)
        legs = self._n_reach
        ok = ca.mmin(margins[:legs]) > 0
        return ca.logic_and(ok, ca.mmin(margins[legs:]) >= 0) if margins.numel() > legs else ok

    @cached_property
    def margin_names(self):
        """What each entry of ``pose_margins`` measures: ``("reach", leg)`` or ``(limit index, "lower" | "upper")``."""
        legs = self._n_reach
        names = [("reach", i) for i in range(legs)]
        for k, lim in enumerate(self._limits):
            if lim.lower is not None:
                names.append((k, "lower"))
            if lim.upper is not None:
                names.append((k, "upper"))
        return tuple(names)

    @cached_property
    def _margin_probe(self):
        """``x -> (pose margins, limit values)`` on the virtual machine (build-time checks)."""
        x, _ = self.task_symbols
        return ca.Function("margin_probe", [x], [self.pose_margins_expression(x), self._limit_values])

    def describe_margin(self, index, pose_values=None):
        """One line saying what the margin ``index`` of ``pose_margins`` means at a pose.

        Parameters
        ----------
        index : int
        pose_values : (n_limits,) array, optional
            ``limits(x)`` at the pose, for the value in the message.
        """
        what, which = self.margin_names[index]
        if what == "reach":
            return f"pose unreachable by leg {which + 1}: {self.mechanism.reach_message or 'out of reach'}"
        name, lower, upper, unit = self.limit_table[what]
        value = "" if pose_values is None else f" {pose_values[what]:.6g} {unit}"
        bound = lower if which == "lower" else upper
        side = "below its lower" if which == "lower" else "above its upper"
        return f"{name}{value} {side} limit {bound:.6g} {unit}"

    @cached_property
    def _n_reach(self):
        """Number of reach margins (the first entries of ``pose_margins``)."""
        return self.mechanism.reach(self.task_symbols[0]).numel()

    def pose_problems(self, poses):
        """The first invalid pose of a stack, or None.

        Parameters
        ----------
        poses : (N, n_task) ndarray

        Returns
        -------
        (row, index, message) or None
            The row, the entry of ``pose_margins`` that fails (:attr:`margin_names`) and a line
            saying what it means.
        """
        poses = np.asarray(poses, dtype=float)
        probe = self._margin_probe if len(poses) == 1 else self._margin_probe.map(len(poses))
        margins, values = probe(poses.T)
        margins, values = np.asarray(margins, dtype=float).T, np.asarray(values, dtype=float).T
        n_reach = self._n_reach
        bad = np.zeros(margins.shape, dtype=bool)
        bad[:, :n_reach] = ~(margins[:, :n_reach] > 0)
        bad[:, n_reach:] = ~(margins[:, n_reach:] >= 0)
        rows = np.flatnonzero(bad.any(axis=1))
        if not rows.size:
            return None
        row = int(rows[0])
        index = int(np.flatnonzero(bad[row])[0])
        return row, index, self.describe_margin(index, values[row] if values.size else None)

    def check_poses(self, x, argument="x", single=True, time=None, row=None):
        """Raise :class:`~srspm_ctrl.errors.KinematicsError` / :class:`~srspm_ctrl.errors.LimitError` naming the first invalid pose of ``x`` (N, n_task).

        The message names the row of ``argument`` when ``single`` is False (``row``: the row that
        ``x``'s first row is, when ``x`` is a slice of a batch).
        """
        problem = self.pose_problems(x)
        if problem is None:
            return
        row_in, index, message = problem
        where = "" if single and row is None else f"{argument} row {row_in + (row or 0)}: "
        row = row_in
        what, _ = self.margin_names[index]
        if what == "reach":
            raise KinematicsError(where + message, pose=x[row], time=time)
        name, lower, upper, _ = self.limit_table[what]
        raise LimitError(where + message, limit=name, bound=lower if self.margin_names[index][1] == "lower" else upper,
                         pose=x[row], time=time)

