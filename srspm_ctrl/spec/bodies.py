"""The ``bodies`` section of a model file: one body's inertial parameters given directly.

A mechanism family builds its bodies from its own keys (a leg's mass, its COM distance along the
leg, principal moments). A real machine is not so regular: a payload bolted off-centre, one leg
with a heavier cable chain, numbers identified from logs. The section gives any body, by the name
the model calls it (``platform``, ``cylinder3``, ...), any of

- ``mass`` [kg];
- ``com``: the COM [m] from the body's origin (the joint it hangs from; the platform's centre), in
  body axes;
- ``inertia``: the six entries ``[xx, xy, xz, yy, yz, zz]`` of the inertia tensor about the COM in
  body axes [kg m^2], positive definite with principal moments that satisfy the triangle
  inequality.

What is not given keeps the family's value. The names are checked against the model's bodies when
it is built (:func:`check_body_names`).
"""

import numpy as np

from ..errors import SpecError, short
from .schema import Field, validate

__all__ = ["BODIES_SCHEMA", "BODY_SCHEMA", "check_bodies", "check_body_names", "inertia_tensor"]

BODIES_SCHEMA = {
    "bodies": Field("mapping", "inertial parameters of named bodies, each {mass, com, inertia} (models/README.md)",
                    default=None),
}

BODY_SCHEMA = {
    "mass": Field("positive", "mass [kg]", default=None, maximum=1e6, unit="kg"),
    "com": Field("vector", "COM from the body's origin, body axes [m]", default=None, length=3, minimum=-100.0,
                 maximum=100.0),
    "inertia": Field("vector", "inertia about the COM, body axes, [xx, xy, xz, yy, yz, zz] [kg m^2]", default=None,
                     length=6, minimum=-1e6, maximum=1e6),
}


def inertia_tensor(entries):
    """The symmetric (3, 3) tensor of the six entries ``[xx, xy, xz, yy, yz, zz]``."""
    xx, xy, xz, yy, yz, zz = entries
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


def check_bodies(params, file=None):
    """Validate the ``bodies`` section in place: each entry by ``BODY_SCHEMA``, each inertia physical.

    Raises
    ------
    SpecError
        Naming ``bodies.NAME.KEY``.
    """
    section = params.get("bodies")
    if section is None:
        return
    checked = {}
    for name, entry in section.items():
        where = f"bodies.{name}"
        if not isinstance(entry, dict):
            raise SpecError(f"expected a mapping of mass, com and inertia, got {short(entry)}", file=file, key=where)
        entry = validate(entry, BODY_SCHEMA, file=file, prefix=where)
        if entry["inertia"] is not None:
            moments = np.linalg.eigvalsh(inertia_tensor(entry["inertia"]))
            a, b, c = moments
            if a <= 0 or a + b < c * (1 - 1e-9):
                raise SpecError(f"principal moments {short(moments.tolist())} are not those of a body (positive, "
                                "each at most the sum of the other two)", file=file, key=f"{where}.inertia")
        checked[str(name)] = entry
    params["bodies"] = checked


def check_body_names(spec, names):
    """Refuse a ``bodies`` entry the model has no body of (SpecError naming it and listing the bodies)."""
    section = spec.params.get("bodies")
    for name in section or ():
        if name not in names:
            raise SpecError(f"this model has no body {name!r}; its bodies: {', '.join(names)}", file=spec.file,
                            key=f"bodies.{name}")
