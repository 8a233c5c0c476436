"""A reference planned once: ``srspm-ctrl plan`` writes it, the ``planned`` trajectory type replays it bit for bit
on any model, ``plan_model`` chooses what it is planned on, and absurd plans or foreign files are refused."""

from pathlib import Path

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.cli import main
from srspm_ctrl.errors import SpecError
from srspm_ctrl.trajectories.base import trajectory_from_dict

TIMES = np.linspace(0.0, 2.0, 4001)

SCENARIO = """name: {name}
kind: tracking
description: the Lissajous curve of lissajous_time_optimal, {what}
model: {model}
trajectory: {trajectory}
duration: 0.2
initial: {{offset: [0, 0, 0, 0, 0, 0]}}
controller: {{space: actuator, kp: 2000.0, kd: 89.4427191, rate: 1000.0}}
outputs: {{plots: false}}
"""

PATH = ("{type: lissajous, amplitude: [0.4, 0.2, 0.133], frequency: [2.0, 8.0, 4.0], "
        "phase: [1.5707963267948966, 0.0, 1.5707963267948966], centre: [0.0, 0.0, 1.0], duration: 3.14}")


def _timed(plan_model=None, tau=1000.0):
    extra = "" if plan_model is None else f", plan_model: {plan_model}"
    return f"{{type: time_optimal, path: {PATH}, limits: {{tau: {tau}}}, grid: 100{extra}}}"


def _scenario(folder, name, model, trajectory, what="timed"):
    path = folder / f"{name}.yaml"
    path.write_text(SCENARIO.format(name=name, what=what, model=model, trajectory=trajectory))
    return path


def _same(a, b):
    return all(np.array_equal(u, v) for u, v in zip(a.sample(TIMES), b.sample(TIMES)))


def test_a_written_plan_replays_bit_for_bit_on_another_model(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SRSPM_CTRL_CODEGEN", "off")  # a reference of its own: 0.2 s on the virtual machine
    planned_on = _scenario(tmp_path, "on_srspm", "srspm", _timed())
    assert main(["plan", str(planned_on), "--out", str(tmp_path / "plan.yaml")]) == 0
    assert "planned on srspm" in capsys.readouterr().out
    original = sc.load_scenario(planned_on).parts["trajectory"]
    replayed = trajectory_from_dict({"type": "planned", "file": "plan.yaml"}, file=tmp_path / "x.yaml")
    assert _same(original, replayed) and replayed.duration == original.duration
    # tracked by a scenario on the electric machine: the same reference, and the summary says where it came from
    follower = _scenario(tmp_path, "follower", "srspm_electric", "{type: planned, file: plan.yaml}")
    spec = sc.load_scenario(follower)
    assert _same(spec.parts["trajectory"], original)
    result = sc.run_scenario(spec, progress=False)
    assert result.summary["plan_model"] == "srspm" and result.summary["plan_file"].endswith("plan.yaml")
    assert result.summary["effort_limit_ratio"] is not None  # watched against the limits it was planned under


def test_plan_model_keeps_the_reference_when_the_scenario_model_changes(tmp_path):
    own = sc.load_scenario(_scenario(tmp_path, "own", "srspm_electric", _timed())).parts["trajectory"]
    fixed = sc.load_scenario(_scenario(tmp_path, "fixed", "srspm_electric", _timed("srspm"))).parts["trajectory"]
    catalogue = sc.load_scenario(_scenario(tmp_path, "cat", "srspm", _timed())).parts["trajectory"]
    assert _same(fixed, catalogue) and fixed.info["plan_model"] == "srspm"
    # the rotors' 59 kg reflected onto each leg slow the electric machine's own plan
    assert own.duration > 1.01 * catalogue.duration and own.info["plan_model"] == "srspm_electric"


def test_a_model_file_as_plan_model_is_found_next_to_the_scenario(tmp_path):
    (tmp_path / "mine.yaml").write_text(Path(sc.load_model("srspm").spec.file).read_text().replace(
        "name: srspm", "name: mine"))
    spec = sc.load_scenario(_scenario(tmp_path, "m", "srspm", _timed("mine.yaml")))
    assert spec.parts["trajectory"].info["plan_model"].endswith("mine.yaml")
    with pytest.raises(SpecError, match="plan_model") as info:
        sc.load_scenario(_scenario(tmp_path, "n", "srspm", _timed("nowhere.yaml")))
    assert info.value.key == "trajectory.plan_model"


def test_absurd_limits_are_refused_not_planned(tmp_path):
    with pytest.raises(SpecError, match="none of them binds|exceeds") as info:
        sc.load_scenario(_scenario(tmp_path, "absurd", "srspm", _timed(tau=1e300)))
    assert info.value.key == "trajectory.limits"


def test_plan_refuses_a_fixed_reference_a_foreign_file_and_a_damaged_plan(tmp_path, capsys):
    mine = tmp_path / "notes.yaml"
    mine.write_text("my: notes\n")
    assert main(["plan", "lissajous_time_optimal", "--out", str(mine)]) == 2
    assert mine.read_text() == "my: notes\n" and "not a plan file" in capsys.readouterr().err
    assert main(["plan", "circle", "--out", str(tmp_path / "c.yaml")]) == 2
    assert "key 'trajectory.type'" in capsys.readouterr().err and not (tmp_path / "c.yaml").exists()
    for text, why in (("my: notes\n", "not a plan file"),
                      ("format: srspm_ctrl plan 1\npath: {type: hold}\n", "damaged plan file")):
        (tmp_path / "bad.yaml").write_text(text)
        with pytest.raises(SpecError, match=why) as info:
            trajectory_from_dict({"type": "planned", "file": "bad.yaml"}, file=tmp_path / "s.yaml")
        assert info.value.key == "trajectory.file"
    with pytest.raises(SpecError, match="no plan file") as info:
        trajectory_from_dict({"type": "planned", "file": "gone.yaml"}, file=tmp_path / "s.yaml")
