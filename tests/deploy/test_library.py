"""Exported controllers: the C in the loop against Python, no heap, single precision, the harness, the Cortex-M7."""

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build.codegen import find_compiler
from srspm_ctrl.cli import main
from srspm_ctrl.deploy.c_code import DAQP_WARNINGS
from srspm_ctrl.deploy.library import export_library
from srspm_ctrl.deploy.targets import build_library
from srspm_ctrl.scenarios.export import default_prefix, export_scenario

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="exporting C needs a C compiler")
ARM = shutil.which("arm-none-eabi-gcc")
SHORT = 0.3  # [s] of each run compared


def _pair(name, tmp_path, precision="double", rate=None, **changes):
    """The scenario run in Python and with its exported C library in the loop (software in the loop); ``rate``:
    the library's, given (a plant with a current loop needs a sampled controller before the library is read)."""
    spec = sc.load_scenario(name).with_changes({"duration": SHORT, **changes})
    folder = tmp_path / f"{name}_{precision}"
    export_scenario(spec, folder, precision=precision)
    build_library(folder, targets=(f"lib{default_prefix(spec.model().spec.name, name)}.so",))
    python = sc.run_scenario(spec, progress=False)
    library = {"type": "c_library", "path": str(folder), **({"rate": rate} if rate else {})}
    in_loop = sc.run_scenario(spec.with_changes({"controller": library}), progress=False)
    assert python.completed and in_loop.completed
    return python, in_loop, folder


@pytest.mark.parametrize("name", ["circle", "circle_rss6", "rectangle_2s_mpc", "circle_five_bar", "heave_tilt_prs3",
                                  "circle_ups8"])
def test_a_double_precision_export_reproduces_the_python_controllers_run(name, tmp_path):
    python, in_loop, _ = _pair(name, tmp_path)
    assert np.abs(in_loop.series["x"] - python.series["x"]).max() <= 1e-9  # measured 3e-16 m (circle)
    scale = np.abs(python.series["tau"]).max()
    assert np.abs(in_loop.series["tau"] - python.series["tau"]).max() <= 1e-9 * scale  # measured 2e-14


def test_a_single_precision_export_stays_within_its_stated_bound_of_the_double_one(tmp_path):
    """The documented bound: poses within 1e-6 m and efforts within 1e-4 of their largest (measured over the whole
    circle: 5.6e-8 m and 7e-6)."""
    python, in_loop, folder = _pair("circle", tmp_path, precision="single")
    assert json.loads((folder / "controller.json").read_text())["precision"] == "single"
    assert np.all(np.isfinite(in_loop.series["tau"]))
    assert np.abs(in_loop.series["x"] - python.series["x"]).max() <= 1e-6
    scale = np.abs(python.series["tau"]).max()
    assert np.abs(in_loop.series["tau"] - python.series["tau"]).max() <= 1e-4 * scale


MPC_SCENARIOS = ["circle_mpc", "rectangle_2s_mpc", "circle_rss6_mpc", "lissajous_mpc", "rectangle_2s_mpc_6600",
                 "rectangle_2s_electric_mpc"]
# the documented bound of a single-precision MPC (measured over the whole scenarios: at most 5.4e-6 m, on
# rectangle_2s_mpc_6600, and 1.0e-2 of the largest effort, on rectangle_2s_electric_mpc)
MPC_POSE_BOUND, MPC_EFFORT_BOUND = 2e-5, 2e-2


def _single_mpc(name, tmp_path, **changes):
    rate = sc.load_scenario(name).parts["controller_settings"].rate
    python, in_loop, folder = _pair(name, tmp_path, precision="single", rate=rate, **changes)
    qp = json.loads((folder / "controller.json").read_text())["qp"]
    assert qp["solver"] == "daqp" and qp["settings"]["pivot_tol"] == 1e-4  # the single-precision tolerances
    assert in_loop.completed and np.all(np.isfinite(in_loop.series["tau"])) and np.all(np.isfinite(in_loop.series["x"]))
    return python, in_loop


def _within_the_mpc_bound(python, in_loop):
    assert np.abs(in_loop.series["x"] - python.series["x"]).max() <= MPC_POSE_BOUND
    scale = np.abs(python.series["tau"]).max()
    assert np.abs(in_loop.series["tau"] - python.series["tau"]).max() <= MPC_EFFORT_BOUND * scale


