"""The 6-RSS manipulator (docs/conventions.md).

``q_e = [x (6), theta (6), phi (6), psi (6)]``: task pose, crank angles (actuated revolutes
at the base vertices, axes tangent to the base circle), and the rod directions
``u_i = R_y(phi_i) R_x(psi_i) e_z`` in world axes. The S-S rod's spin about its own axis is
an idle freedom and is left out: its axial inertia must be zero in the model file (exact for
an axisymmetric rod that does not spin). Loop closure per leg:
``p + R(c) a_li - (s_i + l_rod u_i) = 0`` with the crank tip ``s_i``.
"""

import casadi as ca
import numpy as np

from ..core.geometry import rodrigues_matrix, rot_x, rotation_chain
from ..errors import SpecError
from ..spec.schema import Field
from .base import Body, MechanismFamily
from .hexapod import (HEXAGONS_SCHEMA, HEXAPOD_LAYOUT, POSE_SCHEMA, axial_com, check_pair_angles, check_pose_keys,
                      hexapod_coordinates, hexapod_limits, hexapod_mechanism, leg_attachments, limits_schema,
                      platform_body, platform_vertices)

__all__ = ["RSS", "MECHANISM", "crank_frames"]


def _link(what, inertia_kind, inertia_doc):
    return {
        "mass": Field("positive", f"{what} mass [kg]", unit="kg"),
        "length": Field("positive", f"{what} length [m]", unit="m"),
        "com": Field("nonnegative", f"{what} COM distance from its inner joint along the link [m]", unit="m"),
        "inertia": Field(inertia_kind, inertia_doc),
    }


def crank_frames(base):
    """Zero-angle crank frames ``[e_i, e_z x e_i, e_z]`` (6 of (3, 3)) for base vertices (6, 3)."""
    frames = []
    for b in base:
        alpha = np.arctan2(b[1], b[0])
        e = np.array([-np.sin(alpha), np.cos(alpha), 0.0])
        frames.append(np.column_stack([e, np.cross([0.0, 0.0, 1.0], e), [0.0, 0.0, 1.0]]))
    return frames


