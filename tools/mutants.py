"""Mutation check: break the code on purpose, one defect at a time, and show that the suite fails for each.

    python tools/mutants.py [--only NAME ...] [--json FILE] [--jobs N]

Each mutant is one source edit in a copy of the project (the working tree is never touched). A
mutant is killed when a test of the default suite fails on it. The tests named for it run first
(the quick way to a failure); a mutant they do not kill is run against the whole default suite,
and only one that survives that counts as surviving. Before any mutant, the named tests of every
mutant must pass on an unmutated copy (the baseline), so a kill is the defect's doing.

The script prints one line per mutant (killed or SURVIVED, by which tests, in how many seconds)
and exits 1 if the baseline fails or any mutant survives. ``.ci/run`` runs it after the test
suite; ``tests/test_mutants.py`` runs it under the ``slow`` marker.
"""

import argparse
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# name: (file, original text, mutated text, tests that must catch it, what the defect is)
MUTANTS = {
    "coriolis": (
        "srspm_ctrl/dynamics/lagrangian.py",
        "inertia @ ca.jtimes(w, state, rates) + ca.cross(w, inertia @ w))",
        "inertia @ ca.jtimes(w, state, rates) + 2 * ca.cross(w, inertia @ w))",
        ["tests/mechanisms/test_mechanisms.py::test_forward_dynamics_matches_pinocchio",
         "tests/dynamics/test_dynamics.py::test_task_space_coriolis_makes_mdot_minus_2c_skew"],
        "the gyroscopic term w x I w of every body doubled (the Coriolis/centripetal forces)",
    ),
    "inertia": (
        "srspm_ctrl/mechanisms/ups.py",
        'spec.diag("piston", "inertia"), tip - pis_com * axis',
        'spec.diag("piston", "inertia") * 1.05, tip - pis_com * axis',
        ["tests/mechanisms/test_mechanisms.py::test_mass_matrix_matches_pinocchio_crba",
         "tests/mechanisms/test_mechanisms.py::test_forward_dynamics_matches_pinocchio"],
        "the SRSPM pistons' inertia 5 % too large",
    ),
    "plant_overrides": (
        "srspm_ctrl/scenarios/tracking.py",
        '''    return base.with_overrides(plant["model_overrides"], file=file, key="plant.model_overrides")''',
        '''    base.with_overrides(plant["model_overrides"], file=file, key="plant.model_overrides")
    return base''',
        ["tests/simulation/test_tracking.py::test_the_plant_overrides_are_the_plant_the_run_simulated"],
        "the plant's model overrides validated but not applied (the plant is the controller's model)",
    ),
    "compiled_selection": (
        "srspm_ctrl/build/codegen.py",
        "    return (options.mode, compiler, options.flags, str(cache_dir(options)))",
        "    return (options.mode, options.flags, str(cache_dir(options)))",
        ["tests/build/test_codegen.py::test_fallback_without_compiler",
         "tests/build/test_codegen.py::test_the_compiled_path_survives_the_fallback_test"],
        "process-wide loop caches no longer keyed on the compiler found (a virtual-machine loop is reused)",
    ),
    "heave_duration": (
        "srspm_ctrl/trajectories/builtin.py",
        '"quintic": (lambda u: 10 * u**3 - 15 * u**4 + 6 * u**5, 10 / np.sqrt(3)),',
        '"quintic": (lambda u: 10 * u**3 - 15 * u**4 + 6 * u**5, 10 / np.sqrt(3) * 0.98),',
        ["tests/mechanisms/test_rss6.py::test_shortest_rest_to_rest_duration_from_the_profiles_polynomial",
         "tests/mechanisms/test_rss6.py::test_heave_duration_is_the_shortest_within_the_limit"],
        "the quintic's peak |s''| 2 % low: the 'shortest' heave exceeds 0.8 g",
    ),
    "export_pd": (
        "srspm_ctrl/control/computed_torque.py",
        'tau, _ = law(ins["x_d"], ins["xdot_d"], ins["xddot_d"], ins["kp"], ins["kd"], x, ins["theta"], ins["thetadot"])',
        'tau, _ = law(ins["x_d"], ins["xdot_d"], ins["xddot_d"], ins["kp"], 0 * ins["kd"], x, ins["theta"], '
        'ins["thetadot"])',
        ["tests/build/test_codegen.py::test_exported_c_matches_python_off_the_reference_for_every_function"],
        "the exported C update drops its damping term (the PD's K_d)",
    ),
    "mpc_effort_change_sign": (
        "srspm_ctrl/control/mpc_qp.py",
        "g_tau -= 2 * w_dtau * ca.vertcat(tau_prev, ca.DM.zeros(m * (nb - 1)))",
        "g_tau += 2 * w_dtau * ca.vertcat(tau_prev, ca.DM.zeros(m * (nb - 1)))",
        ["tests/control/test_mpc.py::test_the_condensed_qp_is_the_one_its_definition_gives"],
        "the MPC's effort-change term pulls away from the last applied effort (its linear term's sign)",
    ),
    "mpc_first_step": (
        "srspm_ctrl/control/mpc.py",
        "first = float(s.step) if self.period is None else float(self.period)",
        "first = float(s.step)",
        ["tests/control/test_mpc.py::test_the_condensed_qp_is_the_one_its_definition_gives"],
        "the MPC's first prediction step is the prediction step, not the (shorter) control period",
    ),
    "mpc_terminal_weight": (
        "srspm_ctrl/control/mpc_qp.py",
        "w_stage = duration * (1 - last) + terminal * last",
        "w_stage = duration * (1 - last) + last",
        ["tests/control/test_mpc.py::test_the_condensed_qp_is_the_one_its_definition_gives"],
        "the MPC's terminal weight ignored",
    ),
    "summary_rms": (
        "srspm_ctrl/simulation/closed_loop.py",
        '"rms_error_m": float(np.sqrt(np.mean(err**2))) if len(err) else None,',
        '"rms_error_m": float(np.mean(err)) if len(err) else None,',
        ["tests/simulation/test_summary_metrics.py::test_position_error_metrics_are_those_of_the_series"],
        "the summary's RMS error is the mean error",
    ),
    "summary_after_settle": (
        "srspm_ctrl/simulation/closed_loop.py",
        "after = err[tt >= s.settle_time] if len(tt) else err",
        "after = err[tt >= s.settle_time / 2] if len(tt) else err",
        ["tests/simulation/test_summary_metrics.py::test_position_error_metrics_are_those_of_the_series"],
        "the error after settling is taken from half the settle time",
    ),
    "orientation_error": (
        "srspm_ctrl/core/geometry.py",
        "angle = 2 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))",
        "angle = np.arctan2(np.linalg.norm(v, axis=1), np.abs(w))",
        ["tests/simulation/test_summary_metrics.py::test_orientation_error_metrics_are_the_rotation_angles"],
        "the orientation error is half the rotation angle",
    ),
    "circle_reference": (
        "srspm_ctrl/trajectories/builtin.py",
        "    w = 2 * np.pi / period\n    pos = ca.vertcat(centre[0] + radius * ca.cos(w * t + phase)",
        "    w = 2 * np.pi / period * 1.01\n    pos = ca.vertcat(centre[0] + radius * ca.cos(w * t + phase)",
        ["tests/trajectories/test_reference_formulas.py::test_the_circle_is_the_reports"],
        "the circle turns 1 % too fast",
    ),
    "lissajous_reference": (
        "srspm_ctrl/trajectories/builtin.py",
        "amplitude[i] * ca.sin(frequency[i] * t - phase[i])",
        "amplitude[i] * ca.sin(frequency[i] * t + phase[i])",
        ["tests/trajectories/test_reference_formulas.py::test_the_lissajous_curve_is_table_a2"],
        "the Lissajous curve's phases have the wrong sign",
    ),
    "rectangle_reference": (
        "srspm_ctrl/trajectories/builtin.py",
        "         ca.if_else(s < a + b, y0 + (s - a),",
        "         ca.if_else(s < a + b, y0 + 0.5 * (s - a),",
        ["tests/trajectories/test_reference_formulas.py::test_the_rectangle_is_the_reports"],
        "the rectangle's second side is run at half speed",
    ),
    "sweep_report_rows": (
        "srspm_ctrl/studies/sweep_report.py",
        'picks = [("best", ranked[0]), ("median", ranked[len(ranked) // 2]), ("worst", ranked[-1])]',
        'picks = [("best", ranked[-1]), ("median", ranked[len(ranked) // 2]), ("worst", ranked[0])]',
        ["tests/studies/test_sweeps.py::test_the_report_picks_the_best_median_and_worst_rows_of_the_table"],
        "the study report swaps its best and worst points",
    ),
    "viewer_leg_traces": (
        "srspm_ctrl/viz/viewer.py",
        "pts = np.array([p[leg] for p in chain])",
        "pts = np.array([p[(leg + 1) % f.legs] for p in chain])",
        ["tests/viz/test_viewer.py::test_the_pages_leg_traces_are_the_mechanism_at_the_runs_poses"],
        "the viewer draws each leg at its neighbour's joints",
    ),
    "leg_clearance": (
        "srspm_ctrl/core/geometry.py",
        "    t = clamp(t)\n    return ca.norm_2(r + s * d1 - t * d2)",
        "    return ca.norm_2(r + s * d1 - t * d2)",
        ["tests/analysis/test_atlas.py::test_segment_distance_is_the_closed_form_on_random_and_degenerate_segments",
         "tests/analysis/test_atlas.py::test_classification_equals_the_brute_force_check"],
        "the legs' closest points not clamped to the legs (the distance of their infinite lines)",
    ),
    "holding_effort": (
        "srspm_ctrl/dynamics/statics.py",
        "return inverse.T @ (gravity - generalised)",
        "return inverse.T @ (gravity + generalised)",
        ["tests/analysis/test_atlas.py::test_holding_effort_is_the_static_inverse_dynamics_with_the_payload_on_the_platform"],
        "the payload's wrench added to the efforts with the wrong sign",
    ),
    "topp_elimination": (
        "srspm_ctrl/planning/topp.py",
        "    ks = ca.vertcat(alpha + w, -w - gamma)",
        "    ks = ca.vertcat(alpha - w, -w - gamma)",
        ["tests/planning/test_topp.py::test_a_straight_heave_under_one_effort_limit_is_bang_bang_in_its_closed_form_time"],
        "the time-optimal backward pass pairs a lower bound with the next interval's upper bound with a wrong sign",
    ),
    "effort_timing": (
        "srspm_ctrl/identification/filtering.py",
        "    produced[1:] = 0.5 * (held[1:] + held[:-1])",
        "    produced[1:] = held[1:]",
        ["tests/identification/test_effort_timing_and_covariance.py::test_the_efforts_are_the_held_commands_through_the_current_loop_averaged_over_the_periods_either_side"],
        "identification pairs each sample with the held command's mean over its own period only (half a period late)",
    ),
    "current_lag_mean": (
        "srspm_ctrl/identification/filtering.py",
        "(1.0 - decay) / (2 * np.pi * bandwidth * dt)",
        "(1.0 - decay) / (np.pi * bandwidth * dt)",
        ["tests/identification/test_effort_timing_and_covariance.py::test_the_efforts_are_the_held_commands_through_the_current_loop_averaged_over_the_periods_either_side"],
        "the current loop's lag counted twice in a period's mean effort",
    ),
    "hac_one_sided": (
        "srspm_ctrl/identification/least_squares.py",
        "        s += (1.0 - lag / (lags + 1.0)) * (g + g.T)",
        "        s += (1.0 - lag / (lags + 1.0)) * g",
        ["tests/identification/test_effort_timing_and_covariance.py::test_the_covariance_of_a_fit_with_correlated_residuals_matches_their_spread_over_many_logs"],
        "the Newey-West middle counts each lag's covariance once, not with its transpose",
    ),
    "stribeck_sensitivity": (
        "srspm_ctrl/identification/friction.py",
        "    column = 2 * v ** 2 / velocity ** 3",
        "    column = v ** 2 / velocity ** 3",
        ["tests/identification/test_effort_timing_and_covariance.py::test_the_stribeck_velocitys_sensitivity_is_the_derivative_of_the_efforts"],
        "the Stribeck velocity's sensitivity halved (its own uncertainty understated)",
    ),
    "noise_uncompensated": (
        "srspm_ctrl/identification/least_squares.py",
        "    gain = np.where(swamped, 1.0, 1.0 / (1.0 - np.minimum(share, 1.0 - SWAMPED)))",
        "    gain = np.where(swamped, 1.0, 1.0 + 0 * share)",
        ["tests/identification/test_untuned_machines.py::test_the_plain_estimate_claims_a_precision_it_does_not_have"],
        "the bias the positions' noise puts into the fit measured but not removed",
    ),
    "rails_vertical": (
        "srspm_ctrl/mechanisms/pus.py",
        '    return [ca.DM(r) for r in _rails(spec.value("slider"))]',
        "    return [ca.DM(r) for r in _VERTICAL]",
        ["tests/mechanisms/test_general_geometry.py::test_a_general_geometry_equals_its_pinocchio_twin"],
        "a 6-PUS's rail directions read and checked, then ignored (every rail vertical)",
    ),
    "lengths_of_leg_one": (
        "srspm_ctrl/mechanisms/attachments.py",
        "    return list(values) if values is not None else [spec.value(section, key)] * 6",
        "    return [values[0]] * 6 if values is not None else [spec.value(section, key)] * 6",
        ["tests/mechanisms/test_general_geometry.py::test_a_general_geometry_equals_its_pinocchio_twin"],
        "leg-by-leg lengths replaced by the first leg's",
    ),
    "chart_other_side": (
        "srspm_ctrl/dynamics/assembly.py",
        "            candidates = [ca.vertcat(p + k * dp, ca.vec(rot @ rodrigues_matrix(k * dc))) for k in (1.0, 0.5, 0.25)]",
        "            candidates = [ca.vertcat(p + k * dp, ca.vec(rodrigues_matrix(k * dc) @ rot)) for k in (1.0, 0.5, 0.25)]",
        ["tests/dynamics/test_assembly.py::test_dietmaiers_platform_has_its_40_real_postures_with_the_defaults_and_the_homotopy_agrees"],
        "the branch search's rotation step applied on the wrong side (R(dc) R: the step of another chart)",
    ),
    "search_impatient": (
        "srspm_ctrl/dynamics/assembly.py",
        "            if used - last_new >= max(PATIENCE, 3 * last_new):",
        "            if used - last_new >= BATCH:",
        ["tests/dynamics/test_assembly.py::test_general_six_six_platforms_agree_with_the_homotopy_in_count_and_poses"],
        "the branch search stops after one batch without a new mode",
    ),
    "encoder_scale_inverted": (
        "srspm_ctrl/calibration/model.py",
        "predicted_reading = (self.family.actuator_positions(self.model.spec, x, geometry) - offset) / scale",
        "predicted_reading = (self.family.actuator_positions(self.model.spec, x, geometry) - offset) * scale",
        ["tests/calibration/test_calibration.py::test_the_readings_close_each_legs_loop_on_a_perturbed_machine"],
        "the calibration's readings multiplied by the encoder scale instead of divided (the inverse encoder)",
    ),
    "poses_not_projected_out": (
        "srspm_ctrl/calibration/estimation.py",
        "blocks.append((jt - q @ (q.T @ jt)) * scale)",
        "blocks.append(jt * scale)",
        ["tests/calibration/test_calibration.py::test_a_6_pus_says_its_base_heights_and_slider_offsets_cannot_be_told_apart",
         "tests/calibration/test_calibration.py::test_three_targets_in_an_unknown_tracker_frame_calibrate_the_machine_up_to_its_frames"],
        "what the data identify judged without eliminating the unknown poses (gauge freedoms taken as identified)",
    ),
    "schur_sign": (
        "srspm_ctrl/calibration/estimation.py",
        "return flat.T @ flat - b.reshape(-1, p).T @ (np.linalg.inv(a) @ b).reshape(-1, p)",
        "return flat.T @ flat + b.reshape(-1, p).T @ (np.linalg.inv(a) @ b).reshape(-1, p)",
        ["tests/calibration/test_calibration.py::test_every_identified_parameter_lies_within_its_3_sigma_and_held_out_poses_are_at_the_noise"],
        "the parameters' information with the poses added instead of eliminated (standard deviations too small)",
    ),
    "controller_ignores_its_encoders": (
        "srspm_ctrl/simulation/sensors.py",
        "measured = ca.vertcat(believed.coordinates(reading), believed.rate(rate))",
        "measured = ca.vertcat(reading, rate)",
        ["tests/calibration/test_calibration.py::test_computed_torque_on_the_true_machine_with_the_calibrated_model_holds_poses_10x_closer"],
        "the controller takes the encoders' readings for actuator coordinates, whatever its model's encoders say",
    ),
    "tilt_roll_sign": (
        "srspm_ctrl/cueing/washout.py",
        "target = np.column_stack([np.arcsin(np.clip(sustained[:, 1] / GRAVITY, -limit, limit)),",
        "target = np.column_stack([-np.arcsin(np.clip(sustained[:, 1] / GRAVITY, -limit, limit)),",
        ["tests/cueing/test_cueing.py::test_classical_washout_equals_its_transfer_functions_on_a_chirp"],
        "the tilt coordination rolls the platform the wrong way (gravity gives the opposite lateral cue)",
    ),
    "head_centripetal_dropped": (
        "srspm_ctrl/cueing/metrics.py",
        "a_head = accel[:, :3] + np.cross(alpha, r) + np.cross(world, np.cross(world, r))",
        "a_head = accel[:, :3] + np.cross(alpha, r)",
        ["tests/cueing/test_cueing.py::test_the_platforms_cues_at_the_head_equal_their_closed_forms"],
        "the head's centripetal acceleration left out of the platform's specific force at the head",
    ),
    "mpc_margin_linearisation": (
        "srspm_ctrl/cueing/mpc.py",
        "lower.append(self.margin - values[:, j] - ca.mtimes(jj, s_free[6 * j:6 * (j + 1)] - plan[6 * j:6 * (j + 1)]))",
        "lower.append(self.margin - values[:, j])",
        ["tests/cueing/test_cueing.py::test_mpc_cueing_stays_within_the_exact_models_limits_and_beats_the_classical_on_the_lane_change"],
        "the MPC's margins linearised without the step from the linearisation point (constraints on the wrong poses)",
    ),
    "lag_fold_decay": (
        "srspm_ctrl/simulation/plant.py",
        '    decay = ca.exp(-parts["clock"] / constant)',
        '    decay = ca.exp(-parts["clock"] * constant)',
        ["tests/simulation/test_real_machine.py::test_the_folded_period_is_the_lag_as_an_ode_state"],
        "the folded lag's transient decaying at the wrong rate (time constant and bandwidth confused)",
    ),
    "cueing_shift_by_a_step": (
        "srspm_ctrl/cueing/mpc.py",
        "            plan_s = self._shifted(plan, grid, dt)",
        "            plan_s = np.concatenate([plan[6:], plan[-6:]])",
        ["tests/cueing/test_cueing.py::test_mpc_cueing_plans_the_6rss_braking_at_100_hz_within_its_period"],
        "the MPC cueing's linearisation points moved on by a grid step instead of one period",
    ),
    "atlas_measures_past_limits": (
        "srspm_ctrl/analysis/atlas.py",
        "                inside &= np.all(margins[limits] >= 0, axis=0)",
        "                pass",
        ["tests/analysis/test_atlas.py::test_measures_within_limits_only_classify_as_everywhere"],
        "the map's second pass computing the measures at poses outside a limit (within reach only)",
    ),
    "didim_is_iv": (
        "srspm_ctrl/identification/instrumental.py",
        '        answers = x if estimator == "idim_iv" else z',
        "        answers = x",
        ["tests/identification/test_untuned_machines.py::test_positions_logged_off_bias_the_inverse_model_not_the_output_error"],
        "DIDIM answers to the measured regressor (it becomes IDIM-IV)",
    ),
    "ellipsoid_centre_sign": (
        "srspm_ctrl/identification/consistency.py",
        "    q[:3, 3] = q[3, :3] = inverse @ center",
        "    q[:3, 3] = q[3, :3] = -inverse @ center",
        ["tests/identification/test_untuned_machines.py::test_the_ellipsoid_condition_is_the_mass_outside_it_integrated"],
        "the bounding ellipsoid mirrored through the body's origin",
    ),
    "offsets_not_written": (
        "srspm_ctrl/identification/consistency.py",
        '        section["effort_offset"] = [float(v) for v in per["offset"]]\n',
        "",
        ["tests/identification/test_untuned_machines.py::test_the_written_model_makes_the_efforts_the_identified_parameters_make"],
        "identified.yaml without the fit's effort offsets",
    ),
    "thresholds_unscaled": (
        "srspm_ctrl/cueing/metrics.py",
        "        scaled = scaled + np.sum((err / THRESHOLDS[key]) ** 2, axis=1)",
        "        scaled = scaled + np.sum(err ** 2, axis=1)",
        ["tests/cueing/test_cueing.py::test_the_perceived_motion_error_counts_every_axis_in_its_own_threshold"],
        "the perceived-motion error summed in raw units (a rotation error weighed as a force error)",
    ),
}
_COPY = ("srspm_ctrl", "tests", "models", "scenarios", "docs", "notebooks", "tools", "benchmarks", "pyproject.toml",
         "README.md")


