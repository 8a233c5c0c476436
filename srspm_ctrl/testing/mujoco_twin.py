"""A MuJoCo peer: the mechanism as MuJoCo's users would build it, an open tree closed by equality constraints.

Used by the benchmarks and their tests (``pip install mujoco``); nothing in the toolkit depends on it. The
tree is the Pinocchio twin's (:class:`~srspm_ctrl.testing.pinocchio_twins.PinocchioOracle`, which reads the
model file's numbers itself): its joints become MJCF joints, consecutive joints with no body between them
one MuJoCo body with several joints (MuJoCo refuses a moving body without mass), each leg's spherical joint
a ``connect`` equality between a site on the leg and one on the platform, the actuated joints ``motor``
actuators (gear 1, unlimited) and the rotors' reflected inertia the joints' ``armature``.

MuJoCo's constraints are soft: an equality is a spring-damper of time constant ``solref[0]`` whose
impedance ``solimp`` sets how much of it is regularisation, and its solver stops at a tolerance. So the
loop closes only approximately, and how well is what the benchmarks measure beside the toolkit's exact
extended-space model, whose loops close to rounding.

Coordinates: the platform's free joint holds ``(p, quaternion (w, x, y, z))`` and ``(p_dot in the world
frame, omega in the platform frame)``; the task pose is ``(p, Gibbs vector c)`` with ``c = q_xyz / q_w``.
"""

import numpy as np

from .pinocchio_twins import PinocchioOracle, gibbs_rate_matrix, gibbs_rotation, import_peer

__all__ = ["MujocoTwin", "MUJOCO_DEFAULT_CONSTRAINTS", "LEAST_INERTIA", "mjcf", "stiff_constraints"]

#: MuJoCo's own defaults for an equality (``solref``, ``solimp``): what a user gets without tuning
MUJOCO_DEFAULT_CONSTRAINTS = ((0.02, 1.0), (0.9, 0.95, 0.001, 0.5, 2.0))


def stiff_constraints(timestep):
    """The stiffest closure MuJoCo's documentation advises for ``timestep`` [s]: a time constant of two
    steps, critically damped, and an impedance of 0.9999 (``(solref, solimp)``)."""
    return (2.0 * float(timestep), 1.0), (0.9999, 0.9999, 0.001, 0.5, 2.0)


def _import_mujoco():
    return import_peer("mujoco", "mujoco", "the MuJoCo twin")


def _numbers(values):
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _quaternion(rotation):
    """MuJoCo's ``(w, x, y, z)`` of a rotation matrix (3, 3)."""
    mujoco = _import_mujoco()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, float).ravel())
    return quat


_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_element(joint_model, name, armature):
    """The MJCF ``<joint>`` of a one-degree-of-freedom Pinocchio joint."""
    kind = joint_model.shortname()
    if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        mj_type, axis = "hinge", _AXES[kind[-1]]
    elif kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        mj_type, axis = "slide", _AXES[kind[-1]]
    elif kind == "JointModelPrismaticUnaligned":
        mj_type, axis = "slide", joint_model.extract().axis
    elif kind == "JointModelRevoluteUnaligned":
        mj_type, axis = "hinge", joint_model.extract().axis
    else:  # pragma: no cover - the shipped twins use the kinds above
        raise ValueError(f"joint {name}: no MuJoCo joint for Pinocchio's {kind}")
    return (f'<joint name="{name}" type="{mj_type}" axis="{_numbers(axis)}" armature="{float(armature):.17g}" '
            'limited="false" damping="0"/>')


#: the least principal inertia [kg m^2] MuJoCo is given: a slender rod's zero axial inertia (its spin is
#: not a coordinate of the model) raised to it, which changes no acceleration measurably
LEAST_INERTIA = 1e-12


