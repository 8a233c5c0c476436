"""Every assembly mode of actuator values: all real forward-kinematics solutions, for any mechanism.

The method, which needs nothing of a mechanism but its closed-form inverse kinematics (so a plug-in
has it too):

1. **Starts over all of SO(3).** Each start is a rotation drawn uniformly over every orientation
   (a normalised Gaussian quaternion, so half turns are as likely as small ones) and a position
   in a box about the home pose, mirrored through the base plane for half of them.
2. **Newton in a moving chart.** The unknowns are the platform position ``p`` and its rotation
   matrix ``R``; each step solves ``theta_IK(p + dp, R R(dc)) = theta`` linearised at ``dp = dc = 0``
   (``R(dc)`` the Gibbs map, so the chart is centred on the current rotation and never meets its
   singularity: a mode turning 180 degrees is as reachable as a level one). A start first fits its
   position to the actuator values with its rotation held (Gauss-Newton on ``p``), then takes
   damped steps (each at most half the home pose's distance from the origin and half a radian).
3. **Batches until nothing new.** Starts come in batches; the search stops when the modes found
   reach the family's bound on the number of solutions (``Mechanism.assembly_bound``, 40 for a
   6-UPS: the count is then certain), or when a run of starts as long as three times the starts it
   took to find the last new mode (at least :data:`PATIENCE`) finds none (the count is then
   ``complete`` by that rule, not certain), or at ``max_starts`` (``complete`` False).

A lower-mobility model (a task of fewer than six pose coordinates) is searched in its task coordinates
themselves: positions in the same box, each Gibbs component ``tan(phi / 2)`` of an angle ``phi`` uniform over
a whole turn, and damped Newton steps on the task (``theta_IK(x + dx) = theta``, the position part at most
the position trust, the Gibbs part at most half a radian's worth).

Converged poses inside the model's reach and limits are told apart to ``1e-7`` (max-norm of the
position and the rotation matrix). Within ``1e-3`` rad of a half turn the pose's Gibbs vector, which
the inverse kinematics takes, is longer than 2,000 and loses digits: there a mode may solve the
actuator values only to ``sqrt(tol)``; it is reported so, with ``half_turn`` True, its rotation matrix,
its true residual and its Gibbs vector (``inf`` at an exact half turn, where no limit is checked).

:class:`AssemblyModes` is part of :class:`~srspm_ctrl.dynamics.model.Model`.
"""

import os
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions
from ..core.casadi_tools import ChunkedFunction, named_function
from ..core.geometry import rodrigues_matrix, rotation_to_gibbs
from ..core.inputs import as_points
from ..errors import InputError
from .kinematics import NEWTON, unrolled_newton

__all__ = ["AssemblyMode", "AssemblyModeList", "AssemblyModes", "BATCH", "PATIENCE", "MAX_STARTS"]

BATCH = 128
"""Starts per batch of the search (one compiled, mapped call)."""
PATIENCE = 512
"""The fewest starts after the last new mode before the search calls its modes complete."""
MAX_STARTS = 32768
"""The default start budget: the search stops here even when new modes still turn up (``complete`` False)."""
POSITION_STEPS = 8  # Gauss-Newton steps on the position alone, rotation held
POSE_STEPS = 25  # damped Newton steps on the pose (measured: 40 find no mode 25 do not on Dietmaier's platform)
ROTATION_TRUST = 0.5  # largest rotation of one step [rad]
POSITION_TRUST = 0.5  # largest translation of one step, in units of the home pose's distance from the origin
_DISTINCT = 1e-7  # two converged poses closer than this (max-norm of p [m] and R) are one mode
_HALF_TURN = 1e-3  # [rad] from a half turn: a Gibbs vector longer than 2,000, the inverse kinematics loses digits
_DISTINCT_HALF_TURN = 1e-4  # the same, near a half turn
_CANDIDATES = 8  # candidate starts drawn per start: the reachable ones are taken first


