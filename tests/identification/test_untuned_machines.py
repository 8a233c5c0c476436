"""Identification on machines it was not tuned to: the truth inside the reported uncertainty, held-out efforts
predicted, a friction law outside the model class flagged.

The machines (synthetic.UNTUNED) differ from their nominal models as a user's do: a cabin 57-85 % heavier than
the nominal one with its centre of mass off-centre and up to 0.35 m from the platform's, worn seals (Coulomb
and viscous friction 25-125 % above the catalogue's), heavier rotors, a Stribeck peak of 10 or 20 mm/s or
none, 0.3-2 um of noise on the leg lengths, a 1 um encoder. Their logs are the drives' commanded efforts (the
current loop inverted) at 1 kHz over 20 s of a random Fourier motion. The default suite runs one log of each
machine; ``-m slow`` three seeds of each.

Measured (three seeds each, 2026-12-24): the truth within 3 standard deviations for 96.4-100 % of the base
parameters of every log; held-out effort error 0.13-1.43 % RMS; identification 2-4 s a log.
"""

import numpy as np
import pytest

import srspm_ctrl as sc
from srspm_ctrl.dynamics.regressor import Regressor
from srspm_ctrl.identification.estimation import identify
from srspm_ctrl.identification.logs import Log
from srspm_ctrl.identification.noise import position_noise
from synthetic import UNTUNED, untuned_logs


def _coverage(name, seed):
    nominal, machine, log, held = untuned_logs(name, seed)
    result = identify(log, nominal, validate=held, plots=False)
    truth = result.base.combination @ Regressor(machine).values()
    inside = np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std
    return result, inside


@pytest.mark.parametrize("name", sorted(UNTUNED))
def test_the_truth_lies_within_the_reported_uncertainty(name):
    result, inside = _coverage(name, 0)
    assert inside.mean() >= 0.95, result.base.describe(3)[int(np.argmin(inside))]  # measured 96.4-100 %
    assert result.report["validation"]["torque_rms_error_pct"] <= 2.0  # measured 0.13-1.43 %
    assert not result.report["lack_of_fit"]["flag"], result.report["lack_of_fit"]["message"]
    assert result.report["noise_compensation"]
    stribeck = result.report["stribeck"]  # the slowest peak the log shows is the slowest velocity scored
    scored = [float(k) for k in stribeck["hold_out_scores_pct"] if k != "none"]
    assert stribeck["slowest_visible"] == pytest.approx(min(scored), rel=1e-3) and not stribeck["at_visible_edge"]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
@pytest.mark.parametrize("name", sorted(UNTUNED))
def test_the_truth_lies_within_the_reported_uncertainty_for_other_seeds(name, seed):
    result, inside = _coverage(name, seed)
    assert inside.mean() >= 0.95
    assert result.report["validation"]["torque_rms_error_pct"] <= 2.0


def test_the_plain_estimate_claims_a_precision_it_does_not_have():
    """Without the noise's bias removed the same log puts the truth outside 3 sigma for a third of the base
    parameters (measured 64 % inside): what the compensation is for."""
    nominal, machine, log, _ = untuned_logs("heavy_cabin_stribeck", 0)
    truth = None
    inside = {}
    for compensate in (False, True):
        result = identify(log, nominal, plots=False, noise_compensation=compensate)
        truth = result.base.combination @ Regressor(machine).values() if truth is None else truth
        inside[compensate] = np.mean(np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std)
    assert inside[False] < 0.8 and inside[True] >= 0.95, inside


def test_a_machine_in_the_model_class_is_its_own_pseudo_truth_and_one_outside_is_not():
    """``in_model_class``: the machine's noise-free efforts projected on the fit's rows and columns. For a
    machine the class holds it is the truth's base parameters (measured to 6e-13 sigma); with the Stribeck
    velocity forced to 4x the machine's, the peak amplitudes' truth is no longer the class's, 15 % of the
    estimates miss the raw truth by more than 3 sigma, none misses the class's."""
    for name, options in (("light_cabin_no_peak", {}), ("heavy_cabin_stribeck", {"stribeck_velocity": 0.08})):
        nominal, machine, log, _ = untuned_logs(name, 0)
        result = identify(log, nominal, plots=False, **options)
        truth = result.base.combination @ Regressor(machine).values()
        in_class = result.in_model_class(machine)
        raw = np.mean(np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std)
        held = np.mean(np.abs(result.beta["estimate"] - in_class) <= 3 * result.beta_std)
        if not options:
            assert np.max(np.abs(in_class - truth) / result.beta_std) < 1e-6
        else:
            assert raw < 0.9 and held >= 0.95, (raw, held)  # measured 84.8 % and 100 %


