"""The compiled path: same numbers as the virtual machine, a disk cache, a fallback."""

import subprocess

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build import codegen
from srspm_ctrl.build.codegen import CodegenOptions, CompilerWarning, compile_functions
from srspm_ctrl.simulation.integrators import AdaptiveRK
from support import HOME

needs_cc = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")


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


@needs_cc
def test_fallback_without_compiler(srspm, monkeypatch, tmp_path):
    from srspm_ctrl.simulation.free_fall import simulate_free_fall

    # the compiled twin first, with the compiler there: it really is compiled
    compiled = simulate_free_fall(srspm, HOME, duration=0.2, output_steps=10, integrator=AdaptiveRK())
    assert compiled.summary["compiled_code"]
    with monkeypatch.context() as patch:
        patch.setattr(codegen, "find_compiler", lambda preferred=None: None)
        patch.setattr(codegen, "_WARNED", set())
        with pytest.warns(CompilerWarning, match="no C compiler"):
            lib = compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(cache=tmp_path))
        assert not lib.compiled and lib["energy"] is srspm.task_functions["energy"]
        with pytest.raises(sc.SrspmError, match="no C compiler"):
            compile_functions([srspm.task_functions["energy"]], "energy", CodegenOptions(mode="on", cache=tmp_path))
        # a whole run on the virtual machine (warned once above) gives the compiled run's numbers
        vm = simulate_free_fall(srspm, HOME, duration=0.2, output_steps=10, integrator=AdaptiveRK())
    assert not vm.summary["compiled_code"]
    assert np.allclose(vm["x"], compiled["x"], rtol=0, atol=1e-13)
    assert vm.summary["steps"] == compiled.summary["steps"]


@needs_cc
def test_the_compiled_path_survives_the_fallback_test(srspm):
    """Process-wide caches are keyed on the compiler selection: after the fallback test, runs are compiled again."""
    from srspm_ctrl.control import ComputedTorque
    from srspm_ctrl.simulation.closed_loop import simulate_tracking
    from srspm_ctrl.simulation.free_fall import simulate_free_fall
    from srspm_ctrl.trajectories import circle

    fall = simulate_free_fall(srspm, HOME, duration=0.2, output_steps=10, integrator=AdaptiveRK())
    assert fall.summary["compiled_code"]
    loop = simulate_tracking(ComputedTorque().setup(srspm, circle()), srspm, circle()(0.0)[0], duration=0.05)
    assert loop.summary["compiled_loop"] and loop.summary["compiled_code"]
    assert srspm._calls["forward_dynamics"].is_compiled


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


def _run_example(folder, stem):
    cc = codegen.find_compiler()
    subprocess.run([cc, "-O1", "example.c", f"{stem}.c", "-o", "example", "-lm"], cwd=folder, check=True,
                   capture_output=True)
    return subprocess.run(["./example"], cwd=folder, check=True, capture_output=True, text=True).stdout


