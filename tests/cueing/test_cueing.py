"""Motion cueing: filters against their transfer functions, cues against closed forms, files and refusals."""

import json

import control
import numpy as np
import pytest

from srspm_ctrl.cli import main
from srspm_ctrl.cueing.cue import cue
from srspm_ctrl.cueing.manoeuvres import MANOEUVRES, manoeuvre
from srspm_ctrl.cueing.metrics import platform_cues
from srspm_ctrl.cueing.telemetry import Telemetry, read_telemetry, write_imu_bag, write_telemetry
from srspm_ctrl.cueing.vestibular import canal, otolith, perceive
from srspm_ctrl.cueing.algorithms import algorithm_from_dict
from srspm_ctrl.cueing.washout import ClassicalWashout
from srspm_ctrl.errors import InputError, LogError

G = 9.81


def _chirp_telemetry(amplitude=0.5, rate=100.0, duration=20.0):
    t = np.arange(0.0, duration, 1.0 / rate)
    chirp = amplitude * np.sin(2 * np.pi * (0.05 + 0.1 * t) * t)
    force = np.column_stack([chirp, -0.7 * chirp, G + 0.3 * chirp])
    omega = np.column_stack([0.2 * chirp, -0.1 * chirp, 0.3 * chirp])
    return Telemetry(t, force, omega, "chirp")


def test_classical_washout_equals_its_transfer_functions_on_a_chirp():
    """Each channel of the washout's motion against python-control's forced_response of its transfer function, to
    1e-9 (the tilt's rate limit out of reach, its arcsine applied to the low-pass's response)."""
    washout = ClassicalWashout(tilt_rate_limit=10.0, tilt_limit=1.5)
    tel = _chirp_telemetry()
    motion = washout.run(tel)
    tfs = washout.transfer_functions()

    def response(tf, u):
        return np.asarray(control.forced_response(tf, tel.t, u).outputs).ravel()

    acceleration = tel.specific_force - [0.0, 0.0, G]
    acceleration -= acceleration[0]
    for j in range(3):
        assert np.abs(motion.position[:, j] - response(tfs["translation"], acceleration[:, j])).max() < 1e-9
        rotation = response(tfs["rotation"], tel.angular_velocity[:, j])
        assert np.abs(motion.angles[:, j] - motion.tilt[:, j] - rotation).max() < 1e-9
    assert np.abs(motion.tilt[:, 0] - np.arcsin(response(tfs["tilt"], tel.specific_force[:, 1]) / G)).max() < 1e-9
    assert np.abs(motion.tilt[:, 1] + np.arcsin(response(tfs["tilt"], tel.specific_force[:, 0]) / G)).max() < 1e-9


def test_the_tilt_respects_its_rate_limit_and_its_limit():
    washout = ClassicalWashout()
    motion = washout.run(manoeuvre("braking"))
    rate = np.abs(np.diff(motion.tilt[:, 1])) / np.diff(motion.t)
    assert rate.max() <= washout.tilt_rate_limit * (1 + 1e-12)
    assert np.abs(motion.tilt).max() <= washout.tilt_limit
    assert np.abs(motion.tilt[:, 1]).max() > np.radians(5.0)  # the braking's sustained force is rendered by tilt


def test_the_vestibular_models_have_their_literature_gains():
    """Otoliths: 0.4 for sustained forces, about 1 in the driving band; canals: nothing for constant rotation, 1 in
    their band; a driver adapted to a constant input perceives it unchanged."""
    oto, scc = otolith(), canal()
    assert abs(control.dcgain(oto) - 0.4) < 1e-12 and abs(control.dcgain(scc)) < 1e-12
    assert abs(abs(oto(0.5j)) - 1.0) < 0.15 and abs(abs(scc(1.0j)) - 1.0) < 0.02
    t = np.linspace(0.0, 10.0, 1001)
    f, w = perceive(t, np.tile([1.0, -2.0, G], (len(t), 1)), np.tile([0.1, 0.0, 0.0], (len(t), 1)))
    assert np.abs(f - 0.4 * np.array([1.0, -2.0, G])).max() < 1e-9 and np.abs(w).max() < 1e-9


