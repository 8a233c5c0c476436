"""Loading and validating model and scenario files.

A schema is a nested ``dict`` whose leaves are :class:`Field` objects. Validation
refuses unknown and missing keys and checks every value; each failure is a
:class:`~srspm_ctrl.errors.SpecError` naming the file and the dotted key.
"""

import copy
import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np
import yaml

from .errors import SpecError

__all__ = [
    "Field",
    "REQUIRED",
    "ModelSpec",
    "load_yaml",
    "validate",
    "load_model_spec",
    "model_search_path",
    "scenario_search_path",
    "find_resource",
    "list_resources",
]


class _Required:
    def __repr__(self):
        return "REQUIRED"


REQUIRED = _Required()


@dataclass(frozen=True)
class Field:
    """One leaf of a schema.

    Parameters
    ----------
    kind : str
        ``positive``, ``nonnegative``, ``real``, ``int``, ``bool``, ``string``,
        ``choice``, ``vector`` (``length`` reals), ``inertia`` (3 principal moments
        that are positive and obey the triangle inequality), ``rod_inertia``
        (transverse moments, the axial one may be zero), ``list`` (any list),
        ``mapping`` (free-form mapping, validated by the caller).
    doc : str
        What the value means, with its unit; shown by the documentation.
    default : object
        Value when the key is absent; ``REQUIRED`` makes it mandatory.
    choices : tuple
        Allowed values for ``choice``.
    length : int
        Length of a ``vector``.
    """

    kind: str
    doc: str = ""
    default: object = REQUIRED
    choices: tuple = ()
    length: int = 0


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


_SIMPLE_KINDS = {
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "string": (lambda v: isinstance(v, str) and bool(v), "a non-empty string"),
    "list": (lambda v: isinstance(v, list), "a list"),
    "mapping": (lambda v: isinstance(v, dict), "a mapping"),
}


def _coerce_number(value):
    # YAML 1.1 reads "1e-10" (no dot) as a string; accept any string Python reads as a float
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _check_leaf(value, spec, where, file):
    def fail(msg):
        raise SpecError(msg, file=file, key=where)

    kind = spec.kind
    if kind in ("positive", "nonnegative", "real"):
        value = _coerce_number(value)
        if not _is_number(value) or not math.isfinite(value):
            fail(f"expected a finite number, got {value!r}")
        if kind == "positive" and value <= 0:
            fail(f"must be > 0, got {value!r}")
        if kind == "nonnegative" and value < 0:
            fail(f"must be >= 0, got {value!r}")
        return float(value)
    if kind == "int":
        if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
            fail(f"expected a positive integer, got {value!r}")
        return value
    if kind in _SIMPLE_KINDS:
        accepts, expected = _SIMPLE_KINDS[kind]
        if not accepts(value):
            fail(f"expected {expected}, got {value!r}")
        return value
    if kind == "choice":
        if value not in spec.choices:
            fail(f"expected one of {list(spec.choices)}, got {value!r}")
        return value
    if kind in ("vector", "inertia", "rod_inertia"):
        length = {"inertia": 3, "rod_inertia": 3}.get(kind, spec.length)
        if not isinstance(value, (list, tuple)) or len(value) != length:
            fail(f"expected a list of {length} numbers, got {value!r}")
        value = [_coerce_number(v) for v in value]
        if not all(_is_number(v) and math.isfinite(v) for v in value):
            fail(f"expected finite numbers, got {value!r}")
        vals = [float(v) for v in value]
        if kind == "inertia":
            if min(vals) <= 0:
                fail(f"principal moments of inertia must be > 0, got {vals}")
            _check_triangle(vals, fail)
        if kind == "rod_inertia":
            if min(vals[:2]) <= 0 or vals[2] < 0:
                fail(f"transverse moments must be > 0 and the axial one >= 0, got {vals}")
            _check_triangle(vals, fail)
        return vals
    if kind == "gain":
        # a positive scalar, or one positive value per axis
        if isinstance(value, (list, tuple)):
            vals = _check_leaf(list(value), Field("vector", length=spec.length), where, file)
            if min(vals) <= 0:
                fail(f"expected positive numbers, got {value!r}")
            return vals
        value = _coerce_number(value)
        if not _is_number(value) or not value > 0:
            fail(f"expected a positive number or a list of {spec.length}, got {value!r}")
        return float(value)
    raise AssertionError(f"schema bug: unknown field kind {kind!r}")


