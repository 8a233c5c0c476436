"""Formulations side by side: same physics at the same state, energy, drift, the command."""

import json

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.build.codegen import CodegenOptions
from srspm_ctrl.studies.formulations import FORMULATIONS, ConfigurationSpace, compare

X = np.array([0.02, -0.03, 1.05, 0.02, -0.01, 0.03])
XD = np.array([0.1, -0.2, 0.3, 0.1, 0.2, -0.1])
TAU = np.array([10.0, 20.0, 30.0, 25.0, 15.0, 35.0])


@pytest.fixture(scope="module")
def cs(srspm):
    return ConfigurationSpace(srspm)


def test_configuration_space_is_consistent_at_the_ik_pose(cs):
    q = cs.coordinates_of_pose(X)
    assert np.max(np.abs(np.asarray(cs.system.functions["constraints"](q)))) < 1e-14  # 12 rigidity residuals [m]
    assert np.allclose(np.asarray(cs.functions["pose"](q)).ravel(), X, rtol=0, atol=1e-14)


def test_all_formulations_give_the_same_accelerations(srspm, cs):
    # at one consistent state with non-zero rates and efforts: extended (task and actuator),
    # configuration (multipliers eliminated), configuration -> task (IK) and -> actuator (NR)
    ref_xdd = srspm.forward_dynamics(X, XD, TAU)
    _, qdd_e = srspm.task_functions["extended_rates"](X, XD, ref_xdd)
    qdd_e = np.asarray(qdd_e).ravel()
    scale = np.abs(qdd_e).max()
    q = cs.coordinates_of_pose(X)
    qd = (np.asarray(srspm.task_functions["velocity_map"](X)) @ XD)[6:24]
    qdd_c = np.asarray(cs.functions["forward_dynamics"](q, qd, TAU)).ravel()
    assert np.max(np.abs(qdd_c - qdd_e[6:24])) <= 1e-11 * scale
    xdd_ct = np.asarray(cs.task.functions["forward_dynamics"](X, XD, TAU)).ravel()
    assert np.max(np.abs(xdd_ct - ref_xdd)) <= 1e-11 * np.abs(ref_xdd).max()
    ldd = np.asarray(cs.actuator.functions["forward_dynamics"](q, qd[:6], TAU)).ravel()
    assert np.max(np.abs(ldd - qdd_e[6:12])) <= 1e-11 * scale
    q_e = srspm.inverse_kinematics(X)
    thdd = np.asarray(srspm.actuator.functions["forward_dynamics"](q_e, qd[:6], TAU)).ravel()
    assert np.max(np.abs(thdd - qdd_e[6:12])) <= 1e-11 * scale


def test_comparison_short_horizon(srspm, tmp_path):
    runs = compare(srspm, tmp_path, duration=0.05, output_steps=5, codegen=CodegenOptions(mode="off"))
    entries = json.loads((tmp_path / "comparison.json").read_text())
    assert [e["formulation"] for e in entries] == list(FORMULATIONS)
    keys = {"formulation", "coordinates", "constraints", "simulated_s", "wall_s", "e1_max", "e2_max", "e3_max",
            "energy_drift_pct", "M_nnz", "ops_forward_dynamics", "generated_c_bytes"}
    for e in entries:
        assert keys <= set(e) and e["simulated_s"] == pytest.approx(0.05)
        # unactuated: energy conserved to the integrator's tolerance (rtol 1e-10 over 0.05 s)
        assert e["energy_drift_pct"] < 1e-7
    by = {e["formulation"]: e for e in entries}
    # the mapped task formulations have no constraint to drift from; the configuration model does,
    # and its drift is measured, not hidden (it starts at round-off and grows)
    assert by["extended_task"]["e1_max"] < 1e-14 and by["configuration_task"]["e1_max"] < 1e-14
    config = next(r for r in runs if r.entry["formulation"] == "configuration")
    assert config.series["e1"][0] < 1e-14 and np.all(np.isfinite(config.series["e1"]))
    # the extended model is the sparsest and the cheapest to evaluate
    assert by["extended_task"]["M_nnz"] < by["configuration"]["M_nnz"]
    assert by["extended_task"]["ops_forward_dynamics"] == min(e["ops_forward_dynamics"] for e in entries)
    # every formulation follows the same fall
    z = {r.entry["formulation"]: r.series["x"][-1, 2] for r in runs}
    assert max(z.values()) - min(z.values()) < 1e-9
    assert (tmp_path / "comparison.md").read_text().startswith("| formulation")
    assert (tmp_path / "sparsity_M_C.png").exists() and (tmp_path / "checks_configuration.png").exists()


def test_compare_cli_and_wrong_mechanism(tmp_path):
    from srspm_ctrl.cli import main

    assert main(["compare", "srspm", "--out", str(tmp_path), "--duration", "0.02", "--output-steps", "2",
                 "--formulations", "extended_task,configuration", "--no-plots", "--no-codegen"]) == 0
    assert len(json.loads((tmp_path / "comparison.json").read_text())) == 2
    with pytest.raises(sc.SrspmError, match="ups"):
        ConfigurationSpace(sc.load_model("rss6"))


def test_configuration_drift_follows_the_tolerance(srspm):
    # no constraint enforcement: loosening rtol by 1e4 raises the loop-closure drift by orders of
    # magnitude, while the extended -> task model stays at round-off
    def e1(rtol, name):
        run = compare(srspm, duration=0.3, output_steps=3, rtol=rtol, atol=1e-2 * rtol, formulations=[name],
                      codegen=CodegenOptions(mode="off"))
        return run[0].entry["e1_max"]

    loose, tight = e1(1e-6, "configuration"), e1(1e-10, "configuration")
    assert loose > 100 * tight
    assert e1(1e-6, "extended_task") < 1e-14