def test_the_platforms_cues_at_the_head_equal_their_closed_forms():
    t = np.linspace(0.0, 6.0, 601)
    # a surge sinusoid: f_x = the acceleration, f_z = g
    x = 0.1 * np.sin(2.0 * t) * np.sin(np.pi * t / 6.0) ** 2  # starts and ends at rest (clamped splines)
    rows = np.column_stack([t, x, 0 * t, 1.0 + 0 * t, 0 * t, 0 * t, 0 * t])
    _, f, w = platform_cues(rows)
    accel = np.gradient(np.gradient(x, t), t)
    assert np.abs(f[50:-50, 0] - accel[50:-50]).max() < 2e-3 and np.abs(f[:, 2] - G).max() < 1e-9
    assert np.abs(w).max() < 1e-12
    # a held roll: gravity seen in the platform frame
    rows = np.column_stack([t, 0 * t, 0 * t, 1.0 + 0 * t, 5.0 + 0 * t, 0 * t, 0 * t])
    _, f, _ = platform_cues(rows, head=(0.0, 0.0, 0.8))
    phi = np.radians(5.0)
    assert np.abs(f - [0.0, G * np.sin(phi), G * np.cos(phi)]).max() < 1e-9
    # a steady yaw rate with the head off the axis: the centripetal acceleration
    yaw = np.degrees(0.5 * t)
    rows = np.column_stack([t, 0 * t, 0 * t, 1.0 + 0 * t, 0 * t, 0 * t, yaw])
    _, f, w = platform_cues(rows, head=(0.4, 0.0, 0.0), times=np.linspace(2.0, 4.0, 21))
    assert np.abs(w[:, 2] - 0.5).max() < 1e-6 and np.abs(f[:, 0] + 0.25 * 0.4).max() < 1e-4


def test_the_manoeuvres_do_what_they_say():
    braking = manoeuvre("braking")
    speed = 20.0 + np.concatenate([[0.0], np.cumsum(0.5 * (braking.specific_force[1:, 0]
                                                          + braking.specific_force[:-1, 0]) * np.diff(braking.t))])
    assert abs(speed[-1]) < 0.05 and braking.specific_force[:, 0].min() >= -6.0 - 1e-9
    lane = manoeuvre("lane_change")
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (lane.angular_velocity[1:, 2] + lane.angular_velocity[:-1, 2])
                                               * np.diff(lane.t))])
    lateral = np.sum(20.0 * np.sin(heading[:-1]) * np.diff(lane.t))
    assert abs(lateral - 3.5) < 0.02 and abs(heading[-1]) < 1e-3
    assert abs(np.abs(manoeuvre("slalom").specific_force[:, 1]).max() - 4.0) < 0.05
    take_off = manoeuvre("take_off")
    pitch = -np.sum(take_off.angular_velocity[:-1, 1] * np.diff(take_off.t))
    assert abs(np.degrees(pitch) - 10.0) < 0.05
    assert set(MANOEUVRES) == {"lane_change", "braking", "slalom", "take_off"}
    assert all(manoeuvre(name).name == name for name in MANOEUVRES)  # cueing.json and the figures name it


def test_a_held_telemetry_repeats_its_last_sample_at_its_own_interval():
    """``held(s)``: s more seconds at the telemetry's last interval, every added sample the last one; 0 adds none.
    The cueing's tail (the platform washing out to rest) is this."""
    braking = manoeuvre("braking")
    for seconds in (0.5, 1.0, 4.0):
        held = braking.held(seconds)
        added = len(held.t) - len(braking.t)
        assert added == round(seconds * 100)  # 100 Hz
        assert np.allclose(np.diff(held.t), 0.01) and held.t[-1] == pytest.approx(braking.t[-1] + seconds)
        assert np.all(held.specific_force[-added:] == braking.specific_force[-1])
        assert np.all(held.angular_velocity[-added:] == braking.angular_velocity[-1])
    assert braking.held(0.0) is braking


def test_the_figure_draws_the_perceptions_it_says(tmp_path):
    """``cueing.png``: per axis the vehicle's and the platform's perceived specific force and angular velocity
    (the lines' data are the metrics' series), 1300 x 800 pixels."""
    import struct

    from srspm_ctrl.cueing.cue import plot_cueing

    result = cue("lane_change", {"name": "classical_washout"}, head=(0.0, 0.0, 0.8))
    per = result.metrics["perceived"]
    fig = plot_cueing(result, tmp_path / "cueing.png")
    axes = np.array(fig.axes[:9]).reshape(3, 3)
    for j in range(3):
        vehicle, platform = (line.get_ydata() for line in axes[0, j].get_lines())
        assert np.array_equal(vehicle, per["vehicle_force"][:, j]) and np.array_equal(platform, per["platform_force"][:, j])
        vehicle, platform = (line.get_ydata() for line in axes[1, j].get_lines())
        assert np.allclose(platform, np.degrees(per["platform_rate"][:, j]), rtol=0, atol=1e-12)
    header = (tmp_path / "cueing.png").read_bytes()[:24]
    assert struct.unpack(">II", header[16:24]) == (1300, 800)