def _inertial_element(inertia):
    """The MJCF ``<inertial>`` of a Pinocchio inertia: its principal moments and axes, each moment at least
    :data:`LEAST_INERTIA` (MuJoCo refuses a zero one)."""
    moments, axes = np.linalg.eigh(inertia.inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return (f'<inertial pos="{_numbers(inertia.lever)}" quat="{_numbers(_quaternion(axes))}" '
            f'mass="{inertia.mass:.17g}" diaginertia="{_numbers(np.maximum(moments, LEAST_INERTIA))}"/>')


def mjcf(oracle, timestep=1e-3, integrator="RK4", constraints=MUJOCO_DEFAULT_CONSTRAINTS, pose=None):
    """The MJCF text of ``oracle``'s tree with its closures (see the module's docstring).

    Parameters
    ----------
    oracle : PinocchioOracle
    timestep : float
        MuJoCo's step [s].
    integrator : str
        ``Euler``, ``RK4``, ``implicit`` or ``implicitfast``.
    constraints : ((2,), (5,))
        The equalities' ``solref`` and ``solimp``.
    pose : (6,) or None
        The platform's pose in the file (its ``qpos0``); the state is set afterwards anyway.
    """
    pm = oracle.pin_model
    solref, solimp = constraints
    children = {j: [k for k in range(1, pm.njoints) if pm.parents[k] == j] for j in range(pm.njoints)}

    def identity(placement):
        return np.allclose(placement.rotation, np.eye(3)) and not np.any(placement.translation)

    def group(first):  # joints that share one MuJoCo body: massless links with one child at the same frame
        joints = [first]
        while (pm.inertias[joints[-1]].mass == 0.0 and len(children[joints[-1]]) == 1
               and identity(pm.jointPlacements[children[joints[-1]][0]])):
            joints.append(children[joints[-1]][0])
        return joints

    sites = {}  # pin joint -> list of (site name, point in its frame)
    for k, cm in enumerate(oracle.constraint_models):
        sites.setdefault(cm.joint1_id, []).append((f"closure{k + 1}_leg", cm.joint1_placement.translation))
        sites.setdefault(cm.joint2_id, []).append((f"closure{k + 1}_platform", cm.joint2_placement.translation))

    def body(first, indent):
        joints = group(first)
        placement = pm.jointPlacements[first]
        pad = " " * indent
        lines = [f'{pad}<body name="{pm.names[joints[-1]]}_body" pos="{_numbers(placement.translation)}" '
                 f'quat="{_numbers(_quaternion(placement.rotation))}">']
        for j in joints:
            lines.append(f"{pad}  " + _joint_element(pm.joints[j], pm.names[j], pm.armature[pm.joints[j].idx_v]))
        if pm.inertias[joints[-1]].mass <= 0.0:
            raise ValueError(f"joint {pm.names[joints[-1]]}: a moving body without mass, which MuJoCo refuses")
        lines.append(f"{pad}  " + _inertial_element(pm.inertias[joints[-1]]))
        lines += [f'{pad}  <site name="{name}" pos="{_numbers(point)}" size="0.005"/>'
                  for name, point in sites.get(joints[-1], [])]
        for child in children[joints[-1]]:
            lines += body(child, indent + 2)
        lines.append(f"{pad}</body>")
        return lines

    platform = oracle.platform_joint
    pose = np.zeros(6) if pose is None else np.asarray(pose, float)
    quat = np.concatenate([[1.0], pose[3:6]]) / np.sqrt(1.0 + pose[3:6] @ pose[3:6])
    legs = [j for j in children[0] if j != platform]
    platform_lines = [f'    <body name="platform" pos="{_numbers(pose[0:3])}" quat="{_numbers(quat)}">',
                      '      <freejoint name="platform"/>',
                      "      " + _inertial_element(pm.inertias[platform])]
    platform_lines += [f'      <site name="{name}" pos="{_numbers(point)}" size="0.005"/>'
                       for name, point in sites.get(platform, [])]
    platform_lines.append("    </body>")
    leg_lines = [line for j in legs for line in body(j, 4)]
    equalities = [f'    <connect name="closure{k + 1}" site1="closure{k + 1}_leg" site2="closure{k + 1}_platform" '
                  f'solref="{_numbers(solref)}" solimp="{_numbers(solimp)}"/>'
                  for k in range(len(oracle.constraint_models))]
    actuated = [pm.names[j] for j in range(1, pm.njoints) if pm.joints[j].idx_v in set(oracle.actuated_dofs)]
    order = {pm.joints[pm.getJointId(n)].idx_v: n for n in actuated}
    motors = [f'    <motor name="{order[v]}" joint="{order[v]}" gear="1"/>' for v in oracle.actuated_dofs]
    gravity = pm.gravity.linear
    return "\n".join([
        f'<mujoco model="{oracle.spec.name}">',
        f'  <option timestep="{float(timestep):.17g}" integrator="{integrator}" gravity="{_numbers(gravity)}" '
        'tolerance="1e-10" iterations="100">',
        '    <flag energy="enable" contact="disable"/>',
        "  </option>",
        "  <worldbody>", *platform_lines, *leg_lines, "  </worldbody>",
        "  <equality>", *equalities, "  </equality>",
        "  <actuator>", *motors, "  </actuator>",
        "</mujoco>", ""])


class MujocoTwin:
    """The model's mechanism in MuJoCo (:func:`mjcf` of its Pinocchio twin), with conversions to task coordinates.

    Parameters
    ----------
    model : Model or ModelSpec
        A platform-and-legs family (``ups``, ``ups8``, ``rss``, ``pus``).
    timestep : float
        MuJoCo's step [s].
    integrator : str
        MuJoCo's integrator (``RK4``, ``Euler``, ``implicit``, ``implicitfast``).
    constraints : ((2,), (5,))
        The closures' ``(solref, solimp)``; default MuJoCo's own (:data:`MUJOCO_DEFAULT_CONSTRAINTS`).

    Attributes
    ----------
    oracle : PinocchioOracle
        The tree's source, also the consistent initial states' (its own closure Newton).
    xml : str
        The MJCF.
    mj_model, mj_data : mujoco objects
    """

    def __init__(self, model, timestep=1e-3, integrator="RK4", constraints=MUJOCO_DEFAULT_CONSTRAINTS):
        self.mujoco = mujoco = _import_mujoco()
        self.oracle = PinocchioOracle(model)
        self.xml = mjcf(self.oracle, timestep, integrator, constraints)
        self.mj_model = mujoco.MjModel.from_xml_string(self.xml)
        self.mj_data = mujoco.MjData(self.mj_model)
        pm = self.oracle.pin_model
        if (self.mj_model.nq, self.mj_model.nv) != (pm.nq, pm.nv):  # pragma: no cover - a translation defect
            raise AssertionError("the MJCF's coordinates do not match the tree's")
        names = self.mujoco.mjtObj.mjOBJ_SITE
        self._site_pairs = np.array([[mujoco.mj_name2id(self.mj_model, names, f"closure{k + 1}_{side}")
                                      for side in ("leg", "platform")]
                                     for k in range(len(self.oracle.constraint_models))])
        self.actuated_qpos = np.array([pm.joints[pm.getJointId(self._actuated_name(v))].idx_q
                                       for v in self.oracle.actuated_dofs])
        self.actuated_qvel = np.asarray(self.oracle.actuated_dofs)

    def _actuated_name(self, velocity_index):
        pm = self.oracle.pin_model
        return next(pm.names[j] for j in range(1, pm.njoints) if pm.joints[j].idx_v == velocity_index
                    and pm.joints[j].nv == 1)

    # -- state ------------------------------------------------------------------
    def set_state(self, x, xdot=None, time=0.0):
        """The consistent state at task pose ``x`` (6,) and rates ``xdot`` (6,) (the oracle's closure); returns self."""
        x = np.asarray(x, float)
        q, v = self.oracle.state(x, np.zeros(6) if xdot is None else xdot)
        d = self.mj_data
        d.qpos[:] = np.concatenate([q[0:3], [q[6]], q[3:6], q[7:]])  # Pinocchio's quaternion is (x, y, z, w)
        d.qvel[:] = np.concatenate([gibbs_rotation(x[3:6]) @ v[0:3], v[3:]])
        d.ctrl[:] = 0.0
        d.time = float(time)
        self.mujoco.mj_forward(self.mj_model, d)
        return self

    def task_state(self):
        """``(x, xdot)`` (6,), (6,): the platform's pose ``(p, c)`` and its rates ``(p_dot, c_dot)`` now."""
        d = self.mj_data
        w, xyz = d.qpos[3], d.qpos[4:7]
        c = xyz / w
        x = np.concatenate([d.qpos[0:3], c])
        cdot = np.linalg.solve(gibbs_rate_matrix(c), d.qvel[3:6])
        return x, np.concatenate([d.qvel[0:3], cdot])

    def actuators(self):
        """``(theta, theta_dot)``: the actuated joints' coordinates and rates now (what the drives' sensors read)."""
        d = self.mj_data
        return d.qpos[self.actuated_qpos].copy(), d.qvel[self.actuated_qvel].copy()

    def closure_gap(self):
        """Largest loop-closure gap [m] now: the distance between each closure's two sites."""
        p = self.mj_data.site_xpos
        return float(np.max(np.linalg.norm(p[self._site_pairs[:, 0]] - p[self._site_pairs[:, 1]], axis=1)))

    def energy(self):
        """Kinetic plus potential energy [J] now (MuJoCo's own sum)."""
        return float(np.sum(self.mj_data.energy))

    # -- dynamics -----------------------------------------------------------------
    def task_accelerations(self, x, xdot, tau):
        """MuJoCo's accelerations ``(p_ddot, c_ddot)`` (6,) at the consistent state under efforts ``tau``."""
        self.set_state(x, xdot)
        self.mj_data.ctrl[:] = tau
        self.mujoco.mj_forward(self.mj_model, self.mj_data)
        qacc = self.mj_data.qacc
        x, xdot = np.asarray(x, float), np.asarray(xdot, float)
        w, w_dot = gibbs_rate_matrix(x[3:6], xdot[3:6])
        return np.concatenate([qacc[0:3], np.linalg.solve(w, qacc[3:6] - w_dot @ xdot[3:6])])

    def step(self, tau, steps=1):
        """``steps`` MuJoCo steps under actuator efforts ``tau`` held."""
        self.mj_data.ctrl[:] = tau
        for _ in range(steps):
            self.mujoco.mj_step(self.mj_model, self.mj_data)

    # -- runs -------------------------------------------------------------------
    def _observe(self):
        """Positions, energies and site positions of the current state (MuJoCo's step leaves them a step behind)."""
        self.mujoco.mj_forward(self.mj_model, self.mj_data)

    def simulate_free_fall(self, x0, duration=1.0, outputs=100, xdot0=None):
        """Free fall from the consistent state at ``x0`` (zero efforts), sampled at ``outputs + 1`` instants.

        ``duration / outputs`` must be a whole number of MuJoCo steps.

        Returns
        -------
        dict
            ``t`` (outputs + 1,) [s], ``x`` (outputs + 1, 6) poses, ``closure_gap_m`` (outputs + 1,),
            ``energy_J`` (outputs + 1,), ``wall_s`` the stepping's wall time (the sampling not counted),
            ``steps``.
        """
        import time

        per_output = self._steps_per(duration / outputs)
        self.set_state(x0, xdot0)
        t, poses, gaps, energies, wall = [], [], [], [], 0.0
        for k in range(outputs + 1):
            if k:
                start = time.perf_counter()
                self.step(np.zeros(self.mj_model.nu), per_output)
                wall += time.perf_counter() - start
                self._observe()
            t.append(self.mj_data.time)
            poses.append(self.task_state()[0])
            gaps.append(self.closure_gap())
            energies.append(self.energy())
        return {"t": np.array(t), "x": np.array(poses), "closure_gap_m": np.array(gaps),
                "energy_J": np.array(energies), "wall_s": wall, "steps": outputs * per_output}

    def simulate_tracking(self, controller, x0, duration, xdot0=None):
        """A sampled-data run: ``controller`` (set up, with a control period) reads the actuated joints each period
        and its efforts are held over the period's MuJoCo steps.

        Returns
        -------
        dict
            ``t`` (periods + 1,) [s], ``x`` (periods + 1, 6) poses, ``error_m`` (periods + 1,) the position's
            distance from the reference, ``closure_gap_m`` (periods + 1,), ``wall_s`` the whole loop's wall
            time (controller included), ``controller_s`` the controller's share.
        """
        import time

        period = controller.period
        per_period = self._steps_per(period)
        periods = int(round(duration / period))
        self.set_state(x0, xdot0)
        data = controller.create_data(np.asarray(x0, float))
        reference = controller.reference
        t, poses, errors, gaps, wall, in_controller = [], [], [], [], 0.0, 0.0
        for k in range(periods + 1):
            now = k * period
            x = self.task_state()[0]
            t.append(now)
            poses.append(x)
            errors.append(float(np.linalg.norm(x[0:3] - np.asarray(reference(now)[0], float)[0:3])))
            gaps.append(self.closure_gap())
            if k == periods:
                break
            start = time.perf_counter()
            tau = controller.step(data, now, *self.actuators())
            middle = time.perf_counter()
            self.step(tau, per_period)
            wall += time.perf_counter() - start
            in_controller += middle - start
            self._observe()
        return {"t": np.array(t), "x": np.array(poses), "error_m": np.array(errors),
                "closure_gap_m": np.array(gaps), "wall_s": wall, "controller_s": in_controller,
                "steps": periods * per_period}

    def _steps_per(self, interval):
        steps = interval / self.mj_model.opt.timestep
        if abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < 1:
            raise ValueError(f"{interval} s is not a whole number of MuJoCo steps of {self.mj_model.opt.timestep} s")
        return int(round(steps))