def test_a_best_peak_at_the_slowest_velocity_the_log_sees_is_said_and_left_undetermined():
    from srspm_ctrl.identification.friction import StribeckChoice

    edge = StribeckChoice(0.11, {0.0: 1.0, 0.08: 0.90, 0.113: 0.91, 0.16: 0.95}, slowest_visible=0.08)
    inside = StribeckChoice(0.11, {0.0: 1.0, 0.08: 0.95, 0.113: 0.90, 0.16: 0.93}, slowest_visible=0.08)
    given = StribeckChoice(0.02, {}, given=True)
    assert edge.at_visible_edge and "the slowest this log can see (0.08)" in edge.report()["message"]
    assert not inside.at_visible_edge and inside.message() is None and not given.at_visible_edge


def test_a_friction_law_outside_the_model_class_is_flagged_in_words():
    nominal, _, log, _ = untuned_logs("heavy_cabin_stribeck", 0)
    rate = np.gradient(log.theta, log.t, axis=0)
    drag = Log(log.t, log.theta, effort=log.effort + 500.0 * rate * np.abs(rate), source="drag.csv", kind="csv")
    report = identify(drag, nominal, plots=False).report["lack_of_fit"]
    assert report["flag"] and "actuator 3" in report["message"], report["message"]  # measured 16 % of its residual
    assert "friction the model class does not hold" in report["message"]


def test_the_positions_noise_is_measured_from_the_log():
    """White noise and an encoder's steps on a smooth motion: the level the compensation draws again."""
    t = np.arange(0.0, 10.0, 1e-3)
    smooth = 1.2 + 0.1 * np.sin(2 * np.pi * 0.3 * t)[:, None] * np.ones((1, 2))
    rng = np.random.default_rng(0)
    noisy = smooth + np.array([1e-6, 3e-7]) * rng.standard_normal(smooth.shape)
    noisy[:, 1] = 1e-6 * np.round(noisy[:, 1] / 1e-6)  # a 1 um encoder on the second
    expected = np.array([1e-6, np.hypot(3e-7, 1e-6 / np.sqrt(12))])
    found = position_noise(Log(t, noisy, effort=np.zeros_like(noisy)))
    assert np.all(np.abs(found / expected - 1) < 0.05), found / expected


@pytest.fixture(scope="module")
def closed_loop_run(tmp_path_factory):
    """The shipped excitation run on a machine that is not the catalogue's, 1 um of noise on its sensors."""
    import srspm_ctrl as sc

    machine = {"bodies": {"platform": {"mass": 12.0, "com": [0.05, -0.03, 0.08],
                                       "inertia": [1.9, 0.03, -0.02, 2.0, 0.04, 3.1]}},
               "actuators": {"rotor_inertia": 1.6e-4, "friction": {"coulomb": 28.0, "static": 36.0,
                                                                    "viscous": 260.0}}}
    spec = sc.load_scenario("excitation_electric").with_changes(
        {"plant.model_overrides": machine, "plant.noise_std": 1e-6, "outputs.plots": False})
    folder = tmp_path_factory.mktemp("closed_loop") / "run"
    sc.run_scenario(spec, progress=False).save(folder)
    nominal = sc.load_model("srspm_electric")
    return nominal, sc.load_model(nominal.spec.with_overrides(machine)), folder


def test_idim_iv_simulates_the_loop_that_made_the_log_and_converges(closed_loop_run):
    """Instruments from the identified model in the run's own loop (its scenario file found from the run
    folder): converged, and the truth within the reported 3 sigma (measured 100 % of 106, as for the weighted
    least squares on this log)."""
    nominal, machine, folder = closed_loop_run
    lines = []
    result = identify(folder, nominal, plots=False, estimator="idim_iv", progress=lines.append)
    report = result.report["instrumental"]
    assert report["converged"] and report["iterations"] >= 2 and report["scenario"].endswith("excitation_electric.yaml")
    assert any(line.startswith("IDIM-IV iteration 1:") for line in lines)
    truth = result.base.combination @ Regressor(machine).values()
    inside = np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std
    assert inside.mean() >= 0.95, inside.mean()


