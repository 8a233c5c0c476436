"""Schemas: the one description of every setting, used by YAML files and by the Python API.

A schema is a nested ``dict`` whose leaves are :class:`Field` objects. :func:`validate`
refuses unknown and missing keys and checks every value; each failure is a
:class:`~srspm_ctrl.errors.SpecError` naming the file and the dotted key.

A component's settings are a frozen dataclass deriving from :class:`Settings`, each field
declared with :func:`setting` (its default, kind, unit and YAML key). That dataclass is the
only place a default lives: ``Settings.from_dict`` reads a YAML section through the schema
the fields make up, ``Settings.from_options`` takes Python keywords through the same checks
(errors then name the argument), so the API and the files cannot disagree.
"""

import copy
import dataclasses
import math
from types import MappingProxyType

from ..errors import InputError, InputTypeError, SpecError, UnknownKeyError, short

__all__ = [
    "Field",
    "REQUIRED",
    "validate",
    "check_value",
    "Settings",
    "setting",
    "freeze",
    "thaw",
]


class _Required:
    def __repr__(self):
        return "REQUIRED"

    def __reduce__(self):
        return "REQUIRED"


REQUIRED = _Required()

_MAX_STRING = 200  # characters of a name, a model reference or a description


@dataclasses.dataclass(frozen=True)
class Field:
    """One leaf of a schema.

    Parameters
    ----------
    kind : str
        ``positive`` (> 0), ``nonnegative`` (>= 0), ``real``, ``int`` (an integer >= ``minimum``,
        default 1), ``bool``, ``string`` (non-empty), ``choice`` (one of ``choices``, compared by
        type as well as value, so ``true`` is not ``1``), ``vector`` (``length`` finite reals),
        ``interval`` (two finite reals, the first smaller), ``inertia`` (3 principal moments that
        are positive and obey the triangle inequality), ``rod_inertia`` (transverse moments > 0,
        the axial one may be zero), ``gain`` (a positive finite number or ``length`` of them),
        ``per_actuator`` (a number >= 0, or a list of them, one per actuator: any length here, checked
        against the model when it is built; a negative ``minimum`` lets them be signed), ``points`` (``length`` points, each three finite reals ``[x, y, z]``; ``minimum``/``maximum``
        bound every coordinate), ``list`` (any list), ``mapping`` (a free-form mapping the caller
        validates).
    doc : str
        What the value means, with its unit; shown by the documentation.
    default : object
        Value when the key is absent; ``REQUIRED`` makes it mandatory; ``None`` makes it
        optional (an explicit ``null`` is then accepted too).
    choices : tuple
        Allowed values for ``choice``.
    length : int
        Length of a ``vector`` or a per-axis ``gain`` (0: any length, checked against the model later).
    minimum, maximum : float, optional
        Bounds of a number (inclusive), of an ``int``, or of every entry of a ``vector`` or
        ``gain``; they keep values that would make a run impossible (arrays that do not fit
        in memory, accelerations that overflow) out of the files.
    unit : str
        Unit, for the documentation.
    per : str
        What a list of one value per axis counts (``"task"``: the model's task coordinates,
        ``"actuator"``: its actuators, or a name the settings resolve, e.g. computed torque's
        ``"pd"``): with ``length`` 0, its length is checked against the model once the model is
        known (:meth:`Settings.check_axis_counts`).
    """

    kind: str
    doc: str = ""
    default: object = REQUIRED
    choices: tuple = ()
    length: int = 0
    minimum: float = None
    maximum: float = None
    unit: str = ""
    per: str = ""

    @property
    def required(self):
        return self.default is REQUIRED


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(value):
    """A float from a YAML scalar (YAML 1.1 reads ``1e-10`` as a string), or None."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return None
    if not _is_number(value):
        return None
    try:
        return float(value)
    except OverflowError:  # an integer too large for a float
        return math.inf


def check_value(value, spec, where="", file=None):
    """Check one value against a :class:`Field`; returns it normalised (floats, lists).

    Raises
    ------
    SpecError
        Naming ``file`` and ``where``.
    """

    def fail(msg):
        raise SpecError(msg, file=file, key=where or None)

    kind = spec.kind
    if kind == "any":
        return value
    if kind in ("positive", "nonnegative", "real"):
        number = _number(value)
        if number is None or not math.isfinite(number):
            fail(f"expected a finite number, got {short(value)}")
        if kind == "positive" and number <= 0:
            fail(f"must be > 0, got {short(value)}")
        if kind == "nonnegative" and number < 0:
            fail(f"must be >= 0, got {short(value)}")
        _bounds(number, spec, fail)
        return number
    if kind == "int":
        if not isinstance(value, int) or isinstance(value, bool):
            fail(f"expected an integer, got {short(value)}")
        lower = 1 if spec.minimum is None else spec.minimum
        if value < lower:
            fail(f"must be >= {lower:g}, got {short(value)}")
        _bounds(value, spec, fail)
        return int(value)
    if kind == "bool":
        if not isinstance(value, bool):
            fail(f"expected true or false, got {short(value)}")
        return value
    if kind == "string":
        if not isinstance(value, str) or not value.strip():
            fail(f"expected a non-empty string, got {short(value)}")
        if len(value) > _MAX_STRING or "\n" in value.strip():
            fail(f"expected one line of at most {_MAX_STRING} characters, got {short(value)}")
        return value
    if kind == "text":
        if not isinstance(value, str) or len(value) > 2000:
            fail(f"expected a string of at most 2000 characters, got {short(value)}")
        return value
    if kind == "list":
        if not isinstance(value, list):
            fail(f"expected a list, got {short(value)}")
        return value
    if kind == "mapping":
        if not isinstance(value, dict):
            fail(f"expected a mapping, got {short(value)}")
        return value
    if kind == "choice":
        # compare type and value: YAML true == 1 in Python, but it is not the choice 1
        for choice in spec.choices:
            if type(value) is type(choice) and value == choice:
                return choice
        fail(f"expected one of {list(spec.choices)}, got {short(value)}")
    if kind in ("vector", "inertia", "rod_inertia", "interval"):
        length = {"inertia": 3, "rod_inertia": 3, "interval": 2}.get(kind, spec.length)
        vals = _numbers(value, length, fail)
        if kind == "vector":
            for v in vals:
                _bounds(v, spec, fail)
        if kind == "interval":
            if not vals[0] < vals[1]:
                fail(f"expected [lower, upper] with lower < upper, got {short(value)}")
            for v in vals:
                _bounds(v, spec, fail)
        if kind == "inertia":
            if min(vals) <= 0:
                fail(f"principal moments of inertia must be > 0, got {vals}")
            _check_triangle(vals, fail)
        if kind == "rod_inertia":
            if min(vals[:2]) <= 0 or vals[2] < 0:
                fail(f"transverse moments must be > 0 and the axial one >= 0, got {vals}")
            _check_triangle(vals, fail)
        return vals
    if kind == "per_actuator":
        signed = spec.minimum is not None and spec.minimum < 0
        if isinstance(value, (list, tuple)):
            vals = _numbers(value, spec.length, fail)
            if min(vals) < 0 and not signed:
                fail(f"expected numbers >= 0, got {short(value)}")
            for v in vals:
                _bounds(v, spec, fail)
            return vals
        number = _number(value)
        if number is None or not math.isfinite(number) or (number < 0 and not signed):
            fail(f"expected a number {'' if signed else '>= 0 '}or one per actuator, got {short(value)}")
        _bounds(number, spec, fail)
        return number
    if kind == "points":
        if not isinstance(value, (list, tuple)) or (len(value) != spec.length if spec.length else not value):
            fail(f"expected a list of {spec.length or 'one or more'} points [x, y, z], got {short(value)}")
        rows = []
        for i, point in enumerate(value):
            rows.append(check_value(point, Field("vector", length=3, minimum=spec.minimum, maximum=spec.maximum,
                                                 unit=spec.unit), f"{where}[{i}]", file))
        return rows
    if kind == "gain":
        # a positive scalar, or one positive value per axis
        if isinstance(value, (list, tuple)):
            vals = _numbers(value, spec.length, fail)
            if min(vals) <= 0:
                fail(f"expected positive numbers, got {short(value)}")
            for v in vals:
                _bounds(v, spec, fail)
            return vals
        number = _number(value)
        if number is None or not math.isfinite(number) or not number > 0:
            fail(f"expected a positive finite number or a list of {spec.length}, got {short(value)}")
        _bounds(number, spec, fail)
        return number
    raise AssertionError(f"schema bug: unknown field kind {kind!r}")


def _numbers(value, length, fail):
    """Finite floats of a list of ``length`` numbers (any non-empty length when ``length`` is 0)."""
    if not isinstance(value, (list, tuple)) or (len(value) != length if length else not value):
        fail(f"expected a list of {length or 'one or more'} numbers, got {short(value)}")
    vals = [_number(v) for v in value]
    if not all(v is not None and math.isfinite(v) for v in vals):
        fail(f"expected finite numbers, got {short(value)}")
    return vals


def _bounds(number, spec, fail):
    if spec.minimum is not None and number < spec.minimum:
        fail(f"must be >= {spec.minimum:g}{_unit(spec)}, got {number:g}")
    if spec.maximum is not None and number > spec.maximum:
        fail(f"must be <= {spec.maximum:g}{_unit(spec)}, got {number:g}")


def _unit(spec):
    return f" {spec.unit}" if spec.unit else ""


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
        raise SpecError(f"expected a mapping, got {short(data)}", file=file, key=prefix or None)
    unknown = sorted((k for k in data if k not in schema), key=str)
    if unknown:
        key = f"{prefix}.{unknown[0]}" if prefix else str(unknown[0])
        raise UnknownKeyError(f"unknown key; allowed here: {sorted(schema)}", file=file, key=key)
    out = {}
    for key, sub in schema.items():
        where = f"{prefix}.{key}" if prefix else key
        if key not in data:
            if isinstance(sub, Field):
                if sub.required:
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
                out[key] = check_value(data[key], sub, where, file)
        else:
            out[key] = validate(data[key], sub, file=file, prefix=where)
    return out


def freeze(value):
    """Read-only copy of nested dicts and lists (mapping proxies and tuples)."""
    if isinstance(value, dict):
        return MappingProxyType({k: freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value):
    """Plain nested dicts and lists from :func:`freeze`'s result."""
    if isinstance(value, (MappingProxyType, dict)):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [thaw(v) for v in value]
    return value