@dataclass(frozen=True)
class AssemblyMode:
    """One real solution of the forward kinematics.

    Attributes
    ----------
    x : (n_task,) ndarray
        The task pose [m, Gibbs] (the Gibbs vector ``inf`` at an exact half turn, see ``half_turn``).
    q_e : (n_q,) ndarray
        Its extended coordinates (closed-form IK; NaN at an exact half turn).
    residual : float
        ``max |theta_IK - theta|`` [m or rad] at the pose (at ``x``; the search's, of the rotation matrix,
        at an exact half turn).
    rotation : (3, 3) ndarray
        The platform's rotation matrix.
    angle : float
        Its rotation angle [rad], in ``[0, pi]``.
    half_turn : bool
        Within ``1e-3`` rad of a half turn, where the Gibbs vector is longer than 2,000 and the residual may
        be as large as ``sqrt(tol)``.
    height : float, optional
        The platform's ``z`` [m] (the modes are listed highest first; a lower-mobility task may not hold ``z``).
    """

    x: np.ndarray
    q_e: np.ndarray
    residual: float
    rotation: np.ndarray = None
    angle: float = 0.0
    half_turn: bool = False
    height: float = None


class AssemblyModeList(list):
    """The modes :meth:`AssemblyModes.forward_kinematics_all` found (a list of :class:`AssemblyMode`), and how.

    Attributes
    ----------
    complete : bool
        The search stopped because it was done: the count reached ``bound`` (then it is certain), or a
        long run of starts found nothing new (see the module docstring); False when it stopped at its
        start budget.
    certain : bool
        The count equals the family's bound: no other solution exists, real or complex.
    bound : int or None
        The family's bound on the number of forward-kinematics solutions (None: none known).
    starts_used : int
        Starts the search took.
    """

    def __init__(self, modes=(), complete=False, certain=False, bound=None, starts_used=0):
        super().__init__(modes)
        self.complete, self.certain, self.bound, self.starts_used = complete, certain, bound, starts_used


def _key(mode):
    """``[p, vec R]`` (12,) of a mode, as the search's iterates hold it."""
    return np.concatenate([mode.x[0:3], mode.rotation.T.ravel()])


def rotation_angle(rot):
    """Rotation angle [rad] in ``[0, pi]`` of rotation matrices (..., 3, 3), accurate near 0 and pi."""
    rot = np.asarray(rot, float)
    sine = 0.5 * np.linalg.norm(np.stack([rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
                                          rot[..., 1, 0] - rot[..., 0, 1]], -1), axis=-1)
    cosine = 0.5 * (np.trace(rot, axis1=-2, axis2=-1) - 1)
    return np.arctan2(sine, cosine)


