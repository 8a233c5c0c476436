"""The public Model API as users call it: compiled, virtual machine and batched paths give one answer.

Tolerances: the compiled C and CasADi's virtual machine evaluate the same expression graph, so
they agree to the last bit or to 1e-15 relative where the compiler reorders; a batch runs the very
same compiled code as a single call, so it agrees bit for bit.
"""

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build import codegen
from srspm_ctrl.dynamics.api import THREAD_MIN_ROWS
from srspm_ctrl.dynamics.model import Model
from srspm_ctrl.errors import InputError, KinematicsError, LimitError

needs_cc = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")
METHODS = {
    "forward_dynamics": lambda m, x, xd, u: m.forward_dynamics(x, xd, u),
    "inverse_dynamics": lambda m, x, xd, u: m.inverse_dynamics(x, xd, u / 100.0),
    "energy": lambda m, x, xd, u: m.energy(x, xd),
    "inverse_kinematics": lambda m, x, xd, u: m.inverse_kinematics(x),
}


def states(model, n, seed=0):
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    x = centre + rng.uniform(-0.4, 0.4, (n, 6)) * half
    return x, rng.normal(size=(n, 6)) * 0.3, rng.normal(size=(n, 6)) * 50 + 30


@pytest.fixture(scope="module")
def vm_model(srspm):
    return Model(srspm.spec, codegen=codegen.CodegenOptions(mode="off"))


@needs_cc
@pytest.mark.parametrize("name", sorted(METHODS))
def test_compiled_virtual_machine_and_batch_agree(srspm, vm_model, name):
    assert srspm._calls[name].is_compiled and not vm_model._calls[name].is_compiled
    x, xd, u = states(srspm, 40)
    method = METHODS[name]
    batch = method(srspm, x, xd, u)
    for k in range(len(x)):
        one = method(srspm, x[k], xd[k], u[k])
        assert np.array_equal(batch[k], one)  # the same compiled code: bit for bit
        vm = method(vm_model, x[k], xd[k], u[k])
        assert np.allclose(one, vm, rtol=1e-15, atol=1e-15 * np.max(np.abs(vm)))


