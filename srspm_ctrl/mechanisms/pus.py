"""The 6-PUS hexapod: sliders on vertical rails, universal joints, fixed-length rods, spherical joints.

``q_e = [x (6), h (6), phi (6), psi (6)]``: task pose, slider heights along the rails (actuated,
[m] above the base vertices), and the rod directions ``u_i = R_y(phi_i) R_x(psi_i) e_z`` of the
universal joints on the sliders (``phi`` about the world y axis, then ``psi`` about the rotated x).
The universal joint fixes the rod's spin, so the rods' axial inertia is part of the model.
Loop closure per leg: ``p + R(c) a_li - (b_i + h_i e_z + l_rod u_i) = 0``.

Per leg two bodies: the slider (translating along its rail, so only its mass counts) and the rod
(centre of mass ``com`` along the rod from the slider joint).
"""

import casadi as ca
import numpy as np

from ..core.geometry import rodrigues_matrix, rotation_chain
from ..spec.schema import Field
from .base import Body, MechanismFamily
from .hexapod import (HEXAGONS_SCHEMA, HEXAPOD_LAYOUT, POSE_SCHEMA, axial_com, check_pair_angles, check_pose_keys,
                      hexapod_coordinates, hexapod_limits, hexapod_mechanism, leg_attachments, limits_schema,
                      platform_body, platform_vertices)

__all__ = ["PUS", "MECHANISM"]

_UP = ca.DM([0.0, 0.0, 1.0])


class PUS(MechanismFamily):
    """6-PUS: actuated sliders on vertical rails at the base vertices, rods of fixed length to the platform."""

    name = "pus"
    schema = {
        **HEXAGONS_SCHEMA,
        "slider": {
            "mass": Field("positive", "slider mass [kg] (it translates along its rail only)", unit="kg"),
            "length": Field("positive", "rail length from the base vertex upwards [m] (documentation; the travel "
                                        "is limits.actuator)", unit="m"),
        },
        "rod": {
            "mass": Field("positive", "rod mass [kg]", unit="kg"),
            "length": Field("positive", "rod length between its joints [m]", unit="m"),
            "com": Field("nonnegative", "rod COM distance from the slider joint along the rod [m]", unit="m"),
            "inertia": Field("inertia", "rod principal inertia about its COM in rod axes (xx, yy, axial) [kg m^2]"),
        },
        "ik_branch": Field("choice", "IK root: +1 the slider below its platform vertex (rod pointing up), "
                                     "-1 above", default=1, choices=(1, -1)),
        **POSE_SCHEMA,
        **limits_schema("slider height range along the rail [lower, upper] [m] above the base vertex", {
            "base_cone": "largest angle between a rod and its rail at the slider's universal joint",
            "platform_cone": "largest angle between a rod and the platform normal at its spherical joint",
        }),
    }

    def check(self, params, file=None):
        check_pair_angles(params, file)
        check_pose_keys(params, file)

    def build(self, spec):
        """Bodies and loop closures of a 6-PUS hexapod as SX expressions of ``q_e``."""
        base, top = leg_attachments(spec)
        l_rod, com = spec.value("rod", "length"), spec.value("rod", "com")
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
            joint = ca.DM(base[i]) + height[i] * _UP
            rot_rod, rod_rates = rotation_chain(q, [("y", phi[i]), ("x", psi[i])])
            bodies.append(Body(f"slider{i + 1}", spec.value("slider", "mass"), np.zeros((3, 3)), joint,
                               ca.SX.eye(3), no_rotation, origin=joint, com=np.zeros(3)))
            bodies.append(Body(f"rod{i + 1}", spec.value("rod", "mass"), spec.diag("rod", "inertia"),
                               joint + com * rot_rod[:, 2], rot_rod, rod_rates, origin=joint, com=axial_com(com)))
            closures.append(p + rot_platform @ ca.DM(top[i]) - joint - l_rod * rot_rod[:, 2])

        def _legs(x):
            """Per leg: ``(h, rod vector a_i - s_i, l_rod^2 - horizontal distance^2)`` by the closed-form IK."""
            rot = rodrigues_matrix(x[3:6])
            out = []
            for i in range(6):
                d = x[0:3] + rot @ ca.DM(top[i]) - ca.DM(base[i])
                slack = l_rod**2 - d[0] ** 2 - d[1] ** 2
                h = d[2] - branch * ca.sqrt(slack)
                out.append((h, d - h * _UP, slack))
            return out

        def inverse_kinematics(x):
            hs, phis, psis = [], [], []
            for h, rod, _ in _legs(x):
                u = rod / l_rod
                hs.append(h)
                psis.append(-ca.asin(u[1]))
                phis.append(ca.atan2(u[0], u[2]))
            return ca.vertcat(x, *hs, *phis, *psis)

        def reach(x):
            # the rod reaches the platform vertex from the rail while the vertex is nearer than l_rod
            return ca.vertcat(*[slack / l_rod**2 for _, _, slack in _legs(x)])

        def limits(x):
            legs = _legs(x)
            normal = rodrigues_matrix(x[3:6])[:, 2]
            return hexapod_limits(spec, [h for h, _, _ in legs], "slider height", "m", {
                "base_cone": ("slider joint", [(rod, _UP) for _, rod, _ in legs]),
                "platform_cone": ("platform joint", [(rod, normal) for _, rod, _ in legs]),
            })

        def skeleton(qe):
            return {
                "base": ca.DM(base),
                "slider": ca.horzcat(*[ca.DM(base[i]) + coordinates.get(qe, "actuators")[i] * _UP for i in range(6)]).T,
                "platform": ca.horzcat(*platform_vertices(qe, top)).T,
            }

        return hexapod_mechanism(
            spec, q, names, bodies, closures, inverse_kinematics=inverse_kinematics, reach=reach, limits=limits,
            skeleton=skeleton, actuator_unit="N", actuator_kind="prismatic",
            reach_message="the platform vertex is farther from the rail than the rod's length",
        )


MECHANISM = PUS()
