"""The compiled path (issue 5): same numbers as the virtual machine, a disk cache, a fallback."""

import subprocess

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build import codegen
from srspm_ctrl.build.codegen import CodegenOptions, CompilerWarning, compile_functions
from srspm_ctrl.simulation.integrators import AdaptiveRK

needs_cc = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")
HOME = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])


@needs_cc
def test_compiled_functions_equal_the_virtual_machine(srspm, tmp_path):
    fns = [srspm.task_functions[n] for n in ("forward_dynamics", "inverse_dynamics")]
    lib = compile_functions(fns, "fd_id", CodegenOptions(mode="on", cache=tmp_path))
    assert lib.compiled and not lib.cached and lib.library.exists()
    rng = np.random.default_rng(4)
    for _ in range(10):
        x = HOME + rng.uniform(-0.05, 0.05, 6)
        xd, u = rng.normal(size=6), rng.normal(scale=50, size=6)
        for name in ("forward_dynamics", "inverse_dynamics"):
            vm = np.asarray(srspm.task_functions[name](x, xd, u)).ravel()
            c = np.asarray(lib[name](x, xd, u)).ravel()
            assert np.max(np.abs(c - vm)) <= 1e-13 * max(1.0, np.abs(vm).max()), name


@needs_cc
def test_cache_is_reused_and_invalidated_by_the_spec(srspm, tmp_path):
    opts = CodegenOptions(mode="on", cache=tmp_path)
    first = compile_functions([srspm.task_functions["energy"]], "energy", opts, spec_digest=srspm.spec.digest())
    again = compile_functions([srspm.task_functions["energy"]], "energy", opts, spec_digest=srspm.spec.digest())
    assert again.cached and again.compile_s == 0.0 and again.library == first.library
    heavier = sc.load_model("srspm", overrides={"platform": {"mass": 0.3}})
    other = compile_functions([heavier.task_functions["energy"]], "energy", opts, spec_digest=heavier.spec.digest())
    assert not other.cached and other.library != first.library
    x, xd = HOME, np.full(6, 0.1)
    assert float(other["energy"](x, xd)) > float(first["energy"](x, xd))  # the new mass is in the library
    flags = compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(mode="on", cache=tmp_path,
                                                                                          flags=("-O1",)))
    assert flags.library != first.library  # options are part of the key


def test_fallback_without_compiler(srspm, monkeypatch, tmp_path):
    monkeypatch.setattr(codegen, "find_compiler", lambda preferred=None: None)
    monkeypatch.setattr(codegen, "_WARNED", set())
    with pytest.warns(CompilerWarning, match="no C compiler"):
        lib = compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(cache=tmp_path))
    assert not lib.compiled and lib["energy"] is srspm.task_functions["energy"]
    with pytest.raises(sc.SrspmError, match="no C compiler"):
        compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(mode="on", cache=tmp_path))
    # a whole run on the virtual machine gives the compiled run's numbers
    from srspm_ctrl.simulation.free_fall import simulate_free_fall

    vm = AdaptiveRK(codegen=CodegenOptions(mode="off"))
    a = simulate_free_fall(srspm, HOME, duration=0.2, output_steps=10, integrator=vm)
    b = simulate_free_fall(srspm, HOME, duration=0.2, output_steps=10, integrator=AdaptiveRK())
    assert np.allclose(a["x"], b["x"], rtol=0, atol=1e-13)
    assert a.summary["steps"] == b.summary["steps"]


def test_compiled_loop_and_stepwise_stepping_agree(srspm):
    # the same controller drives both: a per-step callback forces the stepwise path
    from srspm_ctrl.simulation.plant import plant_of

    rhs = plant_of(srspm).rhs
    integ = AdaptiveRK()
    y0 = np.concatenate([HOME, np.zeros(6)])
    t_eval = np.linspace(0, 0.3, 7)
    loop = integ.integrate(rhs, t_eval, y0, params=np.zeros(6))
    steps = integ.integrate(rhs, t_eval, y0, params=np.zeros(6), on_step=lambda t, y: None)
    assert loop.steps == steps.steps and loop.rejected == steps.rejected
    assert np.allclose(loop.y, steps.y, rtol=0, atol=1e-13)