def _check_triangle(vals, fail):
    a, b, c = vals
    slack = 1e-9 * max(vals)
    if a + b < c - slack or b + c < a - slack or a + c < b - slack:
        fail(f"principal moments {vals} violate the triangle inequality (no physical body has them)")


def validate(data, schema, *, file=None, prefix=""):
    """Validate ``data`` against ``schema`` and fill defaults.

    Parameters
    ----------
    data : dict
        Parsed YAML mapping.
    schema : dict
        Nested mapping of keys to :class:`Field` or sub-schemas.
    file : str or Path, optional
        For error messages.
    prefix : str
        Dotted key of ``data`` within the file.

    Returns
    -------
    dict
        A new mapping with numbers as floats and defaults filled in.

    Raises
    ------
    SpecError
        Unknown key, missing key or invalid value; names the file and key.
    """
    if not isinstance(data, dict):
        raise SpecError(f"expected a mapping, got {type(data).__name__}", file=file, key=prefix or None)
    unknown = sorted(set(data) - set(schema), key=str)
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else str(unknown[0])
        raise SpecError(f"unknown key; allowed here: {sorted(schema)}", file=file, key=key)
    out = {}
    for key, sub in schema.items():
        where = f"{prefix}.{key}" if prefix else key
        if key not in data:
            if isinstance(sub, Field):
                if sub.default is REQUIRED:
                    raise SpecError("missing required key", file=file, key=where)
                out[key] = copy.deepcopy(sub.default)
                continue
            # an absent section is taken as empty: it validates when all its keys have defaults
            out[key] = validate({}, sub, file=file, prefix=where)
            continue
        if isinstance(sub, Field):
            if data[key] is None and sub.default is None:
                out[key] = None
            else:
                out[key] = _check_leaf(data[key], sub, where, file)
        else:
            out[key] = validate(data[key], sub, file=file, prefix=where)
    return out


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicated keys instead of silently keeping the last."""


def _construct_unique_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicated key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping
)


def load_yaml(path):
    """Parse a YAML file into a mapping; syntax errors become :class:`SpecError` with the line."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise SpecError(f"cannot read file: {exc.strerror}", file=path) from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise SpecError(f"malformed YAML{line}: {problem}", file=path) from None
    if not isinstance(data, dict):
        raise SpecError("the file must hold a YAML mapping at the top level", file=path)
    return data


