"""How a redundantly actuated model shares the efforts a motion needs among its actuators.

A model with more actuators ``m`` than freedoms ``n`` (the eight-legged ``ups8``) has a tall actuator
Jacobian ``J = d theta / dx`` (m, n): the task-space effort ``f`` (n,) a motion needs is produced by every
``tau`` with ``J' tau = f``, an (m - n)-dimensional family. The model file's ``distribution`` section picks
one, the same for the inverse dynamics, the controllers and the generated code:

- ``minimum_norm`` (default): the least ``sum tau_i^2``, ``tau = J (J' J)^-1 f`` (the pseudo-inverse
  solution);
- ``weighted_norm``: the least ``sum w_i tau_i^2``, ``tau = W^-1 J (J' W^-1 J)^-1 f``: a larger weight gives
  that actuator less;
- ``preload``: the nearest to requested efforts ``p`` in that norm, ``tau = p + W^-1 J (J' W^-1 J)^-1
  (f - J' p)``. The part of ``p`` the platform cannot feel (its projection on the null space of ``J'``) is
  the internal preload the actuators hold against each other, whatever the motion.

- ``minimum_peak``: the least largest effort, ``max_i w_i |tau_i|`` (weights optional, default 1): a
  linear program. Its solution saturates ``m - n + 1`` efforts at the peak (a vertex of the program), so it
  is found exactly by trying every such set of actuators and signs: for a set ``S`` with signs ``s``, the
  efforts ``tau_S = s t / w_S`` and the others ``tau_R`` solve ``J_R' tau_R + g t = f`` (``g = J_S' (s / w_S)``),
  ``n`` equations in ``n`` unknowns, and the candidate counts where no other effort exceeds the peak; the
  least peak among the candidates is the answer (the first in a fixed order among equal ones). Every
  candidate is a few small solves, so the rule compiles like the others: ``C(m, m - n + 1) 2^(m - n)``
  candidates (224 for eight actuators and six freedoms); a model with more than
  :data:`MAX_PEAK_CANDIDATES` is refused.

Each of the first three is the unique minimiser of a strictly convex quadratic on an affine set, so each is a
linear (or affine) function of ``f``: exact, compiled like the rest, no iteration; the minimum peak is piecewise
linear in ``f``. A model with as many actuators as freedoms has one ``tau`` for each ``f`` and refuses a
``distribution`` section that asks for a choice.
"""

import itertools
import math
from dataclasses import dataclass
from typing import Optional

import casadi as ca
import numpy as np

from ..core.casadi_tools import normal_solve
from ..errors import SpecError

__all__ = ["EffortDistribution", "distribution_of", "minimum_peak_efforts", "MAX_PEAK_CANDIDATES"]

MAX_PEAK_CANDIDATES = 4096
"""The most vertex candidates the ``minimum_peak`` rule tries (sets of saturated actuators times their signs)."""


def peak_candidates(m, n):
    """How many vertex candidates ``minimum_peak`` tries for ``m`` actuators and ``n`` freedoms."""
    return math.comb(m, m - n + 1) * 2 ** (m - n)


def minimum_peak_efforts(jacobian, force, weights=None):
    """The efforts (m,) SX of least ``max_i w_i |tau_i|`` with ``J' tau = force`` (the module docstring's method).

    Parameters
    ----------
    jacobian : (m, n) SX
        ``d theta / dx``, m > n, every n - 1 of its rows independent where it is used.
    force : (n,) SX
    weights : (m,) array, optional
        Positive; default all 1.
    """
    m, n = jacobian.shape
    w = np.ones(m) if weights is None else np.asarray(weights, dtype=float)
    gram, jf = jacobian @ jacobian.T, jacobian @ force  # every set's small systems are blocks of these
    best_peak, best = ca.SX(np.inf), ca.SX.zeros(m)
    for saturated in itertools.combinations(range(m), m - n + 1):
        sat, rest = list(saturated), [i for i in range(m) if i not in saturated]
        # tau_R = (J_R J_R')^-1 J_R (f - g t) once f - g t lies in the range of J_R' (n - 1 columns): t makes it
        # so, by the projection P = I - J_R' (J_R J_R')^-1 J_R on the one direction J_R' leaves
        z = normal_solve(gram[rest, rest], ca.horzcat(gram[rest, sat], jf[rest]))
        kc, kf = z[:, :-1], z[:, -1]
        pc = gram[sat, sat] - gram[rest, sat].T @ kc  # J_S P J_S'
        pf = jf[sat] - gram[rest, sat].T @ kf  # J_S P f
        for tail in itertools.product((1.0, -1.0), repeat=m - n):
            signs = ca.DM(np.array((1.0,) + tail) / w[sat])
            t = ca.dot(signs, pf) / ca.dot(signs, pc @ signs)
            tau_rest = kf - (kc @ signs) * t
            tau = ca.SX.zeros(m)
            tau[sat] = signs * t
            tau[rest] = tau_rest
            peak = ca.fabs(t)
            feasible = ca.mmax(ca.fabs(tau_rest) * ca.DM(w[rest])) <= peak * (1 + 1e-9) + 1e-300
            better = ca.logic_and(feasible, peak < best_peak)
            best_peak, best = ca.if_else(better, peak, best_peak), ca.if_else(better, tau, best)
    return best


