"""Independent rigid-body oracle: the same mechanism as a Pinocchio open tree plus loop closures.

Used by the tests and the benchmarks (``pip install pin``); nothing in the toolkit's
own computations depends on it. The tree is built from the model's *parameters*,
not from our SX expressions, so agreement is a genuine cross-check.

Tree for the 6-UPS: a free-flyer platform; per leg a revolute about y at ``b_i``
(``phi``), a revolute about the new x (``psi``) carrying the cylinder, a prismatic
along the new z (``l``) carrying the piston; a 3-D closure between the piston's
joint frame and the platform vertex ``a_li``. Tree for the 6-RSS: see ``_build_rss``.
"""

from functools import cached_property

import casadi as ca
import numpy as np

from .core.geometry import body_angular_velocity, gibbs_to_quaternion, rodrigues_matrix, rot_x, rot_y
from .mechanisms.hexapod import leg_attachments

__all__ = ["PinocchioOracle"]


def _import_pinocchio():
    try:
        import pinocchio as pin
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("the Pinocchio oracle needs the 'pin' package: pip install pin") from exc
    return pin


class PinocchioOracle:
    """Pinocchio model of a :class:`~srspm_ctrl.model.Model`'s mechanism.

    Parameters
    ----------
    model : Model
        Supplies the parameters and, for the leg joint rates, the velocity map
        ``q_e_dot = S x_dot`` (SPEC.md section 7).

    Attributes
    ----------
    pin_model, pin_data : pinocchio objects
    constraint_models, constraint_datas : pinocchio constraint lists
    leg_coordinates : casadi.Function
        ``(q_e, qdot_e) -> (q_legs, v_legs)``: the tree's leg joint positions and rates.
    actuated_dofs : (6,) int
        Tree velocity index of each actuator.
    """

    def __init__(self, model):
        self.pin = pin = _import_pinocchio()
        self.model = model
        builder = {"ups": self._build_ups, "rss": self._build_rss}[model.spec.mechanism]
        self.pin_model = pin.Model()
        self.pin_model.gravity.linear = np.array([0.0, 0.0, -model.spec.gravity])
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        leg_expr, self.actuated_dofs = builder()
        q_e = model.mechanism.q
        qd_e = ca.SX.sym("qd_e", q_e.numel())
        self.leg_coordinates = ca.Function(
            "leg_coordinates", [q_e, qd_e], [leg_expr, ca.jtimes(leg_expr, q_e, qd_e)]
        )
        self.pin_data = self.pin_model.createData()
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(self.pin_model, self.pin_data, self.constraint_models, self.constraint_datas)
        self.settings = pin.ProximalSettings(1e-14, 0.0, 1)

    # -- trees ----------------------------------------------------------------
    def _platform(self):
        pin, spec = self.pin, self.model.spec
        joint = self.pin_model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        self.pin_model.appendBodyToJoint(
            joint,
            pin.Inertia(spec.value("platform", "mass"), np.zeros(3), np.diag(spec.array("platform", "inertia"))),
            pin.SE3.Identity(),
        )
        return joint

    def _close(self, leg_joint, leg_point, platform_joint, platform_point):
        pin = self.pin
        self.constraint_models.append(
            pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D, self.pin_model,
                leg_joint, pin.SE3(np.eye(3), np.asarray(leg_point, float)),
                platform_joint, pin.SE3(np.eye(3), np.asarray(platform_point, float)),
                pin.ReferenceFrame.LOCAL,
            )
        )

    def _inertia(self, part, com):
        spec = self.model.spec
        return self.pin.Inertia(spec.value(part, "mass"), np.asarray(com, float), np.diag(spec.array(part, "inertia")))

    def _build_ups(self):
        pin, spec = self.pin, self.model.spec
        base, top = leg_attachments(spec)
        platform = self._platform()
        coords = []
        for i in range(6):
            j_phi = self.pin_model.addJoint(0, pin.JointModelRY(), pin.SE3(np.eye(3), base[i]), f"phi{i + 1}")
            j_psi = self.pin_model.addJoint(j_phi, pin.JointModelRX(), pin.SE3.Identity(), f"psi{i + 1}")
            self.pin_model.appendBodyToJoint(
                j_psi, self._inertia("cylinder", [0, 0, spec.value("cylinder", "com")]), pin.SE3.Identity()
            )
            j_l = self.pin_model.addJoint(j_psi, pin.JointModelPZ(), pin.SE3.Identity(), f"l{i + 1}")
            self.pin_model.appendBodyToJoint(
                j_l, self._inertia("piston", [0, 0, -spec.value("piston", "com")]), pin.SE3.Identity()
            )
            self._close(j_l, np.zeros(3), platform, top[i])
            coords += [12 + i, 18 + i, 6 + i]
        q_e = self.model.mechanism.q
        return ca.vertcat(*[q_e[k] for k in coords]), 6 + 3 * np.arange(6) + 2

    def _build_rss(self):
        """Per leg: revolute crank about e_i at b_i; at the crank tip a two-axis joint (about the
        crank's x, then the new y) carrying the rod, whose axial inertia is zero."""
        from .mechanisms.rss import crank_frames

        pin, spec = self.pin, self.model.spec
        base, top = leg_attachments(spec)
        frames = crank_frames(base)
        platform = self._platform()
        q_e = self.model.mechanism.q
        l_crank, l_rod = spec.value("crank", "length"), spec.value("rod", "length")
        leg = []
        for i in range(6):
            j_c = self.pin_model.addJoint(0, pin.JointModelRX(), pin.SE3(frames[i], base[i]), f"theta{i + 1}")
            self.pin_model.appendBodyToJoint(j_c, self._inertia("crank", [0, 0, spec.value("crank", "com")]),
                                             pin.SE3.Identity())
            j_a = self.pin_model.addJoint(j_c, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0, 0, l_crank])),
                                          f"rod{i + 1}_a")
            j_b = self.pin_model.addJoint(j_a, pin.JointModelRY(), pin.SE3.Identity(), f"rod{i + 1}_b")
            self.pin_model.appendBodyToJoint(j_b, self._inertia("rod", [0, 0, spec.value("rod", "com")]),
                                             pin.SE3.Identity())
            self._close(j_b, np.array([0, 0, l_rod]), platform, top[i])
            # rod direction in crank axes: R_x(a) R_y(b) e_z = (sin b, -sin a cos b, cos a cos b)
            rot_crank = ca.DM(frames[i]) @ rot_x(q_e[6 + i])
            u = (rot_y(q_e[12 + i]) @ rot_x(q_e[18 + i]))[:, 2]
            u_c = rot_crank.T @ u
            leg += [q_e[6 + i], ca.atan2(-u_c[1], u_c[2]), ca.asin(u_c[0])]
        return ca.vertcat(*leg), 6 + 3 * np.arange(6)

    # -- states ---------------------------------------------------------------
    @cached_property
    def _platform_rates(self):
        c = ca.SX.sym("c", 3)
        cd = ca.SX.sym("cd", 3)
        cdd = ca.SX.sym("cdd", 3)
        w = body_angular_velocity(rodrigues_matrix(c), c, cd)
        wd = ca.jtimes(w, ca.vertcat(c, cd), ca.vertcat(cd, cdd))
        return ca.Function("platform_rates", [c, cd, cdd], [w, wd])

    def state(self, x, xdot):
        """Pinocchio ``(q, v)`` of the consistent state at task pose ``x`` and rates ``xdot``."""
        model = self.model
        q_e = model.inverse_kinematics(x)
        qd_e = np.asarray(model.task_functions["velocity_map"](x)).dot(xdot)
        rot = np.asarray(ca.DM(rodrigues_matrix(x[3:6])))
        omega, _ = self._platform_rates(x[3:6], xdot[3:6], np.zeros(3))
        q_legs, v_legs = (np.asarray(v).ravel() for v in self.leg_coordinates(q_e, qd_e))
        q_pin = np.concatenate([x[0:3], gibbs_to_quaternion(x[3:6]), q_legs])
        v_pin = np.concatenate([rot.T @ xdot[0:3], np.asarray(omega).ravel(), v_legs])
        return q_pin, v_pin

    def joint_torques(self, tau):
        """Tree joint efforts with the actuator efforts ``tau`` on the actuated joints."""
        out = np.zeros(self.pin_model.nv)
        out[self.actuated_dofs] = tau
        return out

    def forward_dynamics(self, x, xdot, tau):
        """Platform ``(p_ddot (3,) world [m/s^2], omega_dot (3,) platform frame [rad/s^2])``.

        Also returns the constraint forces (Pinocchio's multipliers) as a third value.
        """
        pin = self.pin
        q_pin, v_pin = self.state(np.asarray(x, float), np.asarray(xdot, float))
        a = pin.constraintDynamics(
            self.pin_model, self.pin_data, q_pin, v_pin, self.joint_torques(tau),
            self.constraint_models, self.constraint_datas, self.settings,
        )
        rot = np.asarray(ca.DM(rodrigues_matrix(x[3:6])))
        p_ddot = rot @ (a[0:3] + np.cross(v_pin[3:6], v_pin[0:3]))
        return p_ddot, a[3:6].copy(), self.pin_data.lambda_c.copy()

    def task_to_platform(self, x, xdot, xddot):
        """Our task accelerations expressed as ``(p_ddot, omega_dot_body)`` for comparison."""
        _, wd = self._platform_rates(x[3:6], xdot[3:6], xddot[3:6])
        return np.asarray(xddot[0:3], float), np.asarray(wd).ravel()

    def simulate_free_fall(self, x0, duration=1.0, outputs=100, rtol=1e-10, atol=1e-12):
        """Free fall from rest at ``x0`` with ``constraintDynamics`` in SciPy's RK45 (an independent simulation).

        State ``(q, v)`` of the open tree; the free flyer's ``q`` rate is ``(R v_lin, 1/2 q (0, w))``,
        the leg joints' rates are their velocities. No constraint stabilisation (like ours).

        Returns
        -------
        dict
            ``z_end_m`` the final platform height [m], ``e1_max_m`` the largest loop-closure
            gap over the outputs [m], ``rhs_evaluations``.
        """
        from scipy.integrate import solve_ivp

        pin = self.pin
        pm, pd = self.pin_model, self.pin_data
        q0, v0 = self.state(np.asarray(x0, float), np.zeros(6))
        nq = pm.nq
        tau = np.zeros(pm.nv)

        def rhs(_, y):
            q, v = y[:nq].copy(), y[nq:]
            q[3:7] /= np.linalg.norm(q[3:7])
            a = pin.constraintDynamics(pm, pd, q, v, tau, self.constraint_models, self.constraint_datas,
                                       self.settings)
            qx, qy, qz, qw = q[3:7]
            wx, wy, wz = v[3:6]
            rot = pin.Quaternion(qw, qx, qy, qz).toRotationMatrix()
            quat_rate = 0.5 * np.array([qw * wx + qy * wz - qz * wy, qw * wy + qz * wx - qx * wz,
                                        qw * wz + qx * wy - qy * wx, -qx * wx - qy * wy - qz * wz])
            return np.concatenate([rot @ v[0:3], quat_rate, v[6:], a])

        sol = solve_ivp(rhs, (0, duration), np.concatenate([q0, v0]), method="RK45", rtol=rtol, atol=atol,
                        t_eval=np.linspace(0, duration, outputs + 1))
        gap = 0.0
        for y in sol.y.T:
            q = y[:nq].copy()
            q[3:7] /= np.linalg.norm(q[3:7])
            pin.forwardKinematics(pm, pd, q)
            for cm in self.constraint_models:
                a = pd.oMi[cm.joint1_id].act(cm.joint1_placement).translation
                b = pd.oMi[cm.joint2_id].act(cm.joint2_placement).translation
                gap = max(gap, float(np.max(np.abs(a - b))))
        return {"z_end_m": float(sol.y[2, -1]), "e1_max_m": gap, "rhs_evaluations": int(sol.nfev)}
