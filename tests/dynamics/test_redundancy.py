"""A redundantly actuated platform (ups8: eight legs, six freedoms) against closed forms and its Pinocchio twin.

The efforts a motion needs are a choice among every ``tau`` with ``J' tau = f``; each rule of the model's
``distribution`` is checked against its own least-squares problem solved by numpy (the pseudo-inverse, or the
KKT system of the weighted problem), with ``f`` from the loop-closure reduction (not the route the inverse
dynamics takes) and the motion from the independent twin. Tolerances are relative; measured worst cases
(this machine, CasADi 3.x, pin 4.x) in comments.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import InputError, SpecError
from support import workspace_poses

RULES = {
    "minimum_norm": None,
    "weighted_norm": {"rule": "weighted_norm", "weights": [1.0, 2.0, 0.5, 4.0, 1.0, 3.0, 0.25, 1.5]},
    "preload": {"rule": "preload", "weights": [1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0, 2.0],
                "preload": [300.0, -200.0, 150.0, 100.0, -50.0, 250.0, 0.0, 80.0]},
}


def model_with(rule):
    overrides = None if RULES[rule] is None else {"distribution": {"rule": "minimum_norm", "weights": None,
                                                                    "preload": None, **RULES[rule]}}
    return sc.load_model("ups8", overrides)


def states(model, n, seed):
    """``n`` random reachable ``(x, xdot, xddot)`` in the middle of the workspace box."""
    rng = np.random.default_rng(seed + 1000)
    return [(x, rng.normal(size=6) * 0.3, rng.normal(size=6) * 2.0) for x in workspace_poses(model, n, seed)]


def task_effort(model, x, xd, xdd):
    """``f = M_x xddot + b_x`` by the loop-closure reduction (the reference route), and ``J`` (8, 6)."""
    tf = model.task_functions
    mass = np.asarray(tf["mass_matrix"](x), float)
    bias = np.asarray(tf["bias"](x, xd), float).ravel()
    return mass @ xdd + bias, np.asarray(tf["actuator_jacobian"](x), float)


def closed_form(rule, jac, force):
    """The rule's efforts by numpy: min sum w (tau - p)^2 s.t. J' tau = f, from its KKT system."""
    spec = RULES[rule] or {}
    m = jac.shape[0]
    w = np.asarray(spec.get("weights", np.ones(m)), float)
    p = np.asarray(spec.get("preload", np.zeros(m)), float)
    if rule == "minimum_norm":
        return np.linalg.pinv(jac.T) @ force
    kkt = np.block([[np.diag(w), jac], [jac.T, np.zeros((6, 6))]])
    return np.linalg.solve(kkt, np.concatenate([w * p, force]))[:m]


def test_the_model_counts_its_actuators_and_freedoms():
    model = sc.load_model("ups8")
    assert (model.n_task, model.n_actuators, model.n_q) == (6, 8, 30)
    assert model.redundant and model.distribution.redundancy == 2 and model.distribution.rule == "minimum_norm"
    assert not sc.load_model("srspm").redundant


@pytest.mark.parametrize("rule", sorted(RULES))
def test_each_distribution_rule_is_its_least_squares_solution(rule):
    model = model_with(rule)
    worst = 0.0
    for x, xd, xdd in states(model, 8, seed=1):
        force, jac = task_effort(model, x, xd, xdd)
        ours = model.inverse_dynamics(x, xd, xdd)
        theirs = closed_form(rule, jac, force)
        worst = max(worst, np.max(np.abs(ours - theirs)) / np.max(np.abs(theirs)))
        assert np.max(np.abs(jac.T @ ours - force)) <= 1e-11 * np.max(np.abs(force))  # it produces the motion
    assert worst <= 1e-12  # measured 1.3e-15 (minimum norm), 2.1e-15 (weighted), 1.8e-15 (preload)


def test_a_rule_changes_the_efforts_only_by_what_the_platform_cannot_feel():
    base, preloaded = model_with("minimum_norm"), model_with("preload")
    for x, xd, xdd in states(base, 4, seed=2):
        tau, tau_p = base.inverse_dynamics(x, xd, xdd), preloaded.inverse_dynamics(x, xd, xdd)
        jac = np.asarray(base.task_functions["actuator_jacobian"](x), float)
        assert np.max(np.abs(tau_p - tau)) > 10.0  # a real internal load ...
        assert np.max(np.abs(jac.T @ (tau_p - tau))) <= 1e-11 * np.max(np.abs(tau_p))  # ... that moves nothing
        assert np.max(np.abs(base.forward_dynamics(x, xd, tau_p) - xdd)) <= 1e-10 * np.max(np.abs(xdd))


@pytest.mark.parametrize("rule", sorted(RULES))
def test_the_twin_moves_as_the_distributed_efforts_ask(rule):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    model = model_with(rule)
    oracle = PinocchioOracle(model)
    for x, xd, xdd in states(model, 4, seed=3):
        theirs = oracle.task_accelerations(x, xd, model.inverse_dynamics(x, xd, xdd))
        assert np.max(np.abs(theirs - xdd)) <= 1e-10 * np.max(np.abs(xdd))  # measured 1.2e-13


def test_the_weighted_rule_minimises_its_norm():
    """Any move along the null space of J' costs the weighted norm: the rule's tau is the minimiser."""
    model = model_with("weighted_norm")
    w = np.asarray(RULES["weighted_norm"]["weights"])
    rng = np.random.default_rng(4)
    x, xd, xdd = states(model, 1, seed=4)[0]
    tau = model.inverse_dynamics(x, xd, xdd)
    jac = np.asarray(model.task_functions["actuator_jacobian"](x), float)
    null = np.linalg.svd(jac.T)[2][6:].T  # (8, 2)
    cost = w @ tau**2
    for _ in range(20):
        other = tau + null @ rng.normal(size=2) * 10.0
        assert w @ other**2 > cost


def test_forward_kinematics_is_the_least_squares_pose_of_inconsistent_leg_lengths():
    from scipy.optimize import least_squares

    model = sc.load_model("ups8")
    act = model.mechanism.actuators
    rng = np.random.default_rng(5)
    for x, _, _ in states(model, 4, seed=5):
        theta = model.inverse_kinematics(x)[act] + rng.normal(size=8) * 1e-3  # measured with 1 mm errors
        ours = model.forward_kinematics(theta, model.mechanism.home)
        fit = least_squares(lambda y: model.inverse_kinematics(y)[act] - theta, x, xtol=1e-15, ftol=1e-15,
                            gtol=1e-15)
        assert np.max(np.abs(ours - fit.x)) <= 1e-9  # measured 1.1e-10 (SciPy's own convergence)
        misfit = model.inverse_kinematics(ours)[act] - theta  # what the values leave unexplained
        assert 1e-4 < np.max(np.abs(misfit)) < 3e-3
        jac = np.asarray(model.task_functions["actuator_jacobian"](ours), float)
        assert np.max(np.abs(jac.T @ misfit)) <= 1e-12  # no pose change reduces it


def test_the_actuator_space_calls_fit_the_motion_to_the_actuators():
    model = sc.load_model("ups8")
    tf = model.task_functions
    for x, xd, xdd in states(model, 3, seed=6):
        jac = np.asarray(tf["actuator_jacobian"](x), float)
        theta, thetadot = model.inverse_kinematics(x)[model.mechanism.actuators], jac @ xd
        thetaddot = jac @ xdd + np.asarray(tf["actuator_bias"](x, xd), float).ravel()
        tau = model.inverse_dynamics(x, xd, xdd)
        near = x + 0.01
        assert np.max(np.abs(model.actuator_inverse_dynamics(theta, thetadot, thetaddot, near) - tau)) \
            <= 1e-10 * np.max(np.abs(tau))
        assert np.max(np.abs(model.actuator_forward_dynamics(theta, thetadot, tau, near) - thetaddot)) \
            <= 1e-10 * np.max(np.abs(thetaddot))
        assert model.actuator_energy(theta, thetadot, near) == pytest.approx(model.energy(x, xd), rel=1e-12)


def test_methods_that_need_independent_actuators_say_why():
    from srspm_ctrl.simulation.free_fall import simulate_free_fall

    model = sc.load_model("ups8")
    with pytest.raises(InputError, match="8 actuators for 6 freedoms"):
        model.actuator  # noqa: B018 - the property refuses
    with pytest.raises(InputError, match="redundantly actuated.*space: task"):
        simulate_free_fall(model, model.mechanism.home, space="actuator", duration=0.01)
    from srspm_ctrl.identification.estimation import identify

    with pytest.raises(InputError, match="internal choice"):
        identify("a_log_never_read.csv", model)


@pytest.mark.parametrize("section, key, message", [
    ({"rule": "weighted_norm", "weights": [1.0, 2.0]}, "distribution.weights", "one value per actuator"),
    ({"rule": "weighted_norm", "weights": 0.0}, "distribution.weights", "> 0"),
    ({"rule": "weighted_norm"}, "distribution.weights", "needs its weights"),
    ({"rule": "minimum_norm", "weights": 2.0}, "distribution.weights", "weighted_norm"),
    ({"rule": "minimum_norm", "preload": 10.0}, "distribution.rule", "preload"),
    ({"rule": "preload"}, "distribution.preload", "preload"),
])
def test_a_distribution_that_cannot_be_used_is_refused_naming_the_key(section, key, message):
    with pytest.raises(SpecError, match=message) as info:
        sc.load_model("ups8", {"distribution": {"rule": "minimum_norm", "weights": None, "preload": None,
                                                **section}})
    assert info.value.key == key


def test_a_model_with_unique_efforts_refuses_a_distribution():
    with pytest.raises(SpecError, match="nothing to distribute") as info:
        sc.load_model("srspm", {"distribution": {"rule": "weighted_norm", "weights": 2.0}})
    assert info.value.key == "distribution.rule"


def test_a_scenario_chooses_the_distribution_of_its_inverse_dynamics(tmp_path):
    text = ("name: id8\nkind: inverse_dynamics\nmodel: ups8\nduration: 0.5\nsamples: 11\n"
            "trajectory: {type: circle, centre: [0.0, 0.0, 1.1], radius: 0.1, period: 1.0}\n")
    plain, preload = tmp_path / "plain.yaml", tmp_path / "preload.yaml"
    plain.write_text(text + "outputs: {plots: false}\n")
    preload.write_text(text + "outputs: {plots: false}\ndistribution: {rule: preload, preload: [300, -300, 0, 0, "
                              "300, -300, 0, 0]}\n")
    a, b = sc.run_scenario(plain, progress=False), sc.run_scenario(preload, progress=False)
    model = sc.load_model("ups8")
    jac = np.asarray(model.task_functions["actuator_jacobian"].map(11)(a.series["x"].T), float)
    jac = jac.reshape(8, 11, 6).transpose(1, 0, 2)
    difference = b.series["tau"] - a.series["tau"]
    assert np.min(np.max(np.abs(difference), axis=1)) > 50.0
    assert np.max(np.abs(np.einsum("kij,ki->kj", jac, difference))) <= 1e-10 * np.max(np.abs(b.series["tau"]))
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("ups8", "srspm") + "distribution: {rule: preload, preload: 10.0}\n")
    with pytest.raises(SpecError, match="nothing to distribute") as info:
        sc.load_scenario(bad)
    assert info.value.key == "distribution.rule"


def test_computed_torque_tracks_the_circle_with_the_models_distribution():
    result = sc.run_scenario("circle_ups8", progress=False)
    assert result.completed
    assert result.summary["max_error_after_settle_m"] <= 5e-5  # measured 8.8e-6 m
    model = sc.load_model("ups8")
    x, tau = result.series["x"][::50], result.series["tau"][::50]
    for xk, tk in zip(x, tau):  # each command is the minimum-norm one: nothing in the null space of J'
        jac = np.asarray(model.task_functions["actuator_jacobian"](xk), float)
        internal = tk - jac @ np.linalg.lstsq(jac, tk, rcond=None)[0]
        assert np.max(np.abs(internal)) <= 1e-10 * np.max(np.abs(tk))  # measured 2.4e-15


def test_the_mpc_keeps_every_leg_within_its_limit_on_the_rectangle():
    result = sc.run_scenario("rectangle_2s_mpc_ups8", progress=False)
    assert result.completed and result.summary["mpc_fallbacks"] == 0
    assert np.max(np.abs(result.series["tau"])) <= 1000.0
    assert result.summary["mpc_effort_violation"] == 0.0 and result.summary["mpc_plan_excess"] < 1e-6
    assert result.summary["clip_count"] > 0  # the limits were active
    assert result.summary["max_error_after_settle_m"] <= 0.03  # measured 1.97e-2 m


def test_the_mpcs_plan_keeps_the_requested_preload_where_no_limit_binds():
    """With rule preload and no limits, the plan's part the platform cannot feel is the preload's: P (tau - p) = 0."""
    from srspm_ctrl.scenarios.base import scenario_from_dict

    data = dict(sc.load_scenario("circle_ups8").source)
    data.update(duration=0.3, distribution=RULES["preload"],
                controller={"type": "mpc", "rate": 1000.0, "horizon": 10, "step": 0.005})
    result = sc.run_scenario(scenario_from_dict(data), progress=False)
    assert result.completed and result.summary["mpc_fallbacks"] == 0
    model = model_with("preload")
    w = np.asarray(RULES["preload"]["weights"], float)
    p = np.asarray(RULES["preload"]["preload"], float)
    worst = 0.0
    for x, tau in zip(result.series["x"][::20], result.series["tau"][::20]):
        jac = np.asarray(model.task_functions["actuator_jacobian"](x), float)
        scaled = jac / w[:, None]  # W^-1 J
        projection = np.eye(8) - scaled @ np.linalg.solve(jac.T @ scaled, jac.T)
        worst = max(worst, np.max(np.abs(projection @ (tau - p))) / np.max(np.abs(p)))
    assert worst <= 1e-6  # measured 2e-14; a plan that ignored the preload would leave |P p| / |p|, 0.17 at home


@pytest.mark.parametrize("rule", sorted(RULES))
def test_the_wrench_transformation_and_the_holding_efforts_share_by_the_rule(rule):
    """H maps a task effort to the rule's efforts without its preload (J' H = I, H f the rule's least-squares
    solution with p = 0); the holding efforts under no payload are the inverse dynamics at rest, preload
    included. Both against numpy's KKT solve, not the model's solver."""
    import casadi as ca

    model = model_with(rule)
    x_sym, _ = model.task_symbols
    holding = ca.Function("holding", [x_sym], [model.holding_effort_expression(ca.DM.zeros(6))])
    w = np.asarray((RULES[rule] or {}).get("weights", np.ones(8)), float)
    for x, _, _ in states(model, 4, seed=11):
        jac = np.asarray(model.task_functions["actuator_jacobian"](x), float)
        h = model.wrench_transformation(x)
        force = np.asarray(model.task_functions["gravity"](x), float).ravel()
        kkt = np.block([[np.diag(w), jac], [jac.T, np.zeros((6, 6))]])  # least sum w tau^2 with J' tau = f
        unloaded = np.linalg.solve(kkt, np.concatenate([np.zeros(8), force]))[:8]
        assert np.max(np.abs(h @ force - unloaded)) <= 1e-12 * np.max(np.abs(unloaded))  # measured 1.2e-15
        ours = np.asarray(holding(x), float).ravel()
        rest = model.inverse_dynamics(x, np.zeros(6), np.zeros(6))
        assert np.max(np.abs(ours - rest)) <= 1e-12 * np.max(np.abs(rest))  # measured 1.4e-15


@pytest.mark.parametrize("weights", [None, [1.0, 2.0, 0.5, 4.0, 1.0, 3.0, 0.25, 1.5]])
def test_the_minimum_peak_rule_is_the_linear_programs_solution(weights):
    # min t s.t. J' tau = f, -t <= w_i tau_i <= t, solved by SciPy's HiGHS: the same peak, the same efforts
    optimize = pytest.importorskip("scipy.optimize")
    from srspm_ctrl.build.codegen import CodegenOptions

    section = {"rule": "minimum_peak", "weights": weights, "preload": None}
    # CasADi's virtual machine: the rule's 35,000 operations would take longer to compile than to run here
    model = sc.Model(sc.load_model("ups8").spec.with_overrides({"distribution": section}),
                     codegen=CodegenOptions(mode="off"))
    w = np.ones(8) if weights is None else np.asarray(weights)
    worst_peak = worst_tau = 0.0
    for x, xd, xdd in states(model, 6, seed=5):
        force, jac = task_effort(model, x, xd, xdd)
        ours = model.inverse_dynamics(x, xd, xdd)
        rows = np.vstack([np.hstack([np.diag(w), -np.ones((8, 1))]), np.hstack([-np.diag(w), -np.ones((8, 1))])])
        lp = optimize.linprog(np.r_[np.zeros(8), 1.0], A_ub=rows, b_ub=np.zeros(16),
                              A_eq=np.hstack([jac.T, np.zeros((6, 1))]), b_eq=force,
                              bounds=[(None, None)] * 9, method="highs")
        assert lp.status == 0
        peak = np.max(w * np.abs(ours))
        worst_peak = max(worst_peak, abs(peak - lp.x[8]) / lp.x[8])
        worst_tau = max(worst_tau, np.max(np.abs(ours - lp.x[:8])) / lp.x[8])
        assert np.max(np.abs(jac.T @ ours - force)) <= 1e-10 * np.max(np.abs(force))  # it produces the motion
        # below the minimum norm's peak (the least squares spread, not the least largest)
        assert peak <= np.max(w * np.abs(closed_form("minimum_norm", jac, force))) * (1 + 1e-12)
    assert worst_peak <= 1e-12 and worst_tau <= 1e-10  # measured 4.2e-15 and 7.6e-14 (of the peak)


def test_a_minimum_peak_with_a_preload_or_too_many_candidates_is_refused():
    from types import SimpleNamespace

    from srspm_ctrl.dynamics.distribution import MAX_PEAK_CANDIDATES, distribution_of, peak_candidates

    assert peak_candidates(8, 6) == 224 and peak_candidates(7, 6) == 42
    with pytest.raises(SpecError, match="rule preload needs") as info:
        sc.load_model("ups8", {"distribution": {"rule": "minimum_peak", "weights": None, "preload": 10.0}})
    assert info.value.key == "distribution.rule"
    many = SimpleNamespace(params={"distribution": {"rule": "minimum_peak"}}, file=None)
    assert peak_candidates(16, 6) > MAX_PEAK_CANDIDATES
    with pytest.raises(SpecError, match="4,472,832 candidates") as info:
        distribution_of(many, 16, 6)
    assert info.value.key == "distribution.rule"