def test_didim_matches_the_simulated_loop_to_the_measured_efforts(closed_loop_run):
    """The output error: the identified model simulated in the run's loop, its efforts against the log's.
    Converged, the truth within the reported 3 sigma (measured 100 % of 106)."""
    nominal, machine, folder = closed_loop_run
    lines = []
    result = identify(folder, nominal, plots=False, estimator="didim", progress=lines.append)
    report = result.report["instrumental"]
    assert result.report["estimator"] == "didim" and report["converged"], report
    assert any(line.startswith("DIDIM iteration 1:") for line in lines)
    truth = result.base.combination @ Regressor(machine).values()
    inside = np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std
    assert inside.mean() >= 0.95, inside.mean()


def test_positions_logged_off_bias_the_inverse_model_not_the_output_error(closed_loop_run):
    """The run's positions logged 5 mm long on one leg (a logger's calibration; the loop never saw it): IDIM-IV's
    regressor is the logged motion's, so its estimate leaves the truth; DIDIM's is the simulated motion's against
    the logged efforts, so it keeps it (measured within 3 sigma: 65 % for IDIM-IV, as for least squares, 100 %
    for DIDIM; with the offset at 0.5 mm the estimates move by 0.9 and 0.08 sigma)."""
    from srspm_ctrl.identification.logs import read_log

    nominal, machine, folder = closed_loop_run
    run = read_log(folder, 6)
    shifted = run.theta.copy()
    shifted[:, 2] += 5e-3
    log = Log(run.t, shifted, effort=run.effort, source="log.csv", kind="csv")
    inside = {}
    for estimator in ("idim_iv", "didim"):
        result = identify(log, nominal, plots=False, estimator=estimator, scenario="excitation_electric")
        truth = result.base.combination @ Regressor(machine).values()
        inside[estimator] = float(np.mean(np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std))
    assert inside["idim_iv"] < 0.85 and inside["didim"] >= 0.95, inside


def test_idim_iv_without_the_loop_is_refused_before_the_work(closed_loop_run):
    from srspm_ctrl.errors import LogError
    from srspm_ctrl.identification.logs import read_log

    nominal, _, folder = closed_loop_run
    run = read_log(folder, 6)
    table = Log(run.t, run.theta, effort=run.effort, source="log.csv", kind="csv")  # the same log, as a table
    with pytest.raises(LogError, match="give the scenario it was taken with") as info:
        identify(table, nominal, plots=False, estimator="idim_iv", progress=pytest.fail)
    assert info.value.file == "log.csv"


def test_bounds_a_user_states_are_held_and_said_when_the_log_pushes_on_them():
    """Bounds the machine satisfies change nothing; bounds it does not are held, named as active, and cost
    the held-out prediction (measured 0.18 % without, 2.79 % with the cabin held under 230 kg and its
    centre of mass under 0.3 m; the truth 235 kg at 0.35 m)."""
    nominal, _, log, held = untuned_logs("heavy_cabin_stribeck", 0)
    k = nominal.parameter_names().index("platform.mass")
    free = identify(log, nominal, validate=held, plots=False)
    loose = identify(log, nominal, validate=held, plots=False, bounds={"platform": {"mass": [220.0, 250.0]}})
    assert loose.report["bounds_active"] == [] and abs(loose.parameters[k] - free.parameters[k]) < 1e-3
    tight = identify(log, nominal, validate=held, plots=False,
                     bounds={"platform": {"mass": [200.0, 230.0], "com_max": [0.1, 0.1, 0.3]}})
    mass, com = tight.parameters[k], tight.parameters[k + 1:k + 4] / tight.parameters[k]
    assert mass <= 230.0 + 1e-6 and np.all(com <= np.array([0.1, 0.1, 0.3]) + 1e-6)
    assert tight.report["bounds_active"] == ["platform.mass <= 230", "platform.com_z <= 0.3"]
    assert tight.report["validation"]["torque_rms_error_pct"] > 5 * free.report["validation"]["torque_rms_error_pct"]


