"""Sweep files: a base scenario, the keys a study varies, its points and their seeds.

A sweep file::

    name: gains_vs_rate
    base: ../circle.yaml             # relative to this file, a shipped scenario name, or a mapping
    grid:                            # the Cartesian product (the last key varies fastest)
      controller.kp: {logspace: [500, 128000, 9]}     # 9 values from 500 to 128000, geometric
      controller.rate: [50, 100, 250, 500, 1000, 2000]
    random:                          # per grid point, `samples` draws
      samples: 200
      keys:
        plant.model_overrides.platform.mass: {distribution: uniform, low: -0.3, high: 0.3, relative: true}
        plant.noise_std: {distribution: lognormal, mean: -9.2, sigma: 0.5}
    seed: 0
    metrics: [max_error_after_settle_m, peak_tau]

A key is a dotted path into the scenario (``controller.kp``, ``plant.model_overrides.platform.mass``,
``initial.offset.0`` for one entry of a list). Ranges: ``{linspace: [start, stop, n]}``,
``{logspace: [start, stop, n]}`` (geometric from ``start`` to ``stop``, both > 0). Distributions:
``uniform`` (``low``, ``high``), ``normal`` (``mean``, ``std``), ``lognormal`` (``mean``, ``sigma`` of
the logarithm); ``relative: true`` scales the base scenario's value, by ``1 + draw`` (uniform,
normal) or by the draw (lognormal), a vector as a whole; ``truncate: [low, high]`` keeps drawing
until the draw is inside.

Seeds. Point ``i`` of a study with ``S`` random samples is sample ``s = i mod S`` of its grid point;
its seed and its draws come from ``numpy.random.SeedSequence([seed, s])``: every grid point sees
the same random samples (common random numbers), and nothing depends on the order, the grouping
or the worker. The scenario kind's seed key (a tracking run's ``plant.noise_seed``) is set to the
point's seed unless the study varies it.
"""

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputTypeError, SpecError, UnknownKeyError, short
from ..scenarios.base import load_scenario, scenario_from_dict
from ..spec.files import find_resource, load_yaml, scenario_search_path
from ..spec.keys import ChangeError, apply_changes, blocking_value, set_key
from ..spec.schema import Field, validate

__all__ = ["SweepSpec", "load_sweep", "sweep_from_dict", "point_seed", "MAX_POINTS", "sweep_search_path"]

MAX_POINTS = 1_000_000
_MAX_GRID_VALUES = 100_000
_DISTRIBUTIONS = ("uniform", "normal", "lognormal")
_TRUNCATION_TRIES = 10_000

SWEEP_SCHEMA = {
    "name": Field("string", "study name, used in the output folder's files"),
    "description": Field("text", "one line for humans", default=""),
    "base": Field("any", "the base scenario: a path relative to this file, a shipped scenario name, or a "
                         "scenario mapping"),
    "set": Field("mapping", "dotted scenario key -> value given to every point (null: remove the key, back to "
                            "its default)", default={}),
    "grid": Field("mapping", "dotted scenario key -> list of values, {linspace: [a, b, n]} or "
                             "{logspace: [a, b, n]}", default={}),
    "random": {
        "samples": Field("int", "random draws per grid point", default=0, minimum=0, maximum=MAX_POINTS),
        "seed": Field("int", "same as the top-level seed (give one of them)", default=None, minimum=0,
                      maximum=2**63 - 1),
        "keys": Field("mapping", "dotted scenario key -> {distribution: uniform | normal | lognormal, ...}",
                      default={}),
    },
    "seed": Field("int", "seed of the random draws and of each point's own seed", default=None, minimum=0,
                  maximum=2**63 - 1),
    "metrics": Field("list", "summary keys tabulated per point (default: the kind's main ones)", default=None),
    "task_points": Field("int", "points per Dask task (default: chosen from the number of points and workers)",
                         default=None, minimum=1, maximum=MAX_POINTS),
    "max_wall_s": Field("positive", "wall-clock budget of each point [s] (the scenario's max_wall_s): a point that "
                                    "meets it stops as failed, so no point holds the study hostage", default=None,
                        maximum=1e7),
}

