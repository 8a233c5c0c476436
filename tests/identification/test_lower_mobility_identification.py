"""Identification of the lower-mobility families: an exact log of a machine that differs from the nominal model
gives back that machine's base parameters, and predicts a held-out log's efforts.

The logs are synthetic.py's (the machine's own closed-form inverse kinematics and inverse dynamics, no
identification code), along random Fourier motions of the task's own coordinates; the machine carries a
heavier platform (or effector) than the nominal model, so what is recovered is not the nominal's.
"""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.dynamics.regressor import Regressor
from srspm_ctrl.identification.estimation import identify
from synthetic import random_excitation, synthetic_log

# the machine: the nominal model with its moving end heavier (mass [kg])
MACHINES = {"five_bar": {"effector": {"mass": 0.35}}, "delta": {"platform": {"mass": 0.9}},
            "prs3": {"platform": {"mass": 6.5}}, "rrr3_planar": {"platform": {"mass": 0.8}}}


@pytest.mark.parametrize("family", sorted(MACHINES))
def test_an_exact_log_of_a_lower_mobility_machine_gives_back_its_base_parameters(family, tmp_path):
    nominal = sc.load_model(family)
    machine = sc.Model(nominal.spec.with_overrides(MACHINES[family]))
    log, _ = synthetic_log(machine, random_excitation(nominal, seed=1))
    held_out, _ = synthetic_log(machine, random_excitation(nominal, seed=2))
    result = identify(log, nominal, out_dir=tmp_path / "id", validate=held_out)
    truth = result.base.combination @ Regressor(machine).values()
    nominal_beta = result.base.combination @ Regressor(nominal).values()
    precise = np.array(result.report["relative_std"]) < 0.01
    assert precise.sum() >= 0.3 * len(truth)  # a random motion, not a designed one (measured 13 of 34 to 10 of 13)
    error = np.abs(result.beta["wls"] - truth) / np.abs(truth)
    assert np.max(error[precise]) < 1e-2  # measured 0.08 % (five-bar) to 0.25 % (Delta)
    # the heavier end is seen: the parameters it moves from the nominal's are recovered to far less than the move
    moved = np.abs(truth - nominal_beta) / np.abs(truth)
    changed = precise & (moved > 1e-3)
    assert changed.any() and np.all(error[changed] < 1e-3 * moved[changed])  # measured at most 1e-4 of the move
    assert result.report["validation"]["torque_rms_error_pct"] < 0.01  # measured 4e-6 % to 3.3e-4 %
    assert sc.load_model(tmp_path / "id" / "identified.yaml").n_task == nominal.n_task


def test_an_excitation_of_a_lower_mobility_model_runs_as_a_scenario_and_moves_only_its_task(tmp_path):
    # excite writes a Fourier series in the task's own coordinates; its scenario runs, at rest at both ends,
    # and the baseline motion it is compared with moves every task coordinate and none the mechanism holds
    from srspm_ctrl.identification.excitation import _task_baseline, excite

    model = sc.load_model("rrr3_planar")
    excite(model, tmp_path / "ex", plots=True, duration=2.0, harmonics=3, max_iter=15)
    report = json.loads((tmp_path / "ex" / "excitation.json").read_text())
    assert np.isfinite(report["baseline"]["condition_number"]) and report["condition_number"] > 0
    scenario = sc.load_scenario(tmp_path / "ex" / "excitation.yaml")
    reference = scenario.parts["trajectory"]
    assert reference.size == 3
    x, xd, _ = reference.sample(np.array([0.0, reference.duration]))
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)
    np.testing.assert_allclose(x[0], model.mechanism.home, atol=1e-12)
    cue = sc.load_scenario("motion_cue").data["trajectory"]
    section = _task_baseline(model, dict(cue))
    assert [a > 0 for a in section["amplitude"]] == [True, True, False, False, False, True]  # x, y and the yaw
    # each task coordinate swings by half its workspace half width about home (the Gibbs one likewise)
    from srspm_ctrl.trajectories import trajectory_from_dict

    baseline = trajectory_from_dict(section, model=model)
    x = baseline.sample(np.linspace(0.0, 20.0, 200001))[0]
    np.testing.assert_allclose(np.max(np.abs(x - model.mechanism.home), axis=0), 0.5 * model.mechanism.workspace[1],
                               rtol=1e-6)
