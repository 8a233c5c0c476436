"""The streamed reference: the preview window's interpolation, its size, and exports that take it in the loop."""

import json
import os
import shutil

import casadi as ca
import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build.codegen import find_compiler
from srspm_ctrl.cli import main
from srspm_ctrl.deploy.targets import build_library
from srspm_ctrl.deploy.preview import streamed_reference
from srspm_ctrl.scenarios.export import export_scenario
from srspm_ctrl.trajectories.base import make_trajectory

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="the preview's interpolation is C")
SHORT = 0.3  # [s] of each run compared


def _quintic(seed=3):
    """A pose whose six components are polynomials of degree five in t (the interpolation is exact on them)."""
    t = ca.SX.sym("t")
    c = np.random.default_rng(seed).normal(size=(6, 6)) * 0.1
    return make_trajectory("quintic", ca.vertcat(*[sum(c[i, k] * t ** k for k in range(6)) for i in range(6)]), t,
                           1.0, extends=True)


def _streamed_values(reference, times):
    return np.array([np.hstack([np.asarray(v).ravel() for v in reference.function(t)]) for t in times])


def test_between_samples_the_window_is_the_quintic_hermite_polynomial_exact_on_degree_five():
    source = _quintic()
    reference = streamed_reference(source, "srspm_test_quintic", 6, 0.05)
    reference.fill(t0=0.1, samples=8)
    times = 0.1 + np.random.default_rng(0).uniform(0, 0.35, 40)  # inside the window of 7 intervals of 50 ms
    exact = np.hstack(source.sample(times))
    assert np.abs(_streamed_values(reference, times) - exact).max() <= 1e-12 * (1 + np.abs(exact).max())
    # on a grid point, the sample itself; before the window, its first sample
    assert np.allclose(_streamed_values(reference, [0.2]), np.hstack(source.sample([0.2])), rtol=0, atol=1e-15)
    assert np.allclose(_streamed_values(reference, [0.0]), np.hstack(source.sample([0.1])), rtol=0, atol=1e-15)
    # past the last sample (t0 + 7 h = 0.45 s), its Taylor polynomial of constant acceleration
    x, v, a = (np.asarray(w).ravel() for w in source(0.45))
    d = 0.03
    assert np.allclose(_streamed_values(reference, [0.45 + d])[0], np.hstack([x + d * v + 0.5 * d * d * a,
                                                                               v + d * a, a]), rtol=0, atol=1e-14)
    assert reference.lookahead() == pytest.approx(0.48 - 0.1)  # the furthest time asked, after t0


def test_on_a_circle_samples_ten_milliseconds_apart_interpolate_within_the_error_bound():
    """Quintic Hermite's error is h^6 |x^(6)| s^3 (1 - s)^3 / 720 at most: on the 0.4 m circle in 1.57 s
    (|x^(6)| = r w^6 = 1,640 m/s^6) sampled every 10 ms that is 3.6e-11 m; the rate's and acceleration's, one and
    two powers of h less (measured: 3.6e-14 m, 1.2e-11 m/s, 8.6e-9 m/s^2)."""
    source = sc.load_scenario("circle").parts["trajectory"]
    reference = streamed_reference(source, "srspm_test_circle", 6, 0.01)
    reference.fill(t0=0.0, samples=100)
    times = np.random.default_rng(1).uniform(0, 0.98, 60)
    error = np.abs(_streamed_values(reference, times) - np.hstack(source.sample(times)))
    assert error[:, :6].max() <= 4e-11 and error[:, 6:12].max() <= 1e-8 and error[:, 12:].max() <= 1e-5


