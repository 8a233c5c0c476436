"""The calibration's accuracy on machines no test tuned for: the figures of docs/calibration.md's "Measured".

For each family: 50 poses chosen by ``calibration_poses``; 30 machines off the drawing (``perturbed_spec``,
seeds 5000-5029), each measured there by the simulated tracker and calibrated with every pose fitted; the
share of parameters within 3 reported standard deviations of the truth, and the error at 40 poses no
calibration saw (solved from their readings) against the same with the true parameters.

    python tools/calibration_study.py [FAMILY_MODEL ...] [--json FILE]      # default srspm rss6 pus6, ~2 min
"""

import argparse
import json

import numpy as np

import srspm_ctrl as sc
from srspm_ctrl.calibration import CalibrationModel, candidate_poses, perturbed_spec, pose_from_readings


def _unseen_error(result, theta, unseen):
    x = pose_from_readings(result.model, theta, unseen.readings, unseen.observed)
    return float(np.sqrt(np.mean(np.sum((x[:, :3] - unseen.observed[:, :3]) ** 2, axis=1))))


def study(name, machines=30):
    nominal = sc.load_model(name)
    chosen = sc.calibration_poses(nominal, 50, seed=5)
    check = candidate_poses(nominal, 300, seed=11)[200:240]
    inside, ratios, before, seconds = [], [], [], []
    for seed in range(5000, 5000 + machines):
        true = sc.load_model(perturbed_spec(nominal.spec, seed=seed))
        theta = CalibrationModel(true).nominal
        result = sc.calibrate(sc.simulate_measurements(true, chosen.poses, seed=seed), nominal, held_out=0.0)
        seconds.append(result.seconds)
        if result.identified.size == theta.size:  # else the kept parameters' errors are absorbed by others
            inside.append(float(np.mean(np.abs(result.theta - theta) <= 3 * result.std)))
        unseen = sc.simulate_measurements(true, check, seed=seed + 1)
        ratios.append(_unseen_error(result, result.theta, unseen) / _unseen_error(result, theta, unseen))
        before.append(_unseen_error(result, result.model.nominal, unseen))
    return {"identified": int(result.identified.size), "parameters": len(result.theta),
            "within_3_sigma": float(np.mean(inside)) if inside else None,
            "within_3_sigma_worst_machine": min(inside) if inside else None,
            "unseen_error_vs_noise_median": float(np.median(ratios)), "unseen_error_vs_noise_worst": max(ratios),
            "drawing_error_median_m": float(np.median(before)), "seconds_median": float(np.median(seconds)),
            "O1": chosen.O1, "random_O1": chosen.random_O1}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="*", default=["srspm", "rss6", "pus6"])
    parser.add_argument("--json", help="write the figures to this file")
    args = parser.parse_args()
    figures = {}
    for name in args.models:
        figures[name] = study(name)
        print(name, json.dumps(figures[name]), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)


if __name__ == "__main__":
    main()
