"""The real machine's actuators in the model: rotor inertia against Pinocchio's armature, the friction law
against its formula written out, zero numbers against the ideal model, and bad numbers refused by key."""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.errors import InputError, SpecError

ELECTRIC = ("srspm_electric", "rss6_electric", "pus6_electric")


def states(model, count, seed):
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    for _ in range(count):
        yield (centre + rng.uniform(-0.3, 0.3, 6) * half, rng.normal(0, 0.2, 6),
               rng.normal(0, 50.0, 6))


@pytest.mark.parametrize("name", ELECTRIC)
def test_rotor_inertia_is_pinocchios_armature(name):
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    model = sc.load_model(name)
    oracle = PinocchioOracle(model)  # armature on the actuated joints, reflected from the spec's numbers
    assert np.allclose(model.reflected_inertia(), oracle.reflected_inertia(), rtol=1e-14, atol=0)
    assert oracle.reflected_inertia() > 0
    for x, xd, tau in states(model, 6, seed=4):
        ours, ref = model.forward_dynamics(x, xd, tau), oracle.task_accelerations(x, xd, tau)
        assert np.max(np.abs(ours - ref)) <= 1e-10 * np.max(np.abs(ref))
    ideal = sc.load_model(name.replace("_electric", ""))
    x, xd, tau = next(states(model, 1, seed=5))
    assert np.max(np.abs(ideal.forward_dynamics(x, xd, tau) - model.forward_dynamics(x, xd, tau))) > 1e-3


def test_the_screw_reflects_the_rotor_as_the_issue_of_scale_says():
    # J (2 pi / lead)^2 for a 10 mm lead and a 1.5e-4 kg m^2 rotor: 59.2 kg, five times the leg's 12.5 kg
    model = sc.load_model("srspm_electric")
    assert np.allclose(model.reflected_inertia(), 1.5e-4 * (2 * np.pi / 0.010) ** 2, rtol=1e-15)
    assert 59.2 < model.reflected_inertia()[0] < 59.3


def test_friction_law_against_its_formula():
    model = sc.load_model("srspm_electric")
    fc, fs, vs, b, ve = 20.0, 30.0, 0.005, 200.0, 1e-3  # the model file's numbers
    v = np.linspace(-0.05, 0.05, 6 * 41).reshape(-1, 6)
    expected = (fc + (fs - fc) * np.exp(-(v / vs) ** 2)) * np.tanh(v / ve) + b * v
    assert np.allclose(model.actuator_friction(v), expected, rtol=1e-14, atol=1e-12)
    assert np.all(v * model.actuator_friction(v) >= 0)  # friction only dissipates
    assert model.actuator_friction(np.zeros(6)).tolist() == [0.0] * 6
    # regularisation: 76 % of the Coulomb value at the smoothing velocity, 99.9 % at four times it
    f = model.actuator_friction(np.full(6, ve))[0] - b * ve - (fs - fc) * np.exp(-(ve / vs) ** 2) * np.tanh(1.0)
    assert abs(f / fc - np.tanh(1.0)) < 1e-12 and np.tanh(4.0) > 0.999


def test_zero_actuator_numbers_are_the_ideal_model_bit_for_bit():
    ideal = sc.load_model("srspm")
    zero = sc.load_model("srspm", {"actuators": {"transmission": {"type": "screw", "lead": 0.01},
                                                 "rotor_inertia": 0.0, "friction": {"coulomb": 0.0, "viscous": 0.0}}})
    for x, xd, tau in states(ideal, 5, seed=9):
        assert np.max(np.abs(zero.forward_dynamics(x, xd, tau) - ideal.forward_dynamics(x, xd, tau))) <= 1e-12
        xdd = ideal.forward_dynamics(x, xd, tau)
        assert np.max(np.abs(zero.inverse_dynamics(x, xd, xdd) - tau)) <= 1e-10 * np.max(np.abs(tau))
    spec = sc.load_scenario("circle").with_changes({"duration": 0.2, "outputs.plots": False})
    a = sc.run_scenario(spec, progress=False)
    b = sc.run_scenario(spec.with_changes({"model_overrides": {"actuators": {
        "transmission": {"type": "screw", "lead": 0.01}, "rotor_inertia": 0.0}}}), progress=False)
    assert np.max(np.abs(a.series["x"] - b.series["x"])) <= 1e-12
    assert b.summary["energy_dissipated_J"] == 0.0