@dataclass(frozen=True)
class EffortDistribution:
    """The distribution rule of a model.

    Attributes
    ----------
    rule : str
        ``minimum_norm``, ``weighted_norm``, ``preload`` or ``minimum_peak``.
    weights : (m,) ndarray or None
        The norm's weights (None: all 1).
    preload : (m,) ndarray or None
        The requested efforts of rule ``preload`` [N or N m] (None for the other rules).
    redundancy : int
        Actuators beyond the freedoms, ``m - n`` (0: the efforts are unique and nothing is chosen).
    """

    rule: str = "minimum_norm"
    weights: Optional[np.ndarray] = None
    preload: Optional[np.ndarray] = None
    redundancy: int = 0

    def efforts(self, solver, jacobian, force):
        """The actuator efforts ``tau`` (m,) SX with ``J' tau = force`` that this rule picks.

        Parameters
        ----------
        solver : StaticLU, PivotingSolve or LeastSquaresSolve
            The model's solver of ``jacobian`` (:meth:`~srspm_ctrl.dynamics.model.Model.actuator_solver`),
            whose ``solve_transposed`` is this rule's weighted minimum-norm solution.
        jacobian : (m, n) SX
            ``d theta / dx``.
        force : (n,) SX
            The task-space effort.
        """
        if self.rule == "minimum_peak":
            return minimum_peak_efforts(jacobian, force, self.weights)
        if self.preload is None:
            return solver.solve_transposed(force)
        preload = ca.DM(self.preload)
        return preload + solver.solve_transposed(force - jacobian.T @ preload)

    def describe(self):
        """A JSON-ready summary: ``rule``, ``redundancy`` and, when set, ``weights`` and ``preload``."""
        out = {"rule": self.rule, "redundancy": self.redundancy}
        for key in ("weights", "preload"):
            value = getattr(self, key)
            if value is not None:
                out[key] = value.tolist()
        return out


def _per_actuator(section, key, count, file):
    value = section.get(key)
    if value is None:
        return None
    values = np.atleast_1d(np.asarray(value, dtype=float))
    if values.size == 1:
        return np.full(count, float(values[0]))
    if values.size != count:
        raise SpecError(f"expected one value per actuator ({count}), got {values.size}", file=file,
                        key=f"distribution.{key}")
    return values


def distribution_of(spec, n_actuators, n_task):
    """The :class:`EffortDistribution` of a model file's ``distribution`` section.

    Parameters
    ----------
    spec : ModelSpec
    n_actuators, n_task : int
        The mechanism's actuators ``m`` and freedoms ``n``.

    Raises
    ------
    SpecError
        Naming the key: a choice asked of a model whose efforts are unique, weights that are not positive,
        a list of another length than the actuators, a preload without rule ``preload`` or that rule without it.
    """
    section = dict(spec.params.get("distribution") or {})
    file = spec.file
    rule = section.get("rule") or "minimum_norm"
    redundancy = n_actuators - n_task
    given = [k for k in ("weights", "preload") if section.get(k) is not None]
    if redundancy <= 0 and (rule != "minimum_norm" or given):
        raise SpecError(f"this model has {n_actuators} actuators for {n_task} freedoms: each motion has one set of "
                        "efforts, there is nothing to distribute (remove the distribution section)", file=file,
                        key="distribution.rule" if rule != "minimum_norm" else f"distribution.{given[0]}")
    weights = _per_actuator(section, "weights", n_actuators, file)
    preload = _per_actuator(section, "preload", n_actuators, file)
    if weights is not None and not np.all(weights > 0):
        raise SpecError(f"weights must be > 0, got {weights.tolist()}", file=file, key="distribution.weights")
    if rule == "minimum_norm" and weights is not None:
        raise SpecError("minimum_norm weighs every actuator alike: give rule weighted_norm (or preload, or minimum_peak) with weights",
                        file=file, key="distribution.weights")
    if (rule == "preload") != (preload is not None):
        raise SpecError("rule preload needs the requested efforts preload, and preload needs rule preload", file=file,
                        key="distribution.preload" if rule == "preload" else "distribution.rule")
    if rule == "minimum_peak" and peak_candidates(n_actuators, n_task) > MAX_PEAK_CANDIDATES:
        raise SpecError(f"minimum_peak tries every set of {redundancy + 1} saturated actuators and their signs: "
                        f"{peak_candidates(n_actuators, n_task):,} candidates for {n_actuators} actuators and "
                        f"{n_task} freedoms, more than {MAX_PEAK_CANDIDATES:,} (choose weighted_norm)", file=file,
                        key="distribution.rule")
    if rule == "weighted_norm" and weights is None:
        raise SpecError("rule weighted_norm needs its weights (one for all, or one per actuator)", file=file,
                        key="distribution.weights")
    return EffortDistribution(rule=rule, weights=weights, preload=preload, redundancy=max(redundancy, 0))