# -- settings dataclasses -------------------------------------------------------
def setting(default, kind, doc="", *, key=None, **options):
    """A field of a :class:`Settings` dataclass: its default, its check and its YAML key.

    Parameters
    ----------
    default : object
        The default (``REQUIRED`` for none); lists are stored as tuples.
    kind : str
        A :class:`Field` kind.
    doc : str
        Meaning and unit.
    key : str, optional
        Dotted YAML key relative to the section (default: the field name), e.g.
        ``"singularity.threshold"`` for a flat ``singularity_threshold`` field.
    **options
        ``choices``, ``length``, ``minimum``, ``maximum``, ``unit``, ``per`` of :class:`Field`.
    """
    stored = tuple(default) if isinstance(default, list) else default
    fld = Field(kind, doc, default=default, **options)
    return dataclasses.field(default=stored, metadata={"field": fld, "key": key})


def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def refuse_misnamed(data, misnamed, fail):
    """Call ``fail(key, reason)`` for the first key of ``misnamed`` present in ``data``.

    Parameters
    ----------
    data : dict
        A parsed mapping; dotted keys of ``misnamed`` are looked up nested.
    misnamed : dict of str -> str
        Keys a user may reach for by habit, and what to give instead.
    fail : callable
        Raises.
    """
    for key, reason in misnamed.items():
        node = data
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                break
            node = node[part]
        else:
            fail(key, reason)


