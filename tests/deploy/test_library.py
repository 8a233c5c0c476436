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
from srspm_ctrl.deploy.library import build_library, export_library
from srspm_ctrl.scenarios.export import export_scenario

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="exporting C needs a C compiler")
ARM = shutil.which("arm-none-eabi-gcc")
SHORT = 0.3  # [s] of each run compared


def _pair(name, tmp_path, precision="double", **changes):
    """The scenario run in Python and with its exported C library in the loop (software in the loop)."""
    spec = sc.load_scenario(name).with_changes({"duration": SHORT, **changes})
    folder = tmp_path / f"{name}_{precision}"
    export_scenario(spec, folder, precision=precision)
    build_library(folder, targets=(f"libsrspm_{name}.so",))
    python = sc.run_scenario(spec, progress=False)
    in_loop = sc.run_scenario(spec.with_changes({"controller": {"type": "c_library", "path": str(folder)}}),
                              progress=False)
    assert python.completed and in_loop.completed
    return python, in_loop, folder


@pytest.mark.parametrize("name", ["circle", "circle_rss6", "rectangle_2s_mpc"])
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


def test_the_library_never_allocates_and_compiles_clean_under_gcc_and_clang(tmp_path):
    spec = sc.load_scenario("circle")
    folder = tmp_path / "ct"
    export_scenario(spec, folder)
    build_library(folder, targets=("libsrspm_circle.a",))
    (folder / "noheap.c").write_text(r"""
#include <stdio.h>
#include <stdlib.h>
#include "srspm_circle.h"
/* any allocation aborts the program */
void *malloc(size_t n) { (void)n; abort(); }
void *calloc(size_t n, size_t m) { (void)n; (void)m; abort(); }
void *realloc(void *p, size_t n) { (void)p; (void)n; abort(); }
void free(void *p) { if (p) abort(); }
int main(void) {
    static casadi_real theta[SRSPM_CIRCLE_N_ACTUATORS], thetadot[SRSPM_CIRCLE_N_ACTUATORS], tau[SRSPM_CIRCLE_N_ACTUATORS];
    int i, k;
    for (i = 0; i < SRSPM_CIRCLE_N_ACTUATORS; ++i) theta[i] = 1.25;
    if (srspm_circle_init()) return 1;
    for (k = 0; k < 100; ++k) if (srspm_circle_step(1e-3 * k, theta, thetadot, tau)) return 2;
    return tau[0] == tau[0] ? 0 : 3;
}
""")
    cc = find_compiler()
    build = subprocess.run([cc, "-O1", "-static-libgcc", "noheap.c", "libsrspm_circle.a", "-o", "noheap", "-lm"],
                           cwd=folder, capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    run = subprocess.run(["./noheap"], cwd=folder, capture_output=True, text=True)
    assert run.returncode == 0, (run.returncode, run.stderr)  # an allocation would abort (SIGABRT: -6)
    for compiler in ("gcc", "clang"):
        if shutil.which(compiler) is None:
            pytest.fail(f"{compiler} is not installed (apt-get install {compiler}; .ci/run does)")
        for source in ("srspm_circle.c", "plant.c", "rt_loop.c"):
            result = subprocess.run([compiler, "-O1", "-Wall", "-Wextra", "-Werror", "-c", source, "-o", "/dev/null"],
                                    cwd=folder, capture_output=True, text=True)
            assert result.returncode == 0, (compiler, source, result.stderr[:500])


def test_the_real_time_harness_writes_its_latencies_and_follows_the_python_run(tmp_path):
    spec = sc.load_scenario("circle").with_changes({"initial.offset": [0.0] * 6})
    result = export_scenario(spec, tmp_path / "rt", build=True, run_rt_s=SHORT)
    latency = result["latency"]
    for key in ("p50_us", "p99_us", "max_us", "deadline_misses", "sched_fifo", "mlockall"):
        assert key in latency
    assert latency["steps"] == 300 and latency["failed_steps"] == 0 and 0 < latency["p50_us"] <= latency["max_us"]
    # the harness's plant (RK4, one step per period) ends where the Python loop's plant does
    python = sc.run_scenario(spec.with_changes({"duration": SHORT}), progress=False)
    assert np.abs(np.array(latency["final_x"]) - python.series["x"][-1]).max() <= 1e-6


@pytest.mark.skipif(ARM is None and not os.environ.get("CI"), reason="arm-none-eabi-gcc is not installed "
                    "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi; .ci/run does)")
def test_the_single_precision_computed_torque_fits_a_cortex_m7(tmp_path, capsys):
    out = tmp_path / "mcu"
    assert main(["codegen", "circle", "--out", str(out), "--precision", "single", "--target", "cortex-m7"]) == 0
    sizes = json.loads((out / "sizes.json").read_text())
    assert sizes["flash"] <= 64 * 1024 and sizes["stack_step"] <= 16 * 1024  # measured 49,432 B and 2,076 B
    assert "cortex-m7: flash" in capsys.readouterr().out


def test_bad_exports_are_refused_in_one_line_and_write_nothing(tmp_path, capsys, monkeypatch):
    for args, flag in ((["--run-rt", "1"], "--run-rt"), (["--target", "cortex-m7"], "--target"),
                       (["--precision", "single", "--build", "--controller", "mpc"], "precision")):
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