def test_telemetry_reads_back_from_csv_parquet_and_an_imu_bag(tmp_path):
    tel = manoeuvre("lane_change")
    for name in ("t.csv", "t.parquet"):
        back = read_telemetry(write_telemetry(tel, tmp_path / name))
        assert np.array_equal(back.t, tel.t) and np.array_equal(back.specific_force, tel.specific_force)
    bag = write_imu_bag(tel, tmp_path / "bag")
    back = read_telemetry(bag)
    assert np.abs(back.t - tel.t).max() < 1e-9 and np.array_equal(back.angular_velocity, tel.angular_velocity)
    with pytest.raises(LogError, match="no topic '/other'"):
        read_telemetry(bag, topic="/other")


@pytest.mark.parametrize("edit,words", [
    (lambda t, f, w: (np.r_[t[:10], t[9], t[11:]], f, w), ["column 't' row 10", "time does not increase"]),
    (lambda t, f, w: (np.r_[t[:50], t[50:] + 1.0], f, w), ["column 't' row 50", "a gap of 1.01 s"]),
    (lambda t, f, w: (t, np.where(np.arange(len(t))[:, None] == 7, np.nan, f), w), ["column 'f_x' row 7",
                                                                                   "not a finite number"]),
])
def test_bad_telemetry_is_refused_naming_the_file_column_and_row(edit, words, tmp_path):
    tel = manoeuvre("braking")
    t, f, w = edit(tel.t.copy(), tel.specific_force.copy(), tel.angular_velocity.copy())
    path = write_telemetry(Telemetry(t, f, w), tmp_path / "bad.csv")
    with pytest.raises(LogError) as info:
        read_telemetry(path)
    for word in [str(path), *words]:
        assert word in str(info.value), (word, str(info.value))


def test_unstable_settings_and_a_head_off_the_platform_are_refused_by_name():
    with pytest.raises(InputError, match=r"algorithm\.translation_damping.*not a stable filter"):
        algorithm_from_dict({"name": "classical_washout", "translation_damping": -0.1})
    with pytest.raises(InputError, match=r"algorithm\.gain': not a setting of classical_washout"):
        algorithm_from_dict({"gain": 2.0})
    with pytest.raises(InputError, match=r"unknown cueing algorithm 'fancy'"):
        algorithm_from_dict({"name": "fancy"})
    with pytest.raises(InputError, match=r"argument 'head'.*within 2 m"):
        cue("braking", head=(0.0, 0.0, 2.5))


def test_the_command_line_cues_a_manoeuvre_and_checks_the_machines_limits(tmp_path, capsys):
    out = tmp_path / "cue"
    assert main(["cue", "lane_change", "--model", "srspm", "--head", "0", "0", "0.8", "--out", str(out),
                 "--no-plots"]) == 0
    summary = json.loads((out / "cueing.json").read_text())
    for key in ("perceived_error_rms", "false_cues", "limit_margins", "correlation", "workspace_used"):
        assert key in summary
    assert summary["within_limits"] and summary["limit_margins"]["stroke"]["margin"] > 0
    rows = np.loadtxt(out / "motion.csv", delimiter=",", skiprows=1)
    assert rows.shape[1] == 7 and abs(rows[-1, 0] - summary["duration_s"]) < 0.05
    capsys.readouterr()
    assert main(["cue", "lane_change", "--model", "srspm", "--algorithm", "fancy", "--out", str(tmp_path / "x")]) == 2
    assert "--algorithm" in capsys.readouterr().err


def test_the_optimal_washouts_gain_solves_its_riccati_equation_and_its_loop_is_stable():
    """python-control's LQR gain against SciPy's Riccati solution of the same problem (an independent solver), and
    every channel's closed loop (the washout filter) stable."""
    import scipy.linalg

    from srspm_ctrl.cueing.optimal import OptimalWashout, channel_design

    for kind in ("surge", "sway", "heave", "yaw"):
        d = channel_design(kind, OptimalWashout())
        p = scipy.linalg.solve_continuous_are(d["A"], d["B"], d["Q"], d["R"])
        k = np.linalg.solve(d["R"], d["B"].T @ p)
        assert np.abs(k - d["K"]).max() <= 1e-6 * max(1.0, np.abs(k).max()), kind
        m = d["n_inputs"]
        closed = (d["A"] - d["B"] @ d["K"])[m:, m:]
        assert np.linalg.eigvals(closed).real.max() < 0, kind