def test_flagged_periods_are_redone_in_python(srspm):
    # one compiled Newton step cannot converge from the previous period's pose: every period
    # is redone by the Python tracker, and the result is the normal one
    from srspm_ctrl.control import ComputedTorque
    from srspm_ctrl.simulation.closed_loop import simulate_tracking
    from srspm_ctrl.trajectories import circle

    ref = circle(period=1.57)
    x0 = ref(0.0)[0] + [0.02, 0.02, 0.02, 0, 0, 0]
    normal = simulate_tracking(ComputedTorque().setup(srspm, ref), srspm, x0, duration=0.05)
    redone = simulate_tracking(ComputedTorque(fk_steps=1).setup(srspm, ref), srspm, x0, duration=0.05)
    assert np.allclose(redone["x"], normal["x"], rtol=0, atol=1e-12)
    assert np.allclose(redone["tau"], normal["tau"], rtol=0, atol=1e-9)
    assert redone.summary["fk_iterations_max"] >= 2


@needs_cc
def test_exported_c_example_builds_and_matches(tmp_path):
    from srspm_ctrl.cli import main

    assert main(["codegen", "srspm", "--out", str(tmp_path)]) == 0
    cc = codegen.find_compiler()
    subprocess.run([cc, "-O1", "example.c", "srspm_srspm.c", "-o", "example", "-lm"], cwd=tmp_path, check=True,
                   capture_output=True)
    out = subprocess.run(["./example"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout
    taus = [float(line.split("=")[1].split()[0]) for line in out.splitlines() if line.startswith("tau[")]
    expected = sc.load_model("srspm").inverse_dynamics(HOME, np.zeros(6), np.zeros(6))
    assert np.allclose(taus, expected, rtol=1e-10)
    assert "residual" in out and (tmp_path / "README.md").exists()


def test_a_failing_compiler_falls_back_or_raises(srspm, tmp_path, monkeypatch):
    monkeypatch.setattr(codegen, "_WARNED", set())
    bad = ("--no-such-compiler-flag",)
    with pytest.warns(CompilerWarning, match="failed"):
        lib = compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(cache=tmp_path, flags=bad))
    assert not lib.compiled
    with pytest.raises(sc.SrspmError, match="exited with"):
        compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(mode="on", cache=tmp_path,
                                                                                      flags=bad))


def test_buffered_call_equals_the_plain_call_for_every_argument_shape():
    from srspm_ctrl.core.casadi_tools import BufferedFunction

    v, s, m = ca.SX.sym("v", 3), ca.SX.sym("s"), ca.SX.sym("m", 2, 3)
    fn = ca.Function("shapes", [v, s, m], [m @ v * s, ca.vec(m.T)])
    buffered = BufferedFunction(fn)
    vec, mat = np.array([1.0, -2.0, 0.5]), np.arange(6.0).reshape(2, 3)
    for args in ((vec, 2.0, mat), (vec.reshape(3, 1), 3, mat), (list(vec), np.float64(-1.0), ca.DM(mat))):
        out = [o.copy() for o in buffered(*args)]
        ref = [o.full().ravel(order="F") for o in fn(*args)]
        for a, b in zip(out, ref):
            assert np.array_equal(a, b)


def test_batch_evaluation_equals_point_by_point_calls():
    from srspm_ctrl.core.casadi_tools import BufferedFunction

    v, m = ca.SX.sym("v", 3), ca.SX.sym("m", 2, 2)
    fn = ca.Function("pointwise", [v, m], [ca.sin(v) * ca.trace(m), m @ m])
    buffered = BufferedFunction(fn)
    rng = np.random.default_rng(3)
    vs, ms = rng.normal(size=(7, 3)), rng.normal(size=(7, 4))
    batch = buffered.batch(vs, ms)
    for i in range(7):
        point = buffered(vs[i], ms[i])
        for whole, one in zip(batch, point):
            assert np.array_equal(whole[i], one)
