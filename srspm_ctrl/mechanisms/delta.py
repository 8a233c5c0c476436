"""The Delta robot: three motor-driven upper arms, three parallelogram forearms, a travelling plate held level.

Leg ``i`` sits at the angle ``phi_i = 2 pi i / 3`` about the vertical: radial unit ``e_i``, tangent ``t_i``
and the leg frame ``F_i = [e_i, t_i, e_z]``. Its motor turns about ``t_i`` at ``B_i = R e_i`` (``R`` the
base radius, the base plane ``z = 0``), the upper arm (length ``a``) pointing ``F_i R_y(theta_i) e_x``:
horizontal and outwards at ``theta_i = 0``, downwards for a positive angle. At the elbow
``E_i = B_i + a F_i R_y(theta_i) e_x`` the forearm is a parallelogram of two rods of length ``b``, a
distance ``w`` apart along ``t_i``, joined by ball joints to the elbow and to the plate at
``P + r e_i +- (w / 2) t_i`` (``r`` the plate's radius, ``P`` its centre). The parallelograms keep the plate
level: its orientation is not a coordinate, and the task is the plate's position ``x, y, z``.

Both rods of a parallelogram have the same direction ``u_i``, the leg's passive joint pair: ``u_i = F_i
R_y(alpha_i) R_x(beta_i) (-e_z)`` (hanging straight down at zero). Extended coordinates ``q_e = [x, y, z,
theta_1..3, alpha_1, beta_1, .. alpha_3, beta_3]`` (12) with one closure per leg, the forearm's centre
line: ``P + r e_i - E_i - b u_i = 0`` (9). Bodies: the plate (a translating mass), the three upper arms
(rotating about their motor axes) and the six rods, each a body of its own (axial inertia zero: a thin
rod's spin, which its ball joints leave free, carries no energy).

The inverse kinematics is the classical closed form: with ``d = P + r e_i - B_i`` in the leg frame, the
elbow circle meets the sphere of radius ``b`` about the plate joint where ``d_e cos theta - d_z sin theta =
K``, ``K = (|d|^2 + a^2 - b^2) / (2 a)``; ``theta_i = -atan2(d_z, d_e) - acos(K / rho)`` (the elbow outwards,
``rho = sqrt(d_e^2 + d_z^2)``). The reach margin ``1 - (K / rho)^2`` is positive exactly when the leg closes.
"""

import casadi as ca
import numpy as np

from ..core.geometry import azimuth_frame, rotation_chain
from ..spec.schema import Field
from .base import Body, Limit, Mechanism, MechanismFamily, check_link_coms, check_pose_keys, pose_keys, task_pose_schema

__all__ = ["Delta", "MECHANISM"]

_LONGEST = 100.0  # [m]


