"""A tracking run's summary metrics recomputed from its recorded series, independently.

Position errors from the recorded poses and references; orientation errors from rotation matrices
(the angle of R_ref' R, by the trace), not from the Gibbs-vector quaternion formula the toolkit uses.
"""

import numpy as np
import pytest

from srspm_ctrl.control import ComputedTorque
from srspm_ctrl.simulation.closed_loop import simulate_tracking
from srspm_ctrl.trajectories import circle

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


def rotation(c):
    """R(c) of a Gibbs vector, written out from its definition."""
    c = np.asarray(c, float)
    cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return ((1 - c @ c) * np.eye(3) + 2 * np.outer(c, c) + 2 * cx) / (1 + c @ c)


@pytest.fixture(scope="module")
def run(srspm):
    ref = circle(radius=0.4, period=1.57)
    ctrl = ComputedTorque(kp=400.0).setup(srspm, ref)  # slow gains: the error is still large at the settle time
    start = ref(0.0)[0] + np.array([0.03, -0.02, 0.01, 0.04, -0.03, 0.02])
    return simulate_tracking(ctrl, srspm, start, duration=0.6, settle_time=0.25)


def test_position_error_metrics_are_those_of_the_series(run):
    t, x, x_ref = run.t, run.series["x"], run.series["x_ref"]
    err = np.sqrt(np.sum((x[:, :3] - x_ref[:, :3]) ** 2, axis=1))
    s = run.summary
    assert s["max_error_m"] == pytest.approx(err.max(), rel=1e-12)
    assert s["rms_error_m"] == pytest.approx(np.sqrt(np.sum(err**2) / len(err)), rel=1e-12)
    assert s["final_error_m"] == pytest.approx(err[-1], rel=1e-12)
    assert s["max_error_after_settle_m"] == pytest.approx(err[t >= 0.25].max(), rel=1e-12)
    assert s["max_error_after_settle_m"] < 0.5 * s["max_error_m"]  # the two windows differ here


def test_orientation_error_metrics_are_the_rotation_angles(run):
    t, x, x_ref = run.t, run.series["x"], run.series["x_ref"]
    angles = []
    for c, c_ref in zip(x[:, 3:], x_ref[:, 3:]):
        cos = (np.trace(rotation(c_ref).T @ rotation(c)) - 1) / 2
        angles.append(np.arccos(np.clip(cos, -1.0, 1.0)))
    angles = np.array(angles)
    s = run.summary
    assert s["max_orientation_error_rad"] == pytest.approx(angles.max(), rel=1e-7)
    assert s["max_orientation_error_after_settle_rad"] == pytest.approx(angles[t >= 0.25].max(), rel=1e-6, abs=1e-9)
    assert np.allclose(run.series["orientation_error_rad"], angles, atol=1e-7)


def test_one_stability_verdict_from_the_run_with_the_prediction_beside_it():
    from srspm_ctrl.errors import InstabilityError, NumericalError
    from srspm_ctrl.simulation.loop_health import stability_verdict

    prediction = {"predicted_stable": True, "predicted_spectral_radius": 0.9615}
    steady = stability_verdict({"stability_growth_rate": 1.69, "final_error_m": 2e-4, **prediction}, None, 0.0346)
    assert steady["stability_verdict"] == "stable"  # a bounded error whose envelope grows to a steady level
    assert "not a divergence" in steady["stability_evidence"] and "predicts stable" in steady["stability_evidence"]
    growing = stability_verdict({"stability_growth_rate": 3.0, "final_error_m": 0.5, **prediction}, None, 0.0346)
    assert growing["stability_verdict"] == "unstable"  # the run decides, whatever the linearisation says
    stopped = stability_verdict({"stability_growth_rate": None, "final_error_m": 0.01}, InstabilityError("lost"), 0.0)
    assert stopped["stability_verdict"] == "unstable"
    cut = stability_verdict({"stability_growth_rate": 0.5, "final_error_m": 0.02}, NumericalError("nan"), 0.0)
    assert cut["stability_verdict"] == "undecided" and "NumericalError" in cut["stability_evidence"]
