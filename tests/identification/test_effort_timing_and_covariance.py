"""Two pieces of the estimate against computations of their own: the efforts a sample's equation sees (the
current loop integrated finely), and the covariance of a fit whose residuals are correlated (Monte Carlo)."""

import numpy as np

import srspm_ctrl as sc
from srspm_ctrl.identification.filtering import produced_efforts
from srspm_ctrl.identification.least_squares import hac_covariance
from srspm_ctrl.identification.logs import Log


def test_the_efforts_are_the_held_commands_through_the_current_loop_averaged_over_the_periods_either_side():
    """Each command held over its period, the 1 kHz current loop's first-order lag stepped exactly on a grid
    1,000 times finer, each period's mean by the trapezoid rule, then the mean of the two periods around each
    sample (the window of its central-difference acceleration)."""
    model = sc.load_model("srspm_electric")
    rate, fine = 1000.0, 1000
    rng = np.random.default_rng(3)
    u = np.cumsum(rng.normal(size=(60, 6)), axis=0) * 50.0  # commands [N], a random walk
    decay = np.exp(-2 * np.pi * model.actuation.current_bandwidth / (rate * fine))
    tau, means = u[0].copy(), []
    for command in u:
        path = [tau.copy()]
        for _ in range(fine):
            tau = decay * tau + (1 - decay) * command
            path.append(tau.copy())
        path = np.array(path)
        means.append((path[1:] + path[:-1]).sum(axis=0) / (2 * fine))
    means = np.array(means)
    expected = np.vstack([means[:1], 0.5 * (means[1:] + means[:-1])])
    log = Log(np.arange(len(u)) / rate, np.zeros_like(u), effort=u)
    np.testing.assert_allclose(produced_efforts(log, model), expected, rtol=0, atol=1e-6 * np.abs(u).max())


def _ar1(rng, n, rho):
    e = np.empty(n)
    e[0] = rng.normal() / np.sqrt(1 - rho ** 2)
    for k in range(1, n):
        e[k] = rho * e[k - 1] + rng.normal()
    return e


def test_the_covariance_of_a_fit_with_correlated_residuals_matches_their_spread_over_many_logs():
    """A line fitted through AR(1) residuals (rho 0.8): the reported standard deviations against the spread
    of the estimates over 300 logs (within 15 %: measured 14 % and 8 % low, the Bartlett kernel's known shortfall at
    a finite bandwidth); the independent residuals' formula would be
    three times too small."""
    rng = np.random.default_rng(0)
    n, rho = 1500, 0.8
    t = np.linspace(-1.0, 1.0, n)
    x = np.column_stack([np.ones(n), t])
    estimates, reported = [], []
    for _ in range(300):
        e = _ar1(rng, n, rho)
        beta = np.linalg.lstsq(x, e, rcond=None)[0]
        cov, lags = hac_covariance(x, e - x @ beta, np.arange(n))
        estimates.append(beta)
        reported.append(np.sqrt(np.diag(cov)))
    spread, mean_reported = np.std(estimates, axis=0), np.mean(reported, axis=0)
    assert np.all(np.abs(mean_reported / spread - 1) < 0.15), mean_reported / spread
    independent = np.sqrt(np.diag(np.linalg.inv(x.T @ x))) * np.sqrt(1 / (1 - rho ** 2))
    assert np.all(spread > 2.5 * independent)  # what the lags are for


def test_no_variance_is_reported_below_whites():
    """Negatively correlated residuals (rho -0.6: differentiated noise) would bring the lags' sandwich below
    the one without lags; the reported variances are floored at White's, computed here by hand."""
    rng = np.random.default_rng(1)
    n = 2000
    x = np.column_stack([np.ones(n), np.sin(np.linspace(0.0, 20.0, n))])
    e = _ar1(rng, n, -0.6)
    residual = e - x @ np.linalg.lstsq(x, e, rcond=None)[0]
    bread = np.linalg.inv(x.T @ x)
    white = np.diag(bread @ (x.T * residual ** 2) @ x @ bread)
    cov, _ = hac_covariance(x, residual, np.arange(n), lags=10)
    np.testing.assert_allclose(np.diag(cov), white, rtol=1e-9)


def test_the_stribeck_velocitys_sensitivity_is_the_derivative_of_the_efforts():
    """``velocity_column`` (which puts the velocity's own uncertainty into the covariance) against central
    differences of the efforts the ``stribeck`` columns give at neighbouring velocities."""
    from srspm_ctrl.identification.friction import velocity_column

    regressor = sc.load_model("srspm_electric").regressor_function
    rng = np.random.default_rng(2)
    rates = rng.uniform(-0.1, 0.1, size=(40, 6))
    peaks = rng.uniform(5.0, 30.0, size=6)
    v, h = 0.02, 1e-7

    def efforts(velocity):
        return regressor.stribeck_columns(rates, velocity) @ peaks

    numeric = (efforts(v + h) - efforts(v - h)) / (2 * h)
    np.testing.assert_allclose(velocity_column(regressor, rates, v, peaks), numeric, rtol=1e-5,
                               atol=1e-6 * np.abs(numeric).max())
