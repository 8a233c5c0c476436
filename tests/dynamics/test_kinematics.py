"""Kinematics: closed-form IK, Newton-Raphson FK round trips, angular velocity two ways."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import srspm_ctrl as sc
from srspm_ctrl import KinematicsError, SingularityError
from srspm_ctrl.core.geometry import angular_velocity_from_points, body_angular_velocity, rodrigues_matrix
from support import HOME



def test_home_leg_lengths(srspm):
    q = srspm.inverse_kinematics(HOME)
    assert np.allclose(q[6:12], 1.2527, atol=5e-5)  # docs/conventions.md, given to 4 decimals
    assert np.max(np.abs(np.asarray(srspm.system.functions["constraints"](q)))) < 1e-15


def test_rodrigues_matrix_is_a_rotation():
    rng = np.random.default_rng(0)
    for _ in range(10):
        c = rng.normal(size=3)
        r = np.asarray(ca.DM(rodrigues_matrix(c)))
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-14)
        assert np.isclose(np.linalg.det(r), 1.0, atol=1e-14)
        angle = 2 * np.arctan(np.linalg.norm(c))
        assert np.isclose(np.arccos((np.trace(r) - 1) / 2), angle, atol=1e-10)


pose = st.tuples(
    st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(0.8, 1.4),
    st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(-0.2, 0.2),
)
offset = st.tuples(*[st.floats(-0.02, 0.02)] * 6)


@settings(max_examples=60, deadline=None)
@given(pose, offset)
def test_fk_of_ik_round_trip(srspm, x, dx):
    x = np.array(x)
    q = srspm.inverse_kinematics(x)
    x_fk = srspm.forward_kinematics(q[srspm.mechanism.actuators], x + np.array(dx), tol=1e-13)
    assert np.allclose(x_fk, x, rtol=0, atol=1e-11)


def test_fk_nonconvergence_names_pose_and_residual(srspm):
    q = srspm.inverse_kinematics(HOME)
    with pytest.raises(KinematicsError) as info:
        srspm.forward_kinematics(q[6:12] + 0.05, HOME, tol=1e-14, max_iter=1)
    err = info.value
    assert err.residual is not None and err.residual > 1e-14
    assert "did not converge" in str(err) and "pose" in str(err) and "residual" in str(err)


def test_tracker_reports_singularity(srspm):
    """Near the base plane the actuator-space J_d loses rank: the tracker says so."""
    x = np.array([0.0, 0.0, 1e-3, 0.0, 0.0, 0.0])
    q = srspm.inverse_kinematics(x)
    tracker = srspm.tracker(singularity_measure="rcond", singularity_threshold=1e-3)
    with pytest.raises(SingularityError) as info:
        tracker.solve(q[6:12], q[srspm.actuator.dependent], time=0.5)
    assert info.value.time == 0.5 and info.value.measure < 1e-3
    # in the base plane itself J_d is singular: a step from 1 mm off it has no finite iterate, and the error
    # names the time and the actuator values it was solving at
    q = srspm.inverse_kinematics(np.zeros(6))
    with pytest.raises(SingularityError, match="singular constraint Jacobian") as info:
        srspm.tracker().solve(q[6:12], q[srspm.actuator.dependent] + 1e-3, time=0.5)
    assert info.value.time == 0.5 and np.array_equal(info.value.pose, q[6:12])


def test_angular_velocity_two_ways(srspm):
    """(R' R_dot)^v equals Angeles' three-point formula applied to three platform vertices."""
    x = ca.SX.sym("x", 6)
    xd = ca.SX.sym("xd", 6)
    rot = rodrigues_matrix(x[3:6])
    w_body = body_angular_velocity(rot, x, xd)
    qe = srspm.mechanism.inverse_kinematics(x)
    vertices = srspm.mechanism.skeleton(qe)["platform"][[0, 2, 4], :]
    vel = ca.reshape(ca.jtimes(ca.vec(vertices), x, xd), 3, 3)
    f = ca.Function("w", [x, xd], [rot @ w_body, vertices, vel])
    rng = np.random.default_rng(11)
    for _ in range(20):
        xv = HOME + rng.uniform(-0.2, 0.2, 6)
        xdv = rng.normal(size=6)
        w_world, pts, v = (np.asarray(a) for a in f(xv, xdv))
        w_points = angular_velocity_from_points(pts, v)
        assert np.allclose(w_points, w_world.ravel(), rtol=0, atol=1e-12 * np.linalg.norm(w_world))


def test_first_order_tracker_drifts_newton_does_not(srspm):
    """Report method 2 integrates the first-order closure and drifts; method 3 holds eta ~ tol."""
    from srspm_ctrl.simulation.free_fall import simulate_free_fall
    from srspm_ctrl.simulation.integrators import make_integrator

    # loose tolerance and sparse output, so that the steps are long and the drift shows
    loose = make_integrator("rkf45", rtol=1e-6, atol=1e-6)
    r1 = simulate_free_fall(srspm, HOME, duration=0.4, output_steps=2, space="actuator",
                            tracker="first_order", integrator=loose)
    r3 = simulate_free_fall(srspm, HOME, duration=0.4, output_steps=2, space="actuator",
                            tracker="newton", fk_tol=1e-12, integrator=loose)
    assert r3.summary["e1_max"] <= 1e-12
    assert r1.summary["e1_max"] > 1e-9  # drift is measurable: about 1e-7 m here
    assert r1.series["e1"][-1] > r1.series["e1"][1]  # and grows


def test_unreachable_pose_raises(srspm):
    # the leg vector of leg 1 along the world y axis: the universal joint cannot describe it
    from srspm_ctrl.mechanisms.hexapod import leg_attachments

    base, top = leg_attachments(srspm.spec)
    p = base[0] - top[0] + np.array([0.0, 0.7, 0.0])
    with pytest.raises(KinematicsError, match="leg 1"):
        srspm.inverse_kinematics(np.r_[p, 0, 0, 0])


def test_leg_lengths_and_potential_energy_at_a_tilted_pose_by_hand(srspm):
    """At x = (0.05, -0.03, 1.0) tilted 0.1 rad about x, the six leg lengths and the potential energy written
    out from the geometry: base vertices at +-gamma_b/2 about 0, 2pi/3, 4pi/3 on r_b = 1; each joined to the
    platform vertex at -pi/3 + gamma_t/2 (resp. +pi/3 - gamma_t/2) from the same pair centre on r_t = 0.5803;
    cylinder COM 0.75 m up the leg from the base, piston COM 0.25 m down from the platform vertex."""
    gb, gt, rb, rt = 0.2985, 0.6573, 1.0, 0.5803
    angle = 0.1
    p = np.array([0.05, -0.03, 1.0])
    rot = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    lengths, heights = [], 0.0
    for k in range(3):
        centre = 2 * np.pi * k / 3
        for base_angle, top_angle in ((centre - gb / 2, centre - np.pi / 3 + gt / 2),
                                      (centre + gb / 2, centre + np.pi / 3 - gt / 2)):
            b = rb * np.array([np.cos(base_angle), np.sin(base_angle), 0.0])
            a = p + rot @ (rt * np.array([np.cos(top_angle), np.sin(top_angle), 0.0]))
            d = a - b
            length = np.sqrt(d @ d)
            lengths.append(length)
            heights += 11.3404 * (0.75 * d[2] / length) + 1.15719 * (a[2] - 0.25 * d[2] / length)
    potential = 9.81 * (0.20339 * p[2] + heights)
    x = np.r_[p, np.tan(angle / 2), 0.0, 0.0]  # the Gibbs vector of a rotation about x
    assert np.max(np.abs(srspm.inverse_kinematics(x)[6:12] - lengths)) <= 1e-13
    assert srspm.energy(x, np.zeros(6)) == pytest.approx(potential, rel=1e-13)


def test_the_newton_settings_are_whole_numbers_in_their_ranges():
    """An iteration cap or a count of compiled steps is a whole number (2.5 is refused, naming the key); one
    compiled step is allowed, none is not; a tolerance of half a metre is no convergence test."""
    from srspm_ctrl.dynamics.kinematics import NewtonSettings
    from srspm_ctrl.errors import SrspmError

    for key, value in (("max_iter", 2.5), ("warm_steps", 0), ("cold_steps", 0), ("warm_steps", 2.5), ("tol", 0.5)):
        with pytest.raises(SrspmError, match=key):
            NewtonSettings.from_options(None, **{key: value})
    assert NewtonSettings.from_options(None, warm_steps=1, cold_steps=1, max_iter=0).warm_steps == 1


def test_the_pose_newton_takes_at_most_its_iteration_cap(srspm):
    """From a guess 3 cm and 0.02 rad away the pose needs n iterations: with a cap of n it converges in n, with
    n - 1 it is refused (the cap counts steps, not evaluations)."""
    from srspm_ctrl.dynamics.kinematics import PoseNewton

    x_true = HOME + np.array([0.01, -0.02, 0.015, 0.01, -0.005, 0.008])
    theta = np.asarray(srspm.task_functions["actuator_coordinates"](x_true)).ravel()
    guess = x_true + np.array([0.03, 0.0, 0.0, 0.0, 0.02, 0.0])
    free = PoseNewton(srspm, 1e-12, 100)
    assert free.iterations == 0  # none before its first solve (a run's work count starts from it)
    assert np.allclose(free.solve(theta, guess), x_true, atol=1e-10)
    n = free.iterations
    assert n >= 3
    capped = PoseNewton(srspm, 1e-12, n)
    assert np.allclose(capped.solve(theta, guess), x_true, atol=1e-10) and capped.iterations == n
    with pytest.raises(KinematicsError, match=f"in {n - 1} iterations") as caught:
        PoseNewton(srspm, 1e-12, n - 1).solve(theta, guess)
    # the error carries the last residual (above the tolerance) and the actuator values it was given
    assert caught.value.residual > 1e-12 and f"residual = {caught.value.residual:.3e}" in str(caught.value)
    assert np.array_equal(caught.value.pose, theta)


def test_a_newton_that_leaves_the_workspace_names_the_actuators_it_was_given(srspm):
    """Actuator values no pose reaches make the residual non-finite: the error says so with the values."""
    from srspm_ctrl.dynamics.kinematics import PoseNewton

    theta = np.array([1.0, 1.1, np.nan, 1.2, 1.0, 1.1])
    with pytest.raises(KinematicsError, match="left the workspace") as caught:
        PoseNewton(srspm, 1e-12, 10).solve(theta, HOME)
    assert np.array_equal(caught.value.pose, theta, equal_nan=True) and "pose = [1, 1.1, nan" in str(caught.value)


def test_the_actuator_space_newton_names_its_pose_and_residual_when_it_gives_up(srspm):
    """The dependent coordinates' Newton (actuator space) capped below what a far guess needs: the error names
    the independent coordinates it was solving at and its last residual."""
    from srspm_ctrl.dynamics.kinematics import NewtonTracker

    act = srspm.actuator
    q = srspm.inverse_kinematics(HOME + np.array([0.01, 0.0, 0.02, 0.0, 0.01, 0.0]))
    s, d = q[act.independent], q[act.dependent]
    tracker = NewtonTracker(act, 1e-12, 1)
    with pytest.raises(KinematicsError, match="in 1 iterations") as caught:
        tracker.solve(s, d + 0.05, time=0.25)
    assert np.array_equal(caught.value.pose, s) and caught.value.residual > 1e-12
    assert caught.value.time == 0.25 and "t = 0.25" in str(caught.value)  # when in the run it gave up


def test_the_branch_tracker_keeps_the_branch_nearest_the_previous_solution_whichever_it_is():
    # a 3-PRS's actuator values have four assembly modes: started near each, the tracker returns that one
    from srspm_ctrl.dynamics.trackers import NearestBranchTracker

    model = sc.load_model("prs3")
    theta = np.asarray(model.task_functions["actuator_coordinates"](np.array([0.62, 0.03, -0.02]))).ravel()
    modes = model.forward_kinematics_all(theta)
    assert len(modes) >= 3
    tracker = NearestBranchTracker(model, "pose", 1e-12)
    for mode in modes:
        np.testing.assert_array_equal(tracker.solve(theta, mode.x + 1e-3), mode.x)


def test_a_branch_tracker_counts_its_searches_from_zero(srspm):
    from srspm_ctrl.dynamics.trackers import NearestBranchTracker

    tracker = NearestBranchTracker(srspm, "pose", 1e-12)
    assert tracker.calls == 0
    theta = np.asarray(srspm.task_functions["actuator_coordinates"](HOME)).ravel()
    for k in range(3):
        tracker.solve(theta, HOME)
    assert tracker.calls == 3
