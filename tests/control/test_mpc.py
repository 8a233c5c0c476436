"""Model-predictive control against answers known independently.

- Unconstrained, long horizon, uniform steps: the first planned acceleration is python-control's
  discrete LQR law on the sampled double integrator with the same weights.
- The condensed QP is the one its definition gives (built here in NumPy from the public inverse
  dynamics), the applied effort SciPy's bounded least-squares optimum, and the plan carried to the
  next period the optimum's accelerations; under the planned efforts held over each block the plant
  stays within the prediction's discretisation error (the frozen-state linearisation, measured).
- Limits are never exceeded in closed loop; far from the limits the MPC tracks the circle like
  computed torque; under a 1,000 N limit it beats clipped computed torque by an order of magnitude.
- Warm starts lower the QP iterations; a refused plan falls back to computed torque and is counted.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import srspm_ctrl as sc
from srspm_ctrl.build.codegen import CodegenOptions
from srspm_ctrl.control import MPC, ComputedTorque
from srspm_ctrl.control.mpc import default_blocks, lqr_weights
from srspm_ctrl.errors import SpecError
from srspm_ctrl.scenarios.base import scenario_from_dict
from srspm_ctrl.simulation.closed_loop import simulate_tracking
from srspm_ctrl.spec.files import load_yaml
from srspm_ctrl.trajectories import circle, hold
from support import HOME



def measured(model, x, v):
    """Exact actuator positions and rates of the pose ``x`` moving at ``v``."""
    theta = model.inverse_kinematics(x)[model.mechanism.actuators]
    return theta, np.asarray(model.task_functions["actuator_jacobian"](x)) @ v


def test_the_unconstrained_first_move_is_python_controls_discrete_lqr(srspm):
    import control

    n_steps, h = 60, 0.01  # a 0.6 s horizon: the finite-horizon gain has converged far below 1e-6
    ctrl = MPC(rate=1 / h, horizon=n_steps, step=h, blocks=[1] * n_steps,
               natural_frequency=[30.0, 40.0, 50.0, 35.0, 45.0, 55.0], damping=[1.0, 0.8, 1.2, 1.0, 0.9, 1.1]
               ).setup(srspm, hold(HOME), codegen=CodegenOptions(mode="off"))
    x0 = HOME + np.array([0.01, -0.02, 0.015, 0.02, -0.01, 0.03])
    v0 = np.array([0.05, 0.02, -0.03, 0.1, 0.05, -0.02])
    data = ctrl.create_data(x0)
    tau = ctrl.step(data, 0.0, *measured(srspm, x0, v0))
    first = srspm.forward_dynamics(x0, v0, tau)  # the plan's first acceleration (the map is exact at stage 0)
    q, r, s = ctrl.weights()
    a_d, b_d = np.array([[1.0, h], [0.0, 1.0]]), np.array([[h * h / 2], [h]])
    lqr = np.empty(6)
    for i in range(6):
        gain, _, _ = control.dlqr(a_d, b_d, np.diag([q[i], r[i]]), np.array([[s[i]]]))
        lqr[i] = -(gain[0, 0] * (x0[i] - HOME[i]) + gain[0, 1] * v0[i])
    assert np.max(np.abs(first - lqr)) <= 1e-6 * np.max(np.abs(lqr))
    assert ctrl.summary(data)["mpc_fallbacks"] == 0


def test_the_default_weights_give_computed_torques_continuous_gains():
    """q = wn^4, r = 2 (2 zeta^2 - 1) wn^2: the continuous LQR of e'' = u has K = [wn^2, 2 zeta wn]."""
    import control

    for wn, zeta in ((44.72, 1.0), (150.0, 0.9)):
        q, r = lqr_weights(wn, zeta)
        gain, _, _ = control.lqr(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.diag([q, r]),
                                 np.array([[1.0]]))
        assert gain[0] == pytest.approx([wn**2, 2 * zeta * wn], rel=1e-9)


@pytest.fixture(scope="module")
def converged_plan(srspm):
    """An MPC plan on the circle, iterated at one instant until the guess is the plan (the RTI fixed point)."""
    ref = circle(period=1.57)
    ctrl = MPC(rate=1000.0).setup(srspm, ref)
    t0 = 0.4
    x0 = ref(t0)[0] + np.array([0.003, -0.002, 0.001, 0.002, 0.0, -0.001])
    v0 = ref(t0)[1] + 0.01
    data = ctrl.create_data(x0)
    layout = ctrl.memory_layout
    for _ in range(8):
        before = layout.set(data.memory.copy(), "x_guess", x0)
        data.memory = before.copy()
        ctrl.step(data, t0, *measured(srspm, x0, v0))
    big_n = ctrl.horizon
    plan = layout.get(data.memory, "plan").T  # (horizon, n_task): stage k's planned acceleration
    steps = [1e-3] + [ctrl.h] * (big_n - 1)
    xs, vs = [x0], [v0]
    for k in range(big_n):
        xs.append(xs[-1] + steps[k] * vs[-1] + steps[k] ** 2 / 2 * plan[k])
        vs.append(vs[-1] + steps[k] * plan[k])
    return ctrl, plan, np.array(xs), np.array(vs), np.concatenate([[0.0], np.cumsum(steps)]), (t0, x0, v0, before)


def _simulate(srspm, effort, x0, v0, times):
    fd = srspm.task_functions["forward_dynamics"]

    def rhs(t, y):
        return np.concatenate([y[6:], np.asarray(fd(y[:6], y[6:], effort(t, y))).ravel()])

    sol = solve_ivp(rhs, [0.0, times[-1]], np.concatenate([x0, v0]), t_eval=times, rtol=1e-11, atol=1e-13,
                    max_step=2.5e-4)
    return sol.y[:6].T


def test_the_stored_plan_is_the_optimum_of_the_qp_its_guess_gives(srspm, converged_plan):
    """The plan the MPC carries to the next period: the accelerations of the optimal efforts (the QP built in
    NumPy from its definition, solved by least squares) along the maps frozen at the previous plan. An
    arbitrary plan, or one the update did not optimise, fails this."""
    ctrl, plan, _, _, _, (t0, x0, v0, before) = converged_plan
    layout = ctrl.memory_layout
    steps = [ctrl.period] + [ctrl.h] * (ctrl.horizon - 1)
    q, r, s = ctrl.weights()
    s_ = ctrl.settings
    a_mat, r0, accelerations = _independent_qp(
        srspm, ctrl.reference, t0, x0, v0, layout.get(before, "plan"), layout.get(before, "tau_prev"), steps,
        ctrl.blocks, (q, r, s, s_.terminal_weight, s_.effort_weight, s_.effort_change_weight), 1000.0)
    best = np.linalg.lstsq(a_mat, -r0, rcond=None)[0]
    expected = accelerations(best)  # (horizon, n_task)
    assert np.max(np.abs(plan - expected)) <= 1e-6 * np.max(np.abs(expected))


def test_under_the_held_planned_efforts_the_plant_stays_within_the_discretisation_error(srspm, converged_plan):
    ctrl, plan, xs, vs, bounds, _ = converged_plan
    inverse = srspm.task_functions["inverse_dynamics"]
    stage_block = [j for j, size in enumerate(ctrl.blocks) for _ in range(size)]
    starts = np.cumsum([0, *ctrl.blocks])[:-1]
    held = [np.asarray(inverse(xs[k], vs[k], plan[k])).ravel() for k in starts]  # each block's planned effort
    assert np.max(np.abs(held)) < 1e4

    def effort(t, y):
        k = min(int(np.searchsorted(bounds, t, side="right")) - 1, ctrl.horizon - 1)
        return held[stage_block[k]]

    simulated = _simulate(srspm, effort, xs[0], vs[0], bounds)
    error = np.max(np.abs(simulated - xs), axis=1)
    # the first step (what the loop applies, 1 ms) to O(h0^3 jerk): measured 4.7e-9 m; over the 0.1 s
    # horizon the held efforts drift from the piecewise-constant accelerations: measured 2.5e-4 m
    assert error[1] < 1e-7
    assert error.max() < 1e-3


def test_limits_hold_in_closed_loop_and_the_mpc_beats_clipped_computed_torque():
    mpc = sc.run_scenario("rectangle_2s_mpc", progress=False)
    clipped = sc.run_scenario("rectangle_2s_limits", progress=False)
    assert mpc.completed and clipped.completed
    assert np.max(np.abs(mpc.series["tau"])) <= 1000.0
    assert mpc.summary["mpc_effort_violation"] == 0.0 and mpc.summary["mpc_plan_excess"] < 1e-6  # planned, unclipped
    assert mpc.summary["clip_count"] > 0  # the limits were active: planned at 1 kN
    assert mpc.summary["mpc_fallbacks"] == 0
    # measured: 1.67e-2 m against 0.293 m (the goal: <= 0.03 m and a tenth of clipped computed torque)
    assert mpc.summary["max_error_after_settle_m"] <= 0.03
    assert mpc.summary["max_error_after_settle_m"] <= 0.1 * clipped.summary["max_error_after_settle_m"]
    assert mpc.summary["mpc_step_us_median"] is not None and mpc.summary["mpc_horizon"] == 20


def test_within_computed_torques_own_peak_effort_the_mpc_tracks_the_rectangle_three_times_closer():
    mpc = sc.run_scenario("rectangle_2s_mpc_6600", progress=False)
    ct = sc.run_scenario("rectangle_2s", progress=False)
    assert mpc.completed and np.max(np.abs(mpc.series["tau"])) <= 6609.0  # computed torque peaks at 6,608.5 N
    assert ct.summary["peak_tau"] == pytest.approx(6609.0, abs=1.0)
    # measured 3.9 mm against computed torque's 17.4 mm (the goal: <= 5 mm at 6.6 kN)
    assert mpc.summary["max_error_after_settle_m"] <= 5e-3


def test_far_from_its_limits_the_mpc_tracks_the_circle_like_computed_torque():
    mpc = sc.run_scenario("circle_mpc", progress=False)
    ct = sc.run_scenario("circle", progress=False)
    assert mpc.completed
    assert mpc.summary["max_error_after_settle_m"] <= 1e-4  # measured 1.7e-5 m (computed torque 3.8e-5 m)
    assert mpc.summary["max_error_after_settle_m"] <= 2 * ct.summary["max_error_after_settle_m"]
    assert mpc.summary["clip_count"] == 0 and mpc.summary["peak_tau"] < 5000.0


def _short(name, duration, **controller):
    data = load_yaml(sc.load_scenario(name).file)
    data["duration"] = duration
    data["controller"].update(controller)
    return scenario_from_dict(data, file=sc.load_scenario(name).file)


def test_warm_starts_lower_the_qp_iterations():
    runs = {ws: sc.run_scenario(_short("rectangle_2s_mpc", 0.6, solver="qrqp", embed=False, warm_start=ws),
                                progress=False) for ws in (True, False)}
    warm, cold = (runs[ws].summary["mpc_iterations"] for ws in (True, False))
    assert warm is not None and cold is not None and warm < cold  # measured 1.06 against 1.60 per step
    # the same plans either way (the solver's answer does not depend on where it started)
    assert runs[True].summary["max_error_after_settle_m"] == pytest.approx(
        runs[False].summary["max_error_after_settle_m"], rel=1e-9)


def test_the_compiled_loop_gives_the_stepped_loops_run():
    stepped = sc.run_scenario(_short("rectangle_2s_mpc", 0.5), progress=False)
    compiled = sc.run_scenario(_short("rectangle_2s_mpc", 0.5, compiled_loop=True), progress=False)
    assert compiled.summary["compiled_loop"] and not stepped.summary["compiled_loop"]
    assert np.max(np.abs(compiled.series["x"] - stepped.series["x"])) < 1e-9
    assert compiled.summary["mpc_step_us_median"] is None and compiled.summary["controller_update_us"] > 0


def test_a_refused_plan_falls_back_to_computed_torque_and_is_counted(srspm):
    """qp_tol far below round-off: no plan is accepted, every period applies clipped computed torque."""
    ref = circle(period=1.57)
    x0 = ref(0.0)[0] + np.array([0.02, 0.02, 0.02, 0, 0, 0])
    mpc = MPC(rate=1000.0, tau_limit=3000.0, qp_tol=1e-300).setup(srspm, ref)
    ct = ComputedTorque(rate=1000.0, tau_limit=3000.0).setup(srspm, ref)
    a = simulate_tracking(mpc, srspm, x0, duration=0.2)
    b = simulate_tracking(ct, srspm, x0, duration=0.2)
    assert a.summary["mpc_fallbacks"] == a.summary["controller_updates"] == 201
    assert np.max(np.abs(a.series["tau"] - b.series["tau"])) < 1e-6 * np.max(np.abs(b.series["tau"]))


def test_the_mpc_runs_the_6rss_within_its_torque_limit():
    result = sc.run_scenario("circle_rss6_mpc", progress=False)
    assert result.completed and np.max(np.abs(result.series["tau"])) <= 600.0
    assert result.summary["max_error_after_settle_m"] < 2e-4  # measured 6.1e-5 m (clipped computed torque 3e-4)


@pytest.mark.parametrize("settings,key,match", [
    ({"blocks": [1, 2]}, "controller.blocks", "sum to 3"),
    ({"blocks": [0, 20]}, "controller.blocks", "whole numbers"),
    ({"pose_weight": 1.0, "natural_frequency": 10.0}, "controller.pose_weight", "not both"),
    ({"solver": "cplex"}, "controller.solver", "expected one of"),
    ({"horizon": 0}, "controller.horizon", ">= 1"),
    ({"fk_max_iter": 0}, "controller.fk_max_iter", ">= 1"),  # no iteration at all: the pose would never update
])
def test_bad_mpc_settings_are_refused_naming_the_key(settings, key, match):
    data = load_yaml(sc.load_scenario("circle_mpc").file)
    data["controller"].update(settings)
    with pytest.raises(SpecError, match=match) as info:
        scenario_from_dict(data, file="circle_mpc.yaml")
    assert info.value.key == key


def test_default_blocks_cover_the_horizon():
    assert default_blocks(20) == (1, 1, 1, 1, 2, 2, 4, 4, 4)
    for horizon in range(1, 60):
        assert sum(default_blocks(horizon)) == horizon


def _independent_qp(model, ref, t, x, v, plan, tau_prev, steps, blocks, weights, scale):
    """The MPC's QP written from its definition, in NumPy: ``min ||A u + r||^2`` over the scaled efforts ``u``.

    The plan holds block ``j``'s effort ``tau_j = scale * u_j`` over its steps; stage ``k`` (lasting
    ``steps[k]``, the first the control period) maps efforts to accelerations by the inverse
    dynamics frozen at the guess rolled out from the measured state with the previous plan's
    accelerations (``M_k`` and ``b_k`` from the public ``inverse_dynamics``, which is affine in the
    acceleration). The states at the stage ends follow exactly from the held accelerations. The
    residuals: pose and rate errors at each stage end weighted by the stage's length in units of
    the prediction step (the last by the terminal weight), the acceleration against the reference
    at each stage start likewise, every effort weighted by its block's length, and the change
    from the last applied effort and between blocks.
    """
    n, big_n = model.n_task, len(steps)
    q, r, s, terminal, w_tau, w_dtau = weights
    h = steps[1]
    xs, vs = [x], [v]
    for k in range(big_n - 1):  # the guess: the previous plan's accelerations from the measured state
        xs.append(xs[-1] + steps[k] * vs[-1] + steps[k] ** 2 / 2 * plan[:, k])
        vs.append(vs[-1] + steps[k] * plan[:, k])
    zero = np.zeros(n)
    stage_maps = []
    for k in range(big_n):
        bias = model.inverse_dynamics(xs[k], vs[k], zero)
        mass = np.column_stack([model.inverse_dynamics(xs[k], vs[k], e) - bias for e in np.eye(n)])
        stage_maps.append((np.linalg.inv(mass), bias))
    stage_block = [j for j, size in enumerate(blocks) for _ in range(size)]
    times = t + np.concatenate([[0.0], np.cumsum(steps)])

    def residuals(u):
        taus = (u.reshape(len(blocks), n) * scale)
        out, pos, vel = [], x.copy(), v.copy()
        for k in range(big_n):
            inv, bias = stage_maps[k]
            a = inv @ (taus[stage_block[k]] - bias)
            x_ref_k, v_ref_k, a_ref_k = (np.asarray(c, float).ravel() for c in ref(times[k]))
            out.append(np.sqrt(steps[k] / h * s) * (a - a_ref_k))
            pos, vel = pos + steps[k] * vel + steps[k] ** 2 / 2 * a, vel + steps[k] * a
            x_ref_n, v_ref_n, _ = (np.asarray(c, float).ravel() for c in ref(times[k + 1]))
            w = terminal if k == big_n - 1 else steps[k] / h
            out += [np.sqrt(w * q) * (pos - x_ref_n), np.sqrt(w * r) * (vel - v_ref_n)]
        previous = tau_prev
        for j, size in enumerate(blocks):
            out += [np.sqrt(w_tau * size) * taus[j], np.sqrt(w_dtau) * (taus[j] - previous)]
            previous = taus[j]
        return np.concatenate(out)

    def accelerations(u):
        taus = u.reshape(len(blocks), n) * scale
        return np.array([stage_maps[k][0] @ (taus[stage_block[k]] - stage_maps[k][1]) for k in range(big_n)])

    r0 = residuals(np.zeros(n * len(blocks)))
    a_mat = np.column_stack([residuals(e) - r0 for e in np.eye(n * len(blocks))])
    return a_mat, r0, accelerations


def test_the_condensed_qp_is_the_one_its_definition_gives(srspm):
    """The MPC's Hessian and gradient against the QP built in NumPy from the definition (h0 != h, limits
    active, every weight non-zero), and its applied effort against SciPy's bounded least squares."""
    from scipy.optimize import lsq_linear

    ref = circle(period=1.57)
    limit = 900.0
    ctrl = MPC(rate=1000.0, step=0.004, tau_limit=limit, acceleration_weight=[2.0, 1.5, 1.0, 0.5, 0.7, 0.9],
               terminal_weight=3.0, effort_weight=1e-5, effort_change_weight=4e-5,
               pose_weight=[4e6, 3e6, 5e6, 2e6, 2.5e6, 3.5e6], rate_weight=[4e3, 5e3, 3e3, 2e3, 1e3, 6e3]
               ).setup(srspm, ref)
    t0 = 0.3
    x0 = ref(t0)[0] + np.array([0.02, -0.015, 0.01, 0.01, -0.02, 0.015])
    v0 = np.asarray(ref(t0)[1], float).ravel() + np.array([0.1, -0.2, 0.05, 0.1, 0.0, -0.1])
    data = ctrl.create_data(x0)
    rng = np.random.default_rng(3)
    layout = ctrl.memory_layout
    plan = rng.normal(scale=2.0, size=layout.shape("plan"))
    tau_prev = rng.normal(scale=300.0, size=srspm.n_actuators)
    memory = layout.set(layout.set(data.memory.copy(), "plan", plan), "tau_prev", tau_prev)
    theta, thetadot = measured(srspm, x0, v0)
    h_mpc, g_mpc, lbx, ubx, *_ = (np.asarray(o, float) for o in ctrl.builder(t0, theta, thetadot, memory,
                                                                           ctrl.parameters))
    n_var = ctrl.n_var
    h_mpc = h_mpc.reshape(n_var, n_var, order="F")
    q, r, s = ctrl.weights()
    steps = [ctrl.period] + [ctrl.h] * (ctrl.horizon - 1)
    assert steps[0] != steps[1]
    a_mat, r0, _ = _independent_qp(srspm, ref, t0, x0, v0, plan, tau_prev, steps, ctrl.blocks,
                                (q, r, s, 3.0, 1e-5, 4e-5), limit)
    h_ref, g_ref = 2 * a_mat.T @ a_mat, 2 * a_mat.T @ r0
    assert np.max(np.abs(h_mpc - h_ref)) <= 1e-6 * np.max(np.abs(h_ref))
    assert np.max(np.abs(g_mpc.ravel() - g_ref)) <= 1e-6 * np.max(np.abs(g_ref))
    # the plan itself: SciPy's bounded least squares on the same problem, limits active
    best = lsq_linear(a_mat, -r0, bounds=(lbx.ravel(), ubx.ravel()), method="bvls", tol=1e-14)
    assert np.sum(np.abs(best.x) >= 1 - 1e-9) >= 1  # some planned efforts sit at the limit
    data.memory = memory
    tau = ctrl.step(data, t0, theta, thetadot)
    assert ctrl.summary(data)["mpc_fallbacks"] == 0
    assert np.max(np.abs(tau - limit * best.x[:srspm.n_actuators])) <= 1e-6 * limit


