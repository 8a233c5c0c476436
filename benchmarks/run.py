"""Side-by-side timings of srspm_ctrl against Pinocchio on the same SRSPM (never part of the tests).

    python benchmarks/run.py [--quick] [--json out.json]

Prints a table and, with ``--json FILE``, writes every figure. All timings are wall-clock
medians on this machine, ours and the peer's in the same process; what each figure means is
in benchmarks/README.md.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import srspm_ctrl as sc
from srspm_ctrl.build.codegen import compile_functions, find_compiler
from srspm_ctrl.control import ComputedTorque
from srspm_ctrl.control.computed_torque import law_function
from srspm_ctrl.core.casadi_tools import BufferedFunction, operation_count
from srspm_ctrl.pinocchio_oracle import PinocchioOracle
from srspm_ctrl.simulation.free_fall import simulate_free_fall
from srspm_ctrl.trajectories import circle

HOME = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
REPORT = {"freefall_1s_s": 0.036, "circle_s": 0.552, "lissajous_s": 1.24}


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


def per_call(model, oracle, calls):
    """Task-space forward dynamics per call: ours compiled (buffered, and plain), VM, Pinocchio."""
    rng = np.random.default_rng(0)
    x = HOME + rng.uniform(-0.1, 0.1, 6)
    xd = rng.normal(size=6) * 0.3
    tau = rng.normal(size=6) * 50
    fd = model.task_functions["forward_dynamics"]
    lib = compile_functions([fd], "bench_forward_dynamics", spec_digest=model.spec.digest())
    buffered = BufferedFunction(lib["forward_dynamics"])
    pin = oracle.pin
    q_pin, v_pin = oracle.state(x, xd)
    tau_pin = oracle.joint_torques(tau)

    def theirs():
        pin.constraintDynamics(oracle.pin_model, oracle.pin_data, q_pin, v_pin, tau_pin,
                               oracle.constraint_models, oracle.constraint_datas, oracle.settings)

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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (under a minute)")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    calls, runs = (2000, 1) if args.quick else (20000, 5)

    model = sc.load_model("srspm")
    oracle = PinocchioOracle(model)
    calls_us = per_call(model, oracle, calls)
    fall = free_fall(model, oracle, runs)
    track = tracking(3 if args.quick else 9)
    update_us, update_iterations = controller_update(model)
    starts = start_times()

    figures = {
        "machine": {"cores": os.cpu_count(), "compiler": find_compiler(), "python": sys.version.split()[0]},
        "ops": {
            **{name: operation_count(model.task_functions[name])
               for name in ("forward_dynamics", "inverse_dynamics", "mass_matrix")},
            "control_law": operation_count(law_function(model, "actuator")),
            "fk_newton_step": operation_count(model.task_functions["fk_step"]),
        },
        "per_call_us": calls_us,
        "ratio_vs_pinocchio": {"forward_dynamics": calls_us["pinocchio"]["forward_dynamics"]
                               / calls_us["ours"]["forward_dynamics"]},
        "freefall_1s": fall,
        "circle": track["circle"],
        "lissajous": track["lissajous"],
        "controller_update_us": update_us,
        "controller_update_fk_steps": update_iterations,
        **starts,
    }
    ours_fd, pin_fd = calls_us["ours"]["forward_dynamics"], calls_us["pinocchio"]["forward_dynamics"]
    rows = [
        ("task-space FD per call [us]", f"{ours_fd:.2f}", f"pinocchio {pin_fd:.2f}", f"{pin_fd / ours_fd:.1f}x"),
        ("1 s free fall, 100 outputs [s]", f"{fall['ours_s']:.4f}", f"pin+scipy {fall['pinocchio_s']:.3f}",
         f"{fall['ratio_vs_pinocchio']:.0f}x"),
        ("  vs report C++ [s]", f"{fall['ours_s']:.4f}", "report 0.036", f"{fall['ratio_vs_report']:.1f}x"),
        ("circle 1.57 s at 1 kHz [s]", f"{track['circle']['wall_s']:.4f}", "report 0.552",
         f"{track['circle']['ratio_vs_report']:.1f}x"),
        ("lissajous 3.14 s at 1 kHz [s]", f"{track['lissajous']['wall_s']:.4f}", "report 1.24",
         f"{track['lissajous']['ratio_vs_report']:.1f}x"),
        ("controller update [us]", f"{update_us:.2f}", f"{update_iterations} Newton steps", "-"),
        ("cold start (build+compile) [s]", f"{starts['cold_start_s']:.2f}", "-", "-"),
        ("cached start [s]", f"{starts['cached_start_s']:.2f}", "-", "-"),
    ]
    print(f"{'figure':<34}{'ours':>12}  {'peer':<22}{'ratio':>8}")
    for r in rows:
        print(f"{r[0]:<34}{r[1]:>12}  {r[2]:<22}{r[3]:>8}")
    print("operation counts:", figures["ops"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2)
    return figures


if __name__ == "__main__":
    main()
