"""Every constraint and index of a model at a batch of task poses: compiled Functions, mapped in chunks.

At each pose the atlas Function ``atlas(x, wrench)`` gives

- ``margins``: the model's pose margins (:meth:`~srspm_ctrl.dynamics.poses.PoseChecks.pose_margins_expression`:
  reach, then each joint limit's distance to its bounds: actuator strokes, joint cones, leg clearances);
- ``conditioning``: the gain-type measure, the configuration-space measure and the dexterity
  (:meth:`~srspm_ctrl.dynamics.statics.StaticMaps.conditioning_expressions`, each in ``(0, 1]``);
- ``effort``: the largest actuator effort holding the platform still under the payload ``wrench``
  (:meth:`~srspm_ctrl.dynamics.statics.StaticMaps.holding_effort_expression`) [N or N m];
- ``transmission``: the largest actuator speed per unit platform speed, ``max_i |row i of J_h|`` with
  ``J_h`` the actuator rates per platform twist ``(v, omega L)`` (a rotation at ``omega`` counting as the
  speed ``omega L`` of the characteristic length ``L``) [m/s or rad/s per m/s].

:meth:`Atlas.evaluate` runs it over any number of poses in two passes, the margins and then the rest (each
compiled once per model, cached, chunks on threads; the second pass at every pose, or only where every limit
holds), and :meth:`Atlas.classify` groups the margins into named constraints: each pose's margin to every
constraint in its own unit, feasibility, and the constraint that binds first.
"""

import dataclasses
import os
from functools import cached_property

import casadi as ca
import numpy as np

from ..build.codegen import compile_functions
from ..core.casadi_tools import ChunkedFunction, named_function
from ..dynamics.statics import SINGULARITY_THRESHOLD
from ..errors import InputError

__all__ = ["Atlas", "AtlasSettings", "Classified", "atlas_for", "CONSTRAINT_UNITS", "CHUNK", "MEASURES",
           "SINGULARITY_THRESHOLD"]

# the default threshold of both singularity measures [-] (a pose below it is not feasible) lives with the measures

CHUNK = 2048
"""Poses per call of the mapped Function (one buffer of inputs and outputs)."""

MEASURES = ("everywhere", "within_limits")
"""Where :meth:`Atlas.evaluate` computes the measures (see there)."""

CONSTRAINT_UNITS = {"reach": "m", "stroke": None, "cone": "rad", "clearance": "m", "joint": None,
                    "gain_singularity": "-", "configuration_singularity": "-"}
"""The constraints the atlas groups a model's limits into, and the unit of their margins (None: the actuators')."""


@dataclasses.dataclass(frozen=True)
class AtlasSettings:
    """What the atlas measures against.

    Parameters
    ----------
    gain_threshold : float
        A pose is feasible only while the gain-type measure is at least this [-] (the shipped
        actuator-space free fall stops at a 2-norm ``rcond`` of 1e-3 of the same matrix).
    configuration_threshold : float
        Likewise for the configuration-space measure [-].
    wrench : (6,) sequence
        The payload's wrench on the platform at its centre, world axes: force [N], moment [N m].
    length : float, optional
        Characteristic length of the dexterity [m] (default the model's
        :attr:`~srspm_ctrl.dynamics.statics.StaticMaps.characteristic_length`).
    """

    gain_threshold: float = SINGULARITY_THRESHOLD
    configuration_threshold: float = SINGULARITY_THRESHOLD
    wrench: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    length: float = None

    def __post_init__(self):
        for name in ("gain_threshold", "configuration_threshold"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"a singularity threshold must be positive, got {value!r}", argument=name)
        wrench = np.asarray(self.wrench, dtype=float).ravel()
        if wrench.shape != (6,) or not np.isfinite(wrench).all():
            raise InputError(f"the wrench is six finite numbers (fx fy fz [N], mx my mz [N m]), got {len(wrench)} "
                             f"values" if wrench.shape != (6,) else "the wrench must be finite", argument="wrench")
        object.__setattr__(self, "wrench", tuple(float(w) for w in wrench))
        if self.length is not None and not (np.isfinite(self.length) and self.length > 0):
            raise InputError(f"the characteristic length must be positive, got {self.length!r}", argument="length")


