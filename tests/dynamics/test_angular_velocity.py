"""The two angular-velocity formulations (three-point velocities, rotation derivative) against each other,
against the Gibbs map differentiated by complex step, and the dynamics of models built with either."""

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.dynamics.lagrangian import ConstrainedLagrangian
from srspm_ctrl.errors import SpecError
from srspm_ctrl.mechanisms.base import Body
from srspm_ctrl.spec.model_spec import ANGULAR_VELOCITY_FORMULATIONS

MODELS = ("srspm", "rss6", "pus6")
THREE = {"angular_velocity": "three_point_velocities"}


def rotation(c):
    """R(c) of the Gibbs vector, written out; works on complex numbers (for the complex step)."""
    cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return ((1 - c @ c) * np.eye(3) + 2 * np.outer(c, c) + 2 * cx) / (1 + c @ c)


def body_rate_by_complex_step(c, cdot, h=1e-30):
    """(R' R_dot)^v with R_dot = dR/dc c_dot by complex step: exact to round-off, no formula shared with the code."""
    rdot = rotation(c + 1j * h * cdot).imag / h
    w = rotation(c).T @ rdot
    return np.array([w[2, 1], w[0, 2], w[1, 0]])


def platform_rates(model, q, qd):
    jac = model.system.angular_velocity_jacobian("platform")
    return np.asarray(ca.Function("jw", [model.system.q], [jac])(q)).dot(qd)


@pytest.mark.parametrize("name", MODELS)
def test_both_formulations_give_the_gibbs_rate_to_round_off(name):
    rotation_model, three_model = sc.load_model(name), sc.load_model(name, THREE)
    assert (rotation_model.system.angular_velocity, three_model.system.angular_velocity) == ANGULAR_VELOCITY_FORMULATIONS
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.normal(0, 0.4, 24), rng.normal(0, 2.0, 24)
        reference = body_rate_by_complex_step(q[3:6], qd[3:6])
        for model in (rotation_model, three_model):
            w = platform_rates(model, q, qd)
            assert np.max(np.abs(w - reference)) <= 1e-12 * max(1.0, np.max(np.abs(reference)))


@pytest.mark.parametrize("name", MODELS)
def test_a_model_built_with_either_formulation_has_the_same_dynamics(name):
    a, b = sc.load_model(name), sc.load_model(name, THREE)
    centre, half = a.mechanism.workspace
    rng = np.random.default_rng(11)
    for _ in range(5):
        x = centre + rng.uniform(-0.4, 0.4, 6) * half
        xd, tau = rng.normal(0, 0.3, 6), rng.normal(0, 50.0, 6)
        xdd = a.forward_dynamics(x, xd, tau)
        assert np.max(np.abs(b.forward_dynamics(x, xd, tau) - xdd)) <= 1e-12 * np.max(np.abs(xdd))
        assert np.max(np.abs(b.inverse_dynamics(x, xd, xdd) - tau)) <= 1e-10 * np.max(np.abs(tau))
        assert abs(b.energy(x, xd) - a.energy(x, xd)) <= 1e-12 * abs(a.energy(x, xd))
    # the same numbers by another route: the three-point model costs more operations
    assert b.operation_count("forward_dynamics") > a.operation_count("forward_dynamics")


def test_three_points_need_a_body_that_declares_them():
    q = ca.SX.sym("q", 3)
    rot = ca.SX(ca.DM.eye(3))
    body = Body("ball", 1.0, np.eye(3), q, rot)
    with pytest.raises(ValueError, match="declares three points"):
        ConstrainedLagrangian(q, [body], ca.SX(0, 1), angular_velocity="three_point_velocities")
    with pytest.raises(ValueError, match="angular_velocity must be one of"):
        ConstrainedLagrangian(q, [body], ca.SX(0, 1), angular_velocity="euler")


def test_a_scenario_chooses_the_formulation_and_a_wrong_one_is_refused_naming_the_key():
    spec = sc.load_scenario("freefall")
    changed = spec.with_changes({"angular_velocity": "three_point_velocities"})
    assert changed.parts["model_spec"].angular_velocity == "three_point_velocities"
    assert spec.parts["model_spec"].angular_velocity == "rotation_derivative"
    with pytest.raises(SpecError) as info:
        spec.with_changes({"angular_velocity": "quaternion"})
    assert info.value.key == "angular_velocity"
    with pytest.raises(SpecError) as info:
        sc.load_model("srspm", {"angular_velocity": "quaternion"})
    assert "angular_velocity" in str(info.value)
