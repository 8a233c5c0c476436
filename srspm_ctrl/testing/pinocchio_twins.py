"""Independent rigid-body oracle: the same mechanism as a Pinocchio open tree plus loop closures.

Used by the tests and the benchmarks (``pip install pin``); nothing in the toolkit's own
computations depends on it, and it shares no code with them: it reads the model's *numbers*
(a :class:`~srspm_ctrl.spec.model_spec.ModelSpec`) and computes the hexagon vertices, the leg pairing, the
crank frames, rotations and Gibbs-vector conversions itself, from the definitions in docs/conventions.md. A
configuration for a task pose comes from its own Newton iteration on the loop closures (not from
our IK), the joint rates from Pinocchio's constraint Jacobian, so agreement is a genuine cross-check.

Trees (one free-flyer platform, six legs (eight for ``ups8``), a 3-D closure per leg between the leg's last body and
the platform vertex):

- ``ups``: revolute about y at ``b_i`` (``phi``), revolute about the new x (``psi``) carrying the
  cylinder, prismatic along the new z (``l``) carrying the piston;
- ``rss``: revolute crank about ``e_i`` at ``b_i``; at the crank tip revolutes about the crank's x,
  then the new y, carrying the rod (its spin about its axis is left out, as in the model);
- ``pus``: prismatic along z at ``b_i`` carrying the slider; revolute about y, then about the new
  x, carrying the rod.
"""

import importlib

import numpy as np

from ..spec.bodies import inertia_tensor
from ..spec.schema import thaw

__all__ = ["PinocchioOracle", "gibbs_rotation", "gibbs_rate_matrix", "import_peer", "oracle_hexagon_legs",
           "register_twin", "register_twin_class", "twin_families", "twin_of", "leg_frame"]

# mechanism family -> tree builder ``(oracle) -> (leg_q, actuated_dofs, guess)``; the shipped three
# are filled in below the class, a plug-in's through register_twin
_TWINS = {}


def register_twin(family, builder):
    """Register the Pinocchio tree of a mechanism family.

    Parameters
    ----------
    family : str
        The mechanism family's registered name (a model file's ``mechanism``).
    builder : callable
        ``builder(oracle) -> (leg_q, actuated_dofs, guess)``: adds the legs' joints and bodies to
        ``oracle.pin_model`` below the free-flyer platform (``oracle.platform_joint``) with
        ``oracle.add_joint`` and ``oracle.add_body``, closes each leg with ``oracle.close_leg(joint, point,
        vertex)``, and returns each leg's tree configuration indices (``oracle.finish_legs``), the actuated
        velocity indices (``oracle.actuated_velocity_indices``) and ``guess(i, vertex) -> (3,)`` starting joint values
        of leg ``i`` for the closure Newton (see the shipped builders).
    """
    _TWINS[str(family)] = builder


# mechanism family -> a twin class of its own (a mechanism without a free-flying platform: the five-bar)
_TWIN_CLASSES = {}


def register_twin_class(family, factory):
    """Register a whole twin for a mechanism family that the platform-and-legs tree does not fit.

    Parameters
    ----------
    family : str
    factory : callable or str
        ``factory(model) -> twin`` (or its dotted path ``"package.module:Name"``, imported on first use) with
        the methods the shared physics tests call: ``task_accelerations(x, xdot, tau)``, ``mass_matrix(x)``,
        ``kinetic_energy(x, xdot)``, ``potential_energy(x)``, ``statics(x)`` and ``actuator_coordinates(x)``,
        in the model's task coordinates.
    """
    _TWIN_CLASSES[str(family)] = factory


def twin_families():
    """The mechanism families with a registered Pinocchio twin (tuple of str)."""
    return tuple(sorted(set(_TWINS) | set(_TWIN_CLASSES)))