@needs_cc
@pytest.mark.parametrize("model_name, space", [("srspm", "actuator"), ("srspm", "task"), ("rss6", "actuator")])
def test_exported_c_matches_python_off_the_reference_for_every_function(tmp_path, model_name, space):
    """The exported update with a tracking error (so the PD terms act) and every exported function, against Python."""
    from srspm_ctrl.cli import main
    from srspm_ctrl.control import ComputedTorque

    model = sc.load_model(model_name)
    assert main(["codegen", model_name, "--out", str(tmp_path), "--space", space, "--fk-steps", "6"]) == 0
    assert "residual" in _run_example(tmp_path, model_name)  # the shipped example builds and runs
    # a driver calling each exported function at a state off the reference
    home = model.mechanism.home
    x_d, xd_d, xdd_d = home + 0.01, np.full(6, 0.05), np.full(6, 0.3)
    x = home + np.r_[0.004, -0.003, 0.002, 0.01, -0.02, 0.015]
    xd = np.r_[0.02, -0.01, 0.03, 0.05, 0.0, -0.04]
    kp, kd = np.full(6, 2000.0), np.full(6, 90.0)
    theta = model.inverse_kinematics(x)[model.mechanism.actuators]
    thetadot = (np.asarray(model.task_functions["velocity_map"](x)) @ xd)[model.mechanism.actuators]
    tau = model.inverse_dynamics(x, xd, np.zeros(6)) + 5.0
    vec = lambda v: "{" + ", ".join(repr(float(a)) for a in v) + "}"  # noqa: E731
    driver = tmp_path / "driver.c"
    driver.write_text(f"""#include <stdio.h>
#include <stdlib.h>
#include "{model_name}.h"
#define CALL(fn, ARG, RES) do {{ casadi_int na, nr, ni, nw; fn##_work(&na, &nr, &ni, &nw); \\
  casadi_int iw[64]; casadi_real *w = calloc(nw + 1, sizeof(casadi_real)); \\
  if (fn(ARG, RES, iw, w, 0)) return 1; free(w); }} while (0)
int main(void) {{
  casadi_real x_d[6] = {vec(x_d)}, xd_d[6] = {vec(xd_d)}, xdd_d[6] = {vec(xdd_d)}, kp[6] = {vec(kp)}, kd[6] = {vec(kd)};
  casadi_real theta[6] = {vec(theta)}, thetadot[6] = {vec(thetadot)}, guess[6] = {vec(x + 1e-3)};
  casadi_real x[6] = {vec(x)}, xd[6] = {vec(xd)}, tau_in[6] = {vec(tau)};
  casadi_real tau[6], pose[6], res, it, xdd[6], tau_id[6], q[{model.n_q}], e;
  const casadi_real *a1[] = {{x_d, xd_d, xdd_d, kp, kd, theta, thetadot, guess}}; casadi_real *r1[] = {{tau, pose, &res, &it}};
  CALL({model_name}_update, a1, r1);
  const casadi_real *a2[] = {{x, xd, tau_in}}; casadi_real *r2[] = {{xdd}}; CALL({model_name}_forward_dynamics, a2, r2);
  const casadi_real *a3[] = {{x, xd, xdd}}; casadi_real *r3[] = {{tau_id}}; CALL({model_name}_inverse_dynamics, a3, r3);
  const casadi_real *a4[] = {{x}}; casadi_real *r4[] = {{q}}; CALL({model_name}_inverse_kinematics, a4, r4);
  const casadi_real *a5[] = {{x, xd}}; casadi_real *r5[] = {{&e}}; CALL({model_name}_energy, a5, r5);
  for (int i = 0; i < 6; ++i) printf("%.17g %.17g %.17g %.17g\\n", tau[i], pose[i], xdd[i], tau_id[i]);
  for (int i = 0; i < {model.n_q}; ++i) printf("%.17g\\n", q[i]);
  printf("%.17g %.17g\\n", e, res);
  return 0;
}}
""")
    cc = codegen.find_compiler()
    subprocess.run([cc, "-O1", "driver.c", f"{model_name}.c", "-o", "driver", "-lm"], cwd=tmp_path, check=True,
                   capture_output=True)
    lines = subprocess.run(["./driver"], cwd=tmp_path, check=True, capture_output=True, text=True).stdout.split("\n")
    rows = np.array([[float(v) for v in line.split()] for line in lines[:6]])
    q_c = np.array([float(v) for v in lines[6:6 + model.n_q]])
    energy_c, residual_c = (float(v) for v in lines[6 + model.n_q].split())
    # Python: the same law through the controller protocol, the gains as given, at the FK pose
    ctrl = ComputedTorque(space=space, kp=list(kp), kd=list(kd), fk_steps=6)
    law = __import__("srspm_ctrl.control.computed_torque", fromlist=["law_function"]).law_function(model, space)
    tau_py = np.asarray(law(x_d, xd_d, xdd_d, kp, kd, x, theta, thetadot)[0]).ravel()
    pd_part = tau_py - model.inverse_dynamics(x, xd, xdd_d)  # the PD terms matter at this state
    assert np.max(np.abs(pd_part)) > 1.0
    assert np.allclose(rows[:, 0], tau_py, rtol=1e-10, atol=1e-10 * np.abs(tau_py).max())
    assert np.allclose(rows[:, 1], x, rtol=0, atol=1e-11) and residual_c <= 1e-12
    assert np.allclose(rows[:, 2], model.forward_dynamics(x, xd, tau), rtol=1e-12, atol=1e-12)
    assert np.allclose(rows[:, 3], model.inverse_dynamics(x, xd, rows[:, 2]), rtol=1e-10, atol=1e-10)
    assert np.allclose(q_c, model.inverse_kinematics(x), rtol=0, atol=1e-14)
    assert energy_c == pytest.approx(model.energy(x, xd), rel=1e-13)
    assert ctrl.settings.space == space


