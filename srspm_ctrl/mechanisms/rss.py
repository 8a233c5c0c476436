"""The 6-RSS manipulator (docs/conventions.md).

``q_e = [x (6), theta (6), phi (6), psi (6)]``: task pose, crank angles (actuated revolutes
at the base points, axes tangent to the circle about the z axis through each point unless the file
gives ``crank.axes``), and the rod directions
``u_i = R_y(phi_i) R_x(psi_i) e_z`` in world axes. The S-S rod's spin about its own axis is
an idle freedom and is left out: its axial inertia must be zero in the model file (exact for
an axisymmetric rod that does not spin). Loop closure per leg:
``p + R(c) a_li - (s_i + l_rod,i u_i) = 0`` with the crank tip ``s_i`` (crank and rod lengths one for
every leg, or ``lengths`` leg by leg).
"""

import casadi as ca
import numpy as np

from ..core.geometry import rodrigues_matrix, rot_x, rotation_chain
from ..errors import SpecError
from ..spec.schema import Field
from .base import Body, MechanismFamily
from .attachments import attachment_points, check_per_leg, directions, per_leg, per_leg_field
from .hexapod import (HEXAGONS_SCHEMA, HEXAPOD_LAYOUT, POSE_SCHEMA, axial_com, check_attachments, check_pose_keys,
                      hexapod_coordinates, hexapod_geometry, hexapod_limits, hexapod_mechanism, leg_attachments,
                      leg_vectors, limits_schema, platform_body, platform_vertices)

__all__ = ["RSS", "MECHANISM", "crank_frames"]


def _link(what, inertia_kind, inertia_doc):
    return {
        "mass": Field("positive", f"{what} mass [kg]", unit="kg"),
        "length": Field("positive", f"{what} length [m] (or lengths, leg by leg)", default=None, unit="m"),
        "lengths": per_leg_field(f"{what} length"),
        "com": Field("nonnegative", f"{what} COM distance from its inner joint along the link [m]", unit="m"),
        "inertia": Field(inertia_kind, inertia_doc),
    }


_UP = np.array([0.0, 0.0, 1.0])


def crank_frames(base, axes=None):
    """Zero-angle crank frames ``[e_i, z_i x e_i, z_i]`` (6 of (3, 3)): the crank turns about ``e_i``, points along
    ``z_i`` at angle zero and tilts towards ``-(z_i x e_i)`` (outwards) for positive angles.

    Parameters
    ----------
    base : (6, 3) ndarray
        Base points [m].
    axes : (6, 3) ndarray, optional
        Unit crank axes; default the tangent of the circle about the z axis through each base point.
        ``z_i`` is the world z axis made perpendicular to ``e_i`` (the crank "straight up").
    """
    frames = []
    for i, b in enumerate(base):
        if axes is None:
            alpha = np.arctan2(b[1], b[0])
            e, up = np.array([-np.sin(alpha), np.cos(alpha), 0.0]), _UP
        else:
            e = axes[i]
            up = _UP - (_UP @ e) * e
            up = up / np.linalg.norm(up)
        frames.append(np.column_stack([e, np.cross(up, e), up]))
    return frames


def _crank_axes(crank, file=None):
    """The unit crank axes (6, 3) the ``crank`` section gives (``axes``), or None."""
    rows = crank.get("axes")
    return None if rows is None else directions(rows, file=file, key="crank.axes")


def _leg_equations(x, base, top, frames, crank_len, rod_len):
    """Per leg: ``(w = a_i - b_i, A, B, C)`` of ``A sin(theta) + B cos(theta) = C`` (``|a_i - s_i(theta)| = l_rod``).

    ``base``, ``top`` (6, 3) and the lengths (6 each) are numbers, or SX (kinematic calibration).
    """
    out = []
    for i, w in enumerate(leg_vectors(x, base, top)):
        coef_a, coef_b = ca.dot(w, ca.DM(-frames[i][:, 1])), ca.dot(w, ca.DM(frames[i][:, 2]))
        coef_c = (ca.dot(w, w) + crank_len[i]**2 - rod_len[i]**2) / (2 * crank_len[i])
        out.append((w, coef_a, coef_b, coef_c))
    return out


def _crank_angle(coef_a, coef_b, coef_c, branch):
    """The root of ``A sin(theta) + B cos(theta) = C`` on the IK branch [rad]."""
    return ca.atan2(coef_a, coef_b) + branch * ca.acos(coef_c / ca.sqrt(coef_a**2 + coef_b**2))