def test_the_optimal_washout_is_a_linear_filter_and_beats_the_classical_on_rotation():
    from srspm_ctrl.cueing.optimal import OptimalWashout

    tel = _chirp_telemetry(amplitude=0.2)
    tel.specific_force[:, 2] = G  # no heave, so that the input is the chirp alone
    double = Telemetry(tel.t, 2 * (tel.specific_force - [0, 0, G]) + [0, 0, G], 2 * tel.angular_velocity)
    one, two = OptimalWashout().run(tel), OptimalWashout().run(double)
    assert np.abs(two.position - 2 * one.position).max() < 1e-12 and np.abs(two.angles - 2 * one.angles).max() < 1e-12
    for name in MANOEUVRES:
        errors = {algo: cue(name, {"name": algo}, neutral=(0, 0, 1.1), head=(0, 0, 0.8)).metrics["perceived_error_rms"]
                  for algo in ("classical_washout", "optimal_washout")}
        assert errors["optimal_washout"]["total_angular_velocity"] < errors["classical_washout"]["total_angular_velocity"]


def test_mpc_cueing_stays_within_the_exact_models_limits_and_beats_the_classical_on_the_lane_change():
    """The MPC's motion checked through the exact model (every pose margin along it, densely sampled: none
    negative), on the SRSPM, with its strokes narrowed so that they bind; its perceived specific-force error at
    least 30 % below the classical washout's on the lane change."""
    import srspm_ctrl as sc
    from srspm_ctrl.analysis.margins import limit_margins
    from srspm_ctrl.trajectories.waypoints import waypoints

    model = sc.load_model("srspm", overrides={"limits": {"actuator": [0.9, 1.35]}})
    mpc = cue("lane_change", {"name": "mpc_cueing"}, head=(0.0, 0.0, 0.8), model=model)
    classical = cue("lane_change", {"name": "classical_washout"}, head=(0.0, 0.0, 0.8), model=model)
    margins = limit_margins(model, waypoints(mpc.rows), mpc.telemetry.duration, rate=200.0)
    assert all(entry["margin"] >= 0 for entry in margins.values()), margins
    assert margins["stroke"]["margin"] < 0.05  # the narrowed strokes bind
    assert (mpc.metrics["perceived_error_rms"]["total_specific_force"]
            <= 0.7 * classical.metrics["perceived_error_rms"]["total_specific_force"])
    assert mpc.motion.info["qps"] == len(mpc.telemetry.t)
    with pytest.raises(InputError, match="plans within a model's limits"):
        cue("lane_change", {"name": "mpc_cueing"})


def test_the_head_comes_from_the_model_file_unless_it_is_given():
    import srspm_ctrl as sc

    model = sc.load_model("srspm", overrides={"cueing": {"head": [0.1, 0.0, 0.8]}})
    from_file = cue("lane_change", model=model)
    given = cue("lane_change", head=(0.1, 0.0, 0.8), model=sc.load_model("srspm"))
    assert from_file.head.tolist() == [0.1, 0.0, 0.8]
    assert np.array_equal(from_file.platform_force, given.platform_force)
    assert cue("lane_change", model=sc.load_model("srspm")).head.tolist() == [0.0, 0.0, 0.0]


def test_false_cues_count_the_time_a_mirrored_or_an_unasked_cue_is_felt():
    """A platform whose specific force is the vehicle's mirrored (x) is felt opposite exactly while both perceptions
    exceed the 0.17 m/s^2 threshold (the models are linear: the platform's perceived deviation is the vehicle's
    negated), and a cue the vehicle never gives (y) is spurious for as long as it is felt."""
    from srspm_ctrl.cueing.metrics import cueing_metrics

    tel = manoeuvre("braking").resampled(50.0)
    vehicle = tel.specific_force
    platform = vehicle.copy()
    platform[:, 0] = -vehicle[:, 0]
    platform[:, 1] = np.where(tel.t > 2.0, 1.0, 0.0)  # a 1 m/s^2 sideways step the car never makes
    m = cueing_metrics(tel.t, vehicle, tel.angular_velocity, platform, tel.angular_velocity)
    vf, pf = m["perceived"]["vehicle_force"], m["perceived"]["platform_force"]
    felt_x = np.abs(vf[:, 0] - vf[0, 0]) > 0.17
    dt = tel.t[1] - tel.t[0]
    assert np.isclose(m["false_cues"]["specific_force"]["opposite_s"][0], felt_x.sum() * dt)
    assert m["false_cues"]["specific_force"]["spurious_s"][0] == 0.0 and felt_x.sum() > 100
    felt_y = np.abs(pf[:, 1] - pf[0, 1]) > 0.17
    assert np.isclose(m["false_cues"]["specific_force"]["spurious_s"][1], felt_y.sum() * dt) and felt_y.sum() > 50
    assert m["false_cues"]["angular_velocity"]["opposite_s"] == [0.0, 0.0, 0.0]


