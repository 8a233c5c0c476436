"""The sensors: what the controller sees against the leg lengths by inverse kinematics, rounding by hand, late."""

import casadi as ca
import numpy as np
import pytest

from support import HOME
from srspm_ctrl.simulation.plant import plant_of
from srspm_ctrl.simulation.sensors import Sensors, quantised

pytestmark = pytest.mark.smoke


def _states(model, rng, n):
    """Plant states (x, xdot) near home with the leg lengths and rates they imply, from the model's own IK."""
    out = []
    for _ in range(n):
        x = HOME + rng.uniform(-0.05, 0.05, 6)
        xd = rng.normal(size=6) * 0.2
        legs = model.inverse_kinematics(x)[6:12]
        rates = (model.task_functions["velocity_map"](x).full() @ xd)[6:12]
        out.append((np.concatenate([x, xd]), legs, rates))
    return out


def test_a_measurement_is_the_legs_rounded_to_the_encoder_then_noisy(srspm):
    rng = np.random.default_rng(3)
    quantum = 1e-4
    noise = rng.normal(scale=1e-5, size=(5, 12))
    sensors = Sensors(plant_of(srspm), quantum, 0, noise)
    for k, (y, legs, rates) in enumerate(_states(srspm, rng, 5)):
        theta, thetadot = sensors.fresh(y, k)
        np.testing.assert_allclose(theta, np.round(legs / quantum) * quantum + noise[k, :6], rtol=0, atol=1e-12)
        np.testing.assert_allclose(thetadot, rates + noise[k, 6:], rtol=0, atol=1e-12)
        assert np.max(np.abs(theta - noise[k, :6] - legs)) <= quantum / 2 * (1 + 1e-9)


def test_without_an_encoder_the_positions_are_exact(srspm):
    rng = np.random.default_rng(4)
    sensors = Sensors(plant_of(srspm))
    for y, legs, rates in _states(srspm, rng, 3):
        theta, thetadot = sensors.fresh(y, 0)
        np.testing.assert_allclose(theta, legs, rtol=0, atol=1e-12)
        np.testing.assert_allclose(thetadot, rates, rtol=0, atol=1e-12)
    assert quantised(np.array([0.3]), 0.0)[0] == 0.3


@pytest.mark.parametrize("delay", [1, 3])
def test_the_compiled_buffer_and_the_python_history_show_the_same_late_measurement(srspm, delay):
    rng = np.random.default_rng(5)
    states = _states(srspm, rng, 8)
    noise = rng.normal(scale=1e-4, size=(8, 12))
    python = Sensors(plant_of(srspm), 1e-5, delay, noise)
    compiled = Sensors(plant_of(srspm), 1e-5, delay, noise)
    buffer_in, fresh_in = ca.MX.sym("buffer", 12, delay), ca.MX.sym("fresh", 12)
    shift = ca.Function("shift", [buffer_in, fresh_in], list(compiled.shift(buffer_in, fresh_in)))
    for k, (y, _, _) in enumerate(states):
        seen = np.concatenate(python.seen(y, k))
        fresh = np.asarray(compiled.measure(y, noise[k], 1e-5)).ravel()
        if k == 0:  # a compiled chunk starting at sample 0 holds the first measurement back, as the history does
            compiled.store(0, [fresh])
            buffer = compiled.buffer(0)
        seen_c, buffer = shift(buffer, fresh)
        buffer = np.asarray(buffer).reshape(12, delay, order="F")
        np.testing.assert_array_equal(np.asarray(seen_c).ravel(), seen)
        # what is seen at k is the fresh measurement of sample max(k - delay, 0)
        np.testing.assert_array_equal(seen, python.history[max(k - delay, 0)])