@needs_cc
def test_codegen_build_flag_runs_the_example(tmp_path, capsys):
    from srspm_ctrl.cli import main

    assert main(["codegen", "pus6", "--out", str(tmp_path), "--build"]) == 0
    out = capsys.readouterr().out
    taus = [float(line.split("=")[1].split()[0]) for line in out.splitlines() if line.startswith("tau[")]
    home = sc.load_model("pus6").mechanism.home  # the example runs at the mechanism's own home pose
    assert np.allclose(taus, sc.load_model("pus6").inverse_dynamics(home, np.zeros(6), np.zeros(6)), rtol=1e-10)


def test_environment_settings_select_the_compiled_code(srspm, tmp_path, monkeypatch):
    """SRSPM_CTRL_CODEGEN, _CC, _CFLAGS and _CACHE reach every compile."""
    fn = srspm.task_functions["energy"]
    monkeypatch.setenv("SRSPM_CTRL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "off")
    assert not compile_functions([fn], "energy").compiled
    if codegen.find_compiler() is None:
        return
    monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "on")
    monkeypatch.setenv("SRSPM_CTRL_CFLAGS", "-O1")
    lib = compile_functions([fn], "energy")
    assert lib.compiled and lib.library.parent == tmp_path / "cache"
    monkeypatch.setenv("SRSPM_CTRL_CFLAGS", "-O2")
    assert compile_functions([fn], "energy").library != lib.library  # the flags are part of the key
    monkeypatch.setenv("SRSPM_CTRL_CC", "no-such-compiler-xyz")
    assert codegen.find_compiler() is not None  # falls through to cc/gcc/clang
    with pytest.raises(ValueError, match="codegen mode"):
        monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "sometimes")
        codegen.default_options()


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


def test_the_pivot_order_is_kept_in_the_cache_and_a_damaged_entry_is_recomputed(tmp_path, monkeypatch):
    from srspm_ctrl.dynamics.model import Model
    from srspm_ctrl.spec.model_spec import load_model_spec

    monkeypatch.setenv("SRSPM_CTRL_CACHE", str(tmp_path))
    spec = load_model_spec("srspm")
    first = Model(spec)
    chosen = first.actuator_pivots, first.pivot_growth
    (entry,) = (tmp_path / "pivots").glob("srspm_*.json")
    again = Model(spec)
    assert (again.actuator_pivots, again.pivot_growth) == chosen
    entry.write_text("{not json")
    damaged = Model(spec)
    assert (damaged.actuator_pivots, damaged.pivot_growth) == chosen


def _keys_follow_the_definition(tmp_path, name):
    """Three libraries of one name: sin, sin again, cos; the first two share a key (the second is the cached one),
    the third has its own, and it computes cos."""
    import casadi as ca

    opts = codegen.CodegenOptions(mode="auto", cache=str(tmp_path))
    x = ca.SX.sym("x", 2)
    one, same, other = (codegen.compile_functions([ca.Function("f", [x], [op(x)])], name, opts)
                        for op in (ca.sin, ca.sin, ca.cos))
    if not one.compiled:
        pytest.skip("no C compiler")
    assert one.key == same.key and same.cached and other.key != one.key
    assert np.allclose(np.asarray(other["f"]([0.1, 0.2])).ravel(), np.cos([0.1, 0.2]))


