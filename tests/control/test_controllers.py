"""Every controller type through one invariant, each law against an independent evaluation at one state.

In the manner of Drake's controller tests: the efforts a controller returns at one state are
compared with the law written out in numpy from the model's inverse dynamics; and every
registered controller type runs the same regulation task (hold a pose from an offset, exact
model), which each must finish at rest on the pose, holding the statics that the independent
Pinocchio twin computes by virtual work.
"""

import numpy as np
import pytest

from srspm_ctrl import plugins
from srspm_ctrl.control import ComputedTorque, GravityPD
from srspm_ctrl.control.computed_torque import ComputedTorqueSettings
from srspm_ctrl.errors import InputError, SpecError
from srspm_ctrl.simulation.closed_loop import simulate_tracking
from srspm_ctrl.trajectories import circle, hold

CONTROLLERS = plugins.controllers.names()


def _state(model, ref, t, offset):
    """A measured state near the reference: actuators and rates of ``x_d(t) + offset``, ``xdot_d + offset/10``."""
    x_d, xd_d, _ = ref(t)
    x = x_d + offset
    xd = xd_d + offset / 10
    q = model.inverse_kinematics(x)
    qd = np.asarray(model.task_functions["velocity_map"](x)) @ xd
    act = model.mechanism.actuators
    return x, xd, q[act], qd[act]


@pytest.mark.parametrize("space", ["actuator", "task"])
def test_computed_torque_equals_inverse_dynamics_of_the_pd_command(srspm, space):
    ref = circle()
    ctrl = ComputedTorque(space=space, kp=[2000, 1500, 2500, 1800, 2200, 1000], kd=[60, 90, 120, 80, 100, 70])
    ctrl.setup(srspm, ref)
    t, offset = 0.3, np.r_[0.004, -0.003, 0.002, 0.01, -0.02, 0.015]
    x, xd, theta, thetadot = _state(srspm, ref, t, offset)
    data = ctrl.create_data(x + 1e-4)  # a warm start the FK must correct
    tau = ctrl.step(data, t, theta, thetadot)
    x_d, xd_d, xdd_d = ref(t)
    kp, kd = ctrl.gains.kp, ctrl.gains.kd
    tf = srspm.task_functions
    if space == "task":
        command = xdd_d + kd * (xd_d - xd) + kp * (x_d - x)
    else:  # the PD on the actuators, mapped back through theta = theta(x): theta'' = J x'' + Jdot x'
        jac, jac_d = (np.asarray(tf["actuator_jacobian"](p)) for p in (x, x_d))
        bias, bias_d = (np.asarray(tf["actuator_bias"](p, v)).ravel() for p, v in ((x, xd), (x_d, xd_d)))
        theta_d = np.asarray(tf["actuator_coordinates"](x_d)).ravel()
        thetadd_cmd = jac_d @ xdd_d + bias_d + kd * (jac_d @ xd_d - thetadot) + kp * (theta_d - theta)
        command = np.linalg.solve(jac, thetadd_cmd - bias)
    expected = srspm.inverse_dynamics(x, xd, command)
    assert np.max(np.abs(tau - expected)) <= 1e-9 * np.max(np.abs(expected))
    assert np.max(np.abs(data.memory - x)) <= 1e-12  # the FK found the pose