class Settings:
    """Base of the settings dataclasses (declare fields with :func:`setting`).

    Subclasses are ``@dataclasses.dataclass(frozen=True)``; override :meth:`check` for checks
    across fields (it raises :class:`~srspm_ctrl.errors.SpecError` with the key). ``MISNAMED``
    maps a key a user may reach for by habit (another component's name for another quantity) to
    what to give instead: such a key is refused with that explanation, not as merely unknown.
    """

    MISNAMED = {}

    @classmethod
    def _refuse_misnamed(cls, data, fail):
        refuse_misnamed(data, cls.MISNAMED, fail)

    @classmethod
    def _leaves(cls):
        """``(attribute, Field, dotted key)`` per field."""
        out = []
        for f in dataclasses.fields(cls):
            if "field" in f.metadata:
                out.append((f.name, f.metadata["field"], f.metadata["key"] or f.name))
        return out

    @classmethod
    def schema(cls):
        """The nested schema of the YAML section these settings are read from."""
        out = {}
        for _, fld, key in cls._leaves():
            *parents, leaf = key.split(".")
            node = out
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = fld
        return out

    @classmethod
    def from_dict(cls, data, *, file=None, prefix=""):
        """Settings from a parsed YAML section, validated (errors name ``file`` and the key)."""
        if isinstance(data, dict):
            def fail(key, reason):
                raise SpecError(reason, file=file, key=f"{prefix}.{key}" if prefix else key)

            cls._refuse_misnamed(data, fail)
        checked = validate({} if data is None else data, cls.schema(), file=file, prefix=prefix)
        values = {}
        for name, _, key in cls._leaves():
            node = checked
            for part in key.split("."):
                node = node[part]
            values[name] = _tuples(node)
        obj = cls(**values)
        obj.check(file=file, prefix=prefix)
        return obj

    @classmethod
    def from_options(cls, base=None, **options):
        """Settings from Python keywords over ``base`` (default: the defaults), checked like a file.

        Raises
        ------
        InputTypeError, InputError
            An unknown option, or a value the field refuses; the message names the argument.
        """
        if base is not None and not isinstance(base, cls):
            raise InputTypeError(f"expected {cls.__name__}, got {short(base)}", argument="settings")
        leaves = {name: fld for name, fld, _ in cls._leaves()}

        def fail(key, reason):
            raise InputError(reason, argument=key)

        cls._refuse_misnamed(options, fail)
        unknown = sorted(set(options) - set(leaves))
        if unknown:
            raise InputTypeError(f"unknown option; {cls.__name__} takes {sorted(leaves)}", argument=unknown[0])
        values = {} if base is None else {name: getattr(base, name) for name in leaves}
        for name, value in options.items():
            fld = leaves[name]
            if value is None and fld.default is None:
                values[name] = None
                continue
            try:
                values[name] = _tuples(check_value(list(value) if isinstance(value, tuple) else value, fld, name))
            except SpecError as exc:
                raise InputError(exc.reason, argument=name) from None
        missing = [name for name, fld in leaves.items() if name not in values and fld.required]
        if missing:
            raise InputTypeError("missing required option", argument=missing[0])
        obj = cls(**values)
        try:
            obj.check()
        except SpecError as exc:
            raise InputError(exc.reason, argument=exc.key) from None
        return obj

    def check(self, file=None, prefix=""):
        """Checks across fields; raise :class:`~srspm_ctrl.errors.SpecError` naming the key. Default: none."""

    def axis_count(self, per, model):
        """``(count, what one value is for)`` of a per-axis list of ``per`` (a :class:`Field`'s ``per``) for ``model``.

        ``"task"`` counts the model's task coordinates and ``"actuator"`` its actuators; a subclass whose
        fields name another ``per`` resolves it here.
        """
        if per == "task":
            return model.n_task, f"task coordinate ({', '.join(model.mechanism.task_names)})"
        if per == "actuator":
            return model.n_actuators, "actuator"
        raise AssertionError(f"schema bug: {type(self).__name__} does not resolve per={per!r}")

    def check_axis_counts(self, model, fail):
        """Call ``fail(key, reason)`` for the first per-axis list (a field with ``per``) whose length
        is neither 1 nor the count it has on ``model`` (:meth:`axis_count`)."""
        for name, fld, key in self._leaves():
            value = getattr(self, name)
            if fld.per and isinstance(value, (tuple, list)):
                count, what = self.axis_count(fld.per, model)
                if len(value) not in (1, count):
                    fail(key, f"expected one value or {count} (one per {what}), got {len(value)}")

    def key_of(self, name, prefix=""):
        """Dotted YAML key of the attribute ``name`` (for error messages)."""
        for attr, _, key in self._leaves():
            if attr == name:
                return f"{prefix}.{key}" if prefix else key
        return name

    def to_dict(self):
        """The nested YAML section these settings would be read from."""
        out = {}
        for name, _, key in self._leaves():
            *parents, leaf = key.split(".")
            node = out
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = thaw(getattr(self, name))
        return out
