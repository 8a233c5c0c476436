"""The regressor: the inverse dynamics linear in the standard inertial parameters, and its base parameters.

Answers known independently: the model's own inverse dynamics (Newton-Euler on the bodies' COMs, a
different route from the regressor's Lagrangian in the standard parameters) at random states, for the
model's parameters and for random ones; the friction law; a mass at a fixed joint moves nothing.
"""

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.dynamics.regressor import STANDARD_PARAMETERS, Regressor, base_parameters
from srspm_ctrl.errors import InputError

MODELS = ("srspm", "rss6", "pus6", "srspm_electric")


def task_states(model, count, seed):
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    x = centre + rng.uniform(-0.3, 0.3, (count, 6)) * half
    return x, rng.normal(0, 0.3, (count, 6)), rng.normal(0, 2.0, (count, 6))


def mechanical(model, y):
    """The columns of the bodies and the rotors (the inverse dynamics' share; friction and offset are apart)."""
    k = 10 * len(model.system.bodies) + (model.n_actuators if model.actuation.present else 0)
    return y[:, :k]


@pytest.mark.parametrize("name", MODELS)
def test_the_regressor_times_the_parameters_is_the_inverse_dynamics(name):
    model = sc.load_model(name)
    regressor = Regressor(model)
    p = regressor.values()
    k = mechanical(model, np.zeros((1, len(p)))).shape[1]
    for x, xd, xdd in zip(*task_states(model, 6, seed=2)):
        tau = model.inverse_dynamics(x, xd, xdd)
        assert np.max(np.abs(mechanical(model, regressor(x, xd, xdd)) @ p[:k] - tau)) <= 1e-12 * np.max(np.abs(tau))


def test_the_regressor_is_linear_in_random_parameters():
    # one regressor (it depends on the geometry only) against models with other masses, COMs and inertias
    base = sc.load_model("rss6")
    regressor = Regressor(base)
    rng = np.random.default_rng(5)
    for _ in range(3):
        other = sc.load_model("rss6", {
            "platform": {"mass": float(rng.uniform(1, 5)), "inertia": list(rng.uniform(0.05, 0.08, 3))},
            "crank": {"mass": float(rng.uniform(0.5, 2)), "com": float(rng.uniform(0.01, 0.1))},
            "rod": {"mass": float(rng.uniform(0.2, 1)), "com": float(rng.uniform(0.1, 0.5))}})
        p = Regressor(other).values()
        for x, xd, xdd in zip(*task_states(base, 3, seed=6)):
            tau = other.inverse_dynamics(x, xd, xdd)
            assert np.max(np.abs(regressor(x, xd, xdd) @ p - tau)) <= 1e-11 * np.max(np.abs(tau))


def test_the_actuator_space_regressor_and_the_batch():
    model = sc.load_model("pus6")
    x, xd, xdd = task_states(model, 4, seed=8)
    regressor = model.regressor_function
    stacked = regressor.batch(x, xd, xdd)
    for i in range(4):
        y = regressor(x[i], xd[i], xdd[i])
        assert np.array_equal(stacked[6 * i:6 * i + 6], y)
        jac = np.asarray(model.task_functions["actuator_jacobian"](x[i]), float)
        theta = model.inverse_kinematics(x[i])[model.mechanism.actuators]
        thetadot = jac @ xd[i]
        thetaddot = jac @ xdd[i] + np.asarray(model.task_functions["actuator_bias"](x[i], xd[i]), float).ravel()
        assert np.max(np.abs(model.regressor(theta, thetadot, thetaddot, x_guess=x[i]) - y)) <= 1e-9 * np.max(np.abs(y))
    assert len(model.parameter_names()) == stacked.shape[1] == 10 * 13
    assert model.parameter_names()[:2] == ("platform.mass", "platform.mx")


def test_the_friction_columns_are_the_friction_law_without_its_peak():
    model = sc.load_model("srspm_electric", {"actuators": {"friction": {"static": None,
                                                                         "stribeck_velocity": None}}})
    regressor = Regressor(model)
    names, p = regressor.names, regressor.values()
    columns = [j for j, n in enumerate(names) if n.endswith((".coulomb", ".viscous"))]
    for x, xd, xdd in zip(*task_states(model, 3, seed=3)):
        thetadot = np.asarray(model.task_functions["actuator_jacobian"](x), float) @ xd
        friction = regressor(x, xd, xdd)[:, columns] @ p[columns]
        assert np.max(np.abs(friction - model.actuator_friction(thetadot))) <= 1e-12 * np.max(np.abs(friction))


@pytest.mark.parametrize("name", ["srspm", "rss6", "pus6"])
def test_base_parameters_are_stable_and_reproduce_the_efforts(name):
    model = sc.load_model(name)
    regressor = Regressor(model)
    small, large = base_parameters(regressor, samples=60, seed=1), base_parameters(regressor, samples=240, seed=2)
    assert small.rank == large.rank < len(regressor.names)
    x, xd, xdd = task_states(model, 5, seed=9)
    y, p = regressor.batch(x, xd, xdd), regressor.values()
    beta = large.combination @ p
    assert np.max(np.abs(y[:, large.independent] @ beta - y @ p)) <= 1e-10 * np.max(np.abs(y @ p))
    assert len(large.describe()) == large.rank


def test_a_mass_at_a_fixed_joint_is_no_base_parameter():
    # the cylinder hangs from its fixed base joint: its mass moves nothing (only its first moments do)
    regressor = Regressor(sc.load_model("srspm"))
    base = base_parameters(regressor, samples=60)
    used = {regressor.names[j] for j in np.flatnonzero(np.any(np.abs(base.combination) > 1e-9, axis=0))}
    assert not any(f"cylinder{i}.mass" in used for i in range(1, 7))
    assert all(f"piston{i}.mass" in used for i in range(1, 7))


def test_a_body_without_an_origin_has_no_regressor():
    from types import SimpleNamespace

    from srspm_ctrl.mechanisms.base import Body

    q = ca.SX.sym("q", 3)
    body = Body("ball", 1.0, np.eye(3), q, ca.SX(ca.DM.eye(3)))
    with pytest.raises(ValueError, match="origin"):
        Regressor(SimpleNamespace(system=SimpleNamespace(bodies=[body])))
    assert len(STANDARD_PARAMETERS) == 10
    with pytest.raises(InputError, match="numbers"):
        sc.load_model("srspm", parameters=("platform.mass",)).parameter_names()
