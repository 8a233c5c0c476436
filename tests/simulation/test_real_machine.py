"""The real machine in the loop: the power balance, the current loop against its ODE, the encoder, the delay,
friction compensation, the MPC within the current limit and the drives through their gears."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import srspm_ctrl as sc
from srspm_ctrl.simulation.integrators import AdaptiveRK
from srspm_ctrl.simulation.plant import plant_of

SHORT = {"duration": 0.3, "outputs.plots": False}


def run(name, **changes):
    return sc.run_scenario(sc.load_scenario(name).with_changes({**SHORT, **changes}), progress=False)


@pytest.mark.parametrize("name", ["circle_electric", "circle_electric_uncompensated", "rectangle_2s_electric_mpc"])
def test_the_power_balance_closes_and_friction_only_dissipates(name):
    result = run(name)
    s = result.summary
    assert result.completed  # to the end (the start's transient may take a motor past its speed limit)
    # d/dt (T + V + rotors) = motor power - friction power, integrated: the residual is the integration error
    assert s["power_balance_residual"] <= 1e-7 * max(s["motor_work_J"], s["energy_dissipated_J"])
    assert s["energy_dissipated_J"] > 1.0
    power = np.einsum("ij,ij->i", result.series["friction"], result.series["thetadot"])
    assert np.all(power >= -1e-12)


def test_the_current_loop_is_its_first_order_lag():
    # one control period of the electric SRSPM from rest at home, the command stepped 500 N above what holds
    # it: the plant (exact lag under the hold, our integrator) against the lag as an ODE state (scipy)
    model = sc.load_model("srspm_electric")
    plant = plant_of(model)
    x0, zero = model.mechanism.home, np.zeros(6)
    y0 = plant.initial_state(x0, zero)
    hold = y0[plant.layout.slice("effort")]
    command = hold + 500.0
    period, omega = 1e-3, 2 * np.pi * model.actuation.current_bandwidth
    u = plant.inputs(command)
    ours = AdaptiveRK("rkf45", rtol=1e-12, atol=1e-14).integrate(plant.rhs, [0.0, period], y0, params=u)
    y1 = plant.at_sample(ours.y[-1], u)

    def ode(_, z):
        x, xd, tau = z[:6], z[6:12], z[12:]
        thetadot = np.asarray(model.task_functions["actuator_jacobian"](x), float) @ xd
        xdd = model.forward_dynamics(x, xd, tau - model.actuator_friction(thetadot))
        return np.concatenate([xd, xdd, omega * (command - tau)])

    ref = solve_ivp(ode, [0.0, period], np.concatenate([x0, zero, hold]), method="DOP853", rtol=1e-12, atol=1e-14)
    assert np.max(np.abs(y1[:12] - ref.y[:12, -1])) <= 1e-10
    assert np.max(np.abs(y1[plant.layout.slice("effort")] - ref.y[12:, -1])) <= 1e-8 * 500
    step = command + (hold - command) * np.exp(-omega * period)  # the first-order solution
    assert np.max(np.abs(y1[plant.layout.slice("effort")] - step)) <= 1e-9 * 500


def test_the_folded_period_is_the_lag_as_an_ode_state():
    """The same period as above through the fold (``Plant.integrate_period``): the same state to 1e-10, the motor's
    work ``int theta_dot' tau dt`` included (the ODE's own quadrature), and back in the plant's coordinates."""
    model = sc.load_model("srspm_electric")
    plant = plant_of(model)
    assert plant.fold is not None
    x0, zero = model.mechanism.home + np.array([0.02, -0.01, 0.0, 0.01, 0.0, 0.0]), np.zeros(6)
    y0 = plant.initial_state(x0, zero)
    hold = y0[plant.layout.slice("effort")]
    command = hold + np.array([500.0, -300.0, 200.0, 0.0, 100.0, -400.0])
    period, omega = 1e-3, 2 * np.pi * model.actuation.current_bandwidth
    u = plant.inputs(command)
    folded, data = plant.fold.enter(y0, u)
    assert np.max(np.abs(plant.fold.leave(folded, data) - y0)) <= 1e-15 * max(1.0, np.max(np.abs(y0)))
    assert np.max(np.abs(folded - y0)) > 1e-6  # the fold moved the velocity
    run = plant.integrate_period(AdaptiveRK("rkf45", rtol=1e-12, atol=1e-14), 0.0, period, y0, u)
    y1 = run.y[-1]

    def ode(_, z):
        x, xd, tau = z[:6], z[6:12], z[12:18]
        thetadot = np.asarray(model.task_functions["actuator_jacobian"](x), float) @ xd
        xdd = model.forward_dynamics(x, xd, tau - model.actuator_friction(thetadot))
        return np.concatenate([xd, xdd, omega * (command - tau), [thetadot @ tau]])

    ref = solve_ivp(ode, [0.0, period], np.concatenate([x0, zero, hold, [0.0]]), method="DOP853", rtol=1e-12,
                    atol=1e-14)
    assert np.max(np.abs(y1[:12] - ref.y[:12, -1])) <= 1e-10
    assert abs(y1[plant.layout.slice("motor_work")][0] - ref.y[18, -1]) <= 1e-10 * max(1.0, abs(ref.y[18, -1]))
    assert abs(y1[plant.layout.slice("clock")][0] - period) <= 1e-15