def test_the_ellipsoid_condition_is_the_mass_outside_it_integrated():
    """``a @ p`` of point masses equals ``sum m (1 - (r - c)' S^-1 (r - c))`` computed point by point: positive
    for masses all inside, negative for one far enough outside; the parameters built from the points by hand
    (first moments, inertia about the origin)."""
    from srspm_ctrl.identification.consistency import ellipsoid_row

    rng = np.random.default_rng(4)
    center, semi = np.array([0.1, -0.05, 0.3]), np.array([0.4, 0.25, 0.15])
    for outside in (False, True):
        unit = rng.normal(size=(40, 3))
        unit *= (rng.uniform(0, 1, 40) ** (1 / 3) / np.linalg.norm(unit, axis=1))[:, None]
        points = center + semi * unit
        if outside:
            points[0] = center + np.array([0.0, 0.0, 0.6])
        masses = rng.uniform(0.1, 2.0, 40)
        inertia = sum(m * (r @ r * np.eye(3) - np.outer(r, r)) for m, r in zip(masses, points))
        p = np.concatenate([[masses.sum()], masses @ points, inertia[np.triu_indices(3)]])
        by_hand = sum(m * (1 - np.sum(((r - center) / semi) ** 2)) for m, r in zip(masses, points))
        assert ellipsoid_row(center, semi) @ p == pytest.approx(by_hand, rel=1e-12)
        assert (by_hand < 0) == outside


def test_a_bounding_ellipsoid_is_held_and_said_when_the_log_pushes_on_it():
    """The heavy cabin (its centre of mass 0.35 m up) held inside a sphere of 0.3 m about the platform's origin:
    all its mass inside (so the centre of mass too), named as active, the price in the held-out error; a sphere
    of 1 m changes nothing."""
    from srspm_ctrl.identification.consistency import ellipsoid_row

    nominal, _, log, held = untuned_logs("heavy_cabin_stribeck", 0)
    k = nominal.parameter_names().index("platform.mass")
    free = identify(log, nominal, validate=held, plots=False)
    loose = identify(log, nominal, validate=held, plots=False,
                     bounds={"platform": {"ellipsoid": {"center": [0, 0, 0], "semi_axes": [1.0, 1.0, 1.0]}}})
    assert loose.report["bounds_active"] == [] and abs(loose.parameters[k] - free.parameters[k]) < 1e-3
    sphere = {"center": [0.0, 0.0, 0.0], "semi_axes": [0.3, 0.3, 0.3]}
    tight = identify(log, nominal, validate=held, plots=False, bounds={"platform": {"ellipsoid": sphere}})
    body = tight.parameters[k:k + 10]
    assert ellipsoid_row(sphere["center"], sphere["semi_axes"]) @ body >= -1e-6 * body[0]
    assert np.linalg.norm(body[1:4] / body[0]) <= 0.3 + 1e-6
    assert tight.report["bounds_active"] == ["platform on its bounding ellipsoid (some of its mass at the surface)"]
    assert tight.report["validation"]["torque_rms_error_pct"] > 3 * free.report["validation"]["torque_rms_error_pct"]


@pytest.mark.parametrize("bounds, argument", [
    ({"platfrom": {"mass": [1.0, 2.0]}}, "bounds.platfrom"), ({"platform": {"mass": [2.0, 1.0]}}, "bounds.platform.mass"),
    ({"platform": {"com_min": [0.0, 0.0]}}, "bounds.platform.com_min"), ({"platform": {"size": 1}}, "bounds.platform"),
    ({"platform": {"ellipsoid": {"center": [0, 0, 0]}}}, "bounds.platform.ellipsoid"),
    ({"platform": {"ellipsoid": {"center": [0, 0], "semi_axes": [1, 1, 1]}}}, "bounds.platform.ellipsoid.center"),
    ({"platform": {"ellipsoid": {"center": [0, 0, 0], "semi_axes": [1, 0, 1]}}}, "bounds.platform.ellipsoid.semi_axes"),
])
def test_bad_bounds_are_refused_naming_the_body_and_key_before_the_log_is_read(bounds, argument, tmp_path):
    from srspm_ctrl.errors import InputError

    with pytest.raises(InputError) as info:
        identify(tmp_path / "no such log", "srspm_electric", bounds=bounds)
    assert info.value.argument == argument