class RSS(MechanismFamily):
    """6-RSS: revolute cranks at the base, spherical-spherical rods to the platform."""

    name = "rss"
    schema = {
        **HEXAGONS_SCHEMA,
        "crank": {
            **_link("crank (actuated link at b_i)", "inertia",
                    "crank principal inertia about its COM in crank axes (xx, yy, zz) [kg m^2]"),
            "axes": Field("points", "each leg's crank axis [x, y, z] in the base frame, any length (default: tangent "
                                    "to the circle about the z axis through its base point)", default=None, length=6,
                          minimum=-100.0, maximum=100.0),
        },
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
        check_attachments(params, file)
        for section in ("crank", "rod"):
            check_per_leg(params, section, "length", "lengths", file)
        axes = _crank_axes(params["crank"], file)
        if axes is not None:
            for i, e in enumerate(axes):
                if abs(e[2]) > 1 - 1e-9:
                    raise SpecError(f"crank {i + 1}'s axis is vertical: the crank could not point up at angle 0",
                                    file=file, key=f"crank.axes[{i}]")
        else:
            base = attachment_points(params["base"], "base")
            for i, b in enumerate(base):
                if np.hypot(b[0], b[1]) < 1e-9:
                    raise SpecError(f"base point {i + 1} lies on the z axis, where the default crank axis (the circle's "
                                    "tangent) is undefined: give crank.axes", file=file, key=f"base.points[{i}]")
        check_pose_keys(params, file)

    def geometry(self, spec):
        """Both sets of attachment points, the crank and rod lengths (the crank axes stay as drawn; the crank
        angles' zeros are the encoders' offsets)."""
        return hexapod_geometry(spec, "crank", "rod")

    def geometry_held(self, spec):
        """The crank axes (by default tangents at the drawn base points): the calibration keeps them as drawn."""
        frames = crank_frames(leg_attachments(spec)[0], _crank_axes(spec.value("crank")))
        return {"crank.axes": np.array([frame[:, 0] for frame in frames])}

    def actuator_positions(self, spec, x, geometry):
        """Crank angles [rad] by the closed-form IK, its branch ``ik_branch``."""
        base = leg_attachments(spec)[0]
        frames = crank_frames(base, _crank_axes(spec.value("crank")))
        legs = _leg_equations(x, geometry["base.points"], geometry["platform.points"], frames,
                              ca.vec(geometry["crank.lengths"]), ca.vec(geometry["rod.lengths"]))
        return ca.vertcat(*[_crank_angle(a, b, c, spec.value("ik_branch")) for _, a, b, c in legs])

    def build(self, spec):
        """Bodies and loop closures of a 6-RSS manipulator as SX expressions of ``q_e``."""
        base, top = leg_attachments(spec)
        frames = crank_frames(base, _crank_axes(spec.value("crank")))
        crank_len, rod_len = per_leg(spec, "crank", "length", "lengths"), per_leg(spec, "rod", "length", "lengths")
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
            tip = b + crank_len[i] * rot_crank[:, 2]
            rot_rod, rod_rates = rotation_chain(q, [("y", phi[i]), ("x", psi[i])])
            bodies.append(Body(f"crank{i + 1}", spec.value("crank", "mass"), spec.diag("crank", "inertia"),
                               b + spec.value("crank", "com") * rot_crank[:, 2], rot_crank, crank_rates,
                               origin=b, com=axial_com(spec.value("crank", "com"))))
            bodies.append(Body(f"rod{i + 1}", spec.value("rod", "mass"), spec.diag("rod", "inertia"),
                               tip + spec.value("rod", "com") * rot_rod[:, 2], rot_rod, rod_rates,
                               origin=tip, com=axial_com(spec.value("rod", "com"))))
            closures.append(p + rot_platform @ ca.DM(top[i]) - tip - rod_len[i] * rot_rod[:, 2])

        def _legs(x):
            return _leg_equations(x, base, top, frames, crank_len, rod_len)

        def _crank_and_rod(x):
            """Per leg: (theta, crank direction, rod vector a_i - s_i) by the closed-form IK."""
            out = []
            for i, (w, coef_a, coef_b, coef_c) in enumerate(_legs(x)):
                th = _crank_angle(coef_a, coef_b, coef_c, branch)
                crank = (ca.DM(frames[i]) @ rot_x(th))[:, 2]
                out.append((th, crank, w - crank_len[i] * crank))
            return out

        def inverse_kinematics(x):
            # |a_i - s_i(theta)| = l_rod  <=>  A sin(theta) + B cos(theta) = C: two roots, the branch picks one
            thetas, phis, psis = [], [], []
            for i, (th, _, rod) in enumerate(_crank_and_rod(x)):
                u = rod / rod_len[i]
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
            tips = [ca.DM(base[i]) + crank_len[i] * (ca.DM(frames[i]) @ rot_x(cranks[i]))[:, 2] for i in range(6)]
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
