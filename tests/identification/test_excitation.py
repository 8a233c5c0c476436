"""Excitation design: the objective's gradient, the limits along the whole motion, the scenario it writes."""

import json

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.dynamics.regressor import base_parameters
from srspm_ctrl.identification import excitation as ex
from srspm_ctrl.trajectories.fourier import rest_residual


@pytest.fixture(scope="module")
def model():
    return sc.load_model("srspm_electric")


def test_the_objective_gradient_is_exact(model):
    """The Callback's gradient (singular vectors, column scaling, one reverse sweep) against central differences."""
    nodes, harmonics = 12, 2
    problem = ex._Problem(model, model.mechanism.home, 0.25, harmonics)
    times = np.arange(nodes) / (nodes * 0.25)
    c = ca.MX.sym("c", problem.n_c)
    x, xd, xdd = problem.motion(c, times)
    y = model.regressor_function.task_function.map(nodes)(x, xd, xdd)
    g = ca.MX.sym("G", y.shape)
    objective = ex._LogCondition(ca.Function("v", [c], [y]), ca.Function("a", [c, g], [ca.jtimes(y, c, g, True)]),
                                 (model.n_actuators, nodes, len(model.parameter_names())),
                                 base_parameters(model.regressor_function).independent)
    rng = np.random.default_rng(4)
    point = 0.05 * rng.normal(size=problem.n_c)
    value, grad = objective.evaluate(point)
    h = 1e-6
    for j in rng.choice(problem.n_c, 5, replace=False):
        e = np.zeros(problem.n_c)
        e[j] = h
        numeric = (objective.evaluate(point + e)[0] - objective.evaluate(point - e)[0]) / (2 * h)
        assert abs(numeric - grad[j]) <= 1e-5 * max(1.0, abs(grad[j])), j
    # and the Function IPOPT sees gives the same numbers
    assert abs(float(objective(point)) - value) < 1e-12


def test_a_design_keeps_every_limit_along_the_motion_and_improves_the_condition(model, tmp_path):
    lines = []
    design, report = ex.excite(model, tmp_path / "exc", duration=4.0, harmonics=2, nodes=30, max_iter=12,
                               progress=lines.append)
    assert lines[0].startswith("round 1, iteration 0: condition number")  # IPOPT's progress, every ten
    assert any(line.startswith("round 1, iteration 10:") for line in lines)
    assert any(line.startswith("round 1:") for line in lines)  # and each solve's end
    assert np.max(np.abs(rest_residual(design.sine, design.cosine))) < 1e-12
    peaks = design.peaks
    assert peaks["box_ratio"] <= 1 and peaks["speed_ratio"] <= 1 and peaks["effort_ratio"] <= 1
    assert peaks["min_margin"] > 0
    # the dense check is independent of the optimiser: the written trajectory sampled at 2 kHz
    traj = design.trajectory()
    t = np.linspace(0.0, traj.duration, 8001)
    x, xd, _ = traj.sample(t)
    assert np.max(np.abs(x[0] - model.mechanism.home)) < 1e-12 and np.max(np.abs(xd[[0, -1]])) < 1e-12
    centre, half = model.mechanism.workspace
    assert np.all(np.abs(x - centre) <= half)
    assert model.pose_problems(x) is None
    # better conditioned than the start it came from
    problem = ex._Problem(model, design.start, design.base_frequency, 2)
    start = ex._feasible_start(problem, np.random.default_rng(0), half * 0.8, problem.rest_matrix())
    base = ex.excited_base(model)
    xs, xds, xdds, *_ = problem.dense(start, rate=250.0)
    assert design.condition_number < ex.condition_number(ex.base_regressor_along(model, base, xs, xds, xdds))
    written = json.loads((tmp_path / "exc" / "excitation.json").read_text())
    assert written["condition_number"] == pytest.approx(design.condition_number)
    assert written["baseline"]["scenario"] == "motion_cue" and written["baseline"]["condition_number"] > 0
    scenario = sc.load_scenario(tmp_path / "exc" / "excitation.yaml")
    assert scenario.data["trajectory"]["type"] == "fourier" and scenario.data["model"] == "srspm_electric"
    assert scenario.data["controller"]["friction_compensation"] is True


@pytest.mark.parametrize("flags, message", [
    (["--harmonics", "0"], "--harmonics"),
    (["--duration", "-1"], "--duration"),
    (["--duration", "10", "--base-frequency", "0.25"], "not a whole number of periods"),
])
def test_bad_excite_flags_are_refused_in_one_line(flags, message, tmp_path, capsys):
    assert main(["excite", "srspm_electric", "--out", str(tmp_path / "e"), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "e").exists()


@pytest.mark.smoke
@pytest.mark.parametrize("options, argument", [
    ({"harmonics": 0}, "harmonics"), ({"nodes": 5}, "nodes"), ({"duration": 1e6}, "duration"),
    ({"effort_fraction": 1.5}, "effort_fraction"), ({"seed": -1}, "seed"), ({"max_iter": 0}, "max_iter"),
    ({"harmonic": 3}, "harmonic"),
])
def test_the_python_api_refuses_what_the_command_refuses(model, options, argument):
    # the settings check before any work: the API and the command line cannot disagree
    with pytest.raises((sc.InputError, sc.InputTypeError)) as info:
        ex.design_excitation(model, **options)
    assert info.value.argument == argument
    settings = ex.ExcitationSettings(harmonics=3)
    assert ex.ExcitationSettings.from_options(settings, nodes=40) == ex.ExcitationSettings(harmonics=3, nodes=40)


def test_the_scenario_names_a_users_model_by_a_path_that_travels_with_it(tmp_path):
    """A model from the user's own file is written relative to the excitation's folder (a scenario's model path
    is read relative to the scenario), so the two folders can move together; a shipped one by its name."""
    import yaml

    machines = tmp_path / "machines"
    machines.mkdir()
    (machines / "cabin.yaml").write_text(yaml.safe_dump(sc.load_model("srspm_electric").spec.to_dict() | {
        "name": "cabin"}))
    spec = sc.load_model(machines / "cabin.yaml").spec
    folder = tmp_path / "runs" / "exc"
    assert ex.model_reference(spec, folder) == "../../machines/cabin.yaml"
    assert (folder / ex.model_reference(spec, folder)).resolve() == (machines / "cabin.yaml").resolve()
    assert ex.model_reference(sc.load_model("srspm_electric").spec, folder) == "srspm_electric"
    # what excite writes: the relative path, so the two folders still load after moving together
    ex.excite(sc.load_model(machines / "cabin.yaml"), folder, duration=4.0, harmonics=2, nodes=30, max_iter=12,
              plots=False)
    written = yaml.safe_load((folder / "excitation.yaml").read_text())
    assert written["model"] == "../../machines/cabin.yaml"
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    (tmp_path / "runs").rename(moved / "runs")
    machines.rename(moved / "machines")
    assert sc.load_scenario(moved / "runs" / "exc" / "excitation.yaml").model().spec.name == "cabin"