def test_identified_yaml_keeps_each_actuators_own_numbers(tmp_path):
    """The model file takes one value per actuator; the comment block repeats each actuator's estimate, the
    report's numbers (the rotor on the motor side: J = reflected / G^2), and marks those the log does not
    determine: this slow random motion leaves the rotors undetermined (relative standard deviations
    of 460 % and more), the viscous friction within 1.5 % of the truth on every leg."""
    import yaml

    from srspm_ctrl.identification.estimation import PER_ACTUATOR_HEADER

    nominal, _, log, _ = untuned_logs("light_cabin_no_peak", 0)
    result = identify(log, nominal, out_dir=tmp_path / "id", plots=False)
    text = (tmp_path / "id" / "identified.yaml").read_text()
    assert any(line.startswith(PER_ACTUATOR_HEADER) for line in text.splitlines())
    rows = {line[4:].split(" ")[0]: line.rsplit(": ", 1)[1].split(", ")
            for line in text.splitlines() if line.startswith("#   ")}
    assert "static" not in rows  # no peak found: none written
    report = result.report["actuators"]
    rotor = np.array([float(v.rstrip("*")) for v in rows["rotor_inertia"]])
    np.testing.assert_allclose(rotor, np.array(report["rotor_inertia"]) / nominal.actuation.gain ** 2, rtol=1e-5)
    assert all(v.endswith("*") for v in rows["rotor_inertia"])
    assert not any(v.endswith("*") for v in rows["viscous"])
    viscous = np.array([float(v) for v in rows["viscous"]])
    assert np.all(np.abs(viscous / 300.0 - 1) < 0.02), viscous  # the truth: 300 N s/m on every leg (measured 1.5 %)
    section = yaml.safe_load(text)["actuators"]
    np.testing.assert_allclose(section["friction"]["viscous"], viscous, rtol=1e-5)
    np.testing.assert_allclose(section["rotor_inertia"], rotor, rtol=1e-5)
    reloaded = sc.load_model(tmp_path / "id" / "identified.yaml")  # a model with per-actuator numbers, used as is
    np.testing.assert_allclose(reloaded.reflected_inertia(), np.array(report["rotor_inertia"]), rtol=1e-5)


def test_the_written_model_makes_the_efforts_the_identified_parameters_make(tmp_path):
    """identified.yaml, loaded, is the estimate: its inverse dynamics and friction along the held-out motion
    equal the regressor times the identified parameters (to 1e-9 of the efforts), the actuators' effort offsets
    included (a machine whose actuators spend 15, -10, 0, 5, -20 and 8 N whatever their motion). Before the
    model file had the offsets the fit's offsets were dropped from it: up to 80 N per actuator on this log,
    where they trade with the gravity terms (each offset alone is undetermined: 100-500 N standard deviations)."""
    from synthetic import newcomer, random_excitation, synthetic_log

    offset = [15.0, -10.0, 0.0, 5.0, -20.0, 8.0]
    arguments, noise, _ = UNTUNED["light_cabin_no_peak"]
    nominal, machine = newcomer(**arguments)
    machine = sc.load_model(machine.spec.with_overrides({"actuators": {"effort_offset": offset}}))
    log = synthetic_log(machine, random_excitation(nominal, seed=11, duration=20.0), rate=1000.0, noise=noise,
                        seed=3)[0]
    result = identify(log, nominal, out_dir=tmp_path / "id", plots=False)
    identified = sc.load_model(tmp_path / "id" / "identified.yaml")
    held = random_excitation(nominal, seed=12, duration=20.0)
    x, xd, xdd = held.sample(np.linspace(0.5, 19.5, 40))
    from srspm_ctrl.identification.friction import with_stribeck

    regressor = Regressor(nominal)
    velocity = result.report["stribeck"]["velocity"]  # the model class's peak (none found on this machine)
    for k in range(len(x)):
        thetadot = np.asarray(nominal.task_functions["actuator_jacobian"](x[k]), dtype=float) @ xd[k]
        made = identified.inverse_dynamics(x[k], xd[k], xdd[k]) + identified.actuator_friction(thetadot)
        fitted = with_stribeck(regressor, regressor(x[k], xd[k], xdd[k]), thetadot[None, :], velocity) @ result.parameters
        assert np.max(np.abs(made - fitted)) <= 1e-9 * np.max(np.abs(fitted)), k
    columns = [j for j, n in enumerate(regressor.names) if n.endswith(".offset")]
    np.testing.assert_allclose(identified.actuator_friction(np.zeros(6)), result.parameters[columns], rtol=1e-12)
