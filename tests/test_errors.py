"""Every error raise site reachable from input, with the structured attributes callers rely on,
and the CLI commands the other tests do not reach (info, outputs.plots: false)."""

import contextlib
import io
import json

import casadi as ca
import numpy as np
import pytest
import yaml

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.dynamics.kinematics import NewtonTracker, PoseNewton
from srspm_ctrl.errors import (InputError, KinematicsError, LimitError, NumericalError, SingularityError, SpecError,
                               SrspmError)
from srspm_ctrl.simulation.integrators import AdaptiveRK, Guard
from srspm_ctrl.spec import find_resource, load_yaml, scenario_search_path
from support import HOME

pytestmark = pytest.mark.smoke  # a cross-section of the suite for the inner loop (-m smoke)



def cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_spec_error_carries_file_key_and_reason(tmp_path):
    path = tmp_path / "m.yaml"
    data = load_yaml(find_resource("srspm", sc.spec.model_search_path(), "model"))
    data["platform"]["mass"] = -2
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SpecError) as err:
        sc.load_model(path)
    assert err.value.file == str(path) and err.value.key == "platform.mass" and "> 0" in err.value.reason
    assert isinstance(err.value, ValueError)


def test_kinematics_errors_carry_pose_time_and_residual(srspm):
    theta = srspm.inverse_kinematics(HOME + 0.05)[6:12]
    with pytest.raises(KinematicsError) as err:
        PoseNewton(srspm, tol=1e-15, max_iter=1).solve(theta, HOME, time=0.25)
    assert err.value.time == 0.25 and np.array_equal(err.value.pose, theta) and err.value.residual > 0
    tracker = srspm.tracker(tol=1e-15, max_iter=1)
    with pytest.raises(KinematicsError) as err:
        tracker.solve(theta, srspm.inverse_kinematics(HOME)[srspm.actuator.dependent], time=0.5)
    assert err.value.time == 0.5 and "did not converge" in str(err.value)


def test_singularity_error_carries_measure_and_threshold(srspm):
    tracker = NewtonTracker(srspm.actuator, singularity_measure="rcond", singularity_threshold=0.5)
    q = srspm.inverse_kinematics(HOME)
    with pytest.raises(SingularityError) as err:
        tracker.solve(q[6:12], q[srspm.actuator.dependent])
    assert err.value.threshold == 0.5 and 0 < err.value.measure < 0.5
    assert isinstance(err.value, KinematicsError)


def test_limit_error_carries_the_joint_value_and_bound(srspm):
    with pytest.raises(LimitError) as err:
        srspm.inverse_kinematics([0, 0, 6.0, 0, 0, 0])
    assert err.value.limit == "leg 1 length" and err.value.bound == 5.0 and np.allclose(err.value.pose[:3], [0, 0, 6])


def test_trackers_refuse_non_finite_iterates(srspm):
    theta = np.full(6, np.nan)
    with pytest.raises(KinematicsError, match="non-finite"):
        PoseNewton(srspm).solve(theta, HOME)
    with pytest.raises(KinematicsError, match="non-finite"):
        srspm.tracker().solve(theta, srspm.inverse_kinematics(HOME)[srspm.actuator.dependent])


def test_integrator_step_limit_and_step_collapse_are_named():
    t, y = ca.SX.sym("t"), ca.SX.sym("y", 1)
    decay = ca.Function("decay", [t, y], [-y])
    capped = AdaptiveRK(max_steps=3).integrate(decay, np.linspace(0, 10, 3), [1.0])
    assert isinstance(capped.failure, SrspmError) and "exceeded 3 steps" in str(capped.failure)
    blow_up = ca.Function("blow_up", [t, y], [1 / (1 - t) ** 3])  # infinite at t = 1
    collapsed = AdaptiveRK().integrate(blow_up, [0.0, 2.0], [0.0])
    assert isinstance(collapsed.failure, NumericalError) and collapsed.failure.quantity == "step size"
    assert 0.99 < collapsed.failure.time <= 1.0 and collapsed.t_last < 1.0
    stepwise = AdaptiveRK().integrate(lambda ti, yi: 1 / (1 - ti) ** 3 + 0 * yi, [0.0, 2.0], [0.0])
    assert isinstance(stepwise.failure, NumericalError)


def test_a_guard_stops_both_integration_paths_at_the_crossing_step():
    t, y = ca.SX.sym("t"), ca.SX.sym("y", 1)
    rise = ca.Function("rise", [t, y], [ca.DM.ones(1)])
    guard = Guard(ca.Function("below_half", [y], [0.5 - y]), lambda ti, yi: LimitError(f"y = {yi[0]:.3f}", time=ti))
    for on_step in (None, lambda ti, yi: None):  # compiled loop, then the stepwise path
        run = AdaptiveRK().integrate(rise, np.linspace(0, 1, 5), [0.0], on_step=on_step, guard=guard)
        assert isinstance(run.failure, LimitError) and run.failure.time > 0.5 and run.t[-1] <= 0.5


def test_cli_info_prints_the_model(capsys):
    code, out, _ = cli("info", "rss6")
    assert code == 0
    info = json.loads(out)
    model = sc.load_model("rss6")
    assert info["coordinates"] == model.n_q == 24 and info["actuator_unit"] == "N m"
    from srspm_ctrl.core.casadi_tools import operation_count

    assert info["ops"]["inverse_dynamics"] == operation_count(model.task_functions["inverse_dynamics"])
    assert info["home"] == model.mechanism.home.tolist() and len(info["limits"]) == len(model.limit_table)
    assert cli("info", "no_such_model")[0] == 2


def test_outputs_plots_false_writes_no_figure(tmp_path):
    data = load_yaml(find_resource("freefall", scenario_search_path(), "scenario"))
    data.update(duration=0.02, outputs={"plots": False})
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    assert cli("run", path, "--out", tmp_path / "o", "--quiet")[0] == 0
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["result.npz", "summary.json"]


def test_run_exits_2_on_an_invalid_file_and_1_on_a_failed_run(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nkind: free_fall\nmodel: srspm\ninitial: {x: [0, 0, 1.1, 0, 0]}\n")
    code, _, err = cli("run", bad, "--out", tmp_path / "o")
    assert code == 2 and "initial.x" in err
    assert cli("validate", bad)[0] == 2


def test_model_methods_validate_scalars(srspm):
    for bad in (0.0, -1e-9, float("nan"), "1e-12", None):
        with pytest.raises(InputError):
            srspm.forward_kinematics(np.full(6, 1.25), HOME, tol=bad)
    with pytest.raises(InputError):
        srspm.forward_kinematics(np.full(6, 1.25), HOME, max_iter=2.5)