def _copy(dest):
    for name in _COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
        elif src.exists():
            shutil.copy2(src, dest / name)


def _pytest(folder, tests, whole_suite=False):
    """Run ``tests`` (or the whole default suite) in the copy; returns (exit code, failed test lines)."""
    env = dict(os.environ, PYTHONPATH=str(folder), PYTHONDONTWRITEBYTECODE="1")
    check = subprocess.run([sys.executable, "-c", "import srspm_ctrl, sys; print(srspm_ctrl.__file__)"], cwd=folder,
                           env=env, capture_output=True, text=True)
    if not check.stdout.strip().startswith(str(folder)):
        raise RuntimeError(f"the copy's package is not the one imported: {check.stdout or check.stderr}")
    # the named tests run whatever their markers; the whole suite is the default one (its own addopts), stopped
    # at the first failure; a fixed order either way, so a kill is reproducible
    args = (["-x", "-p", "no:randomly"] if whole_suite else
            ["-m", "", "-o", "addopts=", "-p", "no:randomly", *tests])
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", *args], cwd=folder,
                          env=env, capture_output=True, text=True)
    caught = [line for line in proc.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return proc.returncode, caught


def _killed(code, caught):
    return code == 1 and any(line.startswith("FAILED") for line in caught)


def _baseline(tmp, names):
    """The named tests of every mutant on an unmutated copy: they must all pass."""
    folder = Path(tmp) / "_baseline"
    folder.mkdir()
    _copy(folder)
    tests = sorted({t for name in names for t in MUTANTS[name][3]})
    code, caught = _pytest(folder, tests)
    return code == 0, caught


def _one(tmp, name):
    path, original, mutated, tests, what = MUTANTS[name]
    folder = Path(tmp) / name
    folder.mkdir()
    _copy(folder)
    start = time.perf_counter()
    target = folder / path
    text = target.read_text()
    if text.count(original) != 1:
        raise RuntimeError(f"mutant {name}: the original text occurs {text.count(original)} times in {path}")
    target.write_text(text.replace(original, mutated))
    code, caught = _pytest(folder, tests)
    by = "named tests"
    if not _killed(code, caught):  # the named tests missed it: the whole default suite decides
        code, caught = _pytest(folder, tests, whole_suite=True)
        by = "whole suite"
    shutil.rmtree(folder, ignore_errors=True)
    return {"mutant": name, "what": what, "tests": tests, "killed": _killed(code, caught), "by": by,
            "caught_by": caught, "seconds": round(time.perf_counter() - start, 1)}


def run(names, jobs=1):
    """Baseline, then every mutant (``jobs`` at a time); prints a line per mutant as it finishes."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="srspm_mutants_") as tmp:
        ok, caught = _baseline(tmp, names)
        print(f"{'baseline':<24} {'pass' if ok else 'FAIL'}: the named tests of {len(names)} mutants on the "
              "unmutated copy", flush=True)
        for line in caught:
            print(f"    {line[:150]}")
        if not ok:
            return rows, False
        with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            for row in pool.map(lambda n: _one(tmp, n), names):
                rows.append(row)
                print(f"{row['mutant']:<24} {'killed' if row['killed'] else 'SURVIVED'} ({row['by']})  "
                      f"{row['seconds']:>6.1f} s  {row['what']}", flush=True)
                for line in row["caught_by"][:3]:
                    print(f"    {line[:150]}")
    return rows, True


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(MUTANTS), help="mutants to run (default: all)")
    parser.add_argument("--json", help="write the rows to this file")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="mutants run at once (default: cores)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows, baseline = run(args.only or list(MUTANTS), args.jobs)
    killed = sum(r["killed"] for r in rows)
    print(f"{killed} of {len(rows)} mutants killed in {time.perf_counter() - start:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps({"baseline_passed": baseline, "mutants": rows}, indent=2))
    return 0 if baseline and rows and killed == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
