"""Model files: the validated, immutable parameters of one manipulator (:class:`ModelSpec`)."""

import copy
import hashlib
import json
import os
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..errors import InputTypeError, PluginError, SpecError, short
from ..plugins import mechanisms as mechanism_registry
from .files import find_resource, load_yaml, model_search_path
from .schema import Field, freeze, thaw, validate

__all__ = ["ModelSpec", "MODEL_SCHEMA_HEADER", "load_model_spec", "model_schema"]

MODEL_SCHEMA_HEADER = {
    "name": Field("string", "short model name, e.g. srspm"),
    "mechanism": Field("string", "mechanism family, a registered name: ups (6-UPS Stewart), rss (6-RSS), pus (6-PUS)"),
    "description": Field("text", "one line describing the model", default=""),
    "source": Field("text", "where the numbers come from", default=""),
    "gravity": Field("positive", "gravitational acceleration along -z [m/s^2]", default=9.81, maximum=1000.0),
}


def _family(name, file):
    try:
        return mechanism_registry.get(name)
    except KeyError as exc:
        raise SpecError(str(exc.args[0]), file=file, key="mechanism") from None
    except PluginError as exc:
        raise SpecError(str(exc), file=file, key="mechanism") from None


def model_schema(mechanism):
    """The whole schema of a model file of a registered mechanism (header plus the family's keys)."""
    return {**MODEL_SCHEMA_HEADER, **_family(mechanism, None).schema}


@dataclass(frozen=True)
class ModelSpec:
    """A validated, immutable model specification.

    Attributes
    ----------
    name : str
        Model name.
    mechanism : str
        Mechanism family key (``ups``, ``rss``, ``pus`` or a registered plug-in).
    gravity : float
        [m/s^2] along -z.
    params : Mapping
        Mechanism parameters, read-only nested mappings and tuples.
    file : str or None
        File it was loaded from.
    description, source : str
        Documentation fields.
    overrides : tuple of str
        JSON of the overrides applied to the file's parameters, in order.
    """

    name: str
    mechanism: str
    gravity: float
    params: MappingProxyType
    file: str = None
    description: str = ""
    source: str = ""
    overrides: tuple = field(default=())

    @classmethod
    def from_dict(cls, data, *, file=None):
        """Validate a parsed model mapping (header keys plus the mechanism's own schema)."""
        if not isinstance(data, dict):
            raise SpecError(f"a model must be a mapping, got {short(data)}", file=file)
        if "mechanism" not in data:
            raise SpecError("missing required key", file=file, key="mechanism")
        if not isinstance(data["mechanism"], str):
            raise SpecError(f"expected a mechanism name, got {short(data['mechanism'])}", file=file, key="mechanism")
        family = _family(data["mechanism"], file)
        checked = validate(data, {**MODEL_SCHEMA_HEADER, **family.schema}, file=file)
        family.check(checked, file=file)
        header = {k: checked.pop(k) for k in MODEL_SCHEMA_HEADER}
        return cls(params=freeze(checked), file=None if file is None else str(file), **header)

    def to_dict(self):
        """Plain nested dict (the YAML content, validated)."""
        return {
            "name": self.name,
            "mechanism": self.mechanism,
            "description": self.description,
            "source": self.source,
            "gravity": self.gravity,
            **thaw(self.params),
        }

    def with_overrides(self, overrides, *, file=None, key="overrides"):
        """A new spec with some parameters replaced, validated like a model file.

        Parameters
        ----------
        overrides : dict or None
            Nested mapping of the keys to replace, e.g. ``{"platform": {"mass": 0.25}}``.
        file, key : optional
            Where the overrides came from, for error messages (``key`` prefixes the dotted key).

        Raises
        ------
        SpecError
            An unknown key, a value the model's checks refuse (after merging), or overrides
            that are not a mapping; names ``file`` and the dotted key.
        """
        if overrides is None:
            return self
        if not isinstance(overrides, dict):
            raise SpecError(f"expected a mapping of model keys, got {short(overrides)}", file=file, key=key)
        if not overrides:
            return self
        data = self.to_dict()

        def merge(base, new, where):
            for k, v in new.items():
                sub = f"{where}.{k}"
                if not isinstance(k, str) or k not in base or k == "mechanism":
                    allowed = sorted(x for x in base if x != "mechanism")
                    raise SpecError(f"not a model key that can be replaced; allowed: {allowed}", file=file, key=sub)
                if isinstance(base[k], dict):
                    if not isinstance(v, dict):
                        raise SpecError(f"expected a mapping, got {short(v)}", file=file, key=sub)
                    merge(base[k], v, sub)
                else:
                    base[k] = v

        merge(data, copy.deepcopy(overrides), key)
        try:
            spec = ModelSpec.from_dict(data, file=None)
        except SpecError as exc:
            dotted = f"{key}.{exc.key}" if exc.key else key
            raise SpecError(exc.reason, file=file, key=dotted) from None
        return ModelSpec(
            name=spec.name, mechanism=spec.mechanism, gravity=spec.gravity, params=spec.params,
            file=self.file, description=spec.description, source=spec.source,
            overrides=self.overrides + (json.dumps(overrides, sort_keys=True, default=str),),
        )

    def digest(self):
        """SHA-256 of the canonical content (for caches keyed by the model)."""
        payload = json.dumps(self.to_dict(), sort_keys=True).encode()
        return hashlib.sha256(payload).hexdigest()

    def array(self, *keys):
        """A parameter as a numpy array, e.g. ``spec.array("platform", "inertia")``."""
        return np.asarray(self.value(*keys), dtype=float)

    def value(self, *keys):
        """A parameter as stored, e.g. ``spec.value("base", "radius")``."""
        value = self.params
        for k in keys:
            value = value[k]
        return value


def load_model_spec(name_or_path):
    """Load and validate a model file by path or by shipped name.

    Parameters
    ----------
    name_or_path : str or Path
        ``"srspm"``, ``"rss6"``, ``"pus6"`` or a path to a model YAML.

    Returns
    -------
    ModelSpec

    Raises
    ------
    SpecError
        No such model, or an invalid file.
    InputTypeError
        ``name_or_path`` is not a string or path.
    """
    if not isinstance(name_or_path, (str, os.PathLike)):
        raise InputTypeError(f"expected a model name or a path, got {short(name_or_path)}", argument="name_or_path")
    path = find_resource(name_or_path, model_search_path(), "model", argument="name_or_path")
    return ModelSpec.from_dict(load_yaml(path), file=path)
