"""Side-by-side timings of srspm_ctrl against Pinocchio on the same SRSPM (never part of the tests).

    python benchmarks/run.py [--quick] [--json out.json]

Prints a table and, with ``--json FILE``, writes every figure. All timings are wall-clock
medians on this machine, ours and the peer's in the same process; what each figure means is
in benchmarks/README.md.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import srspm_ctrl as sc
from srspm_ctrl.build.codegen import compile_functions, find_compiler
from srspm_ctrl.control import ComputedTorque
from srspm_ctrl.control.computed_torque import law_function
from srspm_ctrl.core.casadi_tools import BufferedFunction, operation_count
from srspm_ctrl.testing.pinocchio_twins import PinocchioOracle
from srspm_ctrl.simulation.free_fall import simulate_free_fall
from srspm_ctrl.trajectories import circle

HOME = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
REPORT = {"freefall_1s_s": 0.036, "circle_s": 0.552, "lissajous_s": 1.24, "freefall_actuator_s": 0.193}


def _median_us(fn, calls, repeats=7):
    return _interleaved_us([fn], calls, repeats)[0]


def _interleaved_us(fns, calls, repeats=9):
    """Median µs per call of each of ``fns``, timed in alternating batches after a warm-up.

    Alternation makes the contenders share the machine's state (clock, caches, other load).
    """
    for fn in fns:
        for _ in range(min(calls, 2000)):
            fn()
    samples = [[] for _ in fns]
    for _ in range(repeats):
        for fn, out in zip(fns, samples):
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            out.append((time.perf_counter() - t0) / calls * 1e6)
    return [statistics.median(s) for s in samples]


def _best_s(fn, runs):
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def _pinocchio_forward_dynamics(oracle, x, xd, tau):
    """A call of ``pinocchio.constraintDynamics`` at one state, the state converted beforehand."""
    pin = oracle.pin
    q_pin, v_pin = oracle.state(x, xd)
    tau_pin = oracle.joint_torques(tau)

    def call():
        pin.constraintDynamics(oracle.pin_model, oracle.pin_data, q_pin, v_pin, tau_pin,
                               oracle.constraint_models, oracle.constraint_datas, oracle.settings)

    return call


def per_call(model, oracle, calls):
    """Task-space forward dynamics per call: ours compiled (buffered, and plain), VM, Pinocchio."""
    rng = np.random.default_rng(0)
    x = HOME + rng.uniform(-0.1, 0.1, 6)
    xd = rng.normal(size=6) * 0.3
    tau = rng.normal(size=6) * 50
    fd = model.task_functions["forward_dynamics"]
    lib = compile_functions([fd], "bench_forward_dynamics", spec_digest=model.spec.digest())
    buffered = BufferedFunction(lib["forward_dynamics"])
    theirs = _pinocchio_forward_dynamics(oracle, x, xd, tau)

    ours, pinocchio = _interleaved_us([lambda: buffered(x, xd, tau), theirs], calls)
    return {
        "ours": {"forward_dynamics": ours},
        "ours_plain_call": {"forward_dynamics": _median_us(lambda: lib["forward_dynamics"](x, xd, tau), calls // 3)},
        "ours_virtual_machine": {"forward_dynamics": _median_us(lambda: fd(x, xd, tau), calls // 3)},
        "pinocchio": {"forward_dynamics": pinocchio},
        "compiled": lib.compiled,
    }


def free_fall(model, oracle, runs):
    res = simulate_free_fall(model, HOME)  # builds (or loads) the compiled loop once
    ours = _best_s(lambda: simulate_free_fall(model, HOME), max(runs, 3))
    theirs_info = {}

    def theirs():
        theirs_info.update(oracle.simulate_free_fall(HOME))

    oracle.simulate_free_fall(HOME, duration=0.05, outputs=5)  # warm-up: imports, first-call costs
    pin_s = _best_s(theirs, 2 if runs == 1 else 3)
    return {
        "ours_s": ours,
        "ours_integration_s": res.summary["wall_time_s"],
        "ours_steps": res.summary["steps"],
        "ours_z_end_m": float(res["x"][-1, 2]),
        "ours_e1_max_m": res.summary["e1_max"],
        "pinocchio_s": pin_s,
        "pinocchio_z_end_m": theirs_info["z_end_m"],
        "pinocchio_e1_max_m": theirs_info["e1_max_m"],
        "pinocchio_rhs_evaluations": theirs_info["rhs_evaluations"],
        "ratio_vs_pinocchio": pin_s / ours,
        "report_cpp_s": REPORT["freefall_1s_s"],
        "ratio_vs_report": REPORT["freefall_1s_s"] / ours,
    }


def _reachable_states(model, n, seed):
    """``n`` random (x, xdot, tau) in the middle of the workspace box, reachable and within the limits."""
    rng = np.random.default_rng(seed)
    centre, half = model.mechanism.workspace
    x = centre + rng.uniform(-0.5, 0.5, (4 * n, 6)) * half
    margins = np.asarray(model.task_functions["pose_margins"].map(len(x))(x.T)).T
    legs = model.mechanism.reach(model.task_symbols[0]).numel()
    ok = np.all(margins[:, :legs] > 0, axis=1) & np.all(margins[:, legs:] >= 0, axis=1)
    x = x[ok][:n]
    xd = rng.normal(size=(n, 6)) * 0.3
    tau = model.inverse_dynamics(x, np.zeros((n, 6)), np.zeros((n, 6))) + rng.normal(size=(n, 6)) * 20
    return x, xd, tau


def public_api(model, oracle, calls):
    """Each documented Model method timed exactly as a user calls it (numpy in, numpy out), and Pinocchio's FD."""
    x, xd, tau = (a[0] for a in _reachable_states(model, 1, seed=0))
    xdd = model.forward_dynamics(x, xd, tau)
    theta = model.inverse_kinematics(x)[model.mechanism.actuators]
    guess = x + 0.01  # a warm start 1 cm (and 0.01 Gibbs) away
    theirs = _pinocchio_forward_dynamics(oracle, x, xd, tau)

    calls_by_name = {
        "forward_dynamics": lambda: model.forward_dynamics(x, xd, tau),
        "inverse_dynamics": lambda: model.inverse_dynamics(x, xd, xdd),
        "inverse_kinematics": lambda: model.inverse_kinematics(x),
        "forward_kinematics": lambda: model.forward_kinematics(theta, guess),
        "energy": lambda: model.energy(x, xd),
    }
    names = list(calls_by_name)
    times = _interleaved_us([calls_by_name[n] for n in names] + [theirs], calls)
    out = dict(zip(names, times))
    pin_us = times[-1]
    return {"us": out, "pinocchio_constraint_dynamics_us": pin_us,
            "ratio_vs_pinocchio": {"forward_dynamics": pin_us / out["forward_dynamics"]},
            "compiled": {n: model.compiled_function(n) is not model.symbolic_function(n) for n in names}}


def all_branches(model, repeats=20):
    """Every assembly mode (``Model.forward_kinematics_all``), median of ``repeats``: one SRSPM pose's leg lengths,
    and Dietmaier's platform (40 real postures), beside the independent homotopy continuation that finds the same
    poses (srspm_ctrl.testing.gough_stewart, numpy)."""
    from srspm_ctrl.testing.gough_stewart import DIETMAIER, real_postures

    def timed(m, theta):
        modes = m.forward_kinematics_all(theta)  # compiles (or loads) the mapped call
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            m.forward_kinematics_all(theta)
            times.append(time.perf_counter() - t0)
        return modes, 1e3 * statistics.median(times)

    x = model.mechanism.home + np.r_[0.03, -0.02, 0.04, 0.05, -0.03, 0.02]
    modes, ms = timed(model, model.inverse_kinematics(x)[model.mechanism.actuators])
    dietmaier = sc.load_model(Path(__file__).resolve().parent.parent / "models" / "dietmaier.yaml")
    postures, dietmaier_ms = timed(dietmaier, DIETMAIER["lengths"])
    t0 = time.perf_counter()
    positions, _, count = real_postures(DIETMAIER["base"], DIETMAIER["platform"], DIETMAIER["lengths"])
    homotopy_ms = 1e3 * (time.perf_counter() - t0)
    return {"ms": ms, "modes": len(modes), "starts_used": modes.starts_used,
            "dietmaier": {"ms": dietmaier_ms, "modes": len(postures), "certain": postures.certain,
                          "starts_used": postures.starts_used, "homotopy_ms": homotopy_ms,
                          "homotopy_real": len(positions), "homotopy_complex": count,
                          "ratio_vs_homotopy": homotopy_ms / dietmaier_ms}}