_DISTRIBUTION_SCHEMA = {
    "distribution": Field("choice", "the distribution", choices=_DISTRIBUTIONS),
    "low": Field("real", "uniform: lower bound", default=None),
    "high": Field("real", "uniform: upper bound", default=None),
    "mean": Field("real", "normal: mean; lognormal: mean of the logarithm", default=None),
    "std": Field("nonnegative", "normal: standard deviation", default=None),
    "sigma": Field("nonnegative", "lognormal: standard deviation of the logarithm", default=None),
    "relative": Field("bool", "scale the base scenario's value (by 1 + draw; lognormal: by the draw)",
                      default=False),
    "truncate": Field("vector", "[low, high]: draw again until inside", default=None, length=2),
}
_NEEDS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mean", "sigma")}


def sweep_search_path():
    """Folders searched for shipped sweep names: ``sweeps/`` of each scenario folder."""
    return [d / "sweeps" for d in scenario_search_path() if (d / "sweeps").is_dir()]


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep.

    Attributes
    ----------
    name, description : str
    file : Path or None
    base : ScenarioSpec
        The base scenario with the ``set:`` keys, validated.
    base_data : dict
        Its mapping as written (the points change it key by key).
    base_file : Path or None
        The file relative references of the scenario are resolved from.
    fixed : dict
        Keys given to every point (``set:``; None removes a key), already applied to ``base`` and
        ``base_data``.
    keys : tuple of str
        The varied keys, grid keys first.
    grid : dict
        Grid key -> tuple of values.
    distributions : dict
        Random key -> validated distribution mapping.
    samples : int
        Random draws per grid point (0: none).
    seed : int
    metrics : tuple of str
    task_points : int or None
    where : dict
        Varied key -> where it is in the sweep file (``grid.KEY`` or ``random.keys.KEY``), for messages.
    """

    name: str
    description: str
    file: Path
    base: object
    base_data: dict
    base_file: Path
    fixed: dict
    keys: tuple
    grid: dict
    distributions: dict
    samples: int
    seed: int
    metrics: tuple
    task_points: int = None
    where: dict = field(default_factory=dict)

    @property
    def n_points(self):
        """Number of points: the grid's size times the samples per grid point."""
        size = int(np.prod([len(v) for v in self.grid.values()])) if self.grid else 1
        return size * max(self.samples, 1)

    def points(self):
        """Every point as ``(index, values, seed)``; ``values`` maps each varied key to its value."""
        grid_keys = list(self.grid)
        combos = list(itertools.product(*(self.grid[k] for k in grid_keys))) if grid_keys else [()]
        samples = max(self.samples, 1)
        draws = [self._draw(s) for s in range(samples)]
        out = []
        for g, combo in enumerate(combos):
            for s in range(samples):
                values = dict(zip(grid_keys, combo))
                values.update(draws[s][1])
                out.append((g * samples + s, values, draws[s][0]))
        return out

    def _draw(self, sample):
        """``(seed, values)`` of random sample ``sample`` (the same for every grid point)."""
        sequence = np.random.SeedSequence([self.seed, sample])
        seed = point_seed(sequence)
        rng = np.random.default_rng(sequence.spawn(1)[0])
        values = {}
        for key, dist in self.distributions.items():
            draw = _sample(dist, rng, self.where[key], self.file)
            if dist["relative"]:
                base = self.base.kind_object().base_value(self.base, key)
                scale = draw if dist["distribution"] == "lognormal" else 1.0 + draw
                values[key] = (np.asarray(base, dtype=float) * scale).tolist()
            else:
                values[key] = draw
        return seed, values

    def point_data(self, values, seed):
        """The scenario mapping of one point: the base with the values set (and the kind's seed key)."""
        data = copy.deepcopy(self.base_data)
        apply_changes(data, values, self.base.data)
        seed_key = self.base.kind_object().seed_key
        if seed_key and seed_key not in values:
            set_key(data, seed_key, int(seed), self.base.data)
        return data

    def digest(self):
        """SHA-256 of what decides the points' results (base, keys, values, seeds, metrics)."""
        payload = {"base": self.base_data, "base_file": None if self.base_file is None else str(self.base_file),
                   "set": self.fixed,
                   "grid": self.grid, "distributions": self.distributions, "samples": self.samples,
                   "seed": self.seed, "metrics": list(self.metrics)}
        return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def point_seed(sequence):
    """A 63-bit integer seed from a ``SeedSequence`` (fits the scenarios' seed keys)."""
    low, high = (int(v) for v in sequence.generate_state(2, dtype=np.uint32))
    return ((high << 32) | low) & (2**63 - 1)


