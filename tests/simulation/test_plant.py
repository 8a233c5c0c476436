"""The plant's guard: a crossed joint limit stops a run with an error naming the limit, its value and its bound."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import LimitError
from srspm_ctrl.simulation.plant import plant_of
from support import HOME

pytestmark = pytest.mark.smoke


def test_a_pose_past_a_stroke_is_named_with_the_leg_length_and_its_bound():
    model = sc.load_model("srspm", {"limits": {"actuator": [1.0, 1.3]}})
    low = HOME - np.array([0.0, 0.0, 0.35, 0.0, 0.0, 0.0])  # every leg shorter than 1.0 m here
    legs = np.asarray(model.task_functions["inverse_kinematics"](low), float).ravel()[6:12]  # unchecked IK
    assert np.all(legs < 1.0)
    guard = plant_of(model).guard
    state = np.concatenate([low, np.zeros(6)])
    assert float(np.asarray(guard.function(state)).ravel()[0]) < 0  # the margin says it is crossed
    error = guard.error(0.25, state)
    assert isinstance(error, LimitError)
    assert error.bound == pytest.approx(1.0) and error.value == pytest.approx(np.min(legs), abs=1e-12)
    assert error.time == 0.25 and str(error)  # a message a user can read
    assert "1" in str(error) and any(word in str(error) for word in ("stroke", "actuator", "leg"))


def test_the_second_order_right_hand_side_of_a_mass_on_a_spring():
    """``y = (s, sdot)``: ``ydot = (sdot, s_ddot)`` with the accelerations of the given forward dynamics; a mass
    on a spring, m s'' = -k s + tau, by hand."""
    import casadi as ca

    from srspm_ctrl.simulation.plant import second_order_rhs

    m, k = 2.0, 50.0
    s, sd, tau = ca.SX.sym("s", 2), ca.SX.sym("sd", 2), ca.SX.sym("tau", 2)
    spring = ca.Function("spring", [s, sd, tau], [(-k * s + tau) / m])
    rhs = second_order_rhs("spring_rhs", spring)
    y = np.array([0.1, -0.2, 0.3, 0.4])
    ydot = np.asarray(rhs(0.0, y, [1.0, -2.0])).ravel()
    assert rhs.name() == "spring_rhs"
    np.testing.assert_allclose(ydot, [0.3, 0.4, (-k * 0.1 + 1.0) / m, (-k * -0.2 - 2.0) / m], rtol=1e-15)
