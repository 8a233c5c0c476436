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
