"""Time-optimal timing: a closed form, grid convergence, toppra on the same problem, refusals."""

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.planning.topp import PathLimits, path_coefficients, plan_time_optimal
from srspm_ctrl.trajectories.time_optimal import path_of

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)

# the 6-PUS on vertical rails: a pure heave moves every body by the same dz (the rods translate), so
# along it the machine is one mass m = platform + 6 sliders + 6 rods, and each slider carries a sixth
PUS_MASS = 8.0 + 6 * 1.5 + 6 * 0.6
G = 9.81


def _line(start, end):
    s = ca.SX.sym("s")
    x = ca.DM(start) + s * ca.DM(np.subtract(end, start))
    xs = ca.jacobian(x, s)
    return ca.Function("line", [s], [x, xs, ca.jacobian(xs, s)], ["s"], ["x", "x_s", "x_ss"])


def test_a_straight_heave_under_one_effort_limit_is_bang_bang_in_its_closed_form_time():
    model = sc.load_model("pus6")
    limit, rise = 60.0, 0.1
    plan = plan_time_optimal(model, _line([0, 0, 1.0, 0, 0, 0], [0, 0, 1.0 + rise, 0, 0, 0]), {"tau": limit},
                             grid=400)
    up = 6 * limit / PUS_MASS - G        # full force up
    down = 6 * limit / PUS_MASS + G      # full force down, and gravity
    t_up = np.sqrt(2 * rise * down / (up * (up + down)))
    closed_form = t_up + up * t_up / down
    assert plan.duration == pytest.approx(closed_form, rel=2e-6)  # measured 1.1e-6 (the grid's)
    # bang-bang: the path accelerates, then brakes, each at the limit; one switch
    assert np.all(plan.binding == "actuator 1 effort") or set(plan.binding) <= {f"actuator {j} effort"
                                                                                 for j in range(1, 7)}
    assert np.sum(np.diff(np.sign(plan.u)) != 0) == 1
    assert plan.summary["topp_max_violation_pct"] <= 1e-9
    switch = plan.t[np.flatnonzero(plan.u < 0)[0]]
    assert switch == pytest.approx(t_up, rel=2e-3)


def test_the_duration_converges_from_above_and_the_violation_shrinks_as_the_grid_is_refined():
    model = sc.load_model("srspm")
    path = path_of(sc.trajectory("lissajous"))
    plans = [plan_time_optimal(model, path, {"tau": 1000.0}, grid=n) for n in (100, 200, 400, 800)]
    durations = [p.duration for p in plans]
    assert all(a > b for a, b in zip(durations, durations[1:])), durations
    violations = [p.summary["topp_max_violation_pct"] for p in plans]
    assert violations[-1] < violations[0] and violations[-1] <= 0.5, violations
    assert abs(durations[-2] - durations[-1]) < abs(durations[0] - durations[1])
    # each plan's own refinement estimate: its half grid's duration, and how far it is from converged
    for p, previous in zip(plans[1:], durations):
        refinement = p.summary["refinement"]
        assert refinement["half_grid_duration_s"] == pytest.approx(previous, rel=1e-12)
        assert 0 < refinement["from_converged_pct"] <= 1.01 * 100 * (previous - p.duration) / p.duration
    assert plans[-1].summary["refinement"]["estimated_converged_s"] < durations[-1]


def test_toppra_on_the_same_grid_and_constraint_matrices_finds_the_same_duration():
    ta = pytest.importorskip("toppra")
    from toppra.constraint import LinearConstraint, canlinear_colloc_to_interpolate

    model = sc.load_model("srspm")
    path = path_of(sc.trajectory("circle"))
    limit = 1000.0
    ours = plan_time_optimal(model, path, {"tau": limit}, grid=300)
    grid = ours.s
    x, xs, xss = (np.array([np.asarray(v, float).ravel() for v in vs])
                  for vs in zip(*[path(s) for s in grid]))
    a, b, c, _, _ = (np.array([np.asarray(v, float).ravel() for v in vs])
                     for vs in zip(*[path_coefficients(model)(*row) for row in zip(x, xs, xss)]))

    class Efforts(LinearConstraint):
        def __init__(self):
            super().__init__()
            self.identical = True

        def compute_constraint_params(self, path_, gridpoints, *args, **kwargs):
            # the interpolation scheme ours uses, as toppra's own constraints convert to it
            f = np.vstack([np.eye(6), -np.eye(6)])
            return canlinear_colloc_to_interpolate(a, b, c, f, np.full(12, limit), None, None, gridpoints,
                                                   identical=True)

    geometry = ta.SplineInterpolator(grid, x)
    algorithm = ta.algorithm.TOPPRA([Efforts()], geometry, gridpoints=grid, solver_wrapper="seidel")
    _, sd, _ = algorithm.compute_parameterization(0, 0)  # (sdd, sd, extra variables)
    theirs = float(np.sum(2 * np.diff(grid) / (sd[:-1] + sd[1:])))
    assert theirs == pytest.approx(ours.duration, rel=0.01)  # measured 1.7e-8 apart (the allowance is the issue's)


