"""Mechanism families: each module says where its bodies are and what its loop closures are.

A mechanism module defines

- ``SCHEMA``: the parameters of its model files (see :mod:`srspm_ctrl.spec`);
- ``check(params, file)``: cross-field checks beyond the schema (may be a no-op);
- ``build(spec) -> Mechanism``: bodies and loop closures as SX expressions of ``q_e``.

A new mechanism is one new module registered in :data:`MECHANISMS`.
"""

import importlib
from dataclasses import dataclass
from typing import Callable, Optional

import casadi as ca
import numpy as np

from ..geometry import semi_regular_hexagon
from ..spec import Field

__all__ = [
    "Mechanism",
    "MECHANISMS",
    "get_mechanism",
    "leg_attachments",
    "HEXAGONS_SCHEMA",
    "check_pair_angles",
    "hexapod_coordinates",
    "platform_body",
]

# base and platform of every semi-regular hexagonal manipulator (SPEC.md section 1)
HEXAGONS_SCHEMA = {
    "base": {
        "radius": Field("positive", "base circumscribed radius r_b [m]"),
        "pair_angle": Field("positive", "angle between the vertices of a base pair gamma_b [rad]"),
    },
    "platform": {
        "radius": Field("positive", "platform circumscribed radius r_t [m]"),
        "pair_angle": Field("positive", "angle between the vertices of a platform pair gamma_t [rad]"),
        "mass": Field("positive", "platform mass [kg]"),
        "inertia": Field("inertia", "platform principal inertia about its centre (xx, yy, zz) [kg m^2]"),
    },
}


def check_pair_angles(params, file=None):
    """Pair angles must leave three distinct pairs of vertices on each hexagon."""
    from ..errors import SpecError

    for part in ("base", "platform"):
        if params[part]["pair_angle"] >= 2 * np.pi / 3:
            raise SpecError("pair angle must be < 2 pi / 3", file=file, key=f"{part}.pair_angle")

MECHANISMS = {"ups": "srspm_ctrl.mechanisms.ups", "rss": "srspm_ctrl.mechanisms.rss"}


def get_mechanism(name):
    """The module of a mechanism family by key (``ups``, ``rss``)."""
    if name not in MECHANISMS:
        raise KeyError(f"unknown mechanism {name!r}; known: {sorted(MECHANISMS)}")
    return importlib.import_module(MECHANISMS[name])


@dataclass(frozen=True)
class Mechanism:
    """A mechanism in extended coordinates, ready for the generic engine.

    Attributes
    ----------
    q : (n,) SX
        Symbol of the extended coordinates.
    coordinate_names : tuple of str
        One name per coordinate.
    task, actuators, passive : (6,), (6,), (n-12,) int arrays
        Indices into ``q`` of the task pose, the actuated and the passive coordinates.
    bodies : tuple of Body
        Rigid bodies as expressions of ``q``.
    constraints : (m,) SX
        Loop-closure residuals ``eta(q)`` [m].
    inverse_kinematics : callable
        ``x (6,) SX -> q_e (n,) SX``, closed form.
    reach : callable
        ``x (6,) SX -> (legs,) SX`` margins, all > 0 exactly when the pose is reachable.
    skeleton : callable
        ``q_e (n,) SX -> dict`` of named ``(k, 3)`` point arrays for drawing.
    actuator_unit : str
        Unit of the actuator effort ``tau``: ``"N"`` or ``"N m"``.
    actuator_kind : str
        ``"prismatic"`` or ``"revolute"``.
    """

    name: str
    q: ca.SX
    coordinate_names: tuple
    task: np.ndarray
    actuators: np.ndarray
    passive: np.ndarray
    bodies: tuple
    constraints: ca.SX
    inverse_kinematics: Callable
    reach: Callable
    skeleton: Callable
    actuator_unit: str
    actuator_kind: str
    gravity: float = 9.81
    reach_message: Optional[str] = None


def hexapod_coordinates(actuator):
    """Symbol and names of ``q_e = [x (6), <actuator> (6), phi (6), psi (6)]`` of a six-legged mechanism.

    Parameters
    ----------
    actuator : str
        Name stem of the actuator coordinates, e.g. ``"l"`` or ``"theta"``.

    Returns
    -------
    q : (24,) SX
    names : tuple of str
    """
    names = ["x", "y", "z", "c1", "c2", "c3"] + [f"{stem}{i}" for stem in (actuator, "phi", "psi") for i in range(1, 7)]
    return ca.SX.sym("q_e", 24), tuple(names)


def platform_body(spec, q):
    """The moving platform: COM at its centre ``q[0:3]``, orientation ``R(q[3:6])``."""
    from ..geometry import gibbs_rate_matrix, rodrigues_matrix
    from ..lagrangian import Body

    rates = ca.SX(3, q.numel())
    rates[:, 3:6] = gibbs_rate_matrix(q[3:6])
    return Body("platform", spec.value("platform", "mass"), np.diag(spec.array("platform", "inertia")),
                q[0:3], rodrigues_matrix(q[3:6]), rates)


def leg_attachments(spec):
    """Base vertices ``b_i`` (world) and platform vertices ``a_li`` (platform frame) per leg.

    SPEC.md section 1: base hexagon with offset 0, platform with offset pi/3;
    leg i joins base vertex i to the platform vertex nearest to it in the
    adjacent pair, i.e. platform vertex i - 1 (cyclically).

    Returns
    -------
    base : (6, 3) ndarray [m]
    platform : (6, 3) ndarray [m]
    """
    base = semi_regular_hexagon(spec.value("base", "radius"), spec.value("base", "pair_angle"), 0.0)
    top = semi_regular_hexagon(
        spec.value("platform", "radius"), spec.value("platform", "pair_angle"), np.pi / 3
    )
    return base, np.roll(top, 1, axis=0)