class RSS(MechanismFamily):
    """6-RSS: revolute cranks at the base, spherical-spherical rods to the platform."""

    name = "rss"
    schema = {
        **HEXAGONS_SCHEMA,
        "crank": _link("crank (actuated link at b_i)", "inertia",
                       "crank principal inertia about its COM in crank axes (xx, yy, zz) [kg m^2]"),
        "rod": _link("rod (S-S link from the crank tip)", "rod_inertia",
                     "rod inertia about its COM (xx, yy, axial); the axial moment must be 0 [kg m^2]"),
        "ik_branch": Field("choice", "IK root: +1 the crank tilted outwards, -1 the other", default=1, choices=(1, -1)),
        **POSE_SCHEMA,
        **limits_schema("crank angle range [lower, upper] [rad], 0 = crank straight up, > 0 tilted outwards", {
            "tip_cone": "largest angle between a rod and its crank at the crank-tip spherical joint",
            "platform_cone": "largest angle between a rod and the platform normal at its spherical joint",
        }),
    }

    def check(self, params, file=None):
        """The rod's spin is left out of the model, so its axial inertia must be zero."""
        if params["rod"]["inertia"][2] != 0.0:
            raise SpecError("the S-S rod's spin is not modelled: its axial inertia must be 0",
                            file=file, key="rod.inertia")
        check_pair_angles(params, file)
        check_pose_keys(params, file)

    def build(self, spec):
        """Bodies and loop closures of a 6-RSS manipulator as SX expressions of ``q_e``."""
        base, top = leg_attachments(spec)
        frames = crank_frames(base)
        l_crank, l_rod = spec.value("crank", "length"), spec.value("rod", "length")
        branch = spec.value("ik_branch")
        q, names = hexapod_coordinates("theta")
        coordinates = HEXAPOD_LAYOUT
        theta, phi, psi = (coordinates.get(q, part) for part in ("actuators", "phi", "psi"))
        platform = platform_body(spec, q)
        p, rot_platform = platform.position, platform.rotation
        bodies = [platform]
        closures = []
        for i in range(6):
            rot_crank, crank_rates = rotation_chain(q, [("x", theta[i])], prefix=frames[i])
            b = ca.DM(base[i])
            tip = b + l_crank * rot_crank[:, 2]
            rot_rod, rod_rates = rotation_chain(q, [("y", phi[i]), ("x", psi[i])])
            bodies.append(Body(f"crank{i + 1}", spec.value("crank", "mass"), spec.diag("crank", "inertia"),
                               b + spec.value("crank", "com") * rot_crank[:, 2], rot_crank, crank_rates,
                               origin=b, com=axial_com(spec.value("crank", "com"))))
            bodies.append(Body(f"rod{i + 1}", spec.value("rod", "mass"), spec.diag("rod", "inertia"),
                               tip + spec.value("rod", "com") * rot_rod[:, 2], rot_rod, rod_rates,
                               origin=tip, com=axial_com(spec.value("rod", "com"))))
            closures.append(p + rot_platform @ ca.DM(top[i]) - tip - l_rod * rot_rod[:, 2])

        def _legs(x):
            """Per leg: (w = a_i - b_i, A, B, C) of A sin(theta) + B cos(theta) = C."""
            rot = rodrigues_matrix(x[3:6])
            out = []
            for i in range(6):
                w = x[0:3] + rot @ ca.DM(top[i]) - ca.DM(base[i])
                outward = ca.DM(-frames[i][:, 1])
                coef_a, coef_b = ca.dot(w, outward), w[2]
                coef_c = (ca.dot(w, w) + l_crank**2 - l_rod**2) / (2 * l_crank)
                out.append((w, coef_a, coef_b, coef_c))
            return out

        def _crank_and_rod(x):
            """Per leg: (theta, crank direction, rod vector a_i - s_i) by the closed-form IK."""
            out = []
            for i, (w, coef_a, coef_b, coef_c) in enumerate(_legs(x)):
                rho = ca.sqrt(coef_a**2 + coef_b**2)
                th = ca.atan2(coef_a, coef_b) + branch * ca.acos(coef_c / rho)
                crank = (ca.DM(frames[i]) @ rot_x(th))[:, 2]
                out.append((th, crank, w - l_crank * crank))
            return out

        def inverse_kinematics(x):
            # |a_i - s_i(theta)| = l_rod  <=>  A sin(theta) + B cos(theta) = C: two roots, the branch picks one
            thetas, phis, psis = [], [], []
            for th, _, rod in _crank_and_rod(x):
                u = rod / l_rod
                thetas.append(th)
                psis.append(-ca.asin(u[1]))
                phis.append(ca.atan2(u[0], u[2]))
            return ca.vertcat(x, *thetas, *phis, *psis)

        def reach(x):
            # rho^2 - C^2 > 0: the rod can close the loop at two crank angles
            return ca.vertcat(*[coef_a**2 + coef_b**2 - coef_c**2 for _, coef_a, coef_b, coef_c in _legs(x)])

        def limits(x):
            legs = _crank_and_rod(x)
            normal = rodrigues_matrix(x[3:6])[:, 2]
            return hexapod_limits(spec, [th for th, _, _ in legs], "crank angle", "rad", {
                "tip_cone": ("crank-tip joint", [(rod, crank) for _, crank, rod in legs]),
                "platform_cone": ("platform joint", [(rod, normal) for _, _, rod in legs]),
            })

        def skeleton(qe):
            cranks = coordinates.get(qe, "actuators")
            tips = [ca.DM(base[i]) + l_crank * (ca.DM(frames[i]) @ rot_x(cranks[i]))[:, 2] for i in range(6)]
            return {
                "base": ca.DM(base),
                "crank_tip": ca.horzcat(*tips).T,
                "platform": ca.horzcat(*platform_vertices(qe, top)).T,
            }

        return hexapod_mechanism(
            spec, q, names, bodies, closures, inverse_kinematics=inverse_kinematics, reach=reach, limits=limits,
            skeleton=skeleton, actuator_unit="N m", actuator_kind="revolute",
            reach_message="the rod cannot reach the platform vertex from any crank angle",
        )


MECHANISM = RSS()
