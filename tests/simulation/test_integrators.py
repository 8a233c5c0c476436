"""The embedded Runge-Kutta pairs: convergence order and tolerance control."""

import casadi as ca
import numpy as np
import pytest

from srspm_ctrl.simulation.integrators import TABLEAUS, AdaptiveRK, Cvodes

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)


def _oscillator():
    t = ca.SX.sym("t")
    y = ca.SX.sym("y", 2)
    return ca.Function("f", [t, y], [ca.vertcat(y[1], -y[0])])


@pytest.mark.parametrize("method", sorted(TABLEAUS))
def test_propagated_solution_is_fifth_order(method):
    """Fixed steps on y'' = -y: halving h divides the global error by about 2^5."""
    step = AdaptiveRK(method).step_function(_oscillator())
    errors = []
    for n in (20, 40):
        h = 2.0 / n
        y = np.array([1.0, 0.0])
        for k in range(n):
            y = np.asarray(step(k * h, y, h)[0]).ravel()
        errors.append(abs(y[0] - np.cos(2.0)))
    order = np.log2(errors[0] / errors[1])
    assert 4.6 < order < 5.4


@pytest.mark.parametrize("method", sorted(TABLEAUS))
def test_error_follows_tolerance(method):
    f = _oscillator()
    t = np.linspace(0, 10, 11)
    errs = []
    for tol in (1e-6, 1e-9, 1e-12):
        r = AdaptiveRK(method, rtol=tol, atol=tol).integrate(f, t, [1.0, 0.0])
        errs.append(np.max(np.abs(r.y[:, 0] - np.cos(r.t))))
        assert errs[-1] < 1e3 * tol  # global error within a few hundred local tolerances
    assert errs[0] > errs[1] > errs[2]


def test_python_rhs_equals_casadi_rhs():
    f = _oscillator()
    t = np.linspace(0, 3, 4)
    a = AdaptiveRK(rtol=1e-10, atol=1e-12).integrate(f, t, [1.0, 0.0])
    b = AdaptiveRK(rtol=1e-10, atol=1e-12).integrate(lambda ti, y: np.array([y[1], -y[0]]), t, [1.0, 0.0])
    assert np.allclose(a.y, b.y, rtol=0, atol=1e-13)


def test_cvodes_matches_analytic():
    r = Cvodes(rtol=1e-10, atol=1e-12).integrate(_oscillator(), np.linspace(0, 5, 6), [1.0, 0.0])
    assert np.max(np.abs(r.y[:, 0] - np.cos(r.t))) < 1e-7