def twin_of(model):
    """The Pinocchio twin of ``model`` (Model or ModelSpec): its family's own class, or :class:`PinocchioOracle`."""
    family = getattr(model, "spec", model).mechanism
    if family not in _TWIN_CLASSES:
        return PinocchioOracle(model)
    factory = _TWIN_CLASSES[family]
    if isinstance(factory, str):
        module, name = factory.split(":")
        factory = getattr(importlib.import_module(module), name)
    return factory(model)

_GRAVITY_AXIS = np.array([0.0, 0.0, 1.0])


def import_peer(module, package, who):
    """``module`` imported, or an ImportError saying that ``who`` needs ``package`` and how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(f"{who} needs the {package!r} package: pip install {package}") from exc


def _import_pinocchio():
    return import_peer("pinocchio", "pin", "the Pinocchio oracle")


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def gibbs_rotation(c):
    """``R(c) = ((1 - c'c) I + 2 c c' + 2 [c]x) / (1 + c'c)`` (docs/conventions.md), numpy."""
    c = np.asarray(c, dtype=float)
    cc = c @ c
    return ((1 - cc) * np.eye(3) + 2 * np.outer(c, c) + 2 * _skew(c)) / (1 + cc)


def gibbs_rate_matrix(c, cdot=None):
    """``W(c)`` with body angular velocity ``w = W c_dot``; with ``cdot`` also ``W_dot``."""
    c = np.asarray(c, dtype=float)
    s = 1 + c @ c
    w = 2 * (np.eye(3) - _skew(c)) / s
    if cdot is None:
        return w
    cdot = np.asarray(cdot, dtype=float)
    w_dot = -2 * _skew(cdot) / s - 2 * (np.eye(3) - _skew(c)) * (2 * (c @ cdot)) / s**2
    return w, w_dot


def leg_frame(i, legs=3):
    """``[e_i, t_i, e_z]`` (3, 3) of leg ``i`` of ``legs`` evenly spaced about z (the three-legged twins')."""
    phi = 2 * np.pi * i / legs
    return np.array([[np.cos(phi), -np.sin(phi), 0.0], [np.sin(phi), np.cos(phi), 0.0], [0.0, 0.0, 1.0]])


def _towards(d, frame, with_length=False):
    """Angles ``(about y, about the new x)`` turning ``frame``'s z axis onto ``d`` (and ``|d|``)."""
    u = frame.T @ d / np.linalg.norm(d)
    angles = [np.arctan2(u[0], u[2]), -np.arcsin(np.clip(u[1], -1, 1))]
    return np.array(angles + ([np.linalg.norm(d)] if with_length else []))


def _hexagon(radius, pair_angle, offset):
    """docs/conventions.md: pairs centred at ``offset + 2 pi k / 3``, vertices at ``+- pair_angle / 2``."""
    out = []
    for k in range(3):
        for sign in (-1.0, 1.0):
            a = offset + 2 * np.pi * k / 3 + sign * pair_angle / 2
            out.append([radius * np.cos(a), radius * np.sin(a), 0.0])
    return np.array(out)


def oracle_hexagon_legs(spec):
    """Base points (6, 3) and, per leg, the platform point it joins (platform frame) from the spec's numbers.

    The file's ``points`` when it gives them (leg i: base point i to platform point i), else the hexagons
    of docs/conventions.md: the base vertex at angle ``-gamma_b/2`` joins the platform vertex at
    ``-pi/3 + gamma_t/2``, the one at ``+gamma_b/2`` joins ``+pi/3 - gamma_t/2``, and so on by ``2 pi / 3``.
    """
    given = [spec.value(part).get("points") for part in ("base", "platform")]
    if given[0] is not None:
        base = np.array([list(p) for p in given[0]], float)
    else:
        base = _hexagon(spec.value("base", "radius"), spec.value("base", "pair_angle"), 0.0)
    if given[1] is not None:
        return base, np.array([list(p) for p in given[1]], float)
    rt, gt = spec.value("platform", "radius"), spec.value("platform", "pair_angle")
    top = []
    for k in range(3):
        centre = 2 * np.pi * k / 3
        for angle in (centre - np.pi / 3 + gt / 2, centre + np.pi / 3 - gt / 2):
            top.append([rt * np.cos(angle), rt * np.sin(angle), 0.0])
    return base, np.array(top)


def _leg_lengths(spec, part):
    """Each leg's length of link ``part``: the file's ``lengths`` (six) or its ``length`` six times."""
    section = spec.value(part)
    lengths = section.get("lengths")
    return [float(v) for v in lengths] if lengths is not None else [float(section["length"])] * 6


class PinocchioOracle:
    """Pinocchio model of a mechanism from a model's parameters.

    Parameters
    ----------
    model : Model or ModelSpec
        Only the spec's numbers are read.

    Attributes
    ----------
    pin_model, pin_data : pinocchio objects
    constraint_models, constraint_datas : pinocchio constraint lists
    actuated_dofs : (n_actuators,) int
        Tree velocity index of each actuator.
    leg_q : list of (3,) int
        Tree configuration indices of each leg's three joints.
    """

    def __init__(self, model):
        self.pin = pin = _import_pinocchio()
        self.spec = getattr(model, "spec", model)
        builder = _TWINS.get(self.spec.mechanism)
        if builder is None:
            raise LookupError(f"no Pinocchio twin is registered for mechanism family {self.spec.mechanism!r} "
                              f"(registered: {', '.join(twin_families())}); see register_twin")
        self.pin_model = pin.Model()
        self.pin_model.gravity.linear = np.array([0.0, 0.0, -self.spec.gravity])
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        self.base, self.top = oracle_hexagon_legs(self.spec)
        self.platform_joint = self._platform()
        self.leg_q, self.actuated_dofs, self._guess = builder(self)
        unsupported = sorted(set(self._bodies) - self._bodies_used)
        if unsupported:
            raise ValueError(f"the twin cannot take the bodies entries {', '.join(unsupported)} (its frames for "
                             "them are not the model's body axes)")
        self.contact_frames = []
        for k, cm in enumerate(self.constraint_models):  # the closures' two points, as frames for Jacobians
            self.contact_frames.append(tuple(
                self.pin_model.addFrame(pin.Frame(f"closure{k + 1}_{side}", joint, 0, placement, pin.FrameType.OP_FRAME))
                for side, joint, placement in (("leg", cm.joint1_id, cm.joint1_placement),
                                               ("platform", cm.joint2_id, cm.joint2_placement))))
        self.pin_model.armature[self.actuated_dofs] = self.reflected_inertia()
        self.kinematics_data = self.pin_model.createData()  # for kinematics: never the dynamics' data
        self.pin_data = self.pin_model.createData()
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        pin.initConstraintDynamics(self.pin_model, self.pin_data, self.constraint_models, self.constraint_datas)
        self.settings = pin.ProximalSettings(1e-14, 0.0, 1)
        self._leg_v = [np.array([self.pin_model.joints[self.pin_model.getJointId(name)].idx_v
                                 for name in names]) for names in self._leg_names]
        for leg in self._leg_v:
            if len(leg) != 3:
                raise ValueError("each leg of the twin has three one-degree-of-freedom joints")

    def reflected_inertia(self):
        """The rotor inertia reflected onto each actuated joint, from the spec's ``actuators`` numbers, written out:
        ``J (2 pi ratio / lead)^2`` for a screw, ``J ratio^2`` for a gear, 0 without a rotor (Pinocchio's armature)."""
        section = self.spec.params.get("actuators") or {}
        rotor = section.get("rotor_inertia") if section else None
        if rotor is None or (np.ndim(rotor) == 0 and not rotor):
            return 0.0
        trans = section["transmission"]
        ratio = trans["ratio"] if trans["ratio"] is not None else 1.0
        gain = 2 * np.pi * ratio / trans["lead"] if trans["type"] == "screw" else ratio
        return np.asarray(rotor, dtype=float) * gain**2  # one for every actuator, or one each

    # -- trees ----------------------------------------------------------------
    def _platform(self):
        pin, spec = self.pin, self.spec
        joint = self.pin_model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        mass, com, inertia = spec.value("platform", "mass"), np.zeros(3), np.diag(spec.array("platform", "inertia"))
        self._bodies = thaw(spec.params.get("bodies") or {})
        self._bodies_used = {"platform"}
        mass, com, inertia = self._given("platform", mass, com, inertia)
        self.pin_model.appendBodyToJoint(joint, pin.Inertia(mass, com, inertia), pin.SE3.Identity())
        return joint

    def _given(self, name, mass, com, inertia, origin=np.zeros(3)):
        """A body's inertial numbers with the file's ``bodies.<name>`` entries in their place (``com`` from the
        body's origin, which sits at ``origin`` in the twin's joint frame, whose axes are the model's body axes)."""
        given = self._bodies.get(name, {})
        mass = mass if given.get("mass") is None else given["mass"]
        com = com if given.get("com") is None else np.asarray(origin, float) + np.asarray(given["com"], float)
        inertia = inertia if given.get("inertia") is None else inertia_tensor(given["inertia"])
        return mass, com, inertia

    def close_leg(self, leg_joint, leg_point, vertex):
        """Close a leg on the platform: a 3-D contact between ``leg_point`` in the frame of ``leg_joint`` and the
        platform's ``vertex`` (3,) [m] in its own frame (a spherical joint's loop closure)."""
        pin = self.pin
        self.constraint_models.append(pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D, self.pin_model,
            leg_joint, pin.SE3(np.eye(3), np.asarray(leg_point, float)),
            self.platform_joint, pin.SE3(np.eye(3), np.asarray(vertex, float)),
            pin.ReferenceFrame.LOCAL))

    def add_body(self, joint, part, com, name=None, origin=np.zeros(3)):
        """Append the model file's body ``part`` (its ``mass`` and principal ``inertia``, zero if it has none) to
        ``joint``, its centre of mass at ``com`` (3,) [m] in the joint's frame.

        ``name``: the model's name of this body (``cylinder3``), whose ``bodies`` entry, if the file has one,
        replaces those numbers; the joint's axes must then be the model's body axes and ``origin`` (3,) the
        body's origin in the joint's frame. Without ``name`` an entry for the body is refused.
        """
        spec = self.spec
        inertia = np.diag(spec.array(part, "inertia")) if "inertia" in spec.value(part) else np.zeros((3, 3))
        mass, com = spec.value(part, "mass"), np.asarray(com, float)
        if name is not None:
            mass, com, inertia = self._given(name, mass, com, inertia, origin)
            self._bodies_used.add(name)
        self.pin_model.appendBodyToJoint(joint, self.pin.Inertia(mass, com, inertia), self.pin.SE3.Identity())

    def add_joint(self, parent, joint_model, placement, name):
        """Add a Pinocchio joint ``joint_model`` below ``parent`` (0: the world) at ``placement`` (``pin.SE3``);
        returns its joint id."""
        return self.pin_model.addJoint(parent, joint_model, placement, name)

    def finish_legs(self, names):
        """Each leg's tree configuration indices from its joints' ``names`` (one list per leg, base to platform)."""
        self._leg_names = names
        leg_q = [np.array([self.pin_model.joints[self.pin_model.getJointId(n)].idx_q for n in leg]) for leg in names]
        return leg_q

    def _build_ups(self):
        pin, spec = self.pin, self.spec
        names, actuated = [], []
        for i in range(len(self.base)):  # six legs, or eight (ups8)
            j_phi = self.add_joint(0, pin.JointModelRY(), pin.SE3(np.eye(3), self.base[i]), f"phi{i + 1}")
            j_psi = self.add_joint(j_phi, pin.JointModelRX(), pin.SE3.Identity(), f"psi{i + 1}")
            self.add_body(j_psi, "cylinder", [0, 0, spec.value("cylinder", "com")], name=f"cylinder{i + 1}")
            j_l = self.add_joint(j_psi, pin.JointModelPZ(), pin.SE3.Identity(), f"l{i + 1}")
            self.add_body(j_l, "piston", [0, 0, -spec.value("piston", "com")], name=f"piston{i + 1}")
            self.close_leg(j_l, np.zeros(3), self.top[i])
            names.append((f"phi{i + 1}", f"psi{i + 1}", f"l{i + 1}"))
            actuated.append(f"l{i + 1}")
        leg_q = self.finish_legs(names)

        def guess(i, vertex):  # the leg pointing at the vertex; Newton polishes
            return _towards(vertex - self.base[i], np.eye(3), with_length=True)

        return leg_q, self.actuated_velocity_indices(actuated), guess

    def crank_frame(self, i):
        """Zero-angle crank frame ``[e_i, z_i x e_i, z_i]`` at base point ``i`` (docs/conventions.md): ``e_i`` the
        file's ``crank.axes`` row (normalised) or the tangent of the circle about z through the point, ``z_i`` the
        vertical made perpendicular to it."""
        axes = self.spec.value("crank").get("axes")
        if axes is None:
            b = self.base[i]
            alpha = np.arctan2(b[1], b[0])
            e = np.array([-np.sin(alpha), np.cos(alpha), 0.0])
        else:
            e = np.array(list(axes[i]), float)
            e /= np.linalg.norm(e)
        up = _GRAVITY_AXIS - (_GRAVITY_AXIS @ e) * e
        up /= np.linalg.norm(up)
        return np.column_stack([e, np.cross(up, e), up])

    def _build_rss(self):
        pin, spec = self.pin, self.spec
        cranks, rods = _leg_lengths(spec, "crank"), _leg_lengths(spec, "rod")
        names, actuated = [], []
        for i in range(6):
            j_c = self.add_joint(0, pin.JointModelRX(), pin.SE3(self.crank_frame(i), self.base[i]), f"theta{i + 1}")
            self.add_body(j_c, "crank", [0, 0, spec.value("crank", "com")], name=f"crank{i + 1}")
            j_a = self.add_joint(j_c, pin.JointModelRX(), pin.SE3(np.eye(3), np.array([0, 0, cranks[i]])),
                                 f"rod{i + 1}_a")
            j_b = self.add_joint(j_a, pin.JointModelRY(), pin.SE3.Identity(), f"rod{i + 1}_b")
            self.add_body(j_b, "rod", [0, 0, spec.value("rod", "com")])  # its axes are not the model's: no entry
            self.close_leg(j_b, np.array([0, 0, rods[i]]), self.top[i])
            names.append((f"theta{i + 1}", f"rod{i + 1}_a", f"rod{i + 1}_b"))
            actuated.append(f"theta{i + 1}")
        leg_q = self.finish_legs(names)
        branch = spec.value("ik_branch")

        def guess(i, vertex):  # the crank tilted outwards (branch +1) or inwards, the rod pointing at the vertex
            theta = 0.35 * branch
            c, s_ = np.cos(theta), np.sin(theta)
            crank = self.crank_frame(i) @ np.array([[1, 0, 0], [0, c, -s_], [0, s_, c]])
            rod = vertex - (self.base[i] + cranks[i] * crank[:, 2])
            b = np.arcsin(np.clip((crank.T @ rod)[0] / np.linalg.norm(rod), -1, 1))
            a = np.arctan2(-(crank.T @ rod)[1], (crank.T @ rod)[2])
            return np.array([theta, a, b])

        return leg_q, self.actuated_velocity_indices(actuated), guess

    def _build_pus(self):
        pin, spec = self.pin, self.spec
        rods = _leg_lengths(spec, "rod")
        given = spec.value("slider").get("rails")
        rails = np.tile(_GRAVITY_AXIS, (6, 1)) if given is None else np.array([list(r) for r in given], float)
        rails /= np.linalg.norm(rails, axis=1)[:, None]
        names, actuated = [], []
        for i in range(6):  # a slider along its rail, its universal joint's axes the world's y, then the new x
            j_h = self.add_joint(0, pin.JointModelPrismaticUnaligned(rails[i]), pin.SE3(np.eye(3), self.base[i]),
                                 f"h{i + 1}")
            self.add_body(j_h, "slider", [0, 0, 0], name=f"slider{i + 1}")
            j_phi = self.add_joint(j_h, pin.JointModelRY(), pin.SE3.Identity(), f"phi{i + 1}")
            j_psi = self.add_joint(j_phi, pin.JointModelRX(), pin.SE3.Identity(), f"psi{i + 1}")
            self.add_body(j_psi, "rod", [0, 0, spec.value("rod", "com")], name=f"rod{i + 1}")
            self.close_leg(j_psi, np.array([0, 0, rods[i]]), self.top[i])
            names.append((f"h{i + 1}", f"phi{i + 1}", f"psi{i + 1}"))
            actuated.append(f"h{i + 1}")
        leg_q = self.finish_legs(names)
        branch = spec.value("ik_branch")

        def guess(i, vertex):  # the slider 0.8 rod lengths behind (branch +1) the vertex, the rod pointing at it
            h = (vertex - self.base[i]) @ rails[i] - branch * 0.8 * rods[i]
            return np.concatenate([[h], _towards(vertex - self.base[i] - h * rails[i], np.eye(3))])

        return leg_q, self.actuated_velocity_indices(actuated), guess

    def actuated_velocity_indices(self, joint_names):
        """The velocity indices of the actuated joints ``joint_names`` (in actuator order); records their
        configuration indices too."""
        joints = [self.pin_model.joints[self.pin_model.getJointId(n)] for n in joint_names]
        self.actuated_q = np.array([j.idx_q for j in joints])
        return np.array([j.idx_v for j in joints])

    # -- configurations by the oracle's own closure ----------------------------
    def _closure_points(self, q):
        """World positions (6, 2, 3) of each closure's leg point and platform vertex, and their Jacobians (6, 2, 3, nv)."""
        pin, pm, pd = self.pin, self.pin_model, self.kinematics_data
        pin.computeJointJacobians(pm, pd, q)
        pin.updateFramePlacements(pm, pd)
        frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        points = np.array([[pd.oMf[f].translation for f in pair] for pair in self.contact_frames])
        jacobians = np.array([[pin.getFrameJacobian(pm, pd, f, frame)[:3] for f in pair]
                              for pair in self.contact_frames])
        return points, jacobians

    def closure_gap(self, q):
        """Largest loop-closure gap [m] of the tree configuration ``q``."""
        points, _ = self._closure_points(q)
        return float(np.max(np.abs(points[:, 0] - points[:, 1])))

    def configuration(self, x, tol=1e-14, max_iter=50):
        """Tree configuration at task pose ``x``: each leg's joints by Newton on its closure (Pinocchio's Jacobians).

        Raises
        ------
        RuntimeError
            A leg's Newton iteration does not converge.
        """
        x = np.asarray(x, dtype=float)
        c = x[3:6]
        q = np.zeros(self.pin_model.nq)
        q[0:3], q[3:7] = x[0:3], np.concatenate([c, [1.0]]) / np.sqrt(1 + c @ c)  # quaternion (x, y, z, w)
        rot = gibbs_rotation(c)
        for leg, idx in enumerate(self.leg_q):
            q[idx] = self._guess(leg, x[0:3] + rot @ self.top[leg])
        legs_v = self._leg_v
        for _ in range(max_iter):
            points, jac = self._closure_points(q)
            gap = points[:, 0] - points[:, 1]
            if np.max(np.abs(gap)) <= tol:
                return q
            for leg, idx in enumerate(self.leg_q):  # one-degree-of-freedom joints: dq = v
                block = jac[leg, 0][:, legs_v[leg]] - jac[leg, 1][:, legs_v[leg]]
                q[idx] -= np.linalg.solve(block, gap[leg])
        raise RuntimeError(f"oracle closure did not converge at x = {x} (gap {np.max(np.abs(gap)):.3e} m)")

    def constraint_jacobian(self, q):
        """Closure Jacobian (3 legs, nv) at ``q``: world velocity of each leg point minus its platform vertex's."""
        _, jac = self._closure_points(q)
        return np.vstack([pair[0] - pair[1] for pair in jac])

    def velocity_map(self, x):
        """``(q, S)``: the configuration and ``v = S x_dot`` (nv, 6) for task rates ``x_dot = (p_dot, c_dot)``."""
        x = np.asarray(x, dtype=float)
        q = self.configuration(x)
        nv = self.pin_model.nv
        rot, w = gibbs_rotation(x[3:6]), gibbs_rate_matrix(x[3:6])
        s = np.zeros((nv, 6))
        s[0:3, 0:3] = rot.T  # free flyer: linear velocity in the platform frame
        s[3:6, 3:6] = w
        jac = self.constraint_jacobian(q)
        legs = np.concatenate(self._leg_v)
        s[legs] = -np.linalg.solve(jac[:, legs], jac[:, 0:6] @ s[0:6])
        return q, s

    def state(self, x, xdot):
        """Pinocchio ``(q, v)`` of the consistent state at task pose ``x`` and rates ``xdot``."""
        q, s = self.velocity_map(x)
        return q, s @ np.asarray(xdot, dtype=float)

    def joint_torques(self, tau):
        """Tree joint efforts with the actuator efforts ``tau`` on the actuated joints."""
        out = np.zeros(self.pin_model.nv)
        out[self.actuated_dofs] = tau
        return out

    # -- dynamics -------------------------------------------------------------
    def forward_dynamics(self, x, xdot, tau):
        """Platform ``(p_ddot (3,) world [m/s^2], omega_dot (3,) platform frame [rad/s^2], multipliers)``."""
        pin = self.pin
        q, v = self.state(x, xdot)
        a = pin.constraintDynamics(self.pin_model, self.pin_data, q, v, self.joint_torques(tau),
                                   self.constraint_models, self.constraint_datas, self.settings)
        rot = gibbs_rotation(np.asarray(x, float)[3:6])
        p_ddot = rot @ (a[0:3] + np.cross(v[3:6], v[0:3]))
        return p_ddot, a[3:6].copy(), self.pin_data.lambda_c.copy()

    def task_accelerations(self, x, xdot, tau):
        """Pinocchio's accelerations in our task coordinates ``xddot = (p_ddot, c_ddot)`` (6,)."""
        p_ddot, w_dot, _ = self.forward_dynamics(x, xdot, tau)
        x, xdot = np.asarray(x, float), np.asarray(xdot, float)
        w, w_dot_matrix = gibbs_rate_matrix(x[3:6], xdot[3:6])
        return np.concatenate([p_ddot, np.linalg.solve(w, w_dot - w_dot_matrix @ xdot[3:6])])

    def task_to_platform(self, x, xdot, xddot):
        """Task accelerations ``(p_ddot, c_ddot)`` expressed as ``(p_ddot, omega_dot_body)`` for comparison."""
        w, w_dot = gibbs_rate_matrix(np.asarray(x, float)[3:6], np.asarray(xdot, float)[3:6])
        return np.asarray(xddot[0:3], float), w @ np.asarray(xddot[3:6], float) + w_dot @ np.asarray(xdot[3:6], float)

    def mass_matrix(self, x):
        """Task-space mass matrix ``S' M_CRBA S`` (6, 6) at pose ``x`` (Pinocchio's CRBA of the tree)."""
        pin = self.pin
        q, s = self.velocity_map(x)
        m = pin.crba(self.pin_model, self.kinematics_data, q)
        m = np.triu(m) + np.triu(m, 1).T
        return s.T @ m @ s

    def kinetic_energy(self, x, xdot):
        """Kinetic energy [J] of the tree at the consistent state."""
        q, v = self.state(x, xdot)
        return float(self.pin.computeKineticEnergy(self.pin_model, self.kinematics_data, q, v))

    def potential_energy(self, x):
        """Gravitational potential [J] at pose ``x`` (zero at z = 0)."""
        q = self.configuration(x)
        return float(self.pin.computePotentialEnergy(self.pin_model, self.kinematics_data, q))

    def actuator_coordinates(self, x):
        """The actuated joints' coordinates (n_actuators,) at pose ``x`` by the oracle's own closure."""
        return self.configuration(x)[self.actuated_q]

    def statics(self, x, step=1e-6):
        """Actuator efforts holding pose ``x`` still, by virtual work: ``(d theta / dx)' tau = dV/dx``.

        Both derivatives by central differences through the oracle's own closure, so no velocity
        map or inverse dynamics of either side enters.
        """
        x = np.asarray(x, dtype=float)
        jac, grad = np.zeros((len(self.actuated_q), 6)), np.zeros(6)
        for k in range(6):
            dx = np.zeros(6)
            dx[k] = step
            jac[:, k] = (self.actuator_coordinates(x + dx) - self.actuator_coordinates(x - dx)) / (2 * step)
            grad[k] = (self.potential_energy(x + dx) - self.potential_energy(x - dx)) / (2 * step)
        # six actuators: the one solution; more (redundant): the least-squares solver's minimum-norm one,
        # numpy's SVD pseudo-inverse, the closed form a redundant model's default distribution must equal
        return np.linalg.solve(jac.T, grad) if jac.shape[0] == 6 else np.linalg.lstsq(jac.T, grad, rcond=None)[0]

    def platform_pose(self, q):
        """Task pose ``(p, Gibbs vector)`` of the tree configuration ``q``."""
        quat = q[3:7] / np.linalg.norm(q[3:7])
        return np.concatenate([q[0:3], quat[0:3] / quat[3]])

    def simulate_free_fall(self, x0, xdot0=None, duration=1.0, outputs=100, rtol=1e-10, atol=1e-12):
        """Free fall from ``x0`` with ``constraintDynamics`` in SciPy's RK45 (an independent simulation).

        State ``(q, v)`` of the open tree; the free flyer's ``q`` rate is ``(R v_lin, 1/2 q (0, w))``,
        the leg joints' rates are their velocities. No constraint stabilisation (like ours).

        Returns
        -------
        dict
            ``t`` (outputs + 1,), ``x`` (outputs + 1, 6) the platform pose [m, Gibbs], ``z_end_m``,
            ``e1_max_m`` the largest loop-closure gap over the outputs [m], ``rhs_evaluations``.
        """
        from scipy.integrate import solve_ivp

        pin = self.pin
        pm, pd = self.pin_model, self.pin_data
        q0, v0 = self.state(x0, np.zeros(6) if xdot0 is None else xdot0)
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

        times = np.linspace(0, duration, outputs + 1)
        sol = solve_ivp(rhs, (0, duration), np.concatenate([q0, v0]), method="RK45", rtol=rtol, atol=atol,
                        t_eval=times)
        gap, poses = 0.0, []
        for y in sol.y.T:
            q = y[:nq].copy()
            q[3:7] /= np.linalg.norm(q[3:7])
            poses.append(self.platform_pose(q))
            gap = max(gap, self.closure_gap(q))
        poses = np.array(poses)
        return {"t": sol.t, "x": poses, "z_end_m": float(poses[-1, 2]), "e1_max_m": gap,
                "rhs_evaluations": int(sol.nfev)}


# the twins of the mechanisms that are not a platform on six legs, by dotted path (imported on first use)
register_twin_class("five_bar", "srspm_ctrl.testing.five_bar_twin:FiveBarTwin")
register_twin_class("rrr3_planar", "srspm_ctrl.testing.rrr3_twin:PlanarRRRTwin")
register_twin_class("delta", "srspm_ctrl.testing.delta_twin:DeltaTwin")
register_twin_class("prs3", "srspm_ctrl.testing.prs_twin:PRSTwin")
register_twin("ups", PinocchioOracle._build_ups)
register_twin("ups8", PinocchioOracle._build_ups)
register_twin("rss", PinocchioOracle._build_rss)
register_twin("pus", PinocchioOracle._build_pus)