@pytest.mark.parametrize("override, key", [
    ({"transmission": {"lead": -0.01}}, "actuators.transmission.lead"),
    ({"motor": {"current_limit": 0.01}}, "actuators.motor.current_limit"),
    ({"friction": {"static": 5.0}}, "actuators.friction.static"),
    ({"transmission": {"type": "gear", "lead": None}}, "actuators.transmission.type"),
])
def test_bad_actuator_numbers_are_refused_naming_the_key(override, key):
    spec = sc.load_scenario("circle_electric")
    with pytest.raises(SpecError) as info:
        spec.with_changes({"model_overrides": {"actuators": override}})
    assert info.value.key.endswith(key) and "circle_electric.yaml" in str(info.value)


@pytest.mark.parametrize("counts", [0, 1.5, "many", -4096])
def test_encoder_counts_must_be_a_positive_integer(counts):
    with pytest.raises(SpecError) as info:
        sc.load_scenario("circle_electric").with_changes({"sensors.encoder_counts_per_rev": counts})
    assert info.value.key == "sensors.encoder_counts_per_rev"


def test_an_encoder_needs_the_plants_transmission_and_a_delay_needs_a_sampled_controller():
    with pytest.raises(SpecError) as info:
        sc.load_scenario("circle").with_changes({"sensors.encoder_counts_per_rev": 4096})
    assert info.value.key == "sensors.encoder_counts_per_rev"
    with pytest.raises(SpecError) as info:
        sc.load_scenario("circle").with_changes({"sensors.delay_periods": 1, "controller.rate": 0.0})
    assert info.value.key == "sensors.delay_periods"
    with pytest.raises(SpecError) as info:
        sc.load_scenario("circle_electric").with_changes({"controller.rate": 0.0})
    assert info.value.key == "controller.rate"


def test_actuator_api_shapes_and_refusals():
    model = sc.load_model("rss6_electric")
    assert model.reflected_inertia().shape == (6,) and model.actuator_friction(np.ones((3, 6))).shape == (3, 6)
    with pytest.raises(InputError, match="theta_dot"):
        model.actuator_friction(np.ones(5))
    parametric = sc.load_model("rss6_electric", parameters=("actuators.friction.coulomb",))
    with pytest.raises(InputError, match="runtime"):
        parametric.actuator_friction(np.ones(6))
    with pytest.raises(SpecError) as info:
        sc.load_scenario("freefall").with_changes({"model": "srspm_electric", "space": "actuator"})
    assert info.value.key == "space"


def test_a_lagging_current_loop_needs_a_sampled_controller_and_a_run_must_fit_in_memory():
    # the plant's current loop has an exact solution only with a command held between samples
    with pytest.raises(sc.SpecError) as info:
        sc.load_scenario("circle_electric").with_changes({"controller.rate": 0.0})
    assert info.value.key == "controller.rate" and "current loop lags" in str(info.value)
    # 1e6 s at 1 kHz is 1e9 periods, past the 2e7 one run records: refused with the memory it would take
    with pytest.raises(sc.SpecError) as info:
        sc.load_scenario("circle").with_changes({"duration": 1e6})
    assert info.value.key == "duration" and "1000000000 control periods" in str(info.value)


def test_a_model_without_an_actuators_section_has_ideal_drives():
    """No actuators section: no drives to report and no drive parameters to identify (the dynamics of ideal drives
    are those of zero drive numbers: test_zero_actuator_numbers_are_the_ideal_model_bit_for_bit)."""
    ideal = sc.load_model("srspm")
    assert not ideal.actuation.present and ideal.drives() is None
    assert ideal.regressor_function.actuator_parameters == ()
    electric = sc.load_model("srspm_electric")
    assert electric.actuation.present and electric.drives()["gain"] > 1.0