def test_a_single_precision_mpc_stays_finite_and_within_its_stated_bound(tmp_path):
    """DAQP in float with tolerances scaled to the type: over the first 0.7 s of the rectangle (its first corner,
    the limits active) within 2e-5 m and 2e-2 of the largest effort of the double run."""
    _within_the_mpc_bound(*_single_mpc("rectangle_2s_mpc", tmp_path, duration=0.7))


@pytest.mark.slow
@pytest.mark.parametrize("name", MPC_SCENARIOS)
def test_every_shipped_mpc_scenario_runs_whole_in_single_precision_within_the_bound(name, tmp_path):
    _within_the_mpc_bound(*_single_mpc(name, tmp_path, duration=sc.load_scenario(name).data["duration"]))


@pytest.mark.slow
def test_the_time_optimal_lap_in_single_precision_tracks_as_the_double_one(tmp_path):
    """At its limits the whole lap (bang-bang efforts): where an effort switches between its limits, the float
    plan switches a period earlier or later (measured: 8 of 1,238 periods more than a tenth of the limit apart), so
    efforts are compared by what they do: poses within 5e-4 m (measured 1.6e-4 m), the tracking error within 1 %
    of the double run's (1.861 mm against 1.857 mm), and the limit held."""
    name = "rectangle_time_optimal_mpc"
    python, in_loop = _single_mpc(name, tmp_path, duration=sc.load_scenario(name).data["duration"])
    assert np.abs(in_loop.series["x"] - python.series["x"]).max() <= 5e-4
    assert in_loop.summary["max_error_m"] == pytest.approx(python.summary["max_error_m"], rel=1e-2)
    assert np.abs(in_loop.series["tau"]).max() <= 1000.0 * (1 + 1e-6)


_NOHEAP = r"""
#include <stdio.h>
#include <stdlib.h>
#include "NAME.h"
/* any allocation aborts the program */
void *malloc(size_t n) { (void)n; abort(); }
void *calloc(size_t n, size_t m) { (void)n; (void)m; abort(); }
void *realloc(void *p, size_t n) { (void)p; (void)n; abort(); }
void free(void *p) { if (p) abort(); }
int main(void) {
    static casadi_real theta[UPPER_N_ACTUATORS] = {THETA}, thetadot[UPPER_N_ACTUATORS], tau[UPPER_N_ACTUATORS];
    static char out[BUFSIZ];  /* stdio would otherwise allocate its buffer on the first printf */
    int k;
    setvbuf(stdout, out, _IOFBF, sizeof out);
    if (NAME_init()) return 1;
    for (k = 0; k < 100; ++k) {
        if (NAME_step(1e-3 * k, theta, thetadot, tau)) return 2;
        ITERATIONS
    }
    return tau[0] == tau[0] ? 0 : 3;
}
"""