def calibration(quick):
    """Kinematic calibration of the SRSPM from 50 chosen poses measured on the machine off its drawing
    (models/srspm_off_drawing.yaml, 10 um tracker): ``sc.calibrate`` as a user calls it (every pose fitted, Huber
    loss), median of several runs; beside SciPy's ``least_squares`` (trust-region reflective, the same Huber
    loss, the same residuals and exact Jacobians, the poses and parameters stacked, least squares first as ours)
    started from the same point."""
    import scipy.optimize

    from srspm_ctrl.calibration.estimation import _fit_poses, _start_poses
    from srspm_ctrl.calibration.model import CalibrationModel

    model = sc.load_model("srspm")
    truth = sc.load_model(Path(__file__).resolve().parent.parent / "models" / "srspm_off_drawing.yaml")
    t0 = time.perf_counter()
    selection = sc.calibration_poses(model, 50)
    select_s = time.perf_counter() - t0
    meas = sc.simulate_measurements(truth, selection.poses, seed=1)
    runs = 3 if quick else 9
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        result = sc.calibrate(meas, model, held_out=0.0)
        times.append(time.perf_counter() - t0)
    cal = CalibrationModel(model)
    sigma, n = meas.sigma(), len(meas)
    x0, _ = _fit_poses(cal, meas, cal.nominal, _start_poses(cal, meas))

    def residuals(z):
        r, _, _ = cal.evaluate(z[:6 * n].reshape(n, 6), z[6 * n:], meas.readings, meas.observed, sigma)
        return r.ravel()

    def jacobian(z):
        _, rx, rt = cal.evaluate(z[:6 * n].reshape(n, 6), z[6 * n:], meas.readings, meas.observed, sigma)
        k = rx.shape[1]
        jac = np.zeros((n * k, z.size))
        for i in range(n):
            jac[i * k:(i + 1) * k, 6 * i:6 * i + 6] = rx[i]
            jac[i * k:(i + 1) * k, 6 * n:] = rt[i]
        return jac

    z0 = np.concatenate([x0.ravel(), cal.nominal])
    t0 = time.perf_counter()
    # as ours: least squares first, then the Huber loss from its solution (Huber from the drawing's millimetre
    # residuals, thousands of standard deviations, crawls)
    first = scipy.optimize.least_squares(residuals, z0, jac=jacobian, method="trf", x_scale="jac")
    peer = scipy.optimize.least_squares(residuals, first.x, jac=jacobian, loss="huber", f_scale=1.345, method="trf",
                                        x_scale="jac")
    peer_s = time.perf_counter() - t0
    theirs, truth_theta = peer.x[6 * n:], CalibrationModel(truth).nominal
    ours_s = statistics.median(times)
    return {"poses": n, "parameters": len(cal.names), "ours_s": ours_s, "iterations": result.iterations,
            "scipy_least_squares_s": peer_s, "scipy_evaluations": int(first.nfev + peer.nfev),
            "ratio_vs_scipy": peer_s / ours_s, "selection_s": select_s,
            "O1_vs_random": selection.O1 / selection.random_O1,
            "max_error_vs_truth_m": float(np.max(np.abs(result.theta - truth_theta)[:36])),
            "scipy_max_error_vs_truth_m": float(np.max(np.abs(theirs - truth_theta)[:36])),
            "max_difference_ours_vs_scipy_in_std": float(np.max(np.abs(result.theta - theirs) / result.std))}