def test_a_long_batch_split_over_the_cores_equals_the_serial_one(srspm):
    n = THREAD_MIN_ROWS + 3  # an uneven length: the split part and the serial remainder
    x, xd, u = states(srspm, n, seed=1)
    whole = srspm.forward_dynamics(x, xd, u)
    assert whole.shape == (n, 6)
    for k in (0, n // 2, n - 1):
        assert np.array_equal(whole[k], srspm.forward_dynamics(x[k], xd[k], u[k]))


def test_broadcasting_and_argument_kinds(srspm):
    x, xd, u = states(srspm, 5, seed=2)
    assert np.array_equal(srspm.forward_dynamics(x, xd[0], u[0]),
                          srspm.forward_dynamics(x, np.tile(xd[0], (5, 1)), np.tile(u[0], (5, 1))))
    assert np.array_equal(srspm.forward_dynamics(list(x[0]), tuple(xd[0]), u[0].astype(np.float32)),
                          srspm.forward_dynamics(x[0], xd[0], u[0].astype(np.float32).astype(float)))
    assert srspm.energy(x, xd).shape == (5,) and isinstance(srspm.energy(x[0], xd[0]), float)
    with pytest.raises(InputError, match="different lengths"):
        srspm.forward_dynamics(x, xd[:3], u)


def test_errors_in_a_batch_name_the_row(srspm):
    x, xd, u = states(srspm, 10, seed=3)
    bad = xd.copy()
    bad[7, 2] = np.nan
    with pytest.raises(InputError, match=r"argument 'xdot' \(row 7\)"):
        srspm.forward_dynamics(x, bad, u)
    far = x.copy()
    far[4] = [0, 0, 9.0, 0, 0, 0]
    with pytest.raises(LimitError, match="row 4"):
        srspm.inverse_dynamics(far, xd, u)
    with pytest.raises(Exception, match="row 2"):
        huge = xd.copy()
        huge[2] = 1e160
        srspm.forward_dynamics(x, huge, u)


def test_forward_kinematics_batches_from_one_guess_or_along_a_trajectory(srspm):
    from srspm_ctrl.trajectories import circle

    times = np.linspace(0, 1.57, 60)
    poses = circle(radius=0.3).sample(times)[0]
    theta = srspm.inverse_kinematics(poses)[:, srspm.mechanism.actuators]
    along = srspm.forward_kinematics(theta, poses[0] + 0.01, warm_start="previous")
    assert np.max(np.abs(along - poses)) <= 1e-11
    guessed = srspm.forward_kinematics(theta, srspm.mechanism.home, warm_start="guess")
    assert np.max(np.abs(guessed - poses)) <= 1e-11
    per_row = srspm.forward_kinematics(theta, poses + 1e-3)
    assert np.max(np.abs(per_row - poses)) <= 1e-11
    with pytest.raises(KinematicsError, match=r"did not converge.*\(row 0\)"):
        srspm.forward_kinematics(theta, srspm.mechanism.home, max_iter=0)
    with pytest.raises(InputError, match="warm_start"):
        srspm.forward_kinematics(theta, poses[0], warm_start="sideways")


def test_forward_kinematics_continues_past_the_compiled_steps(srspm):
    # a guess far enough that the compiled steps do not suffice: Python finishes within max_iter
    x = srspm.mechanism.home + np.r_[0.2, -0.2, 0.25, 0.2, -0.2, 0.2]
    theta = srspm.inverse_kinematics(x)[srspm.mechanism.actuators]
    found = srspm.forward_kinematics(theta, srspm.mechanism.home, tol=1e-13, max_iter=60)
    assert np.max(np.abs(found - x)) <= 1e-11


@pytest.mark.parametrize("name", ["srspm", "rss6", "pus6"])
def test_actuator_space_calls_equal_the_task_space_ones_mapped(name):
    model = sc.load_model(name)
    x, xd, u = states(model, 6, seed=4)
    tf = model.task_functions
    act = model.mechanism.actuators
    for k in range(len(x)):
        jac = np.asarray(tf["actuator_jacobian"](x[k]))
        bias = np.asarray(tf["actuator_bias"](x[k], xd[k])).ravel()
        theta = model.inverse_kinematics(x[k])[act]
        thetad = jac @ xd[k]
        guess = x[k] + 1e-3
        # the pose comes from FK to 1e-14 on the actuators (the 6-RSS's 200 kg platform makes the
        # accelerations sensitive to it: at the default 1e-12 they agree to 3e-9 only)
        thetadd = model.actuator_forward_dynamics(theta, thetad, u[k], guess, tol=1e-14)
        expected = jac @ model.forward_dynamics(x[k], xd[k], u[k]) + bias
        assert np.allclose(thetadd, expected, rtol=1e-10, atol=1e-10 * np.max(np.abs(expected)))
        assert np.allclose(model.actuator_inverse_dynamics(theta, thetad, thetadd, guess, tol=1e-14), u[k],
                           rtol=1e-9, atol=1e-9 * np.max(np.abs(u[k])))
        assert model.actuator_energy(theta, thetad, guess, tol=1e-14) == pytest.approx(model.energy(x[k], xd[k]),
                                                                                          rel=1e-12)


def test_the_compiled_function_embeds_in_a_casadi_graph(srspm):
    fd = srspm.compiled_function("forward_dynamics")
    x, xd, u = states(srspm, 1, seed=5)
    out, ok = fd(x[0], xd[0], u[0])
    assert float(ok) == 1.0 and np.array_equal(np.asarray(out).ravel(), srspm.forward_dynamics(x[0], xd[0], u[0]))
    # inside a user's MX graph: one explicit Euler step of the platform, evaluated through CasADi
    s, v, tau = ca.MX.sym("x", 6), ca.MX.sym("v", 6), ca.MX.sym("tau", 6)
    step = ca.Function("euler", [s, v, tau], [v + 1e-3 * fd(s, v, tau)[0]])
    assert np.allclose(np.asarray(step(x[0], xd[0], u[0])).ravel(),
                       xd[0] + 1e-3 * srspm.forward_dynamics(x[0], xd[0], u[0]), rtol=1e-14, atol=1e-14)
    # the SX original carries derivatives: d xddot / d tau is M^-1 B, against differences
    sym = srspm.symbolic_function("forward_dynamics")
    jac = ca.Function("j", sym.sx_in(), [ca.jacobian(sym.call(sym.sx_in())[0], sym.sx_in()[2])])(x[0], xd[0], u[0])
    h = 1e-4
    diff = np.column_stack([(srspm.forward_dynamics(x[0], xd[0], u[0] + h * e)
                             - srspm.forward_dynamics(x[0], xd[0], u[0] - h * e)) / (2 * h) for e in np.eye(6)])
    assert np.allclose(np.asarray(jac), diff, rtol=1e-7, atol=1e-9)
    assert 4000 < srspm.operation_count("forward_dynamics") < 5000
    with pytest.raises(InputError, match="compiled public calls"):
        srspm.compiled_function("no_such_call")


def test_a_call_first_made_without_compiled_code_is_compiled_when_a_compiler_is_selected_again(monkeypatch):
    """Models are shared process-wide: switching code generation off for one test leaves no interpreted call behind."""
    from srspm_ctrl.build.codegen import find_compiler
    from srspm_ctrl.spec.model_spec import load_model_spec

    if find_compiler() is None:
        pytest.skip("no C compiler: every call runs on the virtual machine anyway")
    spec = load_model_spec("srspm").with_overrides({"platform": {"mass": 0.2034}})  # a model no other test shares
    model = sc.load_model(spec)
    x, zero = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0]), np.zeros(6)
    with monkeypatch.context() as patch:
        patch.setenv("SRSPM_CTRL_CODEGEN", "off")
        patch.setattr("warnings.warn", lambda *a, **k: None)
        interpreted = model.forward_dynamics(x, zero, zero)
        assert not model.compiled_function("forward_dynamics").has_free() and \
            not model._calls["forward_dynamics"].is_compiled
    compiled = model.forward_dynamics(x, zero, zero)
    assert model._calls["forward_dynamics"].is_compiled
    assert np.allclose(compiled, interpreted, rtol=1e-12, atol=1e-12)