def test_the_fold_takes_fewer_steps_for_the_same_motion():
    """The electric circle's first 100 periods, under its own recorded commands at its tolerances, with the lag's
    transient folded out and resolved by the integrator: the same states to the tolerances, in at most 60 % of
    the step attempts (measured 449 against 825; 3,760 against 9,489 over the whole circle)."""
    import dataclasses

    result = run("circle_electric", duration=0.1)
    model = sc.load_model("srspm_electric")
    plant = plant_of(model)
    unfolded = dataclasses.replace(plant, fold=None)
    integrator = sc.load_scenario("circle_electric").parts["integrator"].build()
    ends, attempts = [], []
    for system in (plant, unfolded):
        y, h, tries = plant.initial_state(result["x"][0], result["xdot"][0]), None, 0
        for k, tau in enumerate(result["tau"][:100]):
            u = system.inputs(tau)
            step = system.integrate_period(integrator, k * 1e-3, (k + 1) * 1e-3, y, u, h)
            tries += step.steps + step.rejected
            y, h = system.at_sample(step.y[-1], u), min(step.h_next, system.sample_step)
        ends.append(y)
        attempts.append(tries)
    assert np.max(np.abs(ends[0][:12] - ends[1][:12])) <= 1e-7
    assert attempts[0] <= 0.6 * attempts[1]


def test_the_encoder_quantises_the_leg_lengths_exactly():
    result = run("circle_electric", duration=0.1)
    quantum = 0.010 / (1.0 * 4096)  # lead / (ratio counts)
    counts = result.series["measured"][:, :6] / quantum
    assert np.max(np.abs(counts - np.round(counts))) <= 1e-6
    assert np.max(np.abs(result.series["measured"][:, :6] - result.series["theta"])) <= quantum / 2 * (1 + 1e-9)


def test_a_delay_is_the_same_in_the_compiled_loop_and_in_python():
    # nearest-neighbour FK keeps the loop in Python (same poses as Newton), so the two paths meet
    changes = {"duration": 0.05, "sensors.delay_periods": 2}
    compiled = run("circle_electric", **changes)
    python = run("circle_electric", tracker="nearest_neighbour", **changes)
    assert compiled.summary["compiled_loop"] and not python.summary["compiled_loop"]
    assert np.max(np.abs(compiled.series["x"] - python.series["x"])) <= 1e-9
    undelayed = run("circle_electric", duration=0.05)
    assert np.max(np.abs(compiled.series["tau"][5:] - undelayed.series["tau"][5:])) > 1.0  # it acts


def test_friction_compensation_recovers_the_ideal_tracking_and_its_absence_does_not():
    ideal = sc.run_scenario(sc.load_scenario("circle").with_changes({"outputs.plots": False}), progress=False)
    compensated = sc.run_scenario(sc.load_scenario("circle_electric").with_changes({"outputs.plots": False}),
                                  progress=False)
    uncompensated = sc.run_scenario(sc.load_scenario("circle_electric_uncompensated").with_changes(
        {"outputs.plots": False}), progress=False)
    e_ideal, e_comp, e_unc = (r.summary["max_error_after_settle_m"] for r in (ideal, compensated, uncompensated))
    assert e_comp <= 1.5 * e_ideal  # measured: 1.05
    assert e_unc >= 10 * e_comp  # measured: 39
    assert compensated.summary["current_peak_A"] < 20.0  # within the drives' limit
    assert np.allclose(compensated.series["current"], compensated.series["tau"] / (2 * np.pi / 0.010 * 0.9))


def test_the_mpc_plans_within_the_current_limit():
    result = run("rectangle_2s_electric_mpc", duration=0.5)
    s = result.summary
    assert result.completed and s["current_peak_A"] <= 20.0 * (1 + 1e-9)
    assert s["current_limit_ratio"] <= 1.0 + 1e-9 and not any("current" in x for x in s["exceeded_limits"])
    assert s["mpc_effort_violation"] == 0.0


def test_the_drives_of_the_heave_through_their_gears():
    result = sc.run_scenario(sc.load_scenario("heave_rss6_electric").with_changes({"outputs.plots": False}),
                             progress=False)
    ideal = sc.run_scenario(sc.load_scenario("heave_rss6").with_changes({"outputs.plots": False}), progress=False)
    s, series = result.summary, result.series
    assert np.allclose(series["motor_torque"], series["tau_drive"] / 50.0, rtol=1e-14)
    assert np.allclose(series["current"], series["motor_torque"] / 0.9, rtol=1e-14)
    assert np.allclose(series["tau_drive"] - series["tau"], sc.load_model("rss6_electric").actuator_friction(
        series["thetadot"]), rtol=1e-12, atol=1e-9)
    assert s["current_peak_A"] < s["current_limit_A"]
    assert s["peak_tau"] > ideal.summary["peak_tau"]  # the rotors' reflected inertia costs torque