def batch(model, oracle, n=10_000, repeats=5):
    """Forward dynamics of ``n`` random reachable states: ours in one batched call, Pinocchio in a Python loop."""
    x, xd, tau = _reachable_states(model, n, seed=1)
    model.forward_dynamics(x, xd, tau)  # build the mapped call once
    ours = _best_s(lambda: model.forward_dynamics(x, xd, tau), repeats)
    pin = oracle.pin
    states = [oracle.state(x[k], xd[k]) + (oracle.joint_torques(tau[k]),) for k in range(n)]  # converted beforehand

    def theirs():
        for q_pin, v_pin, tau_pin in states:
            pin.constraintDynamics(oracle.pin_model, oracle.pin_data, q_pin, v_pin, tau_pin,
                                   oracle.constraint_models, oracle.constraint_datas, oracle.settings)

    pin_s = _best_s(theirs, max(2, repeats // 2))
    return {"states": n, "forward_dynamics": {"states_per_s": n / ours, "wall_s": ours},
            "pinocchio_loop": {"states_per_s": n / pin_s, "wall_s": pin_s}, "ratio_vs_pinocchio_loop": pin_s / ours}


def freefall_actuator(model, runs):
    """The SRSPM free fall in actuator space to its gain-type singularity (the scenario freefall_actuator)."""
    spec = sc.load_scenario("freefall_actuator")
    sc.run_scenario(spec, progress=False)  # build or load the compiled loop once
    results = [sc.run_scenario(spec, progress=False).summary for _ in range(max(runs, 3))]
    best = min(results, key=lambda r: r["wall_time_s"])
    return {"wall_s": best["wall_time_s"], "stopped_at_s": best["stop"]["detected_at_s"],
            "simulated_s": best["simulated_s"], "steps": best["steps"], "report_s": REPORT["freefall_actuator_s"],
            "report_stopped_at_s": 0.48, "ratio_vs_report": REPORT["freefall_actuator_s"] / best["wall_time_s"]}


def tracking(runs):
    """Best wall time of ``runs`` runs of each closed-loop scenario, the scenarios alternating.

    Alternating spreads each scenario's runs over the whole section, so a slow spell of the
    machine does not take all of one scenario's runs.
    """
    names = ("circle", "lissajous")
    specs = {name: sc.load_scenario(name) for name in names}
    for spec in specs.values():
        sc.run_scenario(spec, progress=False)  # build or load the compiled loop once
    walls = {name: [] for name in names}
    for _ in range(runs):
        for name in names:
            walls[name].append(sc.run_scenario(specs[name], progress=False).summary)
    out = {}
    for name in names:
        best = min(walls[name], key=lambda s: s["wall_time_s"])
        report = REPORT[f"{name}_s"]
        out[name] = {"wall_s": best["wall_time_s"], "report_s": report, "ratio_vs_report": report / best["wall_time_s"],
                     "max_error_after_settle_m": best["max_error_after_settle_m"],
                     "controller_update_us": best["controller_update_us"], "plant_steps": best["plant_steps"]}
    return out


def real_machine(runs):
    """The electric circle (rotor inertia, friction, 1 kHz current loop, encoder) against the ideal one, same run.

    Also the electric circle without its current loop's lag, which shows what the lag costs: the
    integrator resolves the lag's 0.16 ms time constant in every control period.
    """
    specs = {"ideal": sc.load_scenario("circle"), "electric": sc.load_scenario("circle_electric"),
             "electric_no_lag": sc.load_scenario("circle_electric").with_changes(
                 {"model_overrides": {"actuators": {"motor": {"current_bandwidth": None}}}})}
    specs = {k: v.with_changes({"outputs.plots": False}) for k, v in specs.items()}
    for spec in specs.values():
        sc.run_scenario(spec, progress=False)  # build or load the compiled loops once
    best = {name: None for name in specs}
    for _ in range(runs):
        for name, spec in specs.items():
            s = sc.run_scenario(spec, progress=False).summary
            if best[name] is None or s["wall_time_s"] < best[name]["wall_time_s"]:
                best[name] = s
    out = {name: {"wall_s": s["wall_time_s"], "plant_steps": s["plant_steps"],
                  "plant_rejected_steps": s["plant_rejected_steps"],
                  "max_error_after_settle_m": s["max_error_after_settle_m"],
                  "power_balance_residual_J": s["power_balance_residual"]} for name, s in best.items()}
    out["wall_ratio_electric_vs_ideal"] = out["electric"]["wall_s"] / out["ideal"]["wall_s"]
    out["wall_ratio_no_lag_vs_ideal"] = out["electric_no_lag"]["wall_s"] / out["ideal"]["wall_s"]
    out["error_ratio_electric_vs_ideal"] = (out["electric"]["max_error_after_settle_m"]
                                            / out["ideal"]["max_error_after_settle_m"])
    # the MPC within the drives' current and speed limits, against the ideal machine's MPC at 1 kN
    mpc_specs = {"ideal": sc.load_scenario("rectangle_2s_mpc"), "electric": sc.load_scenario("rectangle_2s_electric_mpc")}
    mpc_best = {}
    for name, spec in mpc_specs.items():
        spec = spec.with_changes({"outputs.plots": False})
        sc.run_scenario(spec, progress=False)
        runs_s = [sc.run_scenario(spec, progress=False).summary for _ in range(max(1, runs // 3))]
        mpc_best[name] = min(runs_s, key=lambda r: r["mpc_step_us_median"])
    out["mpc"] = {name: {"step_us_median": r["mpc_step_us_median"], "step_us_p99": r["mpc_step_us_p99"],
                         "state_constraints": r["mpc_state_constraints"],
                         "motor_speed_limit_ratio": r.get("motor_speed_limit_ratio"),
                         "current_peak_A": r.get("current_peak_A"), "effort_violation": r["mpc_effort_violation"],
                         "max_error_after_settle_m": r["max_error_after_settle_m"]} for name, r in mpc_best.items()}
    out["mpc"]["step_ratio_electric_vs_ideal"] = (mpc_best["electric"]["mpc_step_us_median"]
                                                  / mpc_best["ideal"]["mpc_step_us_median"])
    return out


PAYLOAD_MACHINE = {"bodies": {"platform": {"mass": 12.0, "com": [0.05, -0.03, 0.08],
                                           "inertia": [1.9, 0.03, -0.02, 2.0, 0.04, 3.1]}},
                   "actuators": {"friction": {"coulomb": 28.0, "static": 36.0, "viscous": 260.0}}}


def identification(quick):
    """Identification: the regressor per sample against Pinocchio's open-tree regressor, and a whole 10 s log.

    The peer, ``pinocchio.computeJointTorqueRegressor``, is the regressor of the twin's open tree (the
    platform as a free flyer and the six legs, no loop closure): what closing the chain and mapping it to
    the actuators costs on top. The log is the shipped excitation run on the electric SRSPM carrying a
    payload (1 kHz, 10 s, encoder counts and 1 µm of noise); identified (reading, filtering with the
    cutoff's hold-out, regressor, least squares, the physically consistent estimate) best of 3.
    """
    import pinocchio as pin

    model = sc.load_model("srspm_electric")
    regressor = model.regressor_function
    rng = np.random.default_rng(0)
    n = 1000
    x, xd, _ = _reachable_states(model, n, 1)
    xdd = rng.normal(0, 2.0, (n, 6))
    jac = np.asarray(model.task_functions["actuator_jacobian"].map(n)(x.T), float).T.reshape(n, 6, 6).transpose(0, 2, 1)
    thd, thdd = np.einsum("kij,kj->ki", jac, xd), np.einsum("kij,kj->ki", jac, xdd)
    regressor.actuator_batch(x, thd, thdd)  # compile (cached) and warm
    ours = min(_timed(lambda: regressor.actuator_batch(x, thd, thdd)) for _ in range(3 if quick else 7)) / n * 1e6
    oracle = PinocchioOracle(sc.load_model("srspm"))
    q_pin, v_pin = oracle.state(x[0], xd[0])
    a_pin = np.zeros_like(v_pin)
    peer = _median_us(lambda: pin.computeJointTorqueRegressor(oracle.pin_model, oracle.pin_data, q_pin, v_pin, a_pin),
                      2000 if quick else 20000)
    with tempfile.TemporaryDirectory() as scratch:
        spec = sc.load_scenario("excitation_electric").with_changes(
            {"plant.model_overrides": PAYLOAD_MACHINE, "plant.noise_std": 1e-6, "outputs.plots": False})
        run = sc.run_scenario(spec, progress=False)
        run.save(Path(scratch) / "run")
        sc.identify(Path(scratch) / "run", model)  # warm
        results = [sc.identify(Path(scratch) / "run", model) for _ in range(1 if quick else 3)]
    best = min(results, key=lambda r: r.report["timings"]["total_s"])
    out = {"regressor_us_per_sample": ours, "pinocchio_open_tree_regressor_us": peer,
           "ratio_vs_pinocchio_open_tree": ours / peer, "log_samples": best.report["samples"],
           "identify_s": best.report["timings"]["total_s"], "timings": best.report["timings"],
           "cutoff_hz": best.report["cutoff_hz"], "rank": best.report["rank"]}
    if not quick:
        began = time.perf_counter()
        design = sc.design_excitation(model)
        out["excite_s"] = time.perf_counter() - began
        out["excite_condition_number"] = design.condition_number
    return out


WORKSPACE_MACHINE = {"limits": {"actuator": [1.0, 1.6], "base_cone": float(np.radians(45)),
                                "platform_cone": float(np.radians(60)), "leg_diameter": 0.10}}


def _numpy_atlas(poses, base, top, length, limits):
    """The peer: the SRSPM's classification written by hand in vectorised numpy (what a user writes without the
    atlas): legs from the attachment points, strokes, cones, the 15 clearances by the closed form, the dexterity
    by a batched SVD of the leg Jacobian and the holding forces of a wrench by a batched solve. It omits the
    two extended-space singularity measures and the legs' own weight, which the atlas computes as well."""
    c = poses[:, 3:6]
    cc = np.einsum("ni,ni->n", c, c)
    cx = np.zeros((len(c), 3, 3))
    cx[:, 0, 1], cx[:, 0, 2], cx[:, 1, 0] = -c[:, 2], c[:, 1], c[:, 2]
    cx[:, 1, 2], cx[:, 2, 0], cx[:, 2, 1] = -c[:, 0], -c[:, 1], c[:, 0]
    rot = np.eye(3) + 2 * (cx + cx @ cx) / (1 + cc)[:, None, None]
    arms = np.einsum("nij,kj->nki", rot, top)                        # R a_k (N, 6, 3)
    tips = poses[:, None, 0:3] + arms
    legs = tips - base[None]
    lengths = np.linalg.norm(legs, axis=2)
    low, high = limits["actuator"]
    stroke = np.minimum(lengths - low, high - lengths).min(axis=1)
    units = legs / lengths[:, :, None]
    base_angle = np.arctan2(np.linalg.norm(np.cross(units, [0, 0, 1]), axis=2), units[:, :, 2])
    normal = rot[:, :, 2]
    top_angle = np.arctan2(np.linalg.norm(np.cross(units, normal[:, None]), axis=2),
                           np.einsum("nki,ni->nk", units, normal))
    cone = np.minimum((limits["base_cone"] - base_angle).min(axis=1), (limits["platform_cone"] - top_angle).min(axis=1))
    clearance = np.full(len(poses), np.inf)
    for i in range(6):
        for j in range(i + 1, 6):
            d1, d2, r = legs[:, i], legs[:, j], base[i] - base[j]
            a, e, b = (d1 * d1).sum(1), (d2 * d2).sum(1), (d1 * d2).sum(1)
            cdot, f = d1 @ r, d2 @ r
            den = a * e - b * b
            sv = np.where(den > 1e-12 * a * e, np.clip((b * f - cdot * e) / np.where(den > 0, den, 1), 0, 1), 0)
            t = (b * sv + f) / e
            sv = np.where(t < 0, np.clip(-cdot / a, 0, 1), np.where(t > 1, np.clip((b - cdot) / a, 0, 1), sv))
            t = np.clip(t, 0, 1)
            gap = np.linalg.norm(r + sv[:, None] * d1 - t[:, None] * d2, axis=1)
            clearance = np.minimum(clearance, gap)
    clearance -= limits["leg_diameter"]
    jac = np.concatenate([units, np.cross(arms, units) / length], axis=2)    # leg rates per (v, omega L)
    sv = np.linalg.svd(jac, compute_uv=False)
    dexterity = sv[:, -1] / sv[:, 0]
    wrench = np.array([0.0, 0.0, 981.0, 0.0, 0.0, 0.0])
    scaled = wrench.copy()
    scaled[3:] /= length
    forces = np.linalg.solve(np.transpose(jac, (0, 2, 1)), np.broadcast_to(scaled, (len(poses), 6))[..., None])
    feasible = (stroke >= 0) & (cone >= 0) & (clearance >= 0)
    return feasible, dexterity, np.abs(forces[..., 0]).max(axis=1)


def workspace_atlas(quick):
    """The workspace atlas: poses classified and scored per second, against a vectorised numpy peer.

    Both classify the SRSPM with a machine's limits (legs 1.0-1.6 m, cones 45 and 60 deg, 10 cm legs) on the
    same 262,144 poses (a 64^3 grid of positions at level); ours through ``sc.workspace``, the public call, in
    this process (its compile cached beforehand); the peer is :func:`_numpy_atlas`. Then a 6-D map of about
    10^6 (quick) or 10^7 poses on a local Dask cluster of two workers.
    """
    from srspm_ctrl.mechanisms.hexapod import leg_attachments

    model = sc.load_model("srspm", WORKSPACE_MACHINE)
    box = dict(box_min=[-0.8, -0.8, 0.3], box_max=[0.8, 0.8, 1.8])
    sc.workspace(model, resolution=8, plots=False, **box)  # compile (cached) and warm
    runs = [sc.workspace(model, resolution=64, plots=False, **box) for _ in range(2 if quick else 5)]
    best = min(runs, key=lambda w: w.summary["compute_s"])
    poses = best.grid.poses()
    base, top = leg_attachments(model.spec)
    peer = min(_timed(lambda: _numpy_atlas(poses, base, top, model.characteristic_length,
                                           WORKSPACE_MACHINE["limits"])) for _ in range(2 if quick else 5))
    feasible_peer = _numpy_atlas(poses, base, top, model.characteristic_length, WORKSPACE_MACHINE["limits"])[0]
    out = {"poses": best.grid.size, "compute_s": best.summary["compute_s"],
           "poses_per_s": best.summary["poses_per_s"], "numpy_peer_s": peer,
           "numpy_peer_poses_per_s": best.grid.size / peer, "ratio_vs_numpy_peer": peer / best.summary["compute_s"],
           "same_classification": bool(np.array_equal(best.feasible, feasible_peer)),
           "volume_m3": best.summary["volume"], "wall_s": best.summary["wall_s"]}
    cells = [10] * 6 if quick else [15, 15, 15, 15, 15, 14]
    began = time.perf_counter()
    six = sc.workspace(model, box_min=[-0.4, -0.4, 0.8, -20, -20, -20], box_max=[0.4, 0.4, 1.5, 20, 20, 20],
                       resolution=cells, plots=False, workers=2)
    out["dask_6d"] = {"poses": six.grid.size, "wall_s": time.perf_counter() - began,
                      "compute_s": six.summary["compute_s"], "poses_per_s": six.summary["poses_per_s"],
                      "feasible_fraction": six.summary["feasible_fraction"]}
    return out


def _toppra_plan(path, grid, a, b, c, limit, discretization):
    """toppra's reachability analysis on our constraint matrices: ``(sd, sdd, seconds)``."""
    import toppra as ta
    from toppra.constraint import LinearConstraint, canlinear_colloc_to_interpolate

    n = a.shape[1]

    class Efforts(LinearConstraint):
        def __init__(self):
            super().__init__()
            self.identical = True

        def compute_constraint_params(self, path_, gridpoints, *args, **kwargs):
            params = (a, b, c, np.vstack([np.eye(n), -np.eye(n)]), np.full(2 * n, limit), None, None)
            if discretization == "Interpolation":  # toppra's own constraints convert themselves this way
                return canlinear_colloc_to_interpolate(*params, gridpoints, identical=True)
            return params

    x = np.asarray(path.map(len(grid))(grid[None, :])[0], dtype=float).T
    geometry = ta.SplineInterpolator(grid, x)
    began = time.perf_counter()
    algorithm = ta.algorithm.TOPPRA([Efforts()], geometry, gridpoints=grid, solver_wrapper="seidel")
    sdd, sd, _ = algorithm.compute_parameterization(0, 0)
    return sd, sdd, time.perf_counter() - began


def topp(quick):
    """Time-optimal timing of the Lissajous path within 1 kN per leg on 1,000 grid points, against toppra.

    Ours: ``plan_time_optimal`` end to end (the exact constraint evaluation along the path included), best of 5
    (3 with ``--quick``), compiled code cached. The peer: toppra (seidel solver) on the same grid with the same
    constraint matrices (``a, b, c`` from our model: toppra has no closed-chain dynamics), in its default
    collocation scheme and in the interpolation scheme we use; its own time excludes the constraint evaluation.
    Both timings verified by the same dense resampling through the model's inverse dynamics.
    """
    from srspm_ctrl.planning.topp import TimeOptimalPlan, _coefficients, plan_time_optimal, verify
    from srspm_ctrl.core.casadi_tools import ChunkedFunction
    from srspm_ctrl.planning.topp import _dense, PathLimits
    from srspm_ctrl.trajectories.time_optimal import path_of

    model = sc.load_model("srspm")
    path = path_of(sc.trajectory("lissajous"))
    limits = {"tau": 1000.0}
    plan_time_optimal(model, path, limits, grid=1000)  # compile (cached) and warm
    plans = [plan_time_optimal(model, path, limits, grid=1000) for _ in range(3 if quick else 5)]
    ours = min(plans, key=lambda p: p.summary["plan_s"])
    grid = ours.s
    chunked = ChunkedFunction(_dense(path), 128)
    x, xs, xss = chunked(grid[:, None])
    a, b, c, _, _ = _coefficients(model)[0](x, xs, xss)
    out = {"grid_1000_ms": 1e3 * ours.summary["plan_s"], "max_violation_pct": ours.summary["topp_max_violation_pct"],
           "duration_s": ours.duration}
    vectors = {f: PathLimits(**limits).vector(f, 6) for f in ("tau", "current", "actuator_speed",
                                                               "actuator_acceleration", "effort_rate")}
    for scheme, key in (("Collocation", "toppra"), ("Interpolation", "toppra_interpolation")):
        runs = [_toppra_plan(path, grid, a, b, c, 1000.0, scheme) for _ in range(3 if quick else 5)]
        sd, sdd, seconds = min(runs, key=lambda r: r[2])
        v = np.asarray(sd, dtype=float) ** 2
        dt = 2 * np.diff(grid) / (np.sqrt(v[:-1]) + np.sqrt(v[1:]))
        theirs = TimeOptimalPlan(grid, v, np.asarray(sdd, dtype=float), np.concatenate([[0.0], np.cumsum(dt)]),
                                 np.array([""] * (len(grid) - 1), dtype=object), {})
        checked = verify(model, chunked, theirs, vectors, vectors["tau"])
        out[f"{key}_grid_1000_ms"] = 1e3 * seconds
        out[f"{key}_max_violation_pct"] = checked["topp_max_violation_pct"]
        out[f"{key}_duration_s"] = float(theirs.t[-1])
    out["ratio_vs_toppra"] = out["toppra_grid_1000_ms"] / out["grid_1000_ms"]
    return out


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def controller_update(model):
    """One update from measured actuators one control period along the circle from the warm start."""
    ref = circle(period=1.57)
    ctrl = ComputedTorque().setup(model, ref)
    t = 0.5
    x_now, x_before = ref(t)[0], ref(t - 1e-3)[0]
    theta = model.inverse_kinematics(x_now)[model.mechanism.actuators]
    thetadot = np.asarray(model.task_functions["velocity_map"](x_now) @ ref(t)[1]).ravel()[model.mechanism.actuators]
    data = ctrl.create_data(x_before)
    us = ctrl.time_update(data, t, theta, thetadot, repeats=2000)
    iterations = int(ctrl.evaluate_update(t, theta, thetadot, data.memory)["work"][0])
    return us, iterations


_START = r"""
import json, sys, time
t0 = time.perf_counter()
import srspm_ctrl as sc
from srspm_ctrl.control import ComputedTorque
from srspm_ctrl.simulation.free_fall import simulate_free_fall
from srspm_ctrl.trajectories import circle
t1 = time.perf_counter()
m = sc.load_model("srspm")
ctrl = ComputedTorque().setup(m, circle(period=1.57))
simulate_free_fall(m, [0, 0, 1.1, 0, 0, 0], duration=0.01, output_steps=1)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "ready_s": t2 - t1, "compiled": ctrl.compiled.compiled}))
"""


def start_times():
    """Build + compile with an empty cache, then the same start with the cache filled (fresh processes)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, SRSPM_CTRL_CACHE=cache)
        runs = []
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", _START], env=env, capture_output=True, text=True, check=True)
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    return {"cold_start_s": runs[0]["ready_s"], "cached_start_s": runs[1]["ready_s"], "import_s": runs[1]["import_s"],
            "compiled": runs[1]["compiled"]}


def command_times(repeats=3):
    """What a user waits for at the shell: ``srspm-ctrl`` commands end to end, cache filled, bytecode written.

    Best of ``repeats`` after one warm-up each; the peer is the floor any CasADi tool pays, a process
    that only imports casadi and numpy.
    """
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    exe = shutil.which("srspm-ctrl") or sys.executable
    prefix = [exe] if exe != sys.executable else [sys.executable, "-m", "srspm_ctrl.cli"]
    scenario = str(Path(__file__).resolve().parent.parent / "scenarios" / "circle.yaml")

    def best(args, writes=False):
        times = []
        for k in range(repeats + 1):
            with tempfile.TemporaryDirectory() as out:
                t0 = time.perf_counter()
                subprocess.run(args + (["--out", out + "/run"] if writes else []), env=env, capture_output=True,
                               check=True)
                if k:
                    times.append(time.perf_counter() - t0)
        return min(times)

    return {
        "run_circle_no_plots_s": best(prefix + ["run", scenario, "--no-plots", "--quiet"], writes=True),
        "run_circle_plots_s": best(prefix + ["run", scenario, "--quiet"], writes=True),
        "list_s": best(prefix + ["list"]),
        "import_casadi_numpy_s": best([sys.executable, "-c", "import casadi, numpy"]),
    }


_SWEEP_STUDY = {
    "name": "bench_36", "base": "circle", "set": {"controller.kd": None},
    "grid": {"controller.kp": [1000.0, 2000.0, 4000.0, 8000.0, 16000.0, 32000.0],
             "plant.model_overrides.platform.mass": [0.15, 0.18, 0.20339, 0.23, 0.26, 0.29]},
}

_FIRST_POINT = r"""
import json, sys, tempfile, time
t0 = time.perf_counter()
import srspm_ctrl as sc
from srspm_ctrl.studies.sweep import run_sweep
t1 = time.perf_counter()
study = json.loads(sys.argv[1])
with tempfile.TemporaryDirectory() as out:
    result = run_sweep(study, out + "/s", workers=0, progress=False, plots=False)
print(json.dumps({"import_s": t1 - t0, "prepare_s": result.timings["prepare_s"],
                  "first_point_s": result.timings["first_point_s"]}))
"""


def sweeps(quick):
    """Studies: the same 36 points in a plain loop here, on 1 and on 2 Dask workers; first and new points.

    The plain loop is the engine's own work without Dask or files (each point checked and run on
    the prepared group); the workers' throughput is timed from the first task sent to the last
    row written (the cluster started and its workers prepared before); end-to-end times beside.
    """
    import copy

    from srspm_ctrl.scenarios.base import scenario_from_dict
    from srspm_ctrl.studies.sweep import plan_sweep, run_sweep
    from srspm_ctrl.studies.sweep_spec import sweep_from_dict

    study = sweep_from_dict(copy.deepcopy(_SWEEP_STUDY))
    plan = plan_sweep(study)
    group = next(iter(plan.groups.values()))
    points = [p.data for p in plan.points]
    repeats = 1 if quick else 3
    plain = []
    for _ in range(repeats):
        start = time.perf_counter()
        for data in points:
            group.prepared.run(group.prepared.check(data))
        plain.append(time.perf_counter() - start)
    plain_s = min(plain)
    runs = {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            best = None
            for r in range(repeats):
                result = run_sweep(study, f"{tmp}/w{workers}_{r}", workers=workers, progress=False, plots=False)
                t = result.timings
                pps = (t["points_run"] - 1) / t["dispatch_s"]  # the first point ran here, checking the metrics
                if best is None or pps > best["points_per_s"]:
                    best = {"points_per_s": pps, "dispatch_s": t["dispatch_s"], "cluster_s": t["cluster_s"],
                            "end_to_end_s": result.wall_s, "completed": result.counts["completed"]}
            runs[workers] = best
    # a point never seen against a repeated one, the group prepared (cache warm for the structure)
    repeated_data = points[7]
    group.prepared.run(group.prepared.check(repeated_data))
    timed = {"repeated": [], "new": []}
    rng = np.random.default_rng(5)
    for _ in range(5 if quick else 15):
        data = copy.deepcopy(repeated_data)
        data["controller"]["kp"] = float(rng.uniform(1000, 30000))
        data["plant"]["model_overrides"]["platform"]["mass"] = float(rng.uniform(0.15, 0.29))
        for label, d in (("repeated", repeated_data), ("new", data)):
            start = time.perf_counter()
            group.prepared.run(group.prepared.check(d))
            timed[label].append(time.perf_counter() - start)
    new_s, repeated_s = statistics.median(timed["new"]), statistics.median(timed["repeated"])
    # what the plant's runtime parameters cost: the circle with folded numbers against the parametric plant
    folded_spec = sc.load_scenario("circle")
    folded = folded_spec.kind_object().prepare(folded_spec, {"controller.kp"})
    base = copy.deepcopy(points[0])
    walls = {"folded": [], "parametric": []}
    for _ in range(5 if quick else 15):
        walls["folded"].append(folded.run(folded.check(base)).summary["wall_time_s"])
        walls["parametric"].append(group.prepared.run(group.prepared.check(base)).summary["wall_time_s"])
    # a hand-written loop of run_scenario over new gains (a new controller set up per point)
    naive = []
    for kp in (1100.0, 2300.0, 4700.0):
        data = copy.deepcopy(points[0])
        data["controller"]["kp"] = kp
        data["plant"] = {}
        start = time.perf_counter()
        sc.run_scenario(scenario_from_dict(data), progress=False)
        naive.append(time.perf_counter() - start)
    first = {}
    for label in ("cold", "warm"):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, SRSPM_CTRL_CACHE=cache) if label == "cold" else dict(os.environ)
            one = dict(copy.deepcopy(_SWEEP_STUDY), grid={"controller.kp": [1500.0],
                                                          "plant.model_overrides.platform.mass": [0.21]})
            out = subprocess.run([sys.executable, "-c", _FIRST_POINT, json.dumps(one)], env=env,
                                 capture_output=True, text=True, check=True)
            first[label] = json.loads(out.stdout.strip().splitlines()[-1])
    plain_pps = len(points) / plain_s
    return {
        "points": len(points),
        "plain_loop_points_per_s": plain_pps,
        "points_per_s": {"workers_1": runs[1]["points_per_s"], "workers_2": runs[2]["points_per_s"]},
        "scaling_2_workers": runs[2]["points_per_s"] / runs[1]["points_per_s"],
        "ratio_2_workers_vs_plain_loop": runs[2]["points_per_s"] / plain_pps,
        "overhead_per_point_ms": 1e3 * (1.0 / runs[1]["points_per_s"] - 1.0 / plain_pps),
        "end_to_end_s": {"workers_1": runs[1]["end_to_end_s"], "workers_2": runs[2]["end_to_end_s"]},
        "cluster_start_s": {"workers_1": runs[1]["cluster_s"], "workers_2": runs[2]["cluster_s"]},
        "first_point_s": first["cold"]["prepare_s"] + first["cold"]["first_point_s"],
        "first_point_cached_s": first["warm"]["prepare_s"] + first["warm"]["first_point_s"],
        "new_parameter_s": new_s,
        "repeated_point_s": repeated_s,
        "new_vs_repeated": new_s / repeated_s,
        "circle_run_s": {"folded_plant": min(walls["folded"]), "parametric_plant": min(walls["parametric"])},
        "run_scenario_loop_per_point_s": statistics.median(naive),
    }


def mpc(quick):
    """The MPC on its shipped scenarios (per-step wall times as Python drives them), beside computed torque under
    the same limit and beside the same QP solved by CasADi's qpOASES and OSQP plugins between compiled halves."""
    from srspm_ctrl.scenarios.base import scenario_from_dict
    from srspm_ctrl.spec.files import load_yaml

    def short(name, duration, **controller):
        spec = sc.load_scenario(name)
        data = load_yaml(spec.file)
        data["duration"] = duration
        data["controller"].update(controller)
        return scenario_from_dict(data, file=spec.file)

    rect = sc.run_scenario("rectangle_2s_mpc", progress=False).summary
    clipped = sc.run_scenario("rectangle_2s_limits", progress=False).summary
    circles = [sc.run_scenario("circle_mpc", progress=False).summary for _ in range(1 if quick else 3)]
    circle_best = min(circles, key=lambda c: c["wall_time_s"])
    peers = {}
    for solver in ("qpoases", "osqp"):
        peers[solver] = sc.run_scenario(short("rectangle_2s_mpc", 0.5, solver=solver), progress=False).summary
    ours = sc.run_scenario(short("rectangle_2s_mpc", 0.5), progress=False).summary
    return {
        "horizon": rect["mpc_horizon"],
        "horizon_s": rect["mpc_horizon_s"],
        "blocks": rect["mpc_blocks"],
        "step_us": {"median": rect["mpc_step_us_median"], "p99": rect["mpc_step_us_p99"], "max": rect["mpc_step_us_max"]},
        "rectangle_2s": {"max_error_after_settle_m": rect["max_error_after_settle_m"], "peak_tau": rect["peak_tau"],
                         "effort_violation": rect["mpc_effort_violation"], "plan_excess": rect["mpc_plan_excess"],
                         "fallbacks": rect["mpc_fallbacks"], "wall_s": rect["wall_time_s"]},
        "ctc_clipped": {"rectangle_2s": {"max_error_after_settle_m": clipped["max_error_after_settle_m"],
                                         "clip_count": clipped["clip_count"]}},
        "circle": {"wall_s": circle_best["wall_time_s"], "simulated_s": circle_best["simulated_s"],
                   "max_error_after_settle_m": circle_best["max_error_after_settle_m"],
                   "step_us_median": circle_best["mpc_step_us_median"]},
        "same_qp_other_solvers_step_us_median": {"daqp_compiled": ours["mpc_step_us_median"],
                                                 **{k: v["mpc_step_us_median"] for k, v in peers.items()}},
        "ratio_vs_qpoases": peers["qpoases"]["mpc_step_us_median"] / ours["mpc_step_us_median"],
        "ratio_vs_osqp": peers["osqp"]["mpc_step_us_median"] / ours["mpc_step_us_median"],
    }


def _python_steps_us(name, steps=2000):
    """Median µs of ``Controller.step`` called from Python once per control period along the scenario's reference
    (the measurements, the reference's exact actuator coordinates and rates, computed beforehand)."""
    spec = sc.load_scenario(name)
    parts, model = spec.parts, spec.model()
    reference = parts["trajectory"]
    ctrl = parts["controller_class"](parts["controller_settings"]).setup(model, reference)
    times = ctrl.period * np.arange(steps)
    x, xd, _ = reference.sample(times)
    coordinates, jacobian = model.task_functions["actuator_coordinates"], model.task_functions["actuator_jacobian"]
    measured = [(np.asarray(coordinates(xi), float).ravel(), np.asarray(jacobian(xi) @ vi, float).ravel())
                for xi, vi in zip(x, xd)]
    data = ctrl.create_data()
    samples = []
    for t, (theta, thetadot) in zip(times, measured):
        t0 = time.perf_counter()
        ctrl.step(data, float(t), theta, thetadot)
        samples.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(samples))


def deployed(quick):
    """Exported controllers (computed torque on the circle, the MPC on the rectangle) in their 1 kHz harness,
    against the same controllers stepped from Python in the closed loop; the single-precision MPC on the host;
    the Cortex-M7 sizes when the cross compiler is there."""
    from srspm_ctrl.scenarios.export import export_scenario

    seconds = 10.0 if quick else 60.0
    figures = {"harness_s": seconds}
    with tempfile.TemporaryDirectory() as tmp:
        for name, key in (("circle", "computed_torque"), ("rectangle_2s_mpc", "mpc")):
            latency = export_scenario(name, Path(tmp) / name, build=True, run_rt_s=seconds)["latency"]
            python_us = _python_steps_us(name)
            figures[key] = {
                "scenario": name,
                "c_step_us": {q: latency[f"{q}_us"] for q in ("p50", "p99", "p999", "max")},
                "deadline_misses": latency["deadline_misses"], "steps": latency["steps"],
                "worst_wake_late_us": latency["worst_wake_late_us"], "sched_fifo": latency["sched_fifo"],
                "steal_ms": latency["steal_ms"],
                "python_step_us_median": python_us, "ratio_python_vs_c": python_us / latency["p50_us"],
            }
        single = export_scenario("rectangle_2s_mpc", Path(tmp) / "single", precision="single", build=True,
                                 run_rt_s=seconds)["latency"]
        figures["mpc"]["single_c_step_us"] = {q: single[f"{q}_us"] for q in ("p50", "p99", "p999", "max")}
        figures["cortex_m7"] = None
        if shutil.which("arm-none-eabi-gcc"):
            figures["cortex_m7"] = {
                key: {k: v for k, v in export_scenario(name, Path(tmp) / f"m7_{name}", precision="single",
                                                       target="cortex-m7")["sizes"].items()
                      if k in ("flash", "ram", "text", "data", "bss", "stack_step")}
                for name, key in (("circle", "computed_torque"), ("rectangle_2s_mpc", "mpc"))}
    return figures


#: the MuJoCo configurations the peer runs in: (label, timestep [s], stiff closures)
MUJOCO_SETTINGS = (("defaults_1ms", 1e-3, False), ("stiff_1ms", 1e-3, True), ("stiff_0.1ms", 1e-4, True))


def _crossing_time(t, measure, threshold):
    """The first time ``measure`` (sampled at ``t``) falls below ``threshold``, interpolated; None if never."""
    below = np.flatnonzero(measure < threshold)
    if not below.size or below[0] == 0:
        return None if not below.size else float(t[0])
    k = below[0]
    share = (measure[k - 1] - threshold) / (measure[k - 1] - measure[k])
    return float(t[k - 1] + share * (t[k] - t[k - 1]))


def mujoco_peer(quick):
    """MuJoCo beside us on the SRSPM and the 6-RSS, built from the same model files (an open tree closed by
    ``connect`` equalities, :class:`srspm_ctrl.testing.mujoco_twin.MujocoTwin`), in three configurations
    (MuJoCo's default constraint softness at 1 ms, the stiffest its documentation advises at 1 ms and at
    0.1 ms, RK4): the free fall and the tracked circle, wall time per simulated second against our run of the
    same scenario, loop-closure gap, energy drift, distance from our trajectory, and where its free fall passes
    the gain-type singularity at which ours stops. None without the ``mujoco`` package."""
    try:
        import mujoco
    except ImportError:
        return None
    from srspm_ctrl.dynamics.checks import conditioning, energy_drift_pct
    from srspm_ctrl.testing.mujoco_twin import MUJOCO_DEFAULT_CONSTRAINTS, MujocoTwin, stiff_constraints

    runs = 2 if quick else 5

    def constraints(timestep, stiff):
        return stiff_constraints(timestep) if stiff else MUJOCO_DEFAULT_CONSTRAINTS

    def twin(model, timestep, stiff):
        return MujocoTwin(model, timestep=timestep, constraints=constraints(timestep, stiff))

    def ours(name):
        spec = sc.load_scenario(name).with_changes({"outputs.plots": False})
        sc.run_scenario(spec, progress=False)  # build or load the compiled loop once
        results = [sc.run_scenario(spec, progress=False) for _ in range(runs)]
        return spec, min(results, key=lambda r: r.summary["wall_time_s"])

    out = {"version": mujoco.__version__, "integrator": "RK4",
           "settings": {label: dict(zip(("timestep_s", "solref", "solimp"),
                                        (dt, *map(list, constraints(dt, stiff)))))
                        for label, dt, stiff in MUJOCO_SETTINGS},
           "free_fall": {}, "circle": {}}
    for key, name in (("srspm", "freefall"), ("rss6", "freefall_rss6")):
        spec, res = ours(name)
        model, summary = spec.model(), res.summary
        simulated = summary["simulated_s"]
        entry = {"scenario": name, "simulated_s": simulated,
                 "ours": {"wall_s": summary["wall_time_s"], "wall_per_simulated_s": summary["wall_time_s"] / simulated,
                          "closure_gap_max_m": summary["e1_max"], "energy_drift_pct": summary["energy_drift_pct"]}}
        for label, dt, stiff in MUJOCO_SETTINGS:
            peer = twin(model, dt, stiff)
            falls = [peer.simulate_free_fall(res["x"][0], duration=simulated, outputs=len(res["x"]) - 1)
                     for _ in range(runs)]
            fall = min(falls, key=lambda f: f["wall_s"])
            entry[label] = {"wall_s": fall["wall_s"], "wall_per_simulated_s": fall["wall_s"] / simulated,
                            "closure_gap_max_m": float(fall["closure_gap_m"].max()),
                            "energy_drift_pct": float(np.max(np.abs(energy_drift_pct(fall["energy_J"])))),
                            "distance_from_ours_max_m": float(np.max(np.linalg.norm(fall["x"][:, :3] - res["x"][:, :3],
                                                                                      axis=1))),
                            "ratio_mujoco_vs_ours": fall["wall_s"] / summary["wall_time_s"]}
        out["free_fall"][key] = entry
    # the SRSPM's actuator-space free fall stops where rcond(J_d) falls below its threshold; MuJoCo has no such
    # stop, so its (stiff, 1 ms) fall is sampled every step and the same measure evaluated on its poses
    stop_spec = sc.load_scenario("freefall_actuator")
    stopped = sc.run_scenario(stop_spec, progress=False)
    model = stop_spec.model()
    fall = twin(model, 1e-3, True).simulate_free_fall(stopped["x"][0], duration=0.7, outputs=700)
    n = len(fall["x"])  # J_d of actuator space: the closures' Jacobian in the dependent (task and passive) coordinates
    extended = model.task_functions["inverse_kinematics"].map(n)(fall["x"].T)
    blocks = np.asarray(model.actuator.functions["dependent_jacobian"].map(n)(extended).full())  # (m, m N)
    size = blocks.shape[0]
    measure = conditioning(blocks.reshape(size, n, size).transpose(1, 0, 2), "rcond")
    threshold = stopped.summary["stop"]["threshold"]
    out["singularity"] = {"ours_stopped_at_s": stopped.summary["stop"]["detected_at_s"], "threshold": threshold,
                          "mujoco_stiff_1ms_crosses_at_s": _crossing_time(fall["t"], measure, threshold),
                          "mujoco_min_rcond": float(np.min(measure)),
                          "mujoco_continues_to_z_m": float(fall["x"][-1, 2])}
    for key, name in (("srspm", "circle"), ("rss6", "circle_rss6")):
        spec, res = ours(name)
        model, summary, parts = spec.model(), res.summary, spec.parts
        simulated = summary["simulated_s"]
        entry = {"scenario": name, "simulated_s": simulated,
                 "ours": {"wall_s": summary["wall_time_s"], "wall_per_simulated_s": summary["wall_time_s"] / simulated,
                          "max_error_after_settle_m": summary["max_error_after_settle_m"]}}
        for label, dt, stiff in MUJOCO_SETTINGS:
            peer = twin(model, dt, stiff)
            tracked = []
            for _ in range(runs):
                controller = parts["controller_class"](parts["controller_settings"]).setup(model, parts["trajectory"])
                tracked.append(peer.simulate_tracking(controller, parts["x0"], simulated, parts["xdot0"]))
            run = min(tracked, key=lambda r: r["wall_s"])
            after = run["error_m"][run["t"] >= parts["loop"].settle_time]
            entry[label] = {"wall_s": run["wall_s"], "wall_per_simulated_s": run["wall_s"] / simulated,
                            "controller_s": run["controller_s"], "stepping_s": run["wall_s"] - run["controller_s"],
                            "closure_gap_max_m": float(run["closure_gap_m"].max()),
                            "max_error_after_settle_m": float(after.max()),
                            "ratio_mujoco_vs_ours": run["wall_s"] / summary["wall_time_s"]}
        out["circle"][key] = entry
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (under a minute)")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    calls, runs = (2000, 1) if args.quick else (20000, 5)

    model = sc.load_model("srspm")
    oracle = PinocchioOracle(model)
    calls_us = per_call(model, oracle, calls)
    api = public_api(model, oracle, calls)
    batched = batch(model, oracle, repeats=3 if args.quick else 7)
    branches = all_branches(model, 5 if args.quick else 20)
    calibrated = calibration(args.quick)
    fall_act = freefall_actuator(model, 3 if args.quick else 9)
    fall = free_fall(model, oracle, runs)
    track = tracking(3 if args.quick else 9)
    machine = real_machine(3 if args.quick else 9)
    identified = identification(args.quick)
    atlas = workspace_atlas(args.quick)
    planned = topp(args.quick)
    update_us, update_iterations = controller_update(model)
    starts = start_times()
    commands = command_times(1 if args.quick else 3)
    studies = sweeps(args.quick)
    predictive = mpc(args.quick)
    deploy = deployed(args.quick)
    peer_mujoco = mujoco_peer(args.quick)

    figures = {
        "machine": {"cores": os.cpu_count(), "compiler": find_compiler(), "python": sys.version.split()[0]},
        "ops": {
            **{name: operation_count(model.task_functions[name])
               for name in ("forward_dynamics", "inverse_dynamics", "mass_matrix")},
            "control_law": operation_count(law_function(model, "actuator")),
            "fk_newton_step": operation_count(model.task_functions["fk_step"]),
        },
        "public_api_us": api["us"],
        "public_api_ratio_vs_pinocchio": api["ratio_vs_pinocchio"],
        "public_api_pinocchio_us": api["pinocchio_constraint_dynamics_us"],
        "public_api_compiled": api["compiled"],
        "batch": batched,
        "fk_all_branches": branches,
        "calibration": calibrated,
        "freefall_actuator": fall_act,
        "per_call_us": calls_us,
        "ratio_vs_pinocchio": {"forward_dynamics": calls_us["pinocchio"]["forward_dynamics"]
                               / calls_us["ours"]["forward_dynamics"]},
        "freefall_1s": fall,
        "circle": track["circle"],
        "lissajous": track["lissajous"],
        "real_machine": machine,
        "identification": identified,
        "workspace": atlas,
        "topp": planned,
        "controller_update_us": update_us,
        "controller_update_fk_steps": update_iterations,
        **starts,
        "cli": commands,
        "sweep": studies,
        "mpc": predictive,
        "deploy": deploy,
        "mujoco": peer_mujoco,
    }
    ours_fd, pin_fd = api["us"]["forward_dynamics"], api["pinocchio_constraint_dynamics_us"]
    rows = [
        ("m.forward_dynamics(x, xdot, tau) [us]", f"{ours_fd:.2f}", f"pinocchio {pin_fd:.2f}",
         f"{pin_fd / ours_fd:.1f}x"),
        ("m.inverse_dynamics [us]", f"{api['us']['inverse_dynamics']:.2f}", "-", "-"),
        ("m.inverse_kinematics [us]", f"{api['us']['inverse_kinematics']:.2f}", "-", "-"),
        ("m.forward_kinematics, 1 cm warm [us]", f"{api['us']['forward_kinematics']:.2f}", "-", "-"),
        ("m.energy [us]", f"{api['us']['energy']:.2f}", "-", "-"),
        ("batched FD, 10,000 states [1/s]", f"{batched['forward_dynamics']['states_per_s']:.3g}",
         f"pin loop {batched['pinocchio_loop']['states_per_s']:.3g}", f"{batched['ratio_vs_pinocchio_loop']:.1f}x"),
        ("every FK branch of one pose [ms]", f"{branches['ms']:.2f}", f"{branches['modes']} modes", "-"),
        ("Dietmaier's 40 postures [ms]", f"{branches['dietmaier']['ms']:.1f}",
         f"homotopy {branches['dietmaier']['homotopy_ms']:.0f}", f"{branches['dietmaier']['ratio_vs_homotopy']:.0f}x"),
        ("calibrate 50 poses, 48 parameters [s]", f"{calibrated['ours_s']:.3f}",
         f"scipy {calibrated['scipy_least_squares_s']:.2f}", f"{calibrated['ratio_vs_scipy']:.1f}x"),
        ("actuator free fall to singularity [s]", f"{fall_act['wall_s']:.4f}", "report 0.193",
         f"{fall_act['ratio_vs_report']:.1f}x"),
        ("compiled FD, private buffered [us]", f"{calls_us['ours']['forward_dynamics']:.2f}",
         f"pinocchio {calls_us['pinocchio']['forward_dynamics']:.2f}",
         f"{calls_us['pinocchio']['forward_dynamics'] / calls_us['ours']['forward_dynamics']:.1f}x"),
        ("1 s free fall, 100 outputs [s]", f"{fall['ours_s']:.4f}", f"pin+scipy {fall['pinocchio_s']:.3f}",
         f"{fall['ratio_vs_pinocchio']:.0f}x"),
        ("  vs report C++ [s]", f"{fall['ours_s']:.4f}", "report 0.036", f"{fall['ratio_vs_report']:.1f}x"),
        ("circle 1.57 s at 1 kHz [s]", f"{track['circle']['wall_s']:.4f}", "report 0.552",
         f"{track['circle']['ratio_vs_report']:.1f}x"),
        ("lissajous 3.14 s at 1 kHz [s]", f"{track['lissajous']['wall_s']:.4f}", "report 1.24",
         f"{track['lissajous']['ratio_vs_report']:.1f}x"),
        ("electric circle (rotors, friction, drives) [s]", f"{machine['electric']['wall_s']:.4f}",
         f"ideal {machine['ideal']['wall_s']:.4f}", f"{machine['wall_ratio_electric_vs_ideal']:.1f}x slower"),
        ("  without the current loop's lag [s]", f"{machine['electric_no_lag']['wall_s']:.4f}",
         f"ideal {machine['ideal']['wall_s']:.4f}", f"{machine['wall_ratio_no_lag_vs_ideal']:.1f}x slower"),
        ("MPC step within current and speed limits [us]", f"{machine['mpc']['electric']['step_us_median']:.0f}",
         f"ideal, 1 kN {machine['mpc']['ideal']['step_us_median']:.0f}",
         f"{machine['mpc']['step_ratio_electric_vs_ideal']:.2f}x"),
        ("regressor, one sample, actuator space [us]", f"{identified['regressor_us_per_sample']:.1f}",
         f"pin open tree {identified['pinocchio_open_tree_regressor_us']:.1f}",
         f"{identified['ratio_vs_pinocchio_open_tree']:.1f}x"),
        ("identify a 10 s log at 1 kHz [s]", f"{identified['identify_s']:.2f}", f"{identified['log_samples']} samples",
         "-"),
        ("workspace atlas, 64^3 poses [poses/s]", f"{atlas['poses_per_s']:.3g}",
         f"numpy by hand {atlas['numpy_peer_poses_per_s']:.3g}", f"{atlas['ratio_vs_numpy_peer']:.2f}x"),
        ("  6-D map on 2 Dask workers [s]", f"{atlas['dask_6d']['wall_s']:.1f}", f"{atlas['dask_6d']['poses']:,} poses",
         "-"),
        ("time-optimal Lissajous, 1,000 grid points [ms]", f"{planned['grid_1000_ms']:.1f}",
         f"toppra {planned['toppra_grid_1000_ms']:.1f}", f"{planned['ratio_vs_toppra']:.1f}x"),
        ("  worst violation, 10x dense [%]", f"{planned['max_violation_pct']:.3f}",
         f"toppra {planned['toppra_max_violation_pct']:.2f}", "-"),
        ("controller update [us]", f"{update_us:.2f}", f"{update_iterations} Newton steps", "-"),
        ("cold start (build+compile) [s]", f"{starts['cold_start_s']:.2f}", "-", "-"),
        ("cached start [s]", f"{starts['cached_start_s']:.2f}", "-", "-"),
        ("srspm-ctrl run circle --no-plots [s]", f"{commands['run_circle_no_plots_s']:.2f}",
         f"import casadi+numpy {commands['import_casadi_numpy_s']:.2f}", "-"),
        ("srspm-ctrl run circle, figures [s]", f"{commands['run_circle_plots_s']:.2f}", "-", "-"),
        ("srspm-ctrl list [s]", f"{commands['list_s']:.2f}", "-", "-"),
        ("study, 2 workers [points/s]", f"{studies['points_per_s']['workers_2']:.1f}",
         f"plain loop {studies['plain_loop_points_per_s']:.1f}", f"{studies['ratio_2_workers_vs_plain_loop']:.2f}x"),
        ("study, 1 worker [points/s]", f"{studies['points_per_s']['workers_1']:.1f}",
         f"overhead {studies['overhead_per_point_ms']:.1f} ms/pt", "-"),
        ("study, new point / repeated [s]", f"{studies['new_parameter_s']:.4f}",
         f"repeated {studies['repeated_point_s']:.4f}", f"{studies['new_vs_repeated']:.2f}x"),
        ("study, first point, empty cache [s]", f"{studies['first_point_s']:.2f}",
         f"cached {studies['first_point_cached_s']:.2f}", "-"),
        ("MPC step, 20 steps, hard limits [us]", f"{predictive['step_us']['median']:.0f}",
         f"qpOASES {predictive['same_qp_other_solvers_step_us_median']['qpoases']:.0f}",
         f"{predictive['ratio_vs_qpoases']:.1f}x"),
        ("MPC step p99 / max [us]", f"{predictive['step_us']['p99']:.0f}", f"max {predictive['step_us']['max']:.0f}",
         "-"),
        ("rectangle_2s at 1 kN, max error [m]", f"{predictive['rectangle_2s']['max_error_after_settle_m']:.4f}",
         f"CT clipped {predictive['ctc_clipped']['rectangle_2s']['max_error_after_settle_m']:.3f}",
         f"{predictive['ctc_clipped']['rectangle_2s']['max_error_after_settle_m'] / predictive['rectangle_2s']['max_error_after_settle_m']:.1f}x"),
        ("circle_mpc run (1.57 s simulated) [s]", f"{predictive['circle']['wall_s']:.3f}", "real time 1.57",
         f"{1.57 / predictive['circle']['wall_s']:.1f}x"),
        ("exported CT step, 1 kHz harness p50 [us]", f"{deploy['computed_torque']['c_step_us']['p50']:.1f}",
         f"Python {deploy['computed_torque']['python_step_us_median']:.1f}",
         f"{deploy['computed_torque']['ratio_python_vs_c']:.2f}x"),
        ("  p99 / max [us]", f"{deploy['computed_torque']['c_step_us']['p99']:.1f}",
         f"max {deploy['computed_torque']['c_step_us']['max']:.0f}",
         f"{deploy['computed_torque']['deadline_misses']} miss"),
        ("exported MPC step, 1 kHz harness p50 [us]", f"{deploy['mpc']['c_step_us']['p50']:.0f}",
         f"Python {deploy['mpc']['python_step_us_median']:.0f}", f"{deploy['mpc']['ratio_python_vs_c']:.2f}x"),
        ("  p99 / max [us]", f"{deploy['mpc']['c_step_us']['p99']:.0f}", f"max {deploy['mpc']['c_step_us']['max']:.0f}",
         f"{deploy['mpc']['deadline_misses']} miss"),
        ("  single precision p50 / p99 [us]", f"{deploy['mpc']['single_c_step_us']['p50']:.0f}",
         f"p99 {deploy['mpc']['single_c_step_us']['p99']:.0f}", "-"),
        *([("Cortex-M7 flash, CT / MPC [B]", f"{deploy['cortex_m7']['computed_torque']['flash']}",
            f"MPC {deploy['cortex_m7']['mpc']['flash']}", "-")] if deploy["cortex_m7"] else []),
        ("circle, parametric plant [s]", f"{studies['circle_run_s']['parametric_plant']:.4f}",
         f"folded {studies['circle_run_s']['folded_plant']:.4f}",
         f"{studies['circle_run_s']['parametric_plant'] / studies['circle_run_s']['folded_plant']:.2f}x"),
    ]
    if peer_mujoco:
        for part, title in (("free_fall", "free fall"), ("circle", "tracked circle")):
            for key, entry in peer_mujoco[part].items():
                mj = entry["stiff_1ms"]
                rows.append((f"{key} {title}, wall per sim. s [s]", f"{entry['ours']['wall_per_simulated_s']:.4f}",
                             f"MuJoCo stiff 1 ms {mj['wall_per_simulated_s']:.4f}", f"{mj['ratio_mujoco_vs_ours']:.1f}x"))
                rows.append(("  closure gap, ours / MuJoCo stiff, default [m]",
                             f"{entry['ours'].get('closure_gap_max_m', float('nan')):.1e}",
                             f"{mj['closure_gap_max_m']:.1e}, {entry['defaults_1ms']['closure_gap_max_m']:.1e}", "-"))
        stop = peer_mujoco["singularity"]
        rows.append(("actuator free fall's stop at rcond 1e-3 [s]", f"{stop['ours_stopped_at_s']:.4f}",
                     f"MuJoCo passes {stop['mujoco_stiff_1ms_crosses_at_s']:.4f}", "-"))
    print(f"{'figure':<40}{'ours':>12}  {'peer':<22}{'ratio':>8}")
    for r in rows:
        print(f"{r[0]:<40}{r[1]:>12}  {r[2]:<22}{r[3]:>8}")
    print("operation counts:", figures["ops"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2)
    return figures


if __name__ == "__main__":
    main()
