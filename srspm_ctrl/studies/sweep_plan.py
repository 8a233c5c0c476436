"""Planning a study: every point's scenario, grouped by what it builds, validated before anything runs.

Points are grouped by the values of the keys that shape what is built (the kind's
``runtime_keys`` of the scenario kind tells the others apart); each
group's first valid point is validated whole, the rest by the group's
:class:`~srspm_ctrl.scenarios.base.PreparedRuns` (cheaply). An invalid point is a row with
``status: invalid``; a misspelt varied key refuses the whole study, naming the key.
"""

import hashlib
import json
import time
from dataclasses import dataclass

from ..errors import SpecError, UnknownKeyError, short
from ..scenarios.base import scenario_from_dict
from .sweep_spec import SweepSpec

__all__ = ["SweepPoint", "Group", "SweepPlan", "plan_sweep"]


@dataclass
class SweepPoint:
    """One point of a study before it runs.

    Attributes
    ----------
    index : int
        Its row in the table.
    values : dict
        The study's keys (dotted) and this point's values.
    seed : int or None
        Its random seed (from the study's).
    data : dict
        Its scenario mapping (the base with the values set).
    group : str, optional
        The key of the :class:`~srspm_ctrl.studies.sweep_plan.Group` it runs in.
    status, message : str, optional
        ``"invalid"`` and the reason when validation refused it.
    """

    index: int
    values: dict
    seed: object
    data: dict
    group: str = None
    status: str = None
    message: str = None

    def refuse(self, message):
        """Mark the point invalid (the first reason is kept)."""
        if self.status is None:
            self.status, self.message = "invalid", message


@dataclass
class Group:
    """Points that share everything built: one representative validated whole, one PreparedRuns."""

    key: str
    indices: list
    representative: dict = None
    runtime: tuple = ()
    prepared: object = None
    extra_metrics: tuple = ()

    def payload(self, base_file):
        """What a worker needs to prepare the same group: plain data, no compiled objects.

        Its ``key`` names what is prepared (the representative, its file and the runtime keys), so
        a process that prepared it for one study reuses it for another with the same structure.
        """
        content = {"data": self.representative, "file": None if base_file is None else str(base_file),
                   "runtime": list(self.runtime)}
        digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()
        return {"key": digest, **content}


@dataclass
class SweepPlan:
    """Every point's scenario mapping and status before anything runs.

    Attributes
    ----------
    sweep : SweepSpec
    points : list of SweepPoint
    groups : dict
        Group key -> :class:`~srspm_ctrl.studies.sweep_plan.Group`.
    prepare_s : float
        Wall time of validating and preparing (building, compiling) [s].
    """

    sweep: SweepSpec
    points: list
    groups: dict
    prepare_s: float = 0.0

    @property
    def invalid(self):
        return [p for p in self.points if p.status == "invalid"]


def _touches(error_key, key):
    return bool(error_key) and (error_key == key or error_key.startswith(key + ".") or key.startswith(error_key + "."))


def _refuse_unknown(sweep, exc):
    """A misspelt varied key is the study's error (named where the study gives it), not a point's."""
    if isinstance(exc, UnknownKeyError):
        for key in sweep.keys:
            if _touches(exc.key, key):
                raise UnknownKeyError(f"{exc.reason} (a key of the base scenario, "
                                      f"{short(str(sweep.base_file or 'inline'), 120)})", file=sweep.file,
                                      key=sweep.where[key]) from None


def _structure(values, keys):
    return json.dumps({k: values[k] for k in sorted(keys) if k in values}, sort_keys=True, default=str)


def plan_sweep(sweep, prepare=True):
    """Validate every point and prepare every group (see the module docstring).

    Parameters
    ----------
    sweep : SweepSpec
    prepare : bool
        Build each group's :class:`~srspm_ctrl.scenarios.base.PreparedRuns` (False: validate only).

    Returns
    -------
    SweepPlan

    Raises
    ------
    SpecError
        A varied key that the base scenario does not have (naming the study's file and key).
    """
    start = time.perf_counter()
    kind = sweep.base.kind_object()
    varied = set(sweep.keys)
    if kind.seed_key:
        varied.add(kind.seed_key)
    runtime = set(kind.runtime_keys(sweep.base, varied))
    points = []
    for index, values, seed in sweep.points():
        points.append(SweepPoint(index=index, values=values, seed=seed, data=sweep.point_data(values, seed)))
    seeded = {p.index: p.values for p in points}
    if kind.seed_key and kind.seed_key not in sweep.keys:
        seeded = {p.index: {**p.values, kind.seed_key: p.seed} for p in points}
    queue = _group(points, seeded, varied - runtime)
    groups = {}
    while queue:
        group = queue.pop(0)
        members = [points[i] for i in group.indices]
        rep_spec = _representative(sweep, group, members, varied - runtime)
        if rep_spec is None:
            groups[group.key] = group
            continue
        own = set(kind.runtime_keys(rep_spec, varied))
        if not own >= runtime:  # this group's controller (say) treats fewer keys as runtime: split it
            sub = _group(members, seeded, varied - own, prefix=group.key)
            if len(sub) > 1:
                queue = sub + queue
                continue
        group.runtime = tuple(sorted(own & varied))
        group.extra_metrics = tuple(m for m in kind.extra_metrics(rep_spec) if m not in sweep.metrics)
        groups[group.key] = group
        if not prepare:
            continue
        try:
            group.prepared = kind.prepare(rep_spec, set(group.runtime))
        except SpecError as exc:
            _refuse_unknown(sweep, exc)
            for p in members:
                p.refuse(str(exc))
            group.representative = None
            continue
        for p in members:
            if p.status is not None:
                continue
            try:
                group.prepared.check(p.data, sweep.base_file)
            except SpecError as exc:
                _refuse_unknown(sweep, exc)
                p.refuse(str(exc))
    return SweepPlan(sweep=sweep, points=points, groups=groups, prepare_s=time.perf_counter() - start)


def _representative(sweep, group, members, structural):
    """The group's scenario, validated whole: the base with the group's structural values (its runtime
    values the base's own), else its first point that validates; None when none does (all invalid)."""
    first = members[0]
    candidates = [sweep.point_data({k: v for k, v in first.values.items() if k in structural}, first.seed)]
    candidates += [p.data for p in members]
    for n, data in enumerate(candidates):
        try:
            spec = scenario_from_dict(data, file=sweep.base_file)
        except SpecError as exc:
            _refuse_unknown(sweep, exc)
            if n:
                members[n - 1].refuse(str(exc))
            continue
        group.representative = data
        return spec
    return None


def _group(points, values, structural, prefix=""):
    """Groups of points (their indices, in order) by the values of the structural keys."""
    out = {}
    for p in points:
        key = prefix + "|" + _structure(values[p.index], structural)
        out.setdefault(key, Group(key=key, indices=[]))
        out[key].indices.append(p.index)
        p.group = key
    return list(out.values())
