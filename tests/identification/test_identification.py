"""Identification: logs of a known machine give back its base parameters, physically consistent.

The logs are made without the identification code (synthetic.py: the closed-form inverse kinematics and the
machine's own Newton-Euler inverse dynamics), from a machine that differs from the nominal model (a payload
off-centre on the platform); what is recovered is compared with the machine's own base parameters.
"""

import json

import numpy as np
import pytest
import yaml

import srspm_ctrl as sc
from srspm_ctrl.dynamics.regressor import Regressor
from srspm_ctrl.errors import LogError
from srspm_ctrl.identification.estimation import identify
from srspm_ctrl.identification.logs import Log
from synthetic import random_excitation, synthetic_log

PAYLOAD = {"mass": 8.0, "com": [0.04, -0.02, 0.06], "inertia": [1.5, 0.02, -0.01, 1.6, 0.03, 2.5]}


@pytest.fixture(scope="module")
def nominal():
    return sc.load_model("srspm")


@pytest.fixture(scope="module")
def machine(nominal):
    return sc.Model(nominal.spec.with_overrides({"bodies": {"platform": PAYLOAD}}))


@pytest.fixture(scope="module")
def identified(nominal, machine, tmp_path_factory):
    out = tmp_path_factory.mktemp("identified")
    log, _ = synthetic_log(machine, random_excitation(nominal, seed=1))
    held_out, _ = synthetic_log(machine, random_excitation(nominal, seed=2))
    return identify(log, nominal, out_dir=out / "id", validate=held_out), out / "id"


def test_an_exact_log_gives_back_the_machines_base_parameters(identified, machine):
    result, _ = identified
    truth = result.base.combination @ Regressor(machine).values()
    precise = np.array(result.report["relative_std"]) < 0.01
    assert precise.sum() >= 30  # of 82: a random motion, not a designed one
    for name in ("wls", "consistent"):
        error = np.abs(result.beta[name] - truth) / np.abs(truth)
        assert np.max(error[precise]) < 1e-2, name  # measured: 0.42 % (weighted), 0.29 % (consistent)


def test_the_held_out_efforts_are_predicted(identified):
    result, _ = identified
    assert result.report["validation"]["torque_rms_error_pct"] < 1.0  # measured 0.2 %


def test_the_identified_model_is_physical_and_loads_from_its_file(identified, nominal):
    result, folder = identified
    model = sc.load_model(folder / "identified.yaml")
    assert model.spec.name == "srspm_identified"
    names = model.parameter_names()
    p = model.regressor_function.values()
    for body in model.system.bodies:
        k = names.index(f"{body.name}.mass")
        m, h = p[k], p[k + 1:k + 4]
        inertia = np.array([[p[k + 4], p[k + 5], p[k + 6]], [p[k + 5], p[k + 7], p[k + 8]], [p[k + 6], p[k + 8], p[k + 9]]])
        pseudo = np.block([[0.5 * np.trace(inertia) * np.eye(3) - inertia, h[:, None]], [h[None, :], np.array([[m]])]])
        assert np.linalg.eigvalsh(pseudo)[0] > 0, body.name
    # the file's own numbers give the estimate back (the bodies section round-trips)
    assert np.max(np.abs(p - result.parameters)) <= 1e-9 * np.max(np.abs(p))
    report = json.loads((folder / "identification.json").read_text())
    for key in ("base_parameters", "relative_std", "condition_number", "validation"):
        assert key in report
    assert len(report["base_parameters"]) == len(report["relative_std"]) == report["rank"] == 82
    assert "torque_rms_error_pct" in report["validation"]
    assert {p.name for p in folder.iterdir()} >= {"identification_efforts.png", "residual_spectrum.png",
                                                  "validation_efforts.png"}


def test_a_motion_that_does_not_excite_is_refused_naming_what_it_cannot_see(nominal, machine):
    heave = sc.trajectory("sinusoid", centre=[0.0, 0.0, 1.1], amplitude=[0, 0, 0.1, 0, 0, 0],
                          frequency=[0, 0, 0.5, 0, 0, 0], duration=10.0)
    log, _ = synthetic_log(machine, heave)
    with pytest.raises(LogError, match=r"synthetic: the motion excites \d+ of the model's 82 base parameters.*"
                                       r"unidentifiable from it: .*srspm-ctrl excite"):
        identify(log, nominal)


def test_a_log_too_short_for_the_parameters_is_refused(nominal, machine):
    log, _ = synthetic_log(machine, random_excitation(nominal, seed=1, duration=3.0), rate=20.0)
    with pytest.raises(LogError, match=r"column 't'.*too short"):
        identify(log, nominal, cutoff=2.0)


def test_currents_need_a_motor():
    log = Log(np.arange(100) * 1e-3, np.zeros((100, 6)), current=np.zeros((100, 6)), source="f.csv")
    with pytest.raises(LogError, match=r"f\.csv: column 'current_1'.*no motor"):
        log.efforts(sc.load_model("srspm"))
    assert np.all(log.efforts(sc.load_model("srspm_electric")) == 0)


@pytest.mark.slow  # notebook 08 tracks with its identified model as a scenario's model, in the default suite
def test_the_identified_file_can_be_a_scenarios_model(identified, tmp_path):
    _, folder = identified
    scenario = yaml.safe_load(open(sc.load_scenario("circle").file))
    scenario.update(model=str(folder / "identified.yaml"), duration=0.05, plant={"model": "srspm"})
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(scenario))
    result = sc.run_scenario(sc.load_scenario(path), progress=False)
    assert result.status == "completed"
    assert result.summary["model"] == "srspm_identified" and result.summary["plant_model"] == "srspm"


def test_a_plant_of_another_mechanism_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    data = yaml.safe_load(open(sc.load_scenario("circle").file))
    data["plant"] = {"model": "rss6"}
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(sc.SpecError, match=r"key 'plant.model': the plant is a rss mechanism"):
        sc.load_scenario(path)


@pytest.mark.smoke
@pytest.mark.parametrize("options, argument", [
    ({"cutoff": 0.0}, "cutoff"), ({"joints": ["leg1"] * 6}, "joints"), ({"joints": ["a", ""]}, "joints"),
    ({"topic": ""}, "topic"), ({"estimator": "magic"}, "estimator"), ({"estimator": "DIDIM"}, "estimator"),
    ({"stribeck_velocity": -0.01}, "stribeck_velocity"), ({"noise_compensation": "yes"}, "noise_compensation"),
])
def test_bad_identification_settings_are_refused_before_the_log_is_read(options, argument, tmp_path):
    from srspm_ctrl.identification.estimation import identify

    with pytest.raises((sc.InputError, sc.InputTypeError)) as info:
        identify(tmp_path / "no such log", "srspm_electric", **options)
    assert info.value.argument == argument
