"""``srspm-ctrl compare MODEL --root-tracking``: the report's chapter-3 comparison, its files and its numbers."""

import json

import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.studies.root_tracking import compare_root_tracking

SINGULARITY_S = 0.5696  # the report's gain-type singularity of the SRSPM's free fall from z = 1.1 m


def test_root_tracking_reproduces_the_chapter_conclusion(tmp_path, capsys):
    out = tmp_path / "rt"
    assert main(["compare", "srspm", "--root-tracking", "--trackers", "newton,first_order,newton_with_fallback",
                 "--out", str(out), "--output-steps", "40"]) == 0
    entries = json.loads((out / "root_tracking.json").read_text())
    assert set(entries) == {"newton", "first_order", "newton_with_fallback", "newton_three_point_velocities"}
    assert sorted(p.name for p in out.iterdir()) == ["root_tracking.json", "root_tracking.md", "root_tracking_e1.png"]
    newton, first = entries["newton"], entries["first_order"]
    assert newton["e1_max"] <= 1e-14  # Newton holds the loops at round-off throughout
    for e in entries.values():  # every method meets the singularity where the report finds it
        assert e["status"] == "stopped" and abs(e["stopped_at_s"] - SINGULARITY_S) <= 1e-3
        assert e["us_per_step"] > 0 and e["branch_switches"] == 0
    assert first["e1_max"] > 100 * newton["e1_max"]  # the first-order method drifts
    drifts = [s["e1_max"] for s in first["drift_by_rtol"]]
    assert drifts == sorted(drifts, reverse=True) and drifts[0] > 10 * drifts[-1]  # and less at tighter tolerance
    assert entries["newton_three_point_velocities"]["max_pose_difference_from_newton"] <= 1e-12
    assert "Newton-Raphson keeps e1" in (out / "root_tracking.md").read_text()
    assert "wrote root_tracking.json" in capsys.readouterr().out


def test_root_tracking_refuses_an_unknown_tracker_in_one_line(tmp_path, capsys):
    assert main(["compare", "srspm", "--root-tracking", "--trackers", "bisection", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert "--trackers" in err and "bisection" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_nearest_neighbour_in_the_comparison_costs_more_and_agrees(tmp_path):
    from srspm_ctrl import load_model
    from srspm_ctrl.studies.root_tracking import compare_root_tracking

    entries = compare_root_tracking(load_model("srspm"), trackers=("newton", "nearest_neighbour"), output_steps=20,
                                    angular_velocity=False, drift_study=False, plots=False)
    nearest = entries["nearest_neighbour"]
    assert nearest["us_per_step"] > 10 * entries["newton"]["us_per_step"]
    assert nearest["max_pose_difference_from_newton"] <= 1e-9 and nearest["branch_switches"] == 0


@pytest.mark.smoke
def test_an_unknown_tracker_or_formulation_is_the_projects_input_error(tmp_path):
    from srspm_ctrl.studies.formulations import compare

    model = sc.load_model("srspm")
    with pytest.raises(sc.InputError) as info:
        compare_root_tracking(model, tmp_path / "r", trackers=["newton", "guess"])
    assert info.value.argument == "trackers" and "'guess'" in str(info.value)
    with pytest.raises(sc.InputError) as info:
        compare(model, tmp_path / "c", formulations=["nope"])
    assert info.value.argument == "formulations"
    assert not (tmp_path / "r").exists() and not (tmp_path / "c").exists()