def uniform_rotations(count, rng):
    """``count`` rotation matrices (count, 3, 3) uniform over SO(3) (normalised Gaussian quaternions)."""
    q = rng.normal(size=(count, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


class AssemblyModes:
    """The forward kinematics' every branch (:meth:`forward_kinematics_all`)."""

    @cached_property
    def _home_pose(self):
        """The whole six-coordinate pose (6,) at home [m, Gibbs] (a lower-mobility model's through its closures)."""
        return self.task_poses(self.mechanism.home)[0]

    @cached_property
    def _length_scale(self):
        """[m]: the home pose's distance from the origin (at least 1 mm): the size of the start box and the steps.

        A lower-mobility model's is at least the farthest leg's base from the home position (a planar linkage
        sits at the origin).
        """
        scale = float(np.linalg.norm(self._home_pose[:3]))
        if not self.full_pose:
            x, q_of_x = self.task_symbols
            bases = ca.Function("bases", [x], [ca.horzcat(*[line[0] for line in self.mechanism.leg_lines(q_of_x)])])
            at_home = np.asarray(bases(self.mechanism.home), dtype=float).T
            scale = max(scale, float(np.max(np.linalg.norm(at_home - self._home_pose[:3], axis=1))))
        return max(scale, 1e-3)

    def _task_starts(self, count, seed=0):
        """A lower-mobility model's starts (count, n_task) of one batch: positions as :meth:`covering_starts`
        draws them (about home, every other one mirrored through the base plane), each Gibbs component of an
        angle uniform over a whole turn; reachable candidates first."""
        rng = np.random.default_rng(seed)
        n = _CANDIDATES * count
        rows = self.mechanism.pose_indices
        home = self._home_pose
        starts = np.empty((n, len(rows)))
        for k, row in enumerate(rows):
            if row < 3:
                starts[:, k] = home[row] + rng.uniform(-1.0, 1.0, n) * self._length_scale
                if row == 2:
                    starts[1::2, k] *= -1.0
            else:
                starts[:, k] = np.tan(rng.uniform(-0.5, 0.5, n) * np.pi)
        (reach,) = self._search_batches[1](starts)
        order = np.argsort(~(reach[:, 0] > 0), kind="stable")[:count]
        return starts[order]

    def covering_starts(self, count, seed=0):
        """Starting positions (count, 3) [m] and rotations (count, 3, 3) of one batch of the search (deterministic).

        Candidates: rotations uniform over SO(3); positions uniform in a cube about the home position, of
        half-width the home pose's distance from the origin, every other one mirrored through the base
        plane. Eight are drawn per start and those inside the inverse kinematics' domain (every reach
        margin positive) taken first: a 6-RSS's or a 6-PUS's legs reach a thin set of poses only.
        """
        rng = np.random.default_rng(seed)
        n = _CANDIDATES * count
        rotations = uniform_rotations(n, rng)
        scale = self._length_scale
        positions = self.mechanism.home[:3] + rng.uniform(-1.0, 1.0, (n, 3)) * scale
        positions[1::2, 2] *= -1.0
        trace = np.trace(rotations, axis1=1, axis2=2)  # rotation_to_gibbs, for a stack at once
        gibbs = np.stack([rotations[:, 2, 1] - rotations[:, 1, 2], rotations[:, 0, 2] - rotations[:, 2, 0],
                          rotations[:, 1, 0] - rotations[:, 0, 1]], 1) / np.maximum(1 + trace, 1e-12)[:, None]
        (reach,) = self._search_batches[1](np.hstack([positions, gibbs]))
        order = np.argsort(~(reach[:, 0] > 0), kind="stable")[:count]  # reachable candidates first, in draw order
        return positions[order], rotations[order]

    def _chart_functions(self):
        """``residual(theta, w)``, ``position_step(theta, w)``, ``pose_step(theta, w)`` with ``w = [p (3), vec R (9)]``."""
        x, q_of_x = self.task_symbols
        act = self.mechanism.actuators.tolist()
        theta = ca.SX.sym("theta", len(act))
        w = ca.SX.sym("w", 12)
        p, rot = w[0:3], ca.reshape(w[3:12], 3, 3)
        d = ca.SX.sym("d", 6)
        moved = rot @ rodrigues_matrix(d[3:6])
        gap = ca.substitute(q_of_x[act], x, ca.vertcat(p + d[0:3], rotation_to_gibbs(moved))) - theta
        jac = ca.jacobian(gap, d)
        zero = ca.DM.zeros(6)
        gap, jac = ca.substitute([gap, jac], [d], [zero])
        residual = ca.mmax(ca.fabs(gap))
        trust = POSITION_TRUST * self._length_scale
        # position alone (rotation held): least squares, the step at most `trust` long
        jp = jac[:, 0:3]
        dp = -ca.solve(jp.T @ jp + 1e-12 * ca.DM.eye(3), jp.T @ gap)
        dp = dp * ca.fmin(1, trust / ca.fmax(ca.norm_2(dp), 1e-300))
        # the pose: Newton, each part of the step at most its trust radius
        step = -ca.solve(jac, gap)
        scale = ca.fmin(1, ca.fmin(trust / ca.fmax(ca.norm_2(step[0:3]), 1e-300),
                                   ROTATION_TRUST / ca.fmax(ca.norm_2(step[3:6]), 1e-300)))
        step = step * scale

        residual_at = ca.Function("residual_at", [theta, w], [residual])

        def moved_to(dp, dc):
            """The step, halved once or twice where the full one leaves the inverse kinematics' domain
            (a non-finite residual), or no step."""
            candidates = [ca.vertcat(p + k * dp, ca.vec(rot @ rodrigues_matrix(k * dc))) for k in (1.0, 0.5, 0.25)]
            out = w
            for candidate in reversed(candidates):
                out = ca.if_else(ca.fabs(residual_at(theta, candidate)) < np.inf, candidate, out)
            return out

        names = ["theta", "w"]
        return {
            "residual": named_function("assembly_residual", [theta, w], names, [residual], ["residual"]),
            "position_step": named_function("assembly_position_step", [theta, w], names,
                                            [moved_to(dp, ca.DM.zeros(3))], ["w_next"]),
            "pose_step": named_function("assembly_pose_step", [theta, w], names,
                                        [moved_to(step[0:3], step[3:6])], ["w_next"]),
        }

    def _task_chart_functions(self):
        """A lower-mobility task's ``residual(theta, w)`` and ``pose_step(theta, w)``, ``w`` the task pose itself."""
        x, q_of_x = self.task_symbols
        theta = ca.SX.sym("theta", self.n_actuators)
        gap = q_of_x[self.mechanism.actuators.tolist()] - theta
        jac = ca.jacobian(gap, x)
        residual = ca.mmax(ca.fabs(gap))
        # Newton, or Gauss-Newton for more actuators than task coordinates
        step = -ca.solve(jac, gap) if self.n_actuators == self.n_task else -ca.solve(jac.T @ jac, jac.T @ gap)
        rows = self.mechanism.pose_indices
        positions, angles = [k for k, r in enumerate(rows) if r < 3], [k for k, r in enumerate(rows) if r >= 3]
        scale = 1
        for part, trust in ((positions, POSITION_TRUST * self._length_scale), (angles, np.tan(ROTATION_TRUST / 2))):
            if part:
                scale = ca.fmin(scale, trust / ca.fmax(ca.norm_2(step[part]), 1e-300))
        step = step * scale
        residual_at = ca.Function("residual_at", [theta, x], [residual])
        out = x
        for k in (0.25, 0.5, 1.0):  # the step halved once or twice where the full one leaves the IK's domain
            out = ca.if_else(ca.fabs(residual_at(theta, x + k * step)) < np.inf, x + k * step, out)
        names = ["theta", "w"]
        return {"residual": named_function("assembly_residual", [theta, x], names, [residual], ["residual"]),
                "pose_step": named_function("assembly_pose_step", [theta, x], names, [out], ["w_next"])}

    def _build_search_functions(self):
        theta = ca.MX.sym("theta", self.n_actuators)
        tol = ca.MX.sym("tol")
        x, _ = self.task_symbols
        if self.full_pose:
            parts = self._chart_functions()
            w0 = ca.MX.sym("w0", 12)
            w, _, _ = unrolled_newton(parts["residual"], parts["position_step"], tol, theta, w0, POSITION_STEPS)
        else:
            parts = self._task_chart_functions()
            w0 = w = ca.MX.sym("w0", self.n_task)
        w, residual, _ = unrolled_newton(parts["residual"], parts["pose_step"], tol, theta, w, POSE_STEPS)
        return {
            "search": ca.Function("assembly_search", [theta, w0, tol], [w, residual], ["theta", "w0", "tol"],
                                  ["w", "residual"]),
            "reach": named_function("assembly_reach", [x], ["x"], [ca.mmin(self.mechanism.reach(x))], ["reach"]),
        }

    @cached_property
    def assembly_search_functions(self):
        """The branch search's Functions: ``search(theta, w0, tol) -> (w, residual)``, one start (MX), and
        ``reach(x) -> smallest reach margin`` (SX), which picks starts inside the inverse kinematics' domain.

        ``w = [p (3) [m], vec R (9)]`` (the rotation matrix column by column; a lower-mobility model's task pose
        itself); kept in the model's
        :attr:`~srspm_ctrl.dynamics.model.Model.function_store`.
        """
        return self.function_store.functions(
            "assembly_search", self._build_search_functions,
            parts=[POSITION_STEPS, POSE_STEPS, ROTATION_TRUST, POSITION_TRUST, self._length_scale])

    @cached_property
    def _search_batches(self):
        """``(search, reach)`` compiled and mapped over batches of :data:`BATCH` (and ``8 BATCH`` candidates)."""
        functions = self.assembly_search_functions
        lib = compile_functions([functions["search"], functions["reach"]], f"assembly_{self.spec.name}",
                                self.codegen, spec_digest=self.spec.digest())
        return (ChunkedFunction(lib["assembly_search"], BATCH, os.cpu_count() or 1),
                ChunkedFunction(lib["assembly_reach"], _CANDIDATES * BATCH, 1))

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

    def _checked_theta(self, theta, limits=True):
        theta = as_points(theta, self.n_actuators, "theta", batch=False)[0][0]
        if not np.all(np.isfinite(theta)):
            raise InputError("expected finite actuator values", argument="theta")
        for i, lower, upper, name in self.actuator_limits if limits else ():
            if (lower is not None and theta[i] < lower) or (upper is not None and theta[i] > upper):
                raise InputError(f"{name} {theta[i]:.6g} is outside its stroke [{lower}, {upper}]",
                                 argument="theta")
        return theta

    def forward_kinematics_all(self, theta, max_starts=MAX_STARTS, tol=NEWTON.tol, seed=0, limits=True):
        """Every real assembly mode (task pose) of the actuator values ``theta``, within the model's reach and limits.

        Parameters
        ----------
        theta : (n_actuators,) array
            Actuator coordinates [m or rad].
        max_starts : int
            The start budget (see the module docstring for when the search stops before it).
        tol : float
            Newton convergence on the actuator coordinates [m or rad]; each mode's residual is at most this.
        seed : int
            First batch's seed; batch ``k`` draws from ``seed + k`` (the same call gives the same modes).
        limits : bool
            Keep only the modes within the model's limits, and refuse actuator values outside a stroke
            (default). False: every mode within reach, whatever its limits (a root tracker's, whose run checks
            the limits itself and stops at them).

        Returns
        -------
        AssemblyModeList
            The distinct modes, highest platform first (a list of :class:`AssemblyMode`; empty when no pose
            has these actuator values, never an error), with ``complete``, ``certain``, ``bound`` and
            ``starts_used``.

        Raises
        ------
        InputError
            ``theta`` of the wrong shape, not finite, or outside an actuator's stroke (naming the leg);
            ``max_starts`` below one.
        """
        theta = self._checked_theta(theta, limits)
        within = self._within_limits if limits else self._within_reach
        budget = int(max_starts)
        if budget < 1:
            raise InputError(f"expected at least one start, got {max_starts}", argument="max_starts")
        bound = getattr(self.mechanism, "assembly_bound", None)
        seen, found, used, last_new, batch = [np.zeros((0, 12))], [], 0, 0, 0
        complete = False
        if not self.full_pose:
            seen = [np.zeros((0, self.n_task))]
        while used < budget:
            count = min(BATCH, budget - used)
            if self.full_pose:
                positions, rotations = self.covering_starts(count, seed=seed + batch)
                new = self._add_modes(seen, found, theta, positions, rotations, tol, within)
            else:
                new = self._add_task_modes(seen, found, theta, self._task_starts(count, seed=seed + batch), tol,
                                           within)
            batch += 1
            used += count
            if new:
                last_new = used
            if bound is not None and len(found) >= bound:
                complete = True
                break
            if used - last_new >= max(PATIENCE, 3 * last_new):
                complete = True
                break
        found.sort(key=lambda mode: -(mode.x[2] if self.full_pose else mode.height))
        return AssemblyModeList(found, complete=complete, certain=bound is not None and len(found) == bound,
                                bound=bound, starts_used=used)

    def _add_modes(self, seen, found, theta, positions, rotations, tol, within):
        """Run one batch of starts; append its new valid modes to ``found``; whether any was new.

        ``seen`` (a one-item list holding a (k, 12) array) keeps the keys ``[p, vec R]`` of every distinct pose
        converged to so far, valid or not (a pose outside the limits is checked once); ``within(x)`` says whether
        a pose counts (:meth:`_within_limits` or :meth:`_within_reach`).
        """
        w0 = np.hstack([positions, rotations.transpose(0, 2, 1).reshape(-1, 9)])  # vec R: column by column
        w, residual = self._search_batches[0](theta, w0, np.array([float(tol)]))
        residual = residual[:, 0]
        angles = rotation_angle(w[:, 3:12].reshape(-1, 3, 3))
        turned = np.pi - angles < _HALF_TURN
        accepted = (residual <= tol) | ((residual <= np.sqrt(tol)) & turned)
        keys, residual, turned = w[accepted], residual[accepted], turned[accepted]
        if len(seen[0]) and len(keys):  # drop, at once, every iterate at a pose seen before
            gap = np.min(np.max(np.abs(keys[:, None, :] - seen[0][None, :, :]), axis=2), axis=1)
            fresh = turned | (gap >= _DISTINCT)
            keys, residual, turned = keys[fresh], residual[fresh], turned[fresh]
        new = False
        for key, res, half_turn in zip(keys, residual, turned):
            if half_turn:  # located to about sqrt(tol) only: keep the best of the near ones
                near = [k for k, mode in enumerate(found)
                        if mode.half_turn and np.max(np.abs(_key(mode) - key)) < _DISTINCT_HALF_TURN]
                if near:
                    if res < found[near[0]].residual:
                        better = self._mode(key[0:3], key[3:12].reshape(3, 3).T, theta, res, tol, within)
                        found[near[0]] = better or found[near[0]]
                    continue
            elif len(seen[0]) and np.min(np.max(np.abs(seen[0] - key), axis=1)) < _DISTINCT:
                continue  # the same pose twice in this batch
            seen[0] = np.vstack([seen[0], key])
            mode = self._mode(key[0:3], key[3:12].reshape(3, 3).T, theta, res, tol, within)
            if mode is not None:
                found.append(mode)
                new = True
        return new

    def _within_limits(self, x):
        """The pose ``x`` (n_task,) is within the model's reach and every limit."""
        return self.pose_problems(x[None, :]) is None

    def _within_reach(self, x):
        """The pose ``x`` (n_task,) is within the inverse kinematics' reach (its limits aside)."""
        (reach,) = self._search_batches[1](x[None, :])
        return bool(reach[0, 0] > 0)

    def _add_task_modes(self, seen, found, theta, starts, tol, within):
        """A lower-mobility model's :meth:`_add_modes`: ``seen`` holds task poses (k, n_task)."""
        w, residual = self._search_batches[0](theta, starts, np.array([float(tol)]))
        keys = w[residual[:, 0] <= tol]
        new = False
        for key in keys:
            if len(seen[0]) and np.min(np.max(np.abs(seen[0] - key), axis=1)) < _DISTINCT:
                continue
            seen[0] = np.vstack([seen[0], key])
            if not within(key):
                continue
            q_e = np.asarray(self.task_functions["inverse_kinematics"](key), float).ravel()
            residual = float(np.max(np.abs(q_e[self.mechanism.actuators] - theta)))
            if not residual <= 10 * tol:
                continue
            whole = self.whole_poses(q_e)
            rot = np.asarray(rodrigues_matrix(whole[3:6]), dtype=float)
            found.append(AssemblyMode(x=key.copy(), q_e=q_e, residual=residual, rotation=rot,
                                      angle=float(rotation_angle(rot)), height=float(whole[2])))
            new = True
        return new

    def _mode(self, p, rot, theta, search_residual, tol, within):
        """The :class:`AssemblyMode` at position ``p`` and rotation ``rot``, or None if ``within`` refuses it (or,
        away from a half turn, does not solve ``theta`` to ``tol`` at its Gibbs vector)."""
        angle = float(rotation_angle(rot))
        half_turn = np.pi - angle < _HALF_TURN
        try:
            x = np.concatenate([p, rotation_to_gibbs(rot)])
        except ValueError:  # an exact half turn: no Gibbs vector, no pose to check
            return AssemblyMode(x=np.concatenate([p, np.full(3, np.inf)]), q_e=np.full(self.n_q, np.nan),
                                residual=float(search_residual), rotation=rot.copy(), angle=angle, half_turn=True)
        if not within(x):
            return None
        q_e = np.asarray(self.task_functions["inverse_kinematics"](x), float).ravel()
        residual = float(np.max(np.abs(q_e[self.mechanism.actuators] - theta)))
        if not residual <= (np.sqrt(tol) if half_turn else 10 * tol):
            return None
        return AssemblyMode(x=x, q_e=q_e, residual=residual, rotation=rot.copy(), angle=angle, half_turn=half_turn)