def test_a_path_the_limits_cannot_hold_at_rest_is_refused_naming_the_key_and_the_first_s(tmp_path, capsys):
    model = sc.load_model("pus6")
    # holding the platform still needs 33.7 N per slider: 30 N cannot
    with pytest.raises(sc.SpecError, match=r"s = 0\b.*holding the platform still"):
        plan_time_optimal(model, _line([0, 0, 1.0, 0, 0, 0], [0, 0, 1.1, 0, 0, 0]), {"tau": 30.0}, grid=50)
    scenario = tmp_path / "weak.yaml"
    scenario.write_text("name: weak\nkind: tracking\nmodel: pus6\n"
                        "trajectory: {type: time_optimal, path: {type: waypoints, points: [[0, 0, 0, 1.0, 0, 0, 0], "
                        "[1, 0, 0, 1.1, 0, 0, 0]], boundary: natural}, limits: {tau: 30.0}}\n")
    assert main(["validate", str(scenario)]) == 2
    err = capsys.readouterr().err.strip()
    assert "trajectory.limits" in err and "s = 0" in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("section, key", [
    ("limits: {tau: -5.0}", "trajectory.limits.tau"),
    ("limits: {tau: 0.0}", "trajectory.limits.tau"),
    ("limits: {}", "trajectory.limits"),
    ("limits: {tau: 1000.0}, grid: 5", "trajectory.grid"),
    ("limits: {tau: [1000.0, 1000.0]}", "trajectory.limits.tau"),
    ("limits: {current: 5.0}", "trajectory.limits.current"),  # the ideal SRSPM has no motors
])
def test_bad_time_optimal_sections_are_refused_naming_the_key(tmp_path, capsys, section, key):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("name: bad\nkind: tracking\nmodel: srspm\n"
                        f"trajectory: {{type: time_optimal, path: {{type: circle}}, {section}}}\n")
    assert main(["validate", str(scenario)]) == 2
    err = capsys.readouterr().err.strip()
    assert f"key '{key}'" in err and len(err.splitlines()) == 1, err


def test_nested_and_out_of_workspace_paths_are_refused(tmp_path, capsys):
    for path, key in (("{type: time_optimal, path: {type: circle}, limits: {tau: 1000.0}}", "trajectory.path.type"),
                      ("{type: circle, centre: [0.0, 0.0, 9.0]}", "trajectory.path")):
        scenario = tmp_path / "bad.yaml"
        scenario.write_text(f"name: bad\nkind: tracking\nmodel: srspm\ntrajectory: {{type: time_optimal, path: {path}, "
                            "limits: {tau: 1000.0}}\n")
        assert main(["validate", str(scenario)]) == 2
        err = capsys.readouterr().err.strip()
        assert f"key '{key}'" in err and len(err.splitlines()) == 1, err


def test_speed_acceleration_and_current_limits_hold_on_the_dense_resampling():
    model = sc.load_model("srspm_electric")
    path = path_of(sc.trajectory("circle"))
    free = plan_time_optimal(model, path, {"current": 8.0}, grid=300)
    limits = PathLimits(current=8.0, actuator_speed=0.5, actuator_acceleration=6.0)
    plan = plan_time_optimal(model, path, limits, grid=300)
    assert plan.duration > free.duration
    for name, pct in plan.summary["violation_pct"].items():
        assert pct <= 0.5, (name, pct)
    assert {"speed", "acceleration"} <= set(plan.summary["binding_share"])


def test_an_effort_rate_limit_slows_the_efforts_changes():
    """The second pass lowers the speed where the efforts change fastest; it is not time-optimal under the rate
    limit, and it may stop short of it: the summary says how far (here it meets it)."""
    model = sc.load_model("srspm")
    path = path_of(sc.trajectory("circle"))
    fast = plan_time_optimal(model, path, {"tau": 1000.0}, grid=200)
    rates = np.abs(np.diff(fast.efforts, axis=0)) / np.diff(fast.t)[:, None]
    limit = 0.5 * rates.max()
    smooth = plan_time_optimal(model, path, {"tau": 1000.0, "effort_rate": limit}, grid=200)
    assert smooth.duration > fast.duration
    assert smooth.summary["violation_pct"]["effort_rate"] <= 0.5, smooth.summary["violation_pct"]
    assert smooth.summary["violation_pct"]["effort"] <= 0.5