def test_actuator_numbers_may_differ_leg_by_leg():
    """Rotor inertia and friction given one per actuator: each leg's armature is Pinocchio's for that joint, each
    leg's friction its own formula, and a list of the wrong length is refused naming the key."""
    rotors = [1.0e-4, 1.2e-4, 0.9e-4, 1.1e-4, 1.0e-4, 1.3e-4]
    coulomb, viscous = [40.0, 55.0, 35.0, 60.0, 45.0, 50.0], [200.0, 220.0, 180.0, 260.0, 240.0, 210.0]
    model = sc.load_model("srspm_electric", overrides={"actuators": {
        "rotor_inertia": rotors, "friction": {"coulomb": coulomb, "viscous": viscous, "static": None,
                                              "stribeck_velocity": None}}})
    gain = model.actuation.gain
    np.testing.assert_allclose(model.reflected_inertia(), np.array(rotors) * gain ** 2, rtol=1e-14)
    v = np.array([0.05, -0.1, 0.2, -0.02, 0.0, 0.3])
    ve = model.actuation.smoothing_velocity
    expected = np.array(coulomb) * np.tanh(v / ve) + np.array(viscous) * v
    np.testing.assert_allclose(model.actuator_friction(v), expected, rtol=1e-14, atol=1e-12)
    pytest.importorskip("pinocchio")
    from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle

    oracle = PinocchioOracle(model)
    np.testing.assert_allclose(oracle.pin_model.armature[oracle.actuated_dofs], np.array(rotors) * gain ** 2,
                               rtol=1e-14)
    x = model.mechanism.home + np.r_[0.05, 0.02, -0.03, 0.04, -0.02, 0.03]
    mass = np.asarray(model.task_functions["mass_matrix"](x))
    assert np.max(np.abs(mass - oracle.mass_matrix(x))) <= 1e-12 * np.max(np.abs(mass))
    with pytest.raises(SpecError, match="one value per actuator") as info:
        sc.load_model("srspm_electric", overrides={"actuators": {"rotor_inertia": rotors[:5]}})
    assert info.value.key == "actuators.rotor_inertia"
    with pytest.raises(SpecError, match=r"lists of \[5, 6\]") as info:  # lists of two lengths, refused at reading
        sc.load_model("srspm_electric", overrides={"actuators": {"rotor_inertia": rotors[:5],
                                                                 "friction": {"coulomb": coulomb}}})
    assert info.value.key.endswith("actuators")


def test_an_effort_offset_is_a_constant_effort_the_actuators_spend():
    """With ``effort_offset`` o the plant at rest holds its pose under the ideal machine's holding efforts plus
    o (accelerations zero to 1e-9), and under the holding efforts alone accelerates as the machine without
    it does under its holding efforts less o (the plant's right-hand side against the forward dynamics of the
    model without it); the regressor's offset columns carry it; negative values are accepted and a wrong
    length refused by key."""
    from srspm_ctrl.dynamics.regressor import Regressor
    from srspm_ctrl.simulation.plant import plant_of

    offset = np.array([15.0, -10.0, 0.0, 5.0, -20.0, 8.0])
    base = {"transmission": {"type": "screw", "lead": 0.01}, "friction": {"coulomb": 20.0, "viscous": 200.0}}
    ideal = sc.load_model("srspm", {"actuators": base})
    model = sc.load_model("srspm", {"actuators": {**base, "effort_offset": offset.tolist()}})
    np.testing.assert_array_equal(model.actuator_friction(np.zeros(6)), offset)
    plant = plant_of(model)
    x = model.mechanism.home + np.r_[0.03, -0.02, 0.05, 0.02, 0.01, -0.03]
    y0 = plant.initial_state(x, np.zeros(6))
    hold = ideal.inverse_dynamics(x, np.zeros(6), np.zeros(6))
    at_rest = np.asarray(plant.rhs(0.0, y0, plant.inputs(hold + offset)), dtype=float).ravel()
    assert np.max(np.abs(at_rest[plant.layout.slice("xdot")])) <= 1e-9
    pushed = np.asarray(plant.rhs(0.0, y0, plant.inputs(hold)), dtype=float).ravel()[plant.layout.slice("xdot")]
    expected = ideal.forward_dynamics(x, np.zeros(6), hold - offset)
    assert np.max(np.abs(pushed - expected)) <= 1e-9 * np.max(np.abs(expected)) and np.max(np.abs(expected)) > 0.1
    regressor = Regressor(model)
    columns = [j for j, n in enumerate(regressor.names) if n.endswith(".offset")]
    np.testing.assert_array_equal(regressor.values()[columns], offset)
    with pytest.raises(SpecError, match="one value per actuator") as info:
        sc.load_model("srspm", {"actuators": {**base, "effort_offset": offset[:4].tolist()}})
    assert info.value.key == "actuators.effort_offset"


def test_a_transmission_that_does_not_fit_the_mechanism_is_refused_naming_the_file(tmp_path):
    """A gear on the 6-UPS's prismatic legs, in a model file of one's own: the error names that file and the key."""
    import yaml

    from support import REPO

    data = yaml.safe_load((REPO / "models" / "srspm_electric.yaml").read_text())
    data["actuators"]["transmission"] = {"type": "gear", "ratio": 10.0}
    path = tmp_path / "geared.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SpecError, match="screw") as info:
        sc.load_model(path)
    assert info.value.key == "actuators.transmission.type" and "geared.yaml" in str(info.value)