def test_the_perceived_motion_error_counts_every_axis_in_its_own_threshold():
    """``in_thresholds`` squared is the sum over both senses and the three axes of each axis's RMS error over
    its threshold, squared (the mean of a sum is the sum of the means); an error on one axis alone is that
    axis's RMS in its threshold; the vehicle against itself is 0."""
    from srspm_ctrl.cueing.metrics import cueing_metrics
    from srspm_ctrl.cueing.vestibular import THRESHOLDS

    tel = manoeuvre("slalom").resampled(50.0)
    same = cueing_metrics(tel.t, tel.specific_force, tel.angular_velocity, tel.specific_force, tel.angular_velocity)
    assert same["perceived_error_rms"]["in_thresholds"] == 0.0
    rng = np.random.default_rng(3)
    platform = tel.specific_force + rng.normal(0, 0.3, tel.specific_force.shape)
    rates = tel.angular_velocity + rng.normal(0, 0.05, tel.angular_velocity.shape)
    e = cueing_metrics(tel.t, tel.specific_force, tel.angular_velocity, platform, rates)["perceived_error_rms"]
    by_axis = (np.sum((np.array(e["specific_force"]) / THRESHOLDS["specific_force"]) ** 2)
               + np.sum((np.array(e["angular_velocity"]) / THRESHOLDS["angular_velocity"]) ** 2))
    assert e["in_thresholds"] ** 2 == pytest.approx(by_axis, rel=1e-12)
    # an error on one axis alone (a sideways step of one threshold, perceived through the otoliths): the RMS of
    # that axis's perceived error in its threshold, from the perceptions themselves
    t = np.arange(0.0, 120.0, 0.05)
    vehicle = np.tile([0.0, 0.0, G], (len(t), 1))
    step = vehicle.copy()
    step[:, 1] = THRESHOLDS["specific_force"][1]
    m = cueing_metrics(t, vehicle, np.zeros((len(t), 3)), step, np.zeros((len(t), 3)))
    pf = m["perceived"]["platform_force"][:, 1] - m["perceived"]["vehicle_force"][:, 1]
    late = np.sqrt(np.mean((pf / THRESHOLDS["specific_force"][1]) ** 2))
    assert m["perceived_error_rms"]["in_thresholds"] == pytest.approx(late, rel=1e-12)


def test_the_classical_washout_tuned_is_the_best_setting_within_the_budget():
    """``tune_classical`` on a small grid against every setting of it run by hand: the one it keeps has the lowest
    perceived-motion error of those within the displacement and angle budget (the tilt allowed the whole angle
    budget), and none outside is kept."""
    from srspm_ctrl.cueing.tuning import tune_classical

    grid = {"scale_force": (0.5, 1.0), "translation_frequency": (1.2, 2.5)}
    tel = manoeuvre("lane_change")
    best, info = tune_classical(tel, displacement=0.25, angle=0.2, head=(0, 0, 0.8), grid=grid)
    by_hand = []
    for scale in grid["scale_force"]:
        for frequency in grid["translation_frequency"]:
            washout = ClassicalWashout(scale_force=scale, translation_frequency=frequency, tilt_limit=0.2)
            run = cue(tel, washout, head=(0, 0, 0.8))
            if np.abs(run.motion.position).max() <= 0.25 and np.abs(run.motion.angles).max() <= 0.2:
                by_hand.append((run.metrics["perceived_error_rms"]["in_thresholds"], scale, frequency))
    assert info["tried"] == 4 and info["fitting"] == len(by_hand) and 0 < len(by_hand) < 4, by_hand
    error, scale, frequency = min(by_hand)
    assert info["settings"] == {"scale_force": scale, "translation_frequency": frequency, "tilt_limit": 0.2}
    assert best.metrics["perceived_error_rms"]["in_thresholds"] == error
    # a budget beyond any tilt a platform should hold: the tilt limit stops at TILT_CEILING (60 deg)
    _, wide = tune_classical(tel, displacement=10.0, angle=2.0, head=(0, 0, 0.8), grid={"scale_force": (0.5,)})
    assert wide["settings"]["tilt_limit"] == pytest.approx(np.radians(60.0), rel=1e-12)