def test_a_tracking_scenario_takes_its_duration_from_the_planned_trajectory():
    spec = sc.load_scenario("rectangle_time_optimal")
    trajectory = spec.parts["trajectory"]
    assert spec.data["duration"] == trajectory.duration < 2.0
    assert trajectory.info["topp_max_violation_pct"] <= 0.5
    assert trajectory.info["topp"]["corners"] == pytest.approx([1 / 3, 1 / 2, 5 / 6], abs=1e-9)
    x, xd, _ = trajectory.sample(np.array([0.0, trajectory.duration]))
    assert np.allclose(xd, 0.0, atol=1e-9) and np.allclose(x[0], x[1], atol=1e-8)  # a lap, rest to rest


def test_the_verifier_reports_a_time_scaled_plans_excess_as_its_scale():
    """Played 10 % faster, a timing's actuator speeds are 1.1 times as high everywhere (s_dot scales by 1.1,
    s_ddot by 1.21) and its accelerations by 1.21 at most: a plan whose speed limit binds then exceeds it
    by 10 %, which the dense verifier, through the model's own kinematics, must report as 10 %."""
    import dataclasses

    from srspm_ctrl.planning import topp

    model = sc.load_model("srspm_electric")
    path = path_of(sc.trajectory("circle"))
    limits = PathLimits(current=8.0, actuator_speed=0.5)
    plan = plan_time_optimal(model, path, limits, grid=300)
    # independently of the verifier: the actuator speeds along the plan, by the actuator Jacobian, reach the limit
    times = np.linspace(0.0, plan.duration, 2001)
    s, s_dot, _ = plan.at(times)
    x, x_s, _ = (np.asarray(v, float) for v in path.map(len(s))(s.reshape(1, -1)))
    jac = model.task_functions["actuator_jacobian"].map(len(s))(x)
    jac = np.asarray(jac, float).reshape(6, 6, len(s), order="F")  # [J(x_1) J(x_2) ...]: J(x_k) = jac[:, :, k]
    speeds = np.abs(np.einsum("ijk,jk->ki", jac, x_s * s_dot[None, :]))
    assert np.max(speeds) / 0.5 == pytest.approx(1.0, abs=5e-3)
    fast = dataclasses.replace(plan, v=plan.v * 1.21, u=plan.u * 1.21, t=plan.t / 1.1)
    vectors = {f.name: limits.vector(f.name, 6) for f in dataclasses.fields(PathLimits)}
    dense = topp.ChunkedFunction(topp._dense(path), topp.CHUNK)
    report = topp.verify(model, dense, fast, vectors, None)
    expected = 100 * (1.1 * np.max(speeds) / 0.5 - 1)
    # measured: 10.0101 against 10.0101 by hand (the plan itself is 0.009 % over: its grid's)
    assert report["violation_pct"]["actuator_speed"] == pytest.approx(expected, abs=1e-3)
    assert report["violation_pct"]["actuator_speed"] == pytest.approx(10.0, abs=0.05)
    assert report["topp_max_violation_pct"] >= report["violation_pct"]["actuator_speed"]


def test_each_piece_after_a_corner_is_planned_with_the_directions_beyond_it():
    """The rectangle stops at its three corners; the piece after each starts from rest along the next side, so its
    first grid point must lie just beyond the corner (one-sided): planned with the side before it instead, the
    first acceleration leans on the wrong direction's inertia and the dense resampling exceeds the 1 kN limit by
    0.40 %. One-sided it stays at 0.0009 % (measured; the grid's own interpolation error)."""
    trajectory = sc.load_scenario("rectangle_time_optimal").parts["trajectory"]
    assert len(trajectory.info["topp"]["corners"]) == 3
    assert trajectory.info["topp_max_violation_pct"] <= 0.02


def test_the_plans_grid_efforts_are_the_inverse_dynamics_of_its_own_timing():
    # at each grid point s_k the path's derivatives and the plan's (s_dot^2 = v, s_ddot = the mean u of the
    # segments either side) give the motion; the model's inverse dynamics of it is the effort the plan reports
    model = sc.load_model("srspm")
    path = path_of(sc.trajectory("circle"))
    plan = plan_time_optimal(model, path, {"tau": 1000.0}, grid=120)
    x, x_s, x_ss = (np.asarray(v, dtype=float).T for v in path.map(len(plan.s))(plan.s[None, :]))
    u = np.concatenate([[plan.u[0]], 0.5 * (plan.u[:-1] + plan.u[1:]), [plan.u[-1]]])
    tau = model.inverse_dynamics(x, x_s * np.sqrt(plan.v)[:, None], x_s * u[:, None] + x_ss * plan.v[:, None])
    assert np.abs(plan.efforts - tau).max() <= 1e-9 * np.abs(tau).max()
    assert np.abs(plan.efforts).max() >= 999.0  # time-optimal: at the limit somewhere
