"""The 6-PUS hexapod: sliders on rails, universal joints, fixed-length rods, spherical joints.

``q_e = [x (6), h (6), phi (6), psi (6)]``: task pose, slider travels along the rails (actuated,
[m] from the base points along each rail's unit direction ``r_i``: vertical unless the file gives
``slider.rails``), and the rod directions ``u_i = R_y(phi_i) R_x(psi_i) e_z`` of the
universal joints on the sliders (``phi`` about the world y axis, then ``psi`` about the rotated x).
The universal joint fixes the rod's spin, so the rods' axial inertia is part of the model.
Loop closure per leg: ``p + R(c) a_li - (b_i + h_i r_i + l_rod,i u_i) = 0`` (rod lengths one for
every leg, or ``rod.lengths`` leg by leg). Two sliders on one rail are refused.

Per leg two bodies: the slider (translating along its rail, so only its mass counts) and the rod
(centre of mass ``com`` along the rod from the slider joint).
"""

import casadi as ca
import numpy as np

from ..core.geometry import rodrigues_matrix, rotation_chain
from ..errors import SpecError
from ..spec.schema import Field
from .base import Body, MechanismFamily
from .attachments import COINCIDENT, attachment_points, check_per_leg, directions, per_leg, per_leg_field
from .hexapod import (HEXAGONS_SCHEMA, HEXAPOD_LAYOUT, POSE_SCHEMA, axial_com, check_attachments, check_pose_keys,
                      hexapod_coordinates, hexapod_geometry, hexapod_limits, hexapod_mechanism, leg_attachments,
                      leg_vectors, limits_schema, platform_body, platform_vertices)

__all__ = ["PUS", "MECHANISM"]

_VERTICAL = np.tile([0.0, 0.0, 1.0], (6, 1))


def _rails(slider, file=None):
    """Unit rail directions (6, 3) of the ``slider`` section (``rails``, default vertical)."""
    rows = slider.get("rails")
    return _VERTICAL if rows is None else directions(rows, file=file, key="slider.rails")


def _rail_vectors(spec):
    """The unit rail directions of a validated spec, six (3,) DM."""
    return [ca.DM(r) for r in _rails(spec.value("slider"))]


def _slider_legs(x, base, top, rails, rod_len, branch):
    """Per leg: ``(h, rod vector a_i - s_i, l_rod^2 - distance from the rail^2)`` by the closed-form IK.

    ``base``, ``top`` (6, 3) and ``rod_len`` (6) are numbers, or SX (kinematic calibration).
    """
    out = []
    for i, d in enumerate(leg_vectors(x, base, top)):
        along = ca.dot(d, rails[i])
        across = d - along * rails[i]
        slack = rod_len[i]**2 - ca.dot(across, across)
        h = along - branch * ca.sqrt(slack)
        out.append((h, d - h * rails[i], slack))
    return out