def test_gravity_pd_equals_its_law_and_its_gains_match_the_twins_masses(srspm):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    ref = circle()
    ctrl = GravityPD().setup(srspm, ref)
    t, offset = 0.2, np.r_[0.003, 0.002, -0.004, 0.01, 0.0, -0.01]
    x, xd, theta, thetadot = _state(srspm, ref, t, offset)
    tau = ctrl.step(ctrl.create_data(x), t, theta, thetadot)
    x_d, xd_d, _ = ref(t)
    tf = srspm.task_functions
    kp, kd = ctrl.gain_values()
    theta_d = np.asarray(tf["actuator_coordinates"](x_d)).ravel()
    thetadot_d = np.asarray(tf["actuator_jacobian"](x_d)) @ xd_d
    expected = kp * (theta_d - theta) + kd * (thetadot_d - thetadot) + srspm.inverse_dynamics(x, np.zeros(6),
                                                                                              np.zeros(6))
    assert np.max(np.abs(tau - expected)) <= 1e-9 * np.max(np.abs(expected))
    # the default gains: m_i omega_n^2 with m_i the diagonal of J^-T M_x J^-1 at home, here from the twin
    oracle = PinocchioOracle(srspm)
    home = srspm.mechanism.home
    step = 1e-6
    jac = np.column_stack([(oracle.actuator_coordinates(home + step * e) - oracle.actuator_coordinates(home - step * e))
                           / (2 * step) for e in np.eye(6)])
    inv = np.linalg.inv(jac)
    masses = np.diag(inv.T @ oracle.mass_matrix(home) @ inv)
    assert np.allclose(kp, masses * 2000.0, rtol=1e-7)  # differences of the twin's closure: measured 3e-10
    assert np.allclose(kd, 2 * np.sqrt(2000.0) * masses, rtol=1e-7)


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_regulates_a_pose_to_rest_on_the_statics(srspm, name, tmp_path):
    """Exact model, hold the home pose from a 1 cm offset: every controller type ends still, on the pose, with the statics.

    The C-library controller runs computed torque for the same task, exported and built."""
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    cls = plugins.controllers.get(name)
    home = srspm.mechanism.home
    if name == "c_library":
        from srspm_ctrl.build.codegen import find_compiler
        from srspm_ctrl.deploy.library import export_library
        from srspm_ctrl.deploy.targets import build_library

        if find_compiler() is None:
            pytest.skip("the C-library controller needs a C compiler to build its library")
        export_library(ComputedTorque().setup(srspm, hold(home)), tmp_path / "ct", "hold_ct")
        build_library(tmp_path / "ct", targets=("libhold_ct.so",))
        ctrl = cls(path=str(tmp_path / "ct")).setup(srspm, hold(home))
    else:
        ctrl = cls().setup(srspm, hold(home))
    r = simulate_tracking(ctrl, srspm, home + np.r_[0.01, -0.01, 0.01, 0, 0, 0], duration=2.0)
    assert r.completed, r.message
    assert r.series["error_m"][-1] < 1e-6  # measured: below 1e-9 for computed torque and gravity PD
    assert np.max(np.abs(r.series["xdot"][-1])) < 1e-5
    statics = PinocchioOracle(srspm).statics(home)
    assert np.max(np.abs(r.series["tau"][-1] - statics)) <= 1e-4 * np.max(np.abs(statics))
    assert 0 < r.summary["controller_update_us"] < 1e5  # an update takes time, and less than a tenth of a second


def test_controller_protocol_errors_name_the_argument(srspm):
    with pytest.raises(InputError, match="kp"):
        ComputedTorque(kp=-1.0)
    with pytest.raises(InputError, match="no_such_option"):
        ComputedTorque(no_such_option=1)
    with pytest.raises(InputError, match="not both"):
        ComputedTorque(kp=100.0, natural_frequency=10.0)
    ctrl = ComputedTorque()
    with pytest.raises(InputError, match="not set up"):
        ctrl.create_data()
    ctrl.setup(srspm, circle())
    with pytest.raises(InputError, match="already set up"):
        ctrl.setup(srspm, circle())
    with pytest.raises(InputError, match="tau_limit"):
        ComputedTorque(tau_limit=[1.0, 2.0]).setup(srspm, circle())


def test_settings_from_a_file_and_from_keywords_are_one(srspm):
    from_file = ComputedTorqueSettings.from_dict({"kp": 3000, "tau_limit": [500] * 6})
    from_keywords = ComputedTorque(kp=3000.0, tau_limit=[500.0] * 6).settings
    assert from_file == from_keywords
    assert ComputedTorqueSettings.from_dict({}) == ComputedTorque().settings
    with pytest.raises(SpecError, match="controller.kp"):
        ComputedTorqueSettings.from_dict({"kp": ".inf"}, prefix="controller")