def _sample(dist, rng, where, file):
    kind = dist["distribution"]
    low, high = dist["truncate"] if dist["truncate"] is not None else (-np.inf, np.inf)
    for _ in range(_TRUNCATION_TRIES):
        if kind == "uniform":
            value = rng.uniform(dist["low"], dist["high"])
        elif kind == "normal":
            value = rng.normal(dist["mean"], dist["std"])
        else:
            value = rng.lognormal(dist["mean"], dist["sigma"])
        if low <= value <= high:
            return float(value)
    raise SpecError(f"no draw in {_TRUNCATION_TRIES} fell inside truncate {[low, high]}: the interval has almost "
                    "no probability", file=file, key=f"{where}.truncate")


def _grid_values(spec, where, file):
    """The values of one grid key: a list, or a linspace/logspace range."""
    if isinstance(spec, list):
        if not spec:
            raise SpecError("expected at least one value", file=file, key=where)
        return tuple(spec)
    if isinstance(spec, dict) and len(spec) == 1 and next(iter(spec)) in ("linspace", "logspace"):
        kind, args = next(iter(spec.items()))
        if (not isinstance(args, list) or len(args) != 3
                or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args)):
            raise SpecError(f"expected [start, stop, count], got {short(args)}", file=file, key=f"{where}.{kind}")
        start, stop, count = args
        if count != int(count) or not 1 <= count <= _MAX_GRID_VALUES:
            raise SpecError(f"expected a whole count from 1 to {_MAX_GRID_VALUES}, got {count}", file=file,
                            key=f"{where}.{kind}")
        if not (np.isfinite(start) and np.isfinite(stop)):
            raise SpecError("expected finite start and stop", file=file, key=f"{where}.{kind}")
        if kind == "logspace":
            if start <= 0 or stop <= 0:
                raise SpecError(f"logspace needs start and stop > 0 (it is geometric), got {start}, {stop}",
                                file=file, key=f"{where}.{kind}")
            values = np.geomspace(start, stop, int(count))
        else:
            values = np.linspace(start, stop, int(count))
        return tuple(float(f"{v:.12g}") for v in values)  # 8000, not 8000.000000000003
    raise SpecError(f"expected a list of values, {{linspace: [a, b, n]}} or {{logspace: [a, b, n]}}, got {short(spec)}",
                    file=file, key=where)


def _check_key(key, where, file):
    if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
        raise SpecError(f"expected a dotted scenario key such as controller.kp, got {short(key)}", file=file,
                        key=where)