@pytest.mark.parametrize("solver", ["qrqp", "qpoases", "osqp", "proxqp"])
def test_every_qp_solver_plans_what_daqp_plans_with_the_limits_active(solver):
    """The first 50 ms of the rectangle under 1 kN limits (a quarter of the efforts at the limit): the same QPs
    solved by another of CasADi's solvers give the same efforts; the active-set and interior solvers to
    round-off (measured 2e-13 of the peak), OSQP (first order, its tolerance 1e-10) to 1e-6 (measured 2.5e-7)."""
    daqp = sc.run_scenario(_short("rectangle_2s_mpc", 0.05), progress=False)
    other = sc.run_scenario(_short("rectangle_2s_mpc", 0.05, solver=solver), progress=False)
    assert daqp.completed and other.completed
    at_limit = np.isclose(np.abs(daqp.series["tau"]), 1000.0, atol=1e-6)
    assert at_limit.mean() > 0.1  # the limits shape the plans
    gap = np.abs(other.series["tau"] - daqp.series["tau"]).max() / np.abs(daqp.series["tau"]).max()
    assert gap <= (1e-6 if solver == "osqp" else 1e-10)


def test_with_one_compiled_newton_step_the_fk_continues_in_python_and_the_run_is_the_same():
    """The MPC's update compiles ``fk_steps`` Newton steps; an estimate that needs more continues in Python from
    where they stopped, with the controller's memory (its plan and warm start) kept: the run is the default's."""
    default = sc.run_scenario(_short("circle_mpc", 0.1), progress=False)
    one = sc.run_scenario(_short("circle_mpc", 0.1, fk_steps=1), progress=False)
    assert default.completed and one.completed
    assert one.summary["fk_iterations_max"] > 1  # the Python continuation ran (measured 2)
    assert np.max(np.abs(one.series["x"] - default.series["x"])) <= 1e-12  # measured 5e-17 m