class Delta(MechanismFamily):
    """The Delta robot: three revolute-driven arms, parallelogram forearms, a level plate; task ``x, y, z``."""

    name = "delta"
    schema = {
        "base": {"radius": Field("positive", "the motor axes' distance from the centre, R [m]", maximum=_LONGEST,
                                 unit="m")},
        "arm": {
            "length": Field("positive", "upper arm, motor axis to elbow, a [m]", maximum=_LONGEST, unit="m"),
            "mass": Field("positive", "upper arm mass [kg]", unit="kg"),
            "com": Field("nonnegative", "upper arm COM from the motor axis along the arm [m]", unit="m"),
            "inertia": Field("inertia", "upper arm principal inertia about its COM in arm axes (x along the arm, y "
                                        "the motor axis) [kg m^2]"),
        },
        "rod": {
            "length": Field("positive", "forearm rod, ball to ball, b [m]", maximum=_LONGEST, unit="m"),
            "spacing": Field("positive", "distance between a parallelogram's two rods, w [m]", maximum=_LONGEST,
                             unit="m"),
            "mass": Field("positive", "mass of one rod [kg]", unit="kg"),
            "com": Field("nonnegative", "rod COM from its elbow ball along the rod [m]", unit="m"),
            "inertia": Field("rod_inertia", "one rod's principal inertia about its COM in rod axes (two transverse, "
                                            "then the axial one, which a thin rod's free spin requires to be 0) "
                                            "[kg m^2]"),
        },
        "platform": {
            "radius": Field("positive", "the plate's joint centres' distance from its centre, r [m]",
                            maximum=_LONGEST, unit="m"),
            "mass": Field("positive", "the travelling plate's mass, with its tool and payload [kg]", unit="kg"),
        },
        **task_pose_schema(3, "a reachable, well-conditioned plate position (x, y, z) inside the workspace [m]",
                           "(x, y, z) [m]"),
        "limits": {"actuator": Field("interval", "arm angle range [lower, upper] [rad] (null: none)", default=None)},
    }

    def check(self, params, file=None):
        from ..errors import SpecError

        if params["rod"]["inertia"][2] != 0.0:
            raise SpecError("a rod between two ball joints spins freely: its axial inertia (the third) must be 0",
                            file=file, key="rod.inertia")
        check_link_coms(params, ("arm", "rod"), file)
        check_pose_keys(params, file)

    def build(self, spec):
        """Bodies and loop closures of the Delta as SX expressions of its 12 extended coordinates.

        Parameters
        ----------
        spec : ModelSpec
            Validated model (mechanism ``delta``).

        Returns
        -------
        Mechanism
        """
        big_r, r = spec.value("base", "radius"), spec.value("platform", "radius")
        a, b, w = spec.value("arm", "length"), spec.value("rod", "length"), spec.value("rod", "spacing")
        c_arm, c_rod = spec.value("arm", "com"), spec.value("rod", "com")
        q = ca.SX.sym("q_e", 12)
        names = ("x", "y", "z", "theta1", "theta2", "theta3", "alpha1", "beta1", "alpha2", "beta2", "alpha3",
                 "beta3")
        p = q[0:3]
        rates = ca.SX(3, 12)
        bodies = [Body("platform", spec.value("platform", "mass"), np.zeros((3, 3)), p, ca.SX.eye(3), rates,
                       origin=p, com=np.zeros(3))]
        closures = []
        frames = [azimuth_frame(2 * np.pi * i / 3) for i in range(3)]
        for i, frame in enumerate(frames):
            e, t = ca.DM(frame[:, 0]), ca.DM(frame[:, 1])
            base = big_r * e
            rot_arm, w_arm = rotation_chain(q, [("y", q[3 + i])], prefix=frame)
            elbow = base + a * rot_arm[:, 0]
            bodies.append(Body(f"arm{i + 1}", spec.value("arm", "mass"), spec.diag("arm", "inertia"),
                               base + c_arm * rot_arm[:, 0], rot_arm, w_arm, origin=base,
                               com=np.array([c_arm, 0.0, 0.0])))
            rot_rod, w_rod = rotation_chain(q, [("y", q[6 + 2 * i]), ("x", q[7 + 2 * i])], prefix=frame)
            direction = -rot_rod[:, 2]
            for k, side in enumerate((1.0, -1.0)):
                start = elbow + side * (w / 2) * t
                bodies.append(Body(f"rod{i + 1}{'ab'[k]}", spec.value("rod", "mass"), spec.diag("rod", "inertia"),
                                   start + c_rod * direction, rot_rod, w_rod, origin=start,
                                   com=np.array([0.0, 0.0, -c_rod])))
            closures.append(p + r * e - elbow - b * direction)

        def legs(x):
            """Per leg: ``(theta, elbow, u, margin)`` at the plate position ``x`` (3,)."""
            out = []
            for frame in frames:
                e, t, z = (ca.DM(frame[:, j]) for j in range(3))
                d = x[0:3] + (r - big_r) * e
                d_e, d_z = ca.dot(d, e), ca.dot(d, z)
                rho = ca.sqrt(d_e ** 2 + d_z ** 2)
                ratio = (ca.dot(d, d) + a ** 2 - b ** 2) / (2 * a * rho)
                theta = -ca.atan2(d_z, d_e) - ca.acos(ratio)
                elbow = big_r * e + a * (ca.cos(theta) * e - ca.sin(theta) * z)
                out.append((theta, elbow, (x[0:3] + r * e - elbow) / b, 1 - ratio ** 2))
            return out

        def inverse_kinematics(x):
            thetas, passive = [], []
            for frame, (theta, _, u, _) in zip(frames, legs(x)):
                u_e, u_t, u_z = (ca.dot(u, ca.DM(frame[:, j])) for j in range(3))
                thetas.append(theta)
                passive += [ca.atan2(-u_e, -u_z), ca.asin(u_t)]  # u = F R_y(alpha) R_x(beta) (-e_z)
            return ca.vertcat(x[0:3], *thetas, *passive)

        def limits(x):
            bounds = spec.value("limits")["actuator"]
            if bounds is None:
                return []
            return [Limit(f"arm {i + 1} angle", theta, bounds[0], bounds[1], "rad", kind="stroke")
                    for i, (theta, _, _, _) in enumerate(legs(x))]

        def elbow_of(qe, i):
            e, z = ca.DM(frames[i][:, 0]), ca.DM(frames[i][:, 2])
            return big_r * e + a * (ca.cos(qe[3 + i]) * e - ca.sin(qe[3 + i]) * z)

        def centre_lines(qe):
            """Per leg its centre line: motor axis, elbow, the forearm's end on the plate (the legs' geometry)."""
            return [[ca.DM(big_r * frame[:, 0]), elbow_of(qe, i), qe[0:3] + r * ca.DM(frame[:, 0])]
                    for i, frame in enumerate(frames)]

        def skeleton(qe):
            # what is drawn: two rows per leg, one per rod of its parallelogram: motor, elbow, the rod's ball on
            # the elbow's axle, its ball on the plate (the arm drawn twice, on itself)
            motors, elbows, axles, joints = [], [], [], []
            for i, frame in enumerate(frames):
                e, t = ca.DM(frame[:, 0]), ca.DM(frame[:, 1])
                elbow = elbow_of(qe, i)
                for side in (-0.5, 0.5):
                    motors.append(big_r * e)
                    elbows.append(elbow)
                    axles.append(elbow + side * w * t)
                    joints.append(qe[0:3] + r * e + side * w * t)
            return {"base": ca.horzcat(*motors).T, "elbow": ca.horzcat(*elbows).T, "axle": ca.horzcat(*axles).T,
                    "platform": ca.horzcat(*joints).T}

        home, workspace = pose_keys(spec)
        return Mechanism(
            name=spec.name, q=q, coordinate_names=names, task=np.arange(0, 3), actuators=np.arange(3, 6),
            passive=np.arange(6, 12), bodies=tuple(bodies), constraints=ca.vertcat(*closures),
            inverse_kinematics=inverse_kinematics, reach=lambda x: ca.vertcat(*[m for *_, m in legs(x)]),
            skeleton=skeleton, leg_axes=centre_lines, actuator_unit="N m", actuator_kind="revolute", home=home, workspace=workspace,
            limits=limits, gravity=spec.gravity,
            reach_message="the plate is out of the leg's reach (the arm and the forearm cannot close)",
            pose=lambda qe: ca.vertcat(qe[0:3], 0, 0, 0),
        )


MECHANISM = Delta()