@dataclasses.dataclass
class Classified:
    """The atlas at N poses, by constraint.

    Attributes
    ----------
    margins : dict of str -> (N,) ndarray
        Per constraint (:data:`CONSTRAINT_UNITS`, those the model has): the smallest margin of its
        entries (one unit per constraint), negative where it is violated (NaN where the pose is out of
        reach and the value means nothing). The singularity constraints' margins are the measure minus
        its threshold.
    feasible : (N,) bool
        Every constraint met.
    binding : (N,) int
        Index into ``names`` of the constraint that binds first: out of reach, else the one with the
        smallest margin relative to its scale (the most violated one on an infeasible pose, the
        nearest one on a feasible pose; among the limits alone where the measures were left out,
        ``measures="within_limits"``).
    names : tuple of str
    indices : dict of str -> (N,) ndarray
        ``gain``, ``configuration``, ``dexterity`` [-], ``effort`` [N or N m], ``transmission`` (NaN where
        they were not computed).
    """

    margins: dict
    feasible: np.ndarray
    binding: np.ndarray
    names: tuple
    indices: dict

    def binding_names(self):
        """``binding`` as constraint names, (N,) object array."""
        return np.asarray(self.names, dtype=object)[self.binding]


class Atlas:
    """The compiled atlas of one model under one payload.

    Parameters
    ----------
    model : Model
    settings : AtlasSettings, optional
    threads : int, optional
        Threads each chunk is evaluated on (default one per core; a Dask worker takes one).
    """

    def __init__(self, model, settings=None, threads=None):
        model._numeric_actuation("the workspace atlas")
        self.model = model
        self.settings = settings or AtlasSettings()
        self.threads = int(threads or os.cpu_count() or 1)

    @cached_property
    def function(self):
        """``atlas(x, wrench) -> (margins, conditioning, effort, transmission)`` (SX, one pose).

        Kept in the model's :attr:`~srspm_ctrl.dynamics.model.Model.function_store` (it depends on the model
        and the settings' length scale alone).
        """
        return self.model.function_store.function("atlas", self._build_function, parts=[self.settings.length])

    def _build_function(self):
        model = self.model
        x, _ = model.task_symbols
        wrench = ca.SX.sym("wrench", 6)
        measures = model.conditioning_expressions(self.settings.length)
        conditioning = ca.vertcat(measures["gain"], measures["configuration"], measures["dexterity"])
        effort = ca.mmax(ca.fabs(model.holding_effort_expression(wrench)))
        transmission = ca.sqrt(ca.mmax(ca.sum2(measures["twist_jacobian"] ** 2)))
        return named_function("atlas", [x, wrench], ["x", "wrench"],
                              [model.pose_margins_expression(x), conditioning, effort, transmission],
                              ["margins", "conditioning", "effort", "transmission"])

    @cached_property
    def _library(self):
        """The atlas's two passes (the margins; the rest) compiled together (cached per model; CasADi's virtual
        machine without a compiler)."""
        model = self.model
        full = self.function
        x, wrench = ca.SX.sym("x", full.size1_in(0)), ca.SX.sym("wrench", 6)
        outputs = full(x, wrench)
        margins = named_function("atlas_margins", [x], ["x"], [outputs[0]], ["margins"])
        measures = named_function("atlas_measures", [x, wrench], ["x", "wrench"], list(outputs[1:]),
                                  list(full.name_out()[1:]))
        return compile_functions([margins, measures], "atlas", model.codegen, spec_digest=model.spec.digest())

    @cached_property
    def compiled_margins(self):
        """The pose margins alone, ``atlas_margins(x) -> margins``, compiled: the first pass of :meth:`evaluate`
        (about 5 % of the atlas's operations on the SRSPM)."""
        return self._library["atlas_margins"]

    @cached_property
    def compiled_measures(self):
        """The atlas's other outputs, ``atlas_measures(x, wrench) -> (conditioning, effort, transmission)``,
        compiled: the second pass of :meth:`evaluate`."""
        return self._library["atlas_measures"]

    @cached_property
    def _sizes(self):
        fn = self.function
        return [fn.nnz_out(i) for i in range(fn.n_out())]

    def evaluate(self, poses, progress=None, measures="everywhere"):
        """The atlas outputs at N poses.

        Parameters
        ----------
        poses : (N, n_task) array
            Task poses [m, Gibbs].
        progress : callable, optional
            ``progress(done, total)`` after each chunk.
        measures : {"everywhere", "within_limits"}
            Where the conditioning, effort and transmission are computed: at every pose, or only where the
            pose is within reach and every limit (the margins first, at every pose, then the rest where they
            all hold: what a map needs, since a pose outside a limit is not feasible whatever its measures,
            and far cheaper where most of a box is outside, the measures being about 95 % of the atlas's
            operations). Elsewhere they are NaN.

        Returns
        -------
        dict of str -> ndarray
            ``margins`` (N, k), ``conditioning`` (N, 3), ``effort`` (N,), ``transmission`` (N,) (the 2-D ones
            transposed views of (k, N) arrays) and ``measured`` (N,) bool, where the measures were computed.
        """
        if measures not in MEASURES:
            raise InputError(f"measures is 'everywhere' or 'within_limits', got {measures!r}", argument="measures")
        poses = np.asarray(poses, dtype=float)
        n = len(poses)
        names = self.function.name_out()
        # each output kept one row per entry (k, N): the classification reads whole entries
        outs = [np.full((k, n), np.nan) for k in self._sizes]
        wrench = np.asarray(self.settings.wrench)
        step = CHUNK * 16  # progress every 16 chunks
        measured = np.ones(n, dtype=bool)
        for start in range(0, n, step):
            chunk = poses[start:start + step]
            margins = self._margins_batched(chunk, by_entry=True)[0]
            outs[0][:, start:start + len(chunk)] = margins
            inside = self._within_limits(margins) if measures == "within_limits" else np.ones(len(chunk), bool)
            measured[start:start + len(chunk)] = inside
            if inside.any():
                rows = np.flatnonzero(inside) + start
                for out, values in zip(outs[1:], self._measures_batched(chunk[inside], wrench, by_entry=True)):
                    out[:, rows] = values
            if progress is not None:
                progress(min(start + step, n), n)
        result = {name: (out[0] if size == 1 else out.T) for name, out, size in zip(names, outs, self._sizes)}
        result["measured"] = measured
        return result

    @cached_property
    def _margins_batched(self):
        return ChunkedFunction(self.compiled_margins, CHUNK, self.threads)

    @cached_property
    def _measures_batched(self):
        return ChunkedFunction(self.compiled_measures, CHUNK, self.threads)

    def _within_limits(self, margins):
        """(N,) bool of margins (k, N): within reach (every reach entry positive) and every limit (none negative)."""
        reach = [i for i, _ in self.constraint_groups.get("reach", [])]
        limits = [i for name, entries in self.constraint_groups.items() if name != "reach" for i, _ in entries]
        with np.errstate(invalid="ignore"):
            inside = np.all(margins[reach] > 0, axis=0) if reach else np.ones(margins.shape[1], dtype=bool)
            if limits:
                inside &= np.all(margins[limits] >= 0, axis=0)
        return inside

    @cached_property
    def constraint_groups(self):
        """``{constraint: (entries of margins, scale of each entry)}`` of this model, in report order."""
        model = self.model
        groups = {}
        kinds = model.limit_kinds
        length = model.characteristic_length
        for index, (what, side) in enumerate(model.margin_names):
            if what == "reach":
                groups.setdefault("reach", []).append((index, length))
                continue
            _, lower, upper, _ = model.limit_table[what]
            bound = lower if side == "lower" else upper
            span = (upper - lower) if lower is not None and upper is not None else max(abs(bound), 1e-3)
            groups.setdefault(kinds[what], []).append((index, span))
        order = [name for name in CONSTRAINT_UNITS if name in groups]
        return {name: groups[name] for name in order}

    def classify(self, outputs):
        """Group the outputs of :meth:`evaluate` into constraints (:class:`Classified`)."""
        by_entry = np.ascontiguousarray(outputs["margins"].T)  # one row per margin entry (no copy from evaluate)
        settings = self.settings
        margins, relative = {}, {}
        for name, entries in self.constraint_groups.items():
            # entries of one constraint share a unit: its margin is the smallest; NaN (out of reach) is violated.
            # Column by column: a reduction along rows of a few entries is far slower in numpy.
            smallest = by_entry[entries[0][0]].copy()
            scaled = smallest / entries[0][1]
            for column, scale in entries[1:]:
                np.minimum(smallest, by_entry[column], out=smallest)
                np.minimum(scaled, by_entry[column] / scale, out=scaled)
            margins[name], relative[name] = _nan_as_violated(smallest), _nan_as_violated(scaled)
        cond = np.ascontiguousarray(outputs["conditioning"].T)  # (3, N)
        measured = outputs.get("measured")
        # a measure that is not finite at a pose where it was computed is a singularity (0); where it was left
        # out (outside a limit) it stays NaN: the pose is infeasible anyway and a singularity cannot bind there
        cond = np.where(np.isfinite(cond) | (False if measured is None else ~measured), cond, 0.0)
        for name, column, threshold in (("gain_singularity", 0, settings.gain_threshold),
                                        ("configuration_singularity", 1, settings.configuration_threshold)):
            margins[name] = cond[column] - threshold
            relative[name] = margins[name] / threshold
        names = tuple(margins)
        reach_ok = margins["reach"] > 0
        ok = reach_ok.copy()
        for name in names[1:]:
            ok &= margins[name] >= 0 if name not in ("gain_singularity", "configuration_singularity") \
                else margins[name] > 0
        stacked = np.column_stack([relative[name] for name in names])
        binding = np.argmin(np.where(np.isnan(stacked), np.inf, stacked), axis=1)
        binding[~reach_ok] = 0
        for name in names:
            margins[name] = np.where(reach_ok | (name == "reach"), margins[name], np.nan)
        margins["reach"] = np.where(np.isfinite(margins["reach"]), margins["reach"], np.nan)
        indices = {"gain": cond[0], "configuration": cond[1], "dexterity": cond[2],
                   "effort": np.where(reach_ok, outputs["effort"], np.nan),
                   "transmission": np.where(reach_ok, outputs["transmission"], np.nan)}
        return Classified(margins, ok, binding, names, indices)

    def unit_of(self, constraint):
        """The unit of a constraint's margin (the actuators' for strokes)."""
        unit = CONSTRAINT_UNITS[constraint]
        if unit is None:
            units = {u for (_, _, _, u), kind in zip(self.model.limit_table, self.model.limit_kinds)
                     if kind == constraint}
            unit = units.pop() if len(units) == 1 else "mixed"
        return unit


def _nan_as_violated(values):
    values[np.isnan(values)] = -np.inf
    return values


_ATLASES = {}


def atlas_for(model, settings=None, threads=None):
    """The :class:`Atlas` of ``model`` under ``settings``, built once per process (maps, margins, Dask workers)."""
    settings = settings or AtlasSettings()
    key = (model.spec.digest(), settings, threads)
    if key not in _ATLASES:
        _ATLASES[key] = Atlas(model, settings, threads)
    return _ATLASES[key]