class PUS(MechanismFamily):
    """6-PUS: actuated sliders on rails at the base points (vertical by default), rods of fixed length to the platform."""

    name = "pus"
    schema = {
        **HEXAGONS_SCHEMA,
        "slider": {
            "mass": Field("positive", "slider mass [kg] (it translates along its rail only)", unit="kg"),
            "length": Field("positive", "rail length from the base point along the rail [m] (drawing; the travel "
                                        "is limits.actuator)", unit="m"),
            "rails": Field("points", "each leg's rail direction [x, y, z] in the base frame, any length (default "
                                     "vertical, [0, 0, 1])", default=None, length=6, minimum=-100.0, maximum=100.0),
        },
        "rod": {
            "mass": Field("positive", "rod mass [kg]", unit="kg"),
            "length": Field("positive", "rod length between its joints [m] (or lengths, leg by leg)", default=None,
                            unit="m"),
            "lengths": per_leg_field("rod length"),
            "com": Field("nonnegative", "rod COM distance from the slider joint along the rod [m]", unit="m"),
            "inertia": Field("inertia", "rod principal inertia about its COM in rod axes (xx, yy, axial) [kg m^2]"),
        },
        "ik_branch": Field("choice", "IK root: +1 the slider behind its platform point along the rail (on "
                                     "vertical rails: below it, the rod pointing up), -1 beyond it", default=1,
                           choices=(1, -1)),
        **POSE_SCHEMA,
        **limits_schema("slider height range along the rail [lower, upper] [m] above the base vertex", {
            "base_cone": "largest angle between a rod and its rail at the slider's universal joint",
            "platform_cone": "largest angle between a rod and the platform normal at its spherical joint",
        }),
    }

    def check(self, params, file=None):
        check_attachments(params, file)
        check_per_leg(params, "rod", "length", "lengths", file)
        base, rails = attachment_points(params["base"], "base"), _rails(params["slider"], file)
        for i in range(6):
            for j in range(i + 1, 6):
                offset = base[j] - base[i]
                if (np.linalg.norm(np.cross(rails[i], rails[j])) < 1e-9
                        and np.linalg.norm(offset - (offset @ rails[i]) * rails[i]) < COINCIDENT):
                    raise SpecError(f"legs {i + 1} and {j + 1} would slide on one rail (their base points and rail "
                                    "directions put them on one line)", file=file, key="base.points")
        check_pose_keys(params, file)

    def geometry(self, spec):
        """Both sets of attachment points and the rod lengths (the rails stay as drawn; the sliders' zeros are
        the encoders' offsets)."""
        return hexapod_geometry(spec, "rod")

    def actuator_positions(self, spec, x, geometry):
        """Slider travels along the rails [m] by the closed-form IK, its branch ``ik_branch``."""
        rails = _rail_vectors(spec)
        legs = _slider_legs(x, geometry["base.points"], geometry["platform.points"], rails,
                            ca.vec(geometry["rod.lengths"]), spec.value("ik_branch"))
        return ca.vertcat(*[h for h, _, _ in legs])

    def build(self, spec):
        """Bodies and loop closures of a 6-PUS hexapod as SX expressions of ``q_e``."""
        base, top = leg_attachments(spec)
        rails = _rail_vectors(spec)
        rod_len, com = per_leg(spec, "rod", "length", "lengths"), spec.value("rod", "com")
        branch = spec.value("ik_branch")
        q, names = hexapod_coordinates("h")
        coordinates = HEXAPOD_LAYOUT
        height, phi, psi = (coordinates.get(q, part) for part in ("actuators", "phi", "psi"))
        platform = platform_body(spec, q)
        p, rot_platform = platform.position, platform.rotation
        bodies = [platform]
        closures = []
        no_rotation = ca.SX(3, q.numel())
        for i in range(6):
            joint = ca.DM(base[i]) + height[i] * rails[i]
            rot_rod, rod_rates = rotation_chain(q, [("y", phi[i]), ("x", psi[i])])
            bodies.append(Body(f"slider{i + 1}", spec.value("slider", "mass"), np.zeros((3, 3)), joint,
                               ca.SX.eye(3), no_rotation, origin=joint, com=np.zeros(3)))
            bodies.append(Body(f"rod{i + 1}", spec.value("rod", "mass"), spec.diag("rod", "inertia"),
                               joint + com * rot_rod[:, 2], rot_rod, rod_rates, origin=joint, com=axial_com(com)))
            closures.append(p + rot_platform @ ca.DM(top[i]) - joint - rod_len[i] * rot_rod[:, 2])

        def _legs(x):
            return _slider_legs(x, base, top, rails, rod_len, branch)

        def inverse_kinematics(x):
            hs, phis, psis = [], [], []
            for i, (h, rod, _) in enumerate(_legs(x)):
                u = rod / rod_len[i]
                hs.append(h)
                psis.append(-ca.asin(u[1]))
                phis.append(ca.atan2(u[0], u[2]))
            return ca.vertcat(x, *hs, *phis, *psis)

        def reach(x):
            # the rod reaches the platform vertex from the rail while the vertex is nearer than l_rod
            return ca.vertcat(*[slack / rod_len[i]**2 for i, (_, _, slack) in enumerate(_legs(x))])

        def limits(x):
            legs = _legs(x)
            normal = rodrigues_matrix(x[3:6])[:, 2]
            return hexapod_limits(spec, [h for h, _, _ in legs], "slider height", "m", {
                "base_cone": ("slider joint", [(rod, rails[i]) for i, (_, rod, _) in enumerate(legs)]),
                "platform_cone": ("platform joint", [(rod, normal) for _, rod, _ in legs]),
            })

        def skeleton(qe):
            return {
                "base": ca.DM(base),
                "slider": ca.horzcat(*[ca.DM(base[i]) + coordinates.get(qe, "actuators")[i] * rails[i]
                                        for i in range(6)]).T,
                "platform": ca.horzcat(*platform_vertices(qe, top)).T,
            }

        return hexapod_mechanism(
            spec, q, names, bodies, closures, inverse_kinematics=inverse_kinematics, reach=reach, limits=limits,
            skeleton=skeleton, actuator_unit="N", actuator_kind="prismatic",
            reach_message="the platform vertex is farther from the rail than the rod's length",
        )


MECHANISM = PUS()