@pytest.mark.parametrize("name", ["circle", "rectangle_2s_mpc"])
def test_a_streamed_export_in_the_loop_reproduces_the_python_run_and_its_window_reaches_the_horizon(name, tmp_path):
    spec = sc.load_scenario(name).with_changes({"duration": SHORT})
    folder = tmp_path / "stream"
    export_scenario(spec, folder, reference="stream")
    build_library(folder, targets=(f"libsrspm_{name}.so",))
    manifest = json.loads((folder / "controller.json").read_text())
    preview, period = manifest["preview"], manifest["period_s"]
    assert preview["spacing_s"] == period and preview["fields"] == ["pose", "rate", "acceleration"]
    if name == "circle":  # computed torque needs the reference now only
        assert preview["samples"] == 1
    else:  # the MPC's stages: the first step, then horizon - 1 steps of its stage length
        settings = spec.parts["controller_settings"]
        lookahead = period + (settings.horizon - 1) * settings.step  # (1 ms + 19 x 5 ms: 97 samples)
        assert preview["lookahead_s"] == pytest.approx(lookahead, abs=1e-12)
        assert preview["samples"] == round(lookahead / period) + 1
    header = (folder / f"srspm_{name}.h").read_text()
    assert "const casadi_real *reference_preview" in header and f"SRSPM_{name.upper()}_PREVIEW_SAMPLES" in header
    python = sc.run_scenario(spec, progress=False)
    in_loop = sc.run_scenario(spec.with_changes({"controller": {"type": "c_library", "path": str(folder)}}),
                              progress=False)
    assert in_loop.completed
    assert np.abs(in_loop.series["x"] - python.series["x"]).max() <= 1e-9  # measured 2e-16 m, 1.7e-15 m (MPC)
    scale = np.abs(python.series["tau"]).max()
    assert np.abs(in_loop.series["tau"] - python.series["tau"]).max() <= 1e-9 * scale  # 9e-15, 2.3e-13


def test_the_harness_streams_the_trajectory_and_follows_the_python_run(tmp_path, capsys):
    out = tmp_path / "rt"
    assert main(["codegen", "circle", "--out", str(out), "--reference", "stream", "--build", "--run-rt", "0.3"]) == 0
    assert "rt_loop: 300 steps" in capsys.readouterr().out
    latency = json.loads((out / "latency.json").read_text())
    assert latency["failed_steps"] == 0
    python = sc.run_scenario(sc.load_scenario("circle").with_changes({"duration": 0.3, "initial.offset": [0.0] * 6}),
                             progress=False)
    assert np.abs(np.array(latency["final_x"]) - python.series["x"][-1]).max() <= 1e-6


@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None and not os.environ.get("CI"),
                    reason="arm-none-eabi-gcc is not installed (.ci/run installs it)")
def test_a_streamed_single_precision_export_cross_builds_for_a_cortex_m7(tmp_path, capsys):
    out = tmp_path / "m7"
    assert main(["codegen", "circle", "--out", str(out), "--reference", "stream", "--precision", "single",
                 "--target", "cortex-m7"]) == 0
    sizes = json.loads((out / "sizes.json").read_text())
    assert 0 < sizes["flash"] <= 64 * 1024 and 0 < sizes["stack_step"] <= 16 * 1024
    assert "reference_preview" in (out / "srspm_circle.h").read_text()


def test_a_model_export_refuses_a_streamed_reference(tmp_path, capsys):
    assert main(["codegen", "srspm", "--out", str(tmp_path / "m"), "--reference", "stream"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--reference" in err and len(err.splitlines()) == 1 and not (tmp_path / "m").exists()


def _failing_compiler(tmp_path, message):
    """A compiler that prints ``message`` on its standard error and fails."""
    fake = tmp_path / "failing-cc"
    fake.write_text(f"#!/bin/sh\necho '{message}' >&2\nexit 1\n")
    fake.chmod(0o755)
    return str(fake)


@pytest.mark.smoke
def test_a_stand_in_that_does_not_build_says_what_the_compiler_said(tmp_path):
    cc = _failing_compiler(tmp_path, "fatal: no space left for the stand-in")
    with pytest.raises(sc.SrspmError) as info:
        streamed_reference(_quintic(), "srspm_test_failing_cc", 6, 0.05, compiler=cc)
    assert "did not build: fatal: no space left for the stand-in" in str(info.value)  # text, not b'...'


@pytest.mark.smoke
def test_a_cross_build_that_fails_says_what_the_compiler_said(tmp_path):
    from srspm_ctrl.deploy.targets import cross_build

    out = tmp_path / "export"
    out.mkdir()
    (out / "controller.json").write_text(json.dumps({"name": "demo", "precision": "single", "solver": False,
                                                     "preview": None}))
    cc = _failing_compiler(tmp_path, "demo.c:1: error: unknown type name")
    with pytest.raises(sc.SrspmError) as info:
        cross_build(out, compiler=cc)
    assert "failed: 'demo.c:1: error: unknown type name" in str(info.value)  # the compiler's own words
