"""Model-predictive cueing against the best classical washout in the same workspace: the comparison
docs/cueing.md quotes, measured again.

    python tools/cueing_study.py [--model srspm] [--manoeuvres a,b] [--untuned] [--mpc KEY=VALUE ...]
                                 [--head X,Y,Z] [--out FILE.json]

For each manoeuvre: the MPC's run (its settings from ``--mpc``), the workspace it used (its largest
displacement and angle), the classical washout tuned within that workspace and the exact model's margins
(:func:`srspm_ctrl.cueing.tune_classical`, 432 settings), and the MPC's perceived specific-force and
angular-velocity errors against the tuned washout's, as a change in per cent (negative: the MPC's is lower).
``--untuned`` adds manoeuvres the shipped settings were not chosen on (other speeds, amplitudes and lengths,
from the same vehicle model). Prints a table and writes the rows as JSON.
"""

import argparse
import json
import sys
import time

import numpy as np

import srspm_ctrl as sc
from srspm_ctrl.cueing import cue, manoeuvre, tune_classical
from srspm_ctrl.cueing.mpc import MPCCueing
from srspm_ctrl.cueing.manoeuvres import (RATE, aircraft_telemetry, blend, braking, car_telemetry, path_heading, slalom,
                                          speed_profile)


def untuned():
    """Manoeuvres from the same vehicle model that the shipped settings were not chosen on."""
    t = np.arange(0.0, 7.0 + 1e-9, 1.0 / RATE)
    x = 25.0 * t  # a double lane change at 25 m/s, 3 m each way over 40 m
    double = car_telemetry(t, np.full_like(t, 25.0),
                           path_heading(x, 3.0 * (blend(x, 25.0, 40.0) - blend(x, 90.0, 40.0))), "double_lane_change")
    launch = 3.0 * (blend(t, 1.0, 0.5) - blend(t, 5.0, 0.5))  # from rest at 3 m/s^2 for 4 s
    t_flare = np.arange(0.0, 8.0 + 1e-9, 1.0 / RATE)  # pitch up 4 deg at 2 deg/s while decelerating at 1.5 m/s^2
    return [double,
            braking(14.0, 3.0, 1.0, name="gentle_braking"),
            car_telemetry(t, speed_profile(t, 0.0, launch), np.zeros_like(t), "launch"),
            slalom(10.0, 24.0, 5.0, start=10.0, name="tight_slalom"),
            aircraft_telemetry(t_flare, -1.5 * blend(t_flare, 2.0, 1.0), np.radians(4.0) * blend(t_flare, 1.0, 2.0),
                               "flare", "a landing flare")]


def compare(telemetry, model, mpc, head):
    began = time.perf_counter()
    ours = cue(telemetry, mpc, model=model, head=head)
    mpc_s = time.perf_counter() - began
    used = ours.summary()["workspace_used"]
    displacement, angle = max(used["displacement_m"]), max(used["angle_rad"])
    tuned, info = tune_classical(telemetry, displacement=displacement * 1.0001, angle=angle * 1.0001, model=model,
                                 head=head)
    row = {"manoeuvre": telemetry.name, "displacement_m": displacement, "angle_rad": angle,
           "mpc": ours.metrics["perceived_error_rms"], "mpc_s": mpc_s, "tuned_settings": info["settings"],
           "fitting": info["fitting"]}
    if tuned is None:
        row["classical"] = None
        return row
    row["classical"] = tuned.metrics["perceived_error_rms"]
    for kind in ("total_specific_force", "total_angular_velocity", "in_thresholds"):
        row[f"{kind}_change_pct"] = 100.0 * (row["mpc"][kind] / row["classical"][kind] - 1.0)
    return row


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="srspm")
    parser.add_argument("--manoeuvres", help="comma-separated shipped manoeuvres (default all)")
    parser.add_argument("--untuned", action="store_true", help="add manoeuvres the settings were not chosen on")
    parser.add_argument("--only-untuned", action="store_true", help="only those")
    parser.add_argument("--mpc", nargs="*", default=[], help="MPC settings, KEY=VALUE")
    parser.add_argument("--head", default="0,0,0.8", help="the head in the platform frame [m] (default 0,0,0.8)")
    parser.add_argument("--out", help="write the rows as JSON here")
    args = parser.parse_args(argv)
    model = sc.load_model(args.model)
    mpc = MPCCueing(**{k: float(v) for k, v in (item.split("=", 1) for item in args.mpc)})
    head = [float(v) for v in args.head.split(",")]
    names = [] if args.only_untuned else (args.manoeuvres.split(",") if args.manoeuvres else
                                          ["lane_change", "braking", "slalom", "take_off"])
    telemetries = [manoeuvre(n) for n in names] + (untuned() if args.untuned or args.only_untuned else [])
    rows = []
    print(f"{'manoeuvre':20s} {'MPC force, rate, thresholds':>27s} {'classical':>27s} {'force':>8s} {'rate':>8s} "
          f"{'both':>8s}  workspace")
    for telemetry in telemetries:
        row = compare(telemetry, model, mpc, head)
        rows.append(row)
        m, c = row["mpc"], row["classical"]
        if c is None:
            print(f"{row['manoeuvre']:20s} no classical setting fits the MPC's workspace", flush=True)
            continue
        print(f"{row['manoeuvre']:20s} {m['total_specific_force']:8.3f} {m['total_angular_velocity']:8.4f} "
              f"{m['in_thresholds']:8.3f}  {c['total_specific_force']:8.3f} {c['total_angular_velocity']:8.4f} "
              f"{c['in_thresholds']:8.3f}  {row['total_specific_force_change_pct']:+7.1f}% "
              f"{row['total_angular_velocity_change_pct']:+7.1f}% {row['in_thresholds_change_pct']:+7.1f}%  "
              f"{row['displacement_m']:.3f} m, {np.degrees(row['angle_rad']):.1f} deg ({row['fitting']} fit)",
              flush=True)
    if args.out:
        with open(args.out, "w") as handle:
            json.dump({"model": args.model, "mpc": vars(mpc), "head": head, "rows": rows}, handle, indent=2,
                      default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