def _base(reference, file):
    """``(ScenarioSpec, the mapping as written, the file it is relative to)`` of the sweep's ``base``."""
    if isinstance(reference, dict):
        try:
            spec = scenario_from_dict(reference, file=file)
        except SpecError as exc:
            raise type(exc)(f"base scenario: {exc.reason}", file=file,
                            key=f"base.{exc.key}" if exc.key else "base") from None
        return spec, copy.deepcopy(reference), None if file is None else Path(file)
    if not isinstance(reference, str):
        raise SpecError(f"expected a scenario path, a shipped scenario name or a scenario mapping, got "
                        f"{short(reference)}", file=file, key="base")
    try:
        path = find_resource(reference, scenario_search_path(), "scenario",
                             base=None if file is None else Path(file).parent)
    except SpecError as exc:
        raise SpecError(exc.reason, file=file, key="base") from None
    spec = load_scenario(path)  # its errors name the scenario file and key
    return spec, load_yaml(path), Path(path)


def sweep_from_dict(data, file=None):
    """Validate a parsed sweep mapping: the keys, the ranges and distributions, and the base scenario.

    The points themselves are validated by the engine (:func:`~srspm_ctrl.studies.sweep.plan_sweep`).

    Raises
    ------
    SpecError
        Naming the sweep file and key (or the base scenario's file and key).
    """
    if not isinstance(data, dict):
        raise SpecError(f"a sweep must be a mapping, got {short(data)}", file=file)
    checked = validate(data, SWEEP_SCHEMA, file=file)
    seed = checked["seed"]
    if checked["random"]["seed"] is not None:
        if seed is not None and seed != checked["random"]["seed"]:
            raise SpecError("seed and random.seed differ: give one of them", file=file, key="random.seed")
        seed = checked["random"]["seed"]
    seed = 0 if seed is None else seed
    base, base_data, base_file = _base(checked["base"], file)
    fixed = {}
    for key, value in checked["set"].items():
        _check_key(key, f"set.{key}", file)
        fixed[key] = value
    if checked["max_wall_s"] is not None:
        if "max_wall_s" not in base.kind_object().schema:
            raise SpecError(f"the base scenario's kind ({base.kind}) runs no closed loop and has no wall-clock "
                            "budget", file=file, key="max_wall_s")
        fixed["max_wall_s"] = checked["max_wall_s"]
    if fixed:
        base, base_data = _with_fixed(base, base_data, base_file, fixed, file)
    where, grid = {}, {}
    for key, values in checked["grid"].items():
        _check_key(key, f"grid.{key}", file)
        grid[key] = _grid_values(values, f"grid.{key}", file)
        where[key] = f"grid.{key}"
    distributions = {}
    samples = checked["random"]["samples"]
    for key, dist in checked["random"]["keys"].items():
        _check_key(key, f"random.keys.{key}", file)
        if key in grid:
            raise SpecError("varied by the grid and at random: give it one way", file=file, key=f"random.keys.{key}")
        prefix = f"random.keys.{key}"
        distributions[key] = _distribution(dist, key, prefix, base, file)
        where[key] = prefix
    if distributions and samples == 0:
        raise SpecError("random keys need samples >= 1", file=file, key="random.samples")
    if samples and not distributions:
        raise SpecError("samples without random keys: give random.keys (or vary by the grid)", file=file,
                        key="random.keys")
    if not grid and not distributions:
        raise SpecError("nothing varies: give grid or random keys", file=file, key="grid")
    metrics = checked["metrics"]
    if metrics is None:
        metrics = list(base.kind_object().metrics)
    if not metrics or not all(isinstance(m, str) and m for m in metrics) or len(set(metrics)) != len(metrics):
        raise SpecError(f"expected distinct summary key names, got {short(metrics)}", file=file, key="metrics")
    spec = SweepSpec(name=checked["name"], description=checked["description"],
                     file=None if file is None else Path(file), base=base, base_data=base_data, base_file=base_file,
                     fixed=fixed,
                     keys=tuple(grid) + tuple(distributions), grid=grid, distributions=distributions,
                     samples=samples, seed=seed, metrics=tuple(metrics), task_points=checked["task_points"],
                     where=where)
    if spec.n_points > MAX_POINTS:
        raise SpecError(f"{spec.n_points} points; a study holds at most {MAX_POINTS}", file=file, key="grid")
    for key in fixed:
        if key in grid or key in distributions:
            raise SpecError(f"set here and varied at {where[key]}: give it one way", file=file, key=f"set.{key}")
    for key in spec.keys:  # a path through a value that is neither a mapping nor a list
        try:
            set_key(copy.deepcopy(base_data), key, 0.0, base.data)
        except KeyError:
            raise SpecError(f"not a path into the base scenario (it passes through {short(blocking_value(base_data, key))})",
                            file=file, key=where[key]) from None
    return spec


