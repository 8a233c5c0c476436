"""Side-by-side timings of srspm_ctrl against Pinocchio on the same SRSPM.

Prints a table and, with ``--json FILE``, writes the figures. Not part of the tests.

    python benchmarks/run.py [--quick] [--json out.json]

Figures (medians over many calls, both from Python, in one process):

- ``per_call_us.ours.forward_dynamics``: the task-space forward-dynamics ``casadi.Function``
  (SX virtual machine) called with numpy arrays;
- ``per_call_us.pinocchio.forward_dynamics``: ``pinocchio.constraintDynamics`` on the open tree
  with six 3-D loop closures at the same state (state conversion done beforehand);
- ``freefall_1s.ours_s``: the 1 s task-space free fall (RKF45, rtol 1e-10, 100 outputs), wall time;
- ``ops``: SX operation counts of the task-space Functions (deterministic).
"""

import argparse
import json
import statistics
import time

import numpy as np

import srspm_ctrl as sc
from srspm_ctrl.casadi_tools import operation_count
from srspm_ctrl.pinocchio_oracle import PinocchioOracle
from srspm_ctrl.simulate import simulate_free_fall


def _median_us(fn, calls, repeats=5):
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(samples)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls (under a minute)")
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args(argv)
    calls = 300 if args.quick else 3000

    model = sc.load_model("srspm")
    oracle = PinocchioOracle(model)
    pin = oracle.pin
    rng = np.random.default_rng(0)
    x = np.array([0, 0, 1.1, 0, 0, 0]) + rng.uniform(-0.1, 0.1, 6)
    xd = rng.normal(size=6) * 0.3
    tau = rng.normal(size=6) * 50
    fd = model.task_functions["forward_dynamics"]
    q_pin, v_pin = oracle.state(x, xd)
    tau_pin = oracle.joint_torques(tau)

    def ours():
        fd(x, xd, tau)

    def theirs():
        pin.constraintDynamics(oracle.pin_model, oracle.pin_data, q_pin, v_pin, tau_pin,
                               oracle.constraint_models, oracle.constraint_datas, oracle.settings)

    ours_us = _median_us(ours, calls)
    pin_us = _median_us(theirs, calls)
    runs = 1 if args.quick else 5
    fall = min(simulate_free_fall(model, [0, 0, 1.1, 0, 0, 0]).summary["wall_time_s"] for _ in range(runs))
    figures = {
        "ops": {name: operation_count(model.task_functions[name])
                for name in ("forward_dynamics", "inverse_dynamics", "mass_matrix")},
        "per_call_us": {"ours": {"forward_dynamics": ours_us}, "pinocchio": {"forward_dynamics": pin_us}},
        "ratio_vs_pinocchio": {"forward_dynamics": pin_us / ours_us},
        "freefall_1s": {"ours_s": fall, "report_cpp_s": 0.036},
        "path": "SX virtual machine (no compiled code yet)",
    }
    rows = [
        ("task-space FD per call [us]", f"{ours_us:.1f}", f"{pin_us:.1f}", f"{pin_us / ours_us:.2f}x"),
        ("1 s free fall [s]", f"{fall:.3f}", "-", "report C++ 0.036 s"),
    ]
    print(f"{'figure':<30}{'ours':>12}{'pinocchio':>12}{'ratio':>18}")
    for r in rows:
        print(f"{r[0]:<30}{r[1]:>12}{r[2]:>12}{r[3]:>18}")
    print("operation counts:", figures["ops"])
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(figures, fh, indent=2)
    return figures


if __name__ == "__main__":
    main()
