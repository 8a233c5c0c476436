"""The file reference: every key of model, scenario and sweep files, generated from the package's schemas.

The same :class:`~srspm_ctrl.spec.schema.Field` objects that validate the files give each key's type,
bounds, unit, default and meaning, so the reference cannot drift from what ``validate`` accepts.
``docs/reference/files.md`` in the repository is :func:`render`'s output (``python
tools/file_reference.py`` rewrites it; a test fails when it is stale). Only the built-in mechanism
families, scenario kinds, controllers and trajectory types are listed: a plug-in documents its own.
"""

from .plugins import controllers, mechanisms, scenario_kinds, trajectories
from .scenarios.base import HEADER
from .spec.actuators import ACTUATORS_SCHEMA
from .spec.bodies import BODY_SCHEMA
from .spec.model_spec import MODEL_SCHEMA_HEADER
from .spec.schema import REQUIRED, Field
from .studies.sweep_spec import _DISTRIBUTION_SCHEMA, SWEEP_SCHEMA

__all__ = ["render", "table"]

_INTRO = """# Model, scenario and study files

Every key a file may hold, generated from the package's own schemas (the same objects that
validate the files): types, bounds, units, defaults and meanings. Keys are dotted where a file
nests them (`controller.kp` is `kp` inside `controller:`). `srspm-ctrl validate FILE` checks a
model, scenario or sweep file against them; numbers are read as YAML 1.2 reads them (`2.5e4` and
`1.0e5` are both numbers). This page is generated (`python tools/file_reference.py`); a test fails
when it is stale.
"""

_KINDS = {"positive": "number > 0", "nonnegative": "number >= 0", "real": "number", "int": "integer",
          "bool": "true or false", "string": "text (one line)", "text": "text", "list": "list", "mapping": "mapping",
          "choice": "one of", "vector": "list of numbers", "interval": "[lower, upper]",
          "inertia": "3 principal moments", "rod_inertia": "3 moments (axial may be 0)",
          "gain": "number > 0 or one per axis", "points": "list of [x, y, z] points",
          "per_actuator": "number >= 0 or one per actuator",
          "any": "see the meaning"}


_PER = {"task": "task coordinate", "actuator": "actuator",
        "pd": "axis of the PD: actuator or task coordinate, by `space`"}


def _cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def _type(field):
    text = _KINDS.get(field.kind, field.kind)
    if field.kind == "choice":
        text += " " + ", ".join(f"`{c}`" for c in field.choices)
    if field.length and field.kind in ("vector", "gain", "points"):
        text += f" ({field.length})"
    elif field.per:
        text = f"{text.removesuffix(' or one per axis')} or one per {_PER.get(field.per, field.per)}"
    bounds = []
    if field.minimum is not None and field.kind not in ("positive", "nonnegative"):
        bounds.append(f">= {field.minimum:g}")
    if field.maximum is not None:
        bounds.append(f"<= {field.maximum:g}")
    if bounds:
        text += ", " + " and ".join(bounds)
    if field.unit:
        text += f" [{field.unit}]"
    return text


def _default(field):
    if field.default is REQUIRED:
        return "**required**"
    if field.default is None:
        return "none"
    if field.default == {} or field.default == []:
        return "empty"
    return f"`{field.default}`"


def _rows(schema, prefix=""):
    for key, sub in schema.items():
        name = f"{prefix}{key}"
        if isinstance(sub, Field):
            yield name, sub
        elif isinstance(sub, dict):
            yield from _rows(sub, f"{name}.")


def table(schema, prefix=""):
    """A Markdown table of every key of ``schema`` (dotted under ``prefix``)."""
    lines = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for name, field in _rows(schema, prefix):
        lines.append(f"| `{name}` | {_cell(_type(field))} | {_cell(_default(field))} | {_cell(field.doc)} |")
    return "\n".join(lines)


def render():
    """The whole reference page (Markdown)."""
    out = [_INTRO, "## Model files", "", "Every model file has the common keys, then its mechanism family's.", "",
           table(MODEL_SCHEMA_HEADER), "",
           "Any model may add the drives (`actuators`, absent: ideal force or torque sources) and the inertial "
           "parameters of named bodies (`bodies.NAME`, e.g. `bodies.platform`: a payload, identified numbers).", "",
           table(ACTUATORS_SCHEMA), "", table(BODY_SCHEMA, "bodies.NAME."), ""]
    for name in mechanisms.builtin_names():
        family = mechanisms.get(name)
        out += [f"### Mechanism `{name}`", "", (getattr(family, "__doc__", "") or "").strip().split("\n")[0], "",
                table(family.schema), ""]
    out += ["## Scenario files", "", "Every scenario has these keys, then its kind's.", "", table(HEADER), ""]
    for name in scenario_kinds.builtin_names():
        kind = scenario_kinds.get(name)
        out += [f"### Kind `{name}`", "", (type(kind).__doc__ or "").strip().split("\n")[0], "", table(kind.schema),
                ""]
    out += ["## Controllers (`controller:` of a tracking scenario)", "",
            "`type` names the controller (default `computed_torque`); its settings follow.", ""]
    for name in controllers.builtin_names():
        cls = controllers.get(name)
        out += [f"### `type: {name}`", "", (cls.__doc__ or "").strip().split("\n")[0], "",
                table(cls.Settings.schema(), "controller."), ""]
    out += ["## Trajectories (`trajectory:`)", ""]
    for name in trajectories.builtin_names():
        kind = trajectories.get(name)
        out += [f"### `type: {name}`", "", (type(kind).__doc__ or "").strip().split("\n")[0], "",
                table(kind.schema, "trajectory."), ""]
    out += ["## Sweep files (`srspm-ctrl sweep`)", "", table(SWEEP_SCHEMA), "",
            "Each `random.keys` entry:", "", table(_DISTRIBUTION_SCHEMA), ""]
    return "\n".join(out)
