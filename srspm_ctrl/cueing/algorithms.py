"""The cueing algorithms by name, and an algorithm from its file section.

``classical_washout`` (:class:`~srspm_ctrl.cueing.washout.ClassicalWashout`) and ``optimal_washout``
(:class:`~srspm_ctrl.cueing.optimal.OptimalWashout`); each takes its settings as keyword arguments and has
``run(telemetry) -> PlatformMotion``.
"""

import dataclasses

from ..errors import InputError
from .mpc import MPCCueing
from .optimal import OptimalWashout
from .washout import ClassicalWashout

__all__ = ["ALGORITHMS", "algorithm_from_dict"]

ALGORITHMS = {"classical_washout": ClassicalWashout, "optimal_washout": OptimalWashout, "mpc_cueing": MPCCueing}
"""Cueing algorithms by name; each takes its settings as keyword arguments and has ``run(telemetry)``."""


def algorithm_from_dict(data):
    """A cueing algorithm from ``{name: ..., setting: value, ...}`` (InputError naming a bad key)."""
    data = dict(data or {})
    name = data.pop("name", "classical_washout")
    if name not in ALGORITHMS:
        raise InputError(f"unknown cueing algorithm {name!r} (known: {', '.join(ALGORITHMS)})",
                         argument="algorithm.name")
    cls = ALGORITHMS[name]
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise InputError(f"not a setting of {name} (its settings: {', '.join(sorted(fields))})",
                         argument=f"algorithm.{unknown[0]}")
    for key, value in data.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"expected a number, got {value!r}", argument=f"algorithm.{key}")
    types = {f.name: f.type for f in dataclasses.fields(cls)}
    return cls(**{k: (int(v) if types[k] in (int, "int") and float(v).is_integer() else float(v))
                  for k, v in data.items()})