def _freeze(value):
    if isinstance(value, dict):
        return MappingProxyType({k: _freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(_freeze(v) for v in value)
    return value


def _thaw(value):
    if isinstance(value, MappingProxyType):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return [_thaw(v) for v in value]
    return value


MODEL_SCHEMA_HEADER = {
    "name": Field("string", "short model name, e.g. srspm"),
    "mechanism": Field("string", "mechanism family: ups (6-UPS Stewart) or rss (6-RSS)"),
    "description": Field("string", "one line describing the model", default=""),
    "source": Field("string", "where the numbers come from", default=""),
    "gravity": Field("positive", "gravitational acceleration along -z [m/s^2]", default=9.81),
}


@dataclass(frozen=True)
class ModelSpec:
    """A validated, immutable model specification.

    Attributes
    ----------
    name : str
        Model name.
    mechanism : str
        Mechanism family key (``ups``, ``rss``).
    gravity : float
        [m/s^2] along -z.
    params : Mapping
        Mechanism parameters, read-only nested mappings and tuples.
    file : str or None
        File it was loaded from.
    description, source : str
        Documentation fields.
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
        from .mechanisms import get_mechanism

        if not isinstance(data, dict):
            raise SpecError("a model must be a mapping", file=file)
        mech_name = data.get("mechanism")
        if mech_name is None:
            raise SpecError("missing required key", file=file, key="mechanism")
        try:
            mechanism = get_mechanism(mech_name)
        except KeyError as exc:
            raise SpecError(str(exc.args[0]), file=file, key="mechanism") from None
        schema = {**MODEL_SCHEMA_HEADER, **mechanism.SCHEMA}
        checked = validate(data, schema, file=file)
        mechanism.check(checked, file=file)
        header = {k: checked.pop(k) for k in MODEL_SCHEMA_HEADER}
        return cls(params=_freeze(checked), file=None if file is None else str(file), **header)

    def to_dict(self):
        """Plain nested dict (the YAML content, validated)."""
        return {
            "name": self.name,
            "mechanism": self.mechanism,
            "description": self.description,
            "source": self.source,
            "gravity": self.gravity,
            **_thaw(self.params),
        }

    def with_overrides(self, overrides, *, file=None, key="overrides"):
        """A new spec with some parameters replaced, validated like a file.

        Parameters
        ----------
        overrides : dict
            Nested mapping of the keys to replace, e.g. ``{"platform": {"mass": 0.25}}``.
        file, key : optional
            Where the overrides came from, for error messages.
        """
        if not overrides:
            return self
        data = self.to_dict()

        def merge(base, new, where):
            if not isinstance(new, dict):
                raise SpecError("expected a mapping", file=file, key=where)
            for k, v in new.items():
                sub = f"{where}.{k}"
                if k not in base:
                    raise SpecError(f"unknown model key; allowed: {sorted(base)}", file=file, key=sub)
                if isinstance(base[k], dict):
                    merge(base[k], v, sub)
                else:
                    base[k] = v

        merge(data, copy.deepcopy(overrides), key)
        try:
            spec = ModelSpec.from_dict(data, file=file)
        except SpecError as exc:
            raise SpecError(f"after applying {key}: {exc}", file=None) from None
        return ModelSpec(
            name=spec.name, mechanism=spec.mechanism, gravity=spec.gravity, params=spec.params,
            file=self.file, description=spec.description, source=spec.source,
            overrides=self.overrides + (json.dumps(overrides, sort_keys=True),),
        )

    def digest(self):
        """SHA-256 of the canonical content (for caches keyed by the model)."""
        payload = json.dumps(self.to_dict(), sort_keys=True).encode()
        return hashlib.sha256(payload).hexdigest()

    def array(self, *keys):
        """A parameter as a numpy array, e.g. ``spec.array("platform", "inertia")``."""
        value = self.params
        for k in keys:
            value = value[k]
        return np.asarray(value, dtype=float)

    def value(self, *keys):
        """A parameter as stored, e.g. ``spec.value("base", "radius")``."""
        value = self.params
        for k in keys:
            value = value[k]
        return value


_PACKAGE_DIR = Path(__file__).resolve().parent


def _search_path(env_var, repo_dir, package_dir):
    dirs = []
    env = os.environ.get(env_var)
    if env:
        dirs.extend(Path(p) for p in env.split(os.pathsep) if p)
    dirs.append(_PACKAGE_DIR.parent / repo_dir)  # a clone or an editable install
    dirs.append(_PACKAGE_DIR / package_dir)  # an installed wheel
    return [d for d in dirs if d.is_dir()]


def model_search_path():
    """Directories searched for model names: ``$SRSPM_CTRL_MODELS``, the clone's and the wheel's."""
    return _search_path("SRSPM_CTRL_MODELS", "models", "_models")


def scenario_search_path():
    """Directories searched for scenario names: ``$SRSPM_CTRL_SCENARIOS``, the clone's and the wheel's."""
    return _search_path("SRSPM_CTRL_SCENARIOS", "scenarios", "_scenarios")


def find_resource(name_or_path, search_path, what):
    """Resolve a file path or a bare name (``srspm``) against a search path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") and candidate.is_file():
        return candidate
    stem = candidate.name if candidate.suffix in (".yaml", ".yml") else f"{candidate.name}.yaml"
    for directory in search_path:
        path = directory / stem
        if path.is_file():
            return path
    known = sorted({p.stem for d in search_path for p in d.glob("*.yaml")})
    raise SpecError(f"no {what} named {str(name_or_path)!r}; known: {known}", file=None)


def list_resources(search_path):
    """Names and paths of the YAML files on a search path, earlier directories first."""
    found = {}
    for directory in search_path:
        for path in sorted(directory.glob("*.yaml")):
            found.setdefault(path.stem, path)
    return found


def load_model_spec(name_or_path):
    """Load and validate a model file by path or by shipped name.

    Parameters
    ----------
    name_or_path : str or Path
        ``"srspm"``, ``"rss6"`` or a path to a model YAML.

    Returns
    -------
    ModelSpec
    """
    path = find_resource(name_or_path, model_search_path(), "model")
    return ModelSpec.from_dict(load_yaml(path), file=path)
