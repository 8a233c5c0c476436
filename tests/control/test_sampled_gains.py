"""The sampled-data prediction of the computed-torque loop against hand-derived characteristic polynomials."""

import numpy as np
import pytest

from srspm_ctrl.control.gains import Gains, sampled_axis_report, sampled_loop

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


def hand_polynomial(kp, kd, period, delay):
    """The characteristic polynomial of state feedback [kp, kd] on the ZOH double integrator, by hand.

    A_d = [[1, T], [0, 1]], B_d = [T^2/2, T]: det(zI - A_d + B_d K) = z^2 + (kp T^2/2 + kd T - 2) z
    + (1 - kd T + kp T^2/2); with one period of delay, det(zI - [[A_d, B_d], [-K, 0]])
    = z^3 - 2 z^2 + (1 + kp T^2/2 + kd T) z + (kp T^2/2 - kd T).
    """
    a, b = kp * period**2 / 2, kd * period
    if delay == 0:
        return np.array([1.0, a + b - 2.0, 1.0 - b + a])
    return np.array([1.0, -2.0, 1.0 + a + b, a - b])


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("kp,kd,rate", [(2000.0, 2 * np.sqrt(2000.0), 1000.0), (1.6e5, 800.0, 500.0),
                                        (5.0e4, 10.0, 2000.0)])
def test_the_closed_loop_poles_are_the_roots_of_the_hand_polynomial(kp, kd, rate, delay):
    closed, _ = sampled_loop(kp, kd, rate, delay)
    assert np.allclose(np.poly(closed), hand_polynomial(kp, kd, 1.0 / rate, delay), rtol=0, atol=1e-12)


def test_the_stability_boundary_without_delay_is_the_hand_derived_one():
    # complex poles of z^2 + a1 z + a0 have |z|^2 = a0 = 1 - kd T + kp T^2 / 2: the boundary is kp = 2 kd / T
    period = 1e-3
    kd = 30.0
    kp_boundary = 2 * kd / period  # 1 - kd T + kp T^2/2 = 1
    below = sampled_axis_report(0.9 * kp_boundary, kd, 1 / period)
    above = sampled_axis_report(1.1 * kp_boundary, kd, 1 / period)
    assert below["stable"] and not above["stable"]
    assert below["spectral_radius"] == pytest.approx(np.sqrt(1 - kd * period + 0.9 * kp_boundary * period**2 / 2), rel=1e-9)


@pytest.mark.parametrize("rate,wn_45", [(1000.0, 177.0), (500.0, 88.0), (2000.0, 355.0)])
def test_critically_damped_loop_with_one_period_of_delay_keeps_45_degrees_up_to_the_measured_frequency(rate, wn_45):
    pm_at = Gains.from_values(natural_frequency=wn_45).sampled_report(rate, delay=1)["phase_margin_deg"]
    pm_above = Gains.from_values(natural_frequency=1.05 * wn_45).sampled_report(rate, delay=1)["phase_margin_deg"]
    assert pm_at == pytest.approx(45.0, abs=0.5)
    assert pm_above < 45.0


def test_the_shipped_gains_have_68_degrees_and_an_unstable_stiff_loop_is_decided_by_its_poles():
    assert Gains.from_values().sampled_report(1000.0, delay=1)["phase_margin_deg"] == pytest.approx(68.4, abs=0.1)
    stiff = Gains.from_values(natural_frequency=1200.0).sampled_report(1000.0, delay=1)
    assert not stiff["stable"] and stiff["phase_margin_deg"] is None
    assert stiff["axes"][0]["spectral_radius"] > 1.0


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("zeta", [0.7, 1.0])
def test_from_bandwidth_places_the_dominant_poles_where_the_continuous_design_maps(delay, zeta):
    wn, rate = 120.0, 500.0
    gains = Gains.from_bandwidth(natural_frequency=wn, damping=zeta, rate=rate, delay=delay)
    axis = gains.sampled_report(rate, delay)["axes"][0]
    assert axis["stable"]
    s = complex(-zeta * wn, wn * np.sqrt(max(0.0, 1 - zeta**2)))
    target = np.exp(s / rate)
    assert np.min(np.abs(np.asarray(axis["poles"]) - target)) < 1e-6
    assert axis["natural_frequency"] == pytest.approx(wn, rel=1e-6 if zeta < 1 else 1e-5)  # a double pole splits


