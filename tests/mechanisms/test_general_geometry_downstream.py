"""Everything downstream of the model on a general geometry: the MPC, the workspace atlas, time-optimal timing and
the C export, each on the SRSPM as built (models/srspm_as_built.yaml: every attachment point a few millimetres
off its drawing, one heavier leg) against the same computation on the SRSPM it was built from.

The geometry differs by millimetres, so each answer must be close to the ideal machine's (stated tolerance)
and computed from the machine's own numbers (it must differ from the ideal one's, or the points were ignored).
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.analysis.workspace import workspace


def on(name, model):
    return sc.load_scenario(name).with_changes({"model": model})


def test_the_mpc_tracks_the_circle_on_the_machine_as_built_as_on_the_drawing():
    ideal = sc.run_scenario("circle_mpc", progress=False)
    built = sc.run_scenario(on("circle_mpc", "srspm_as_built"), progress=False)
    assert built.completed
    ratio = built.summary["max_error_after_settle_m"] / ideal.summary["max_error_after_settle_m"]
    assert 0.5 <= ratio <= 1.5
    assert not np.array_equal(built.series["tau"], ideal.series["tau"])  # the machine's own numbers


def test_the_workspace_atlas_of_the_machine_as_built_is_the_drawings_within_its_offsets():
    """Strokes that bind (1.0-1.5 m): the reachable volume moves by about the points' offsets (<= 17.5 mm) over
    the box's size, a few per cent at most."""
    short = {"limits": {"actuator": [1.0, 1.5]}}
    box = dict(box_min=[-0.6, -0.6, 0.6], box_max=[0.6, 0.6, 1.7], resolution=12)
    maps = {name: workspace(sc.load_model(name, short), **box) for name in ("srspm", "srspm_as_built")}
    volumes = {name: m.summary["volume"] for name, m in maps.items()}
    assert volumes["srspm"] > 0 and abs(volumes["srspm_as_built"] / volumes["srspm"] - 1) <= 0.05
    assert volumes["srspm_as_built"] != volumes["srspm"]


def test_time_optimal_timing_on_the_machine_as_built():
    ideal = on("rectangle_time_optimal", "srspm").parts["trajectory"]
    built = on("rectangle_time_optimal", "srspm_as_built").parts["trajectory"]
    assert built.info["topp_max_violation_pct"] <= 0.5
    assert abs(built.duration / ideal.duration - 1) <= 0.05 and built.duration != ideal.duration


def test_the_c_export_of_the_machine_as_built_reproduces_its_python_run(tmp_path):
    from srspm_ctrl.build.codegen import find_compiler
    from srspm_ctrl.deploy.targets import build_library
    from srspm_ctrl.scenarios.export import default_prefix, export_scenario

    if find_compiler() is None:
        pytest.skip("exporting C needs a C compiler")
    spec = sc.load_scenario("circle_as_built").with_changes({"duration": 0.3})
    folder = tmp_path / "lib"
    export_scenario(spec, folder)
    build_library(folder, targets=(f"lib{default_prefix(spec.model().spec.name, spec.name)}.so",))
    python = sc.run_scenario(spec, progress=False)
    in_loop = sc.run_scenario(spec.with_changes({"controller": {"type": "c_library", "path": str(folder)}}),
                              progress=False)
    assert python.completed and in_loop.completed
    assert np.abs(in_loop.series["x"] - python.series["x"]).max() <= 1e-9