def test_the_mpc_keeps_the_motors_within_their_speed_limit():
    spec = sc.load_scenario("rectangle_2s_electric_mpc").with_changes({"outputs.plots": False})
    within = sc.run_scenario(spec, progress=False).summary
    free = sc.run_scenario(spec.with_changes({"controller.state_constraints": False}), progress=False).summary
    assert within["mpc_state_constraints"] == ["speed", "stroke"] and free["mpc_state_constraints"] == []
    assert free["motor_speed_limit_ratio"] > 1.1  # the rectangle asks for more than the motors give
    assert within["motor_speed_limit_ratio"] <= 1.01  # planned within it: at most 1 % over (measured 0.09 %)
    assert within["mpc_fallbacks"] == 0 and within["mpc_effort_violation"] == 0.0
    assert within["current_peak_A"] <= 20.0 * (1 + 1e-9)


def test_friction_and_rotor_are_runtime_parameters_of_one_compiled_plant():
    from srspm_ctrl.simulation.closed_loop import simulate_tracking

    spec = sc.load_scenario("circle_electric").with_changes({"duration": 0.1, "outputs.plots": False})
    p = spec.parts
    keys = ("actuators.friction.coulomb", "actuators.rotor_inertia")
    parametric = sc.load_model("srspm_electric", parameters=keys)
    controller = p["controller_class"](p["controller_settings"]).setup(spec.model(), p["trajectory"])
    for coulomb, rotor in ((20.0, 1.5e-4), (28.0, 0.5e-4)):
        numeric = sc.load_model("srspm_electric", {"actuators": {"friction": {"coulomb": coulomb},
                                                                 "rotor_inertia": rotor}})
        a = simulate_tracking(controller, parametric, p["x0"], settings=p["loop"], plant_parameters=[coulomb, rotor])
        b = simulate_tracking(controller, numeric, p["x0"], settings=p["loop"])
        assert np.max(np.abs(a.series["x"] - b.series["x"])) <= 1e-12
        assert abs(a.summary["energy_dissipated_J"] - b.summary["energy_dissipated_J"]) <= 1e-9


def test_passive_joint_damping_against_the_extended_model_with_its_generalised_force():
    # the plant's accelerations against the extended DAE solved directly: M qdd + h + G = B tau - c qdot_p + J' lam
    model = sc.load_model("srspm", {"actuators": {"passive_damping": 4.0}})
    plant = plant_of(model)
    fns, mech = model.system.functions, model.mechanism
    rng = np.random.default_rng(12)
    for _ in range(4):
        x = mech.home + rng.uniform(-0.05, 0.05, 6)
        xd, tau = rng.normal(0, 0.3, 6), rng.normal(0, 50.0, 6)
        y = np.concatenate([x, xd, [0.0, 0.0]])
        ours = np.asarray(plant.rhs(0.0, y, plant.inputs(tau)), float).ravel()[6:12]
        q = model.inverse_kinematics(x)
        qd = np.asarray(model.task_functions["velocity_map"](x), float) @ xd
        mass, jac = (np.asarray(fns[k](q), float) for k in ("mass_matrix", "constraint_jacobian"))
        force = -np.asarray(fns["coriolis"](q, qd), float).ravel() - np.asarray(fns["gravity"](q), float).ravel()
        force[mech.actuators] += tau
        force[mech.passive] -= 4.0 * qd[mech.passive]
        n, k = mass.shape[0], jac.shape[0]
        kkt = np.block([[mass, -jac.T], [jac, np.zeros((k, k))]])
        rhs = np.concatenate([force, -np.asarray(fns["constraint_bias"](q, qd), float).ravel()])
        qdd = np.linalg.solve(kkt, rhs)[:n]
        assert np.max(np.abs(ours - qdd[mech.task])) <= 1e-9 * np.max(np.abs(qdd[mech.task]))
    spec = sc.load_scenario("circle").with_changes({"duration": 0.3, "outputs.plots": False,
                                                   "model_overrides": {"actuators": {"passive_damping": 4.0}}})
    damped = sc.run_scenario(spec, progress=False)
    assert damped.summary["energy_dissipated_J"] > 0.1
    assert damped.summary["power_balance_residual"] <= 1e-7 * damped.summary["energy_dissipated_J"]
    undamped = sc.run_scenario(spec.with_changes({"controller.friction_compensation": False}), progress=False)
    assert damped.summary["max_error_after_settle_m"] < undamped.summary["max_error_after_settle_m"]