def test_gravity_pd_loses_to_computed_torque_at_speed(srspm):
    """The baseline's error grows with speed where computed torque's does not (report's literature review)."""
    errors = {}
    for period in (8.0, 1.57):
        ref = circle(period=period)
        for cls in (ComputedTorque, GravityPD):
            r = simulate_tracking(cls().setup(srspm, ref), srspm, ref(0.0)[0], duration=0.8)
            errors[cls.name, period] = r.summary["max_error_after_settle_m"]
    assert errors["gravity_pd", 1.57] > 5 * errors["gravity_pd", 8.0]  # 1.6 m/s against 0.31 m/s
    assert errors["gravity_pd", 1.57] > 50 * errors["computed_torque", 1.57]


def test_a_controller_without_a_label_is_named_in_words_and_its_fk_tolerance_is_bounded():
    """Figures name a controller by its label, or its registered name with spaces; a pose-feedback controller's
    FK tolerance of half a metre (or rad) is no convergence test and is refused, naming the key."""
    from srspm_ctrl.control.pose_feedback import PoseFeedbackSettings

    class Unlabelled(GravityPD):
        name, label = "plain_joint_pd", ""

    assert Unlabelled().describe() == "plain joint pd" and GravityPD().describe() == GravityPD.label
    with pytest.raises(InputError, match="fk_tol"):
        PoseFeedbackSettings.from_options(None, fk_tol=0.5)
    assert PoseFeedbackSettings.from_options(None, fk_tol=1e-3).fk_tol == 1e-3


def test_the_pose_estimate_never_changes_the_memory_it_is_given(srspm):
    """A tracker that finds the pose before the update (first order, nearest branch) puts it into a copy of the
    controller's memory: the caller's memory is the same afterwards, whatever ``with_pose`` does to its argument."""
    from srspm_ctrl.control.pose_estimate import PoseEstimator

    home = np.array(srspm.mechanism.home, dtype=float)
    x = home + np.array([0.004, -0.003, 0.002, 0.001, 0.0, -0.002])
    theta = np.asarray(srspm.task_functions["actuator_coordinates"](x)).ravel()

    def with_pose(memory, pose):  # an MPC-like memory: the pose first, written in place
        memory[:6] = pose
        return memory

    for tracker in ("first_order", "nearest_neighbour"):
        estimator = PoseEstimator(srspm, tracker, 1e-12, 25)
        memory = np.concatenate([home, [7.0, 8.0]])
        before = memory.copy()
        seen = []
        out = estimator.update(lambda m: seen.append(m.copy()) or {"ok": np.array([1.0]), "work": np.array([0.0]),
                                                                   "memory_next": m},
                               theta, memory, 0.0, pose_of=lambda m: m[:6], with_pose=with_pose)
        assert np.array_equal(memory, before), tracker
        assert out["ok"][0] == 1.0 and np.array_equal(seen[0][6:], [7, 8])
        if tracker == "nearest_neighbour":  # the branch search finds the pose; first order starts from its guess
            assert np.allclose(seen[0][:6], x, atol=1e-9)


def test_a_c_library_rate_is_a_rate_and_a_failed_fk_finish_names_its_time(srspm):
    from srspm_ctrl.control.c_library import CLibrarySettings
    from srspm_ctrl.control.pose_estimate import PoseEstimator
    from srspm_ctrl.errors import KinematicsError

    with pytest.raises(InputError, match="rate"):
        CLibrarySettings.from_options(None, path="anywhere", rate=-10.0)
    estimator = PoseEstimator(srspm, "newton", 1e-12, 3)
    theta = np.full(6, 5.0)  # legs of 5 m: no pose of the SRSPM has them
    home = np.array(srspm.mechanism.home, dtype=float)
    not_converged = {"ok": np.array([0.0]), "work": np.array([8.0]), "memory_next": home}
    with pytest.raises(KinematicsError, match="t = 0.25 s"):
        estimator.update(lambda m: dict(not_converged), theta, home, 0.25)