def test_the_linearisation_points_move_on_by_one_period_on_either_grid():
    """Each period's margins are linearised about the last plan moved on by one cueing period (not by one of the
    grid's steps): on a uniform and on a geometric grid the points are the plan interpolated at its grid's times
    plus the period, held at the last pose beyond the horizon."""
    from srspm_ctrl.cueing.mpc import MPCCueing

    dt = 0.01
    for algorithm in (MPCCueing(steps=20), MPCCueing(steps=16, first_step=0.04)):
        grid = np.cumsum(algorithm.durations())
        slopes = np.array([1.0, -2.0, 0.5, 0.1, -0.3, 0.2])
        plan = (grid[:, None] * slopes[None, :]).ravel()  # poses linear in time along the plan
        moved = MPCCueing._shifted(plan, grid, dt).reshape(-1, 6)
        expected = np.minimum(grid + dt, grid[-1])[:, None] * slopes[None, :]
        assert np.allclose(moved, expected, rtol=0, atol=1e-15)
        assert not np.allclose(moved[:-1], plan.reshape(-1, 6)[1:])  # not the plan's next step


def test_mpc_cueing_plans_the_6rss_braking_at_100_hz_within_its_period():
    """The 6-RSS's braking cued at 100 Hz with the defaults (4 s, 20 steps, the singularity constraints): every
    period has a plan within the linearised margins (with the points moved on by a grid step instead, the QP
    found none at 2.95 s) and the margins' linearisation is compiled code wherever a C compiler is found."""
    import srspm_ctrl as sc
    from srspm_ctrl.build.codegen import default_options, find_compiler
    from srspm_ctrl.cueing.mpc import margins_function

    model = sc.load_model("rss6")
    run = cue("braking", {"name": "mpc_cueing"}, model=model, rate=100.0)
    assert run.motion.info["qps"] == len(run.motion.t) and run.motion.info["period_s"] == pytest.approx(0.01)
    function = margins_function(model)
    assert function.size_out(1) == (function.size1_out(0), 6)
    assert function.is_a("External") == (find_compiler() is not None and default_options().mode != "off")


def test_a_grid_that_starts_fine_holds_the_limits_where_a_uniform_one_steps_over_them():
    """``first_step``: the grid's steps grow geometrically from it and fill the horizon; on the 6-RSS's braking with
    16 steps over 4 s the uniform grid (0.25 s) lets the gain-type singularity measure dip below its threshold
    between two steps (measured 5.9e-4 below, every margin densely along the motion), a grid starting at 0.04 s
    holds every margin (measured 1.2e-4 above)."""
    import srspm_ctrl as sc
    from srspm_ctrl.analysis.margins import limit_margins
    from srspm_ctrl.cueing.mpc import MPCCueing
    from srspm_ctrl.trajectories.waypoints import waypoints

    fine = MPCCueing(steps=16, first_step=0.04)
    d = fine.durations()
    assert d.sum() == pytest.approx(4.0, rel=1e-12) and d[0] == pytest.approx(0.04, rel=1e-9)
    assert np.allclose(d[1:] / d[:-1], d[1] / d[0], rtol=1e-9) and d[1] > d[0]
    assert np.all(MPCCueing(steps=16).durations() == 0.25)
    with pytest.raises(InputError) as info:
        MPCCueing(steps=16, first_step=0.3)
    assert info.value.argument == "algorithm.first_step"
    model = sc.load_model("rss6")
    lowest = {}
    for name, settings in (("uniform", {"steps": 16}), ("fine", {"steps": 16, "first_step": 0.04})):
        run = cue("braking", {"name": "mpc_cueing", **settings}, head=(0.0, 0.0, 0.8), model=model)
        margins = limit_margins(model, waypoints(run.rows), run.telemetry.duration, rate=200.0)
        lowest[name] = min(entry["margin"] for entry in margins.values())
    assert lowest["uniform"] < -1e-4 and lowest["fine"] >= 0.0, lowest