def _distribution(dist, key, prefix, base, file):
    """A random key's distribution validated: its parameters those it needs, ordered, and relative only to a
    number the base scenario has."""
    if not isinstance(dist, dict):
        raise SpecError(f"expected {{distribution: uniform | normal | lognormal, ...}}, got {short(dist)}",
                        file=file, key=prefix)
    dist = validate(dist, _DISTRIBUTION_SCHEMA, file=file, prefix=prefix)
    for needed in _NEEDS[dist["distribution"]]:
        if dist[needed] is None:
            raise SpecError(f"{dist['distribution']} needs {' and '.join(_NEEDS[dist['distribution']])}",
                            file=file, key=f"{prefix}.{needed}")
    extra = [k for k in ("low", "high", "mean", "std", "sigma") if dist[k] is not None
             and k not in _NEEDS[dist["distribution"]]]
    if extra:
        raise UnknownKeyError(f"{dist['distribution']} takes {' and '.join(_NEEDS[dist['distribution']])}",
                              file=file, key=f"{prefix}.{extra[0]}")
    if dist["distribution"] == "uniform" and not dist["low"] <= dist["high"]:
        raise SpecError(f"low {dist['low']} is above high {dist['high']}", file=file, key=f"{prefix}.high")
    if dist["truncate"] is not None and not dist["truncate"][0] < dist["truncate"][1]:
        raise SpecError("expected [low, high] with low < high", file=file, key=f"{prefix}.truncate")
    if dist["relative"]:
        try:
            base_value = base.kind_object().base_value(base, key)
        except KeyError:
            raise SpecError("relative: true needs a value in the base scenario to scale; it has none here",
                            file=file, key=f"{prefix}.relative") from None
        if not np.all(np.isfinite(np.asarray(base_value, dtype=float))):
            raise SpecError(f"relative: true scales a number or a vector, the base has {short(base_value)}",
                            file=file, key=f"{prefix}.relative")
    return dist


def _with_fixed(base, base_data, base_file, fixed, file):
    """The base scenario with the sweep's ``set:`` keys (None removes one), validated again."""
    data = copy.deepcopy(base_data)
    try:
        apply_changes(data, fixed, base.data)
    except ChangeError as exc:
        raise SpecError(f"not a path into the base scenario (it passes through "
                        f"{short(blocking_value(base_data, exc.key))})", file=file, key=f"set.{exc.key}") from None
    try:
        return scenario_from_dict(data, file=base_file), data
    except SpecError as exc:
        touched = [k for k in fixed if exc.key and (exc.key == k or exc.key.startswith(k + ".")
                                                    or k.startswith(exc.key + "."))]
        if touched:
            raise type(exc)(exc.reason, file=file, key=f"set.{touched[0]}") from None
        raise


def load_sweep(name_or_path):
    """Load and validate a sweep file by path or shipped name (``gains_vs_rate``).

    Raises
    ------
    SpecError
        No such sweep, or an invalid file (naming the file and key).
    InputTypeError
        ``name_or_path`` is not a string or a path.
    """
    import os

    if not isinstance(name_or_path, (str, os.PathLike)):
        raise InputTypeError(f"expected a sweep name or a path, got {short(name_or_path)}", argument="sweep")
    path = find_resource(name_or_path, sweep_search_path(), "sweep", argument="sweep")
    return sweep_from_dict(load_yaml(path), file=path)