@pytest.mark.parametrize("name", ["circle", pytest.param("rectangle_2s_mpc", marks=pytest.mark.slow)])  # the MPC: 100 s
def test_the_library_never_allocates_and_compiles_clean_under_gcc_and_clang(name, tmp_path):
    """Computed torque and the MPC (its QP solver, DAQP, compiled in): init and 100 steps with an allocator that
    aborts; every C file of the export, the solver's included, under -Wall -Wextra -Werror."""
    spec = sc.load_scenario(name)
    folder = tmp_path / "lib"
    export_scenario(spec, folder)
    prefix = f"srspm_{name}"
    build_library(folder, targets=(f"lib{prefix}.a",))
    model = spec.model()
    theta = np.asarray(model.task_functions["actuator_coordinates"](spec.parts["trajectory"](0.0)[0])).ravel()
    qp = json.loads((folder / "controller.json").read_text())["qp"]
    program = (_NOHEAP.replace("NAME", prefix).replace("UPPER", prefix.upper())
               .replace("THETA", ", ".join(repr(float(v)) for v in theta))
               .replace("ITERATIONS", f'printf("%d\\n", {prefix}_qp_iterations());' if qp else ""))
    (folder / "noheap.c").write_text(program)
    cc = find_compiler()
    build = subprocess.run([cc, "-O1", "-static-libgcc", "noheap.c", f"lib{prefix}.a", "-o", "noheap", "-lm"],
                           cwd=folder, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run(["./noheap"], cwd=folder, capture_output=True, text=True)
    assert run.returncode == 0, (run.returncode, run.stderr)  # an allocation would abort (SIGABRT: -6)
    if qp:  # warm starts: the first period solves from an empty active set, the others from the last one
        iterations = np.array(run.stdout.split(), int)
        assert iterations.size == 100 and iterations[0] >= 2 and iterations[1:].mean() < iterations[0] / 2
    sources = [f"{prefix}.c", "plant.c", "rt_loop.c"] + (
        [str(p.relative_to(folder)) for p in sorted((folder / "solver" / "daqp").glob("*.c"))] if qp else [])
    for compiler in ("gcc", "clang"):
        if shutil.which(compiler) is None:
            pytest.fail(f"{compiler} is not installed (apt-get install {compiler}; .ci/run does)")
        for source in sources:
            extra = [DAQP_WARNINGS] if source.startswith("solver") else []
            result = subprocess.run([compiler, "-O1", "-Wall", "-Wextra", "-Werror", *extra, "-Isolver", "-c", source,
                                     "-o", "/dev/null"], cwd=folder, capture_output=True, text=True)
            assert result.returncode == 0, (compiler, source, result.stderr[:500])


def test_the_real_time_harness_writes_its_latencies_and_follows_the_python_run(tmp_path):
    spec = sc.load_scenario("circle").with_changes({"initial.offset": [0.0] * 6})
    result = export_scenario(spec, tmp_path / "rt", build=True, run_rt_s=SHORT)
    latency = result["latency"]
    for key in ("p50_us", "p99_us", "max_us", "deadline_misses", "sched_fifo", "mlockall", "steal_ms"):
        assert key in latency
    assert latency["steps"] == 300 and latency["failed_steps"] == 0 and 0 < latency["p50_us"] <= latency["max_us"]
    # the harness's plant (RK4, one step per period) ends where the Python loop's plant does
    python = sc.run_scenario(spec.with_changes({"duration": SHORT}), progress=False)
    assert np.abs(np.array(latency["final_x"]) - python.series["x"][-1]).max() <= 1e-6


@pytest.mark.skipif(ARM is None and not os.environ.get("CI"), reason="arm-none-eabi-gcc is not installed "
                    "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi; .ci/run does)")
@pytest.mark.parametrize("name, flash_kib", [("circle", 64), ("rectangle_2s_mpc", 256), ("pick_place_delta", 128)])
def test_the_single_precision_controllers_fit_a_cortex_m7(name, flash_kib, tmp_path, capsys):
    """Computed torque in 64 KiB of flash (measured 49,000 B, stack of step 2,024 B), the MPC with DAQP in 256 KiB
    (measured 182,500 B, stack of step 7,036 B), the Delta's computed torque at 5 kHz in 128 KiB (measured 96,200 B,
    stack of step 5,936 B); the stack of step within 16 KiB."""
    out = tmp_path / "mcu"
    assert main(["codegen", name, "--out", str(out), "--precision", "single", "--target", "cortex-m7"]) == 0
    sizes = json.loads((out / "sizes.json").read_text())
    assert 0 < sizes["flash"] <= flash_kib * 1024 and 0 < sizes["stack_step"] <= 16 * 1024
    assert "cortex-m7: flash" in capsys.readouterr().out


def test_bad_exports_are_refused_in_one_line_and_write_nothing(tmp_path, capsys, monkeypatch):
    for args, flag in ((["--run-rt", "1"], "--run-rt"), (["--target", "cortex-m7"], "--target"),
                       (["--precision", "half"], "--precision")):
        out = tmp_path / "x"
        assert main(["codegen", "circle", "--out", str(out), *args]) == 2
        err = capsys.readouterr().err.strip()
        assert flag in err and len(err.splitlines()) == 1 and not out.exists(), err
    monkeypatch.setenv("PATH", "/nonexistent")  # no cross compiler on the path
    assert main(["codegen", "circle", "--out", str(tmp_path / "y"), "--precision", "single", "--target",
                 "cortex-m7"]) == 2
    assert "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi" in capsys.readouterr().err
    monkeypatch.undo()
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "notes.txt").write_text("mine")
    assert main(["codegen", "circle", "--out", str(busy)]) == 2
    assert "choose a new or empty folder" in capsys.readouterr().err and (busy / "notes.txt").read_text() == "mine"
    # a controller without a CasADi update: the C-library controller itself
    spec = sc.load_scenario("circle")
    folder = tmp_path / "ct"
    export_scenario(spec, folder)
    build_library(folder, targets=("libsrspm_circle.so",))
    from srspm_ctrl.control.c_library import CLibrary

    loaded = CLibrary(path=str(folder)).setup(spec.model(), spec.parts["trajectory"])
    with pytest.raises(sc.InputError, match="no CasADi update"):
        export_library(loaded, tmp_path / "z")
    assert not (tmp_path / "z").exists()