def test_from_bandwidth_without_a_rate_is_the_continuous_design_and_crossover_round_trips():
    g = Gains.from_bandwidth(natural_frequency=50.0, damping=0.8)
    assert g.kp[0] == pytest.approx(2500.0) and g.kd[0] == pytest.approx(80.0)
    wc = 90.0
    g = Gains.from_bandwidth(crossover=wc)
    assert abs(complex(g.kp[0], g.kd[0] * wc)) == pytest.approx(wc**2, rel=1e-9)
    with pytest.raises(ValueError):
        Gains.from_bandwidth()


@pytest.mark.parametrize("kp,kd", [(2000.0, 2 * np.sqrt(2000.0)), (2000.0, 30.0), (2000.0, 200.0), (1e5, 100.0)])
def test_closed_form_settling_time_agrees_with_python_control_step_info(kp, kd):
    import control

    from srspm_ctrl.control.gains import settling_time

    reference = control.step_info(control.tf([kp], [1.0, kd, kp]), SettlingTimeThreshold=0.02)["SettlingTime"]
    assert settling_time(kp, kd) == pytest.approx(reference, rel=2e-2)  # step_info reads a time grid
    if kd == 2 * np.sqrt(kp):  # critically damped: (1 + w t) exp(-w t) = 0.02 at w t = 5.8335
        assert settling_time(kp, kd) == pytest.approx(5.8335 / np.sqrt(kp), rel=1e-4)


@pytest.mark.parametrize("kp,kd", [(2000.0, -1.0), (2000.0, 0.0), (-10.0, 5.0)])
def test_an_axis_that_does_not_settle_has_an_infinite_settling_time(kp, kd):
    # growing (kd < 0), undamped (kd = 0: it oscillates for ever) or without stiffness: python-control's
    # step response of the same loop never stays within 2 % either
    import control

    from srspm_ctrl.control.gains import settling_time

    assert settling_time(kp, kd) == float("inf")
    response = control.step_response(control.tf([kp], [1.0, kd, kp]), np.linspace(0.0, 2.0, 2001))
    assert np.abs(response.outputs[-200:] - 1.0).max() > 0.02


def test_a_tracking_summary_carries_the_sampled_prediction():
    import srspm_ctrl as sc
    from srspm_ctrl.control.gains import spectral_radius

    spec = sc.load_scenario("circle")
    result = sc.run_scenario(spec, progress=False)
    assert result.summary["predicted_stable"] is True
    assert result.summary["predicted_spectral_radius"] == pytest.approx(spectral_radius(2000.0, 89.4427191, 1000.0))


@pytest.mark.parametrize("rate", [50.0, 1000.0, 2000.0])
def test_the_closed_form_hold_equals_python_control_c2d(rate):
    import control

    from srspm_ctrl.control.gains import zoh_double_integrator

    plant = control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.zeros((2, 1))), 1 / rate,
                        "zoh")
    a, b = zoh_double_integrator(1 / rate)
    assert np.allclose(a, plant.A, rtol=1e-12, atol=0) and np.allclose(b, plant.B, rtol=1e-12, atol=1e-18)


def test_a_loop_with_no_phase_crossover_reports_no_gain_margin_and_stays_valid_json():
    """Sampled at 100 kHz a PD loop on the double integrator never crosses -180 degrees: python-control's gain
    margin is infinite, which the report gives as None (JSON has no infinity); with its crossover at 1 kHz
    sampling it is finite and reported as it is."""
    import json

    import control

    from srspm_ctrl.control.gains import sampled_axis_report, sampled_loop

    for kp, kd, rate, infinite in ((100.0, 20.0, 1e5, True), (2000.0, 89.4427191, 1000.0, False)):
        report = sampled_axis_report(kp, kd, rate)
        gm, pm, *_ = control.stability_margins(sampled_loop(kp, kd, rate)[1])
        assert np.isinf(gm) == infinite
        assert (report["gain_margin"] is None) if infinite else report["gain_margin"] == pytest.approx(gm, rel=1e-9)
        assert report["phase_margin_deg"] == pytest.approx(pm, rel=1e-9)
        json.dumps(report, default=str, allow_nan=False)  # no inf or NaN in what the summaries write