def test_the_cache_key_follows_the_functions_definition(tmp_path):
    _keys_follow_the_definition(tmp_path, "keyed")


def test_a_function_casadi_cannot_serialize_is_keyed_by_its_generated_c(tmp_path, monkeypatch):
    """Some solver plug-ins do not serialize: their library is then keyed by the C they generate, so the key still
    follows the definition (the same Function: the same library; another: another) and the library works."""
    import casadi as ca

    def unserializable(self, *args, **kwargs):
        raise RuntimeError("this plug-in does not serialize")

    monkeypatch.setattr(ca.Function, "serialize", unserializable)
    _keys_follow_the_definition(tmp_path, "by_source")


@needs_cc
def test_the_tuned_dense_product_gives_the_generated_kernels_sums(tmp_path):
    """Plain and transposed dense products, accumulated into a non-zero start (a sum of products), compiled from
    CasADi's own kernel and from the tuned one: the same bits without fused multiply-adds (-O2), and within
    round-off where the compiler fuses them, each its own way (-O3 -march=native)."""
    a, b, c = ca.MX.sym("a", 7, 5), ca.MX.sym("b", 5, 3), ca.MX.sym("c", 7, 3)
    fn = ca.Function("products", [a, b, c], [ca.mtimes(a, b) + ca.mtimes(c, ca.DM.ones(3, 3)),
                                             ca.mtimes(a.T, c), ca.mtimes([a, b, b.T])])
    gen = ca.CodeGenerator("products.c", {"with_header": False})
    gen.add(fn)
    source = gen.dump()
    tuned = codegen.tuned_kernels(source)
    assert tuned != source  # the kernel was found and replaced
    cc = codegen.find_compiler()
    rng = np.random.default_rng(7)
    values = [rng.normal(size=(7, 5)), rng.normal(size=(5, 3)), rng.normal(size=(7, 3))]
    for flags, tolerance in ((["-O2"], 0.0), (["-O3", "-march=native"], 4e-16)):
        outputs = []
        for label, text in (("generated", source), ("tuned", tuned)):
            stem = f"{label}_{flags[0][1:]}"  # a library file per build: a loaded one is not loaded again
            (tmp_path / f"{stem}.c").write_text(text)
            subprocess.run([cc, *flags, "-fPIC", "-shared", f"{stem}.c", "-o", f"{stem}.so"], cwd=tmp_path,
                           check=True)
            outputs.append([np.asarray(o) for o in ca.external("products", str(tmp_path / f"{stem}.so"))(*values)])
        for generated, tuned_out in zip(*outputs):
            assert np.abs(generated - tuned_out).max() <= tolerance * np.abs(generated).max(), flags


_COMPILE_ONE = """
import sys, time
from pathlib import Path
import casadi as ca
from srspm_ctrl.build.codegen import CodegenOptions, compile_functions
x = ca.SX.sym("x", 40)
y = x
for k in range(60):  # a Function that takes a second or so to compile
    y = ca.sin(y) * ca.cos(ca.sum1(y) + k) + y[::-1]
go = Path(sys.argv[1])
while not go.exists():
    time.sleep(0.01)
lib = compile_functions([ca.Function("contended", [x], [y])], "contended", CodegenOptions(mode="on", cache=sys.argv[2]))
print(int(lib.cached), lib.compile_s)
"""


def test_processes_sharing_a_cache_compile_a_library_once(tmp_path):
    # two processes ask for the same library at the same moment: one compiles, the other waits and loads it
    import sys

    script, go, cache = tmp_path / "one.py", tmp_path / "go", tmp_path / "cache"
    script.write_text(_COMPILE_ONE)
    procs = [subprocess.Popen([sys.executable, str(script), str(go), str(cache)], stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    go.touch()
    outs = [p.communicate(timeout=300)[0].split() for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert sorted(int(o[0]) for o in outs) == [0, 1], outs  # exactly one compiled, the other found it cached
    assert len(list(cache.glob("contended_*.so"))) == 1