def test_the_harness_simulates_the_scenarios_machine_and_the_header_carries_the_drives(tmp_path):
    """The electric SRSPM's export: the harness's plant holds the friction, the current limit and the current loop
    (it ends where the Python plant does, the encoder left out of both), and the header's drive helpers give the
    numbers of the model file (screw lead 10 mm, K_t 0.9 N m/A, 20 A)."""
    spec = sc.load_scenario("circle_electric").with_changes({"initial.offset": [0.0] * 6,
                                                              "sensors.encoder_counts_per_rev": None})
    result = export_scenario(spec, tmp_path / "rt", build=True, run_rt_s=SHORT)
    manifest = json.loads((tmp_path / "rt" / "controller.json").read_text())
    assert manifest["name"] == "srspm_electric_circle_electric"  # named after the model, not srspm_ for every one
    assert "friction" in manifest["harness_plant"] and "current loop" in manifest["harness_plant"]
    assert manifest["drives"]["effort_per_amp"] == pytest.approx(2 * np.pi / 0.010 * 0.9, rel=1e-14)
    python = sc.run_scenario(spec.with_changes({"duration": SHORT}), progress=False)
    # the plant without friction ends 1.3 mm away from the one with it after these 0.3 s (measured when this test
    # was written): a harness without the friction could not come within a micrometre
    assert np.abs(np.array(result["latency"]["final_x"]) - python.series["x"][-1]).max() <= 1e-6
    name = manifest["name"]
    (tmp_path / "rt" / "drives.c").write_text(
        f'#include <stdio.h>\n#include "{name}.h"\nint main(void) {{\n'
        "    long counts[6] = {4096, 0, -2048, 1, 0, 8192}, home[6] = {0, 0, 0, 0, 0, 0};\n"
        "    casadi_real theta_home[6] = {1, 1, 1, 1, 1, 1}, theta[6], tau[6] = {565.4866776461628, 0, -20000, 0, 0, 0},"
        " amps[6], omega[6] = {628.3185307179587, 0, 0, 0, 0, 0}, rate[6];\n"
        f"    {name}_theta_of_counts(counts, home, theta_home, 4096, theta);\n"
        f"    {name}_currents(tau, amps);\n    {name}_thetadot_of_motor_speeds(omega, rate);\n"
        '    printf("%.17g %.17g %.17g %.17g %.17g %.17g\\n", theta[0], theta[2], theta[5], amps[0], amps[2], rate[0]);\n'
        "    return 0;\n}\n")
    compiler = find_compiler(None)
    subprocess.run([compiler, "drives.c", "-o", "drives", "-lm"], cwd=tmp_path / "rt", check=True)
    out = subprocess.run(["./drives"], cwd=tmp_path / "rt", capture_output=True, text=True, check=True).stdout
    theta0, theta2, theta5, amps0, amps2, rate0 = map(float, out.split())
    assert theta0 == pytest.approx(1.010, rel=1e-15)  # one motor turn: one 10 mm lead
    assert theta2 == pytest.approx(0.995, rel=1e-15) and theta5 == pytest.approx(1.020, rel=1e-15)
    assert amps0 == pytest.approx(1.0, rel=1e-15) and amps2 == -20.0  # clipped at the current limit
    assert rate0 == pytest.approx(1.0 / (2 * np.pi / 0.010) * 628.3185307179587, rel=1e-15)


@pytest.mark.smoke
def test_export_names_are_c_identifiers_made_by_one_rule():
    from srspm_ctrl.deploy.c_code import c_identifier

    assert [c_identifier(t) for t in ("srspm", "hexsim 2.0", "rss6-bench", "6dof", "_x", "Überbau")] == [
        "srspm", "hexsim_2_0", "rss6_bench", "c_6dof", "c__x", "c__berbau"]
    assert default_prefix("hexsim 2.0", "heave") == "hexsim_2_0_heave"
    assert default_prefix("rss6", "rss6_heave") == "rss6_heave"  # the scenario already names the model
    assert default_prefix("6dof", "6dof_heave") == "c_6dof_heave" == c_identifier("6dof_heave")
