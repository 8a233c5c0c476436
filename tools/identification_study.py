"""Identification on machines it was not tuned to: the numbers docs/identification.md quotes, measured again.

    python tools/identification_study.py [--out DIR] [--seeds N] [--machines a,b] [--no-loop]

Two studies on the machines of tests/identification/synthetic.py (``UNTUNED``):

- **open loop**: logs the machine would write following a random Fourier motion exactly (commanded efforts,
  noisy positions), ``--seeds`` of them per machine: the share of base parameters whose truth lies within
  the reported 3 sigma, the held-out effort error, the time.
- **closed loop** (``--no-loop`` skips it): the shipped excitation run on the machine by the nominal model's
  controller, with the machine's sensor noise; identified by ``wls`` and ``idim_iv``; the Lissajous curve then
  tracked with each identified model, the true one and the nominal one (error after settling).

Prints a table per study and writes ``study.json`` to ``--out``.
"""

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "identification"))

import srspm_ctrl as sc  # noqa: E402
from srspm_ctrl.dynamics.regressor import Regressor  # noqa: E402
from synthetic import UNTUNED, newcomer, untuned_logs  # noqa: E402


def _inside(result, machine):
    truth = result.base.combination @ Regressor(machine).values()
    return float(np.mean(np.abs(result.beta["estimate"] - truth) <= 3 * result.beta_std))


def open_loop(names, seeds):
    rows = []
    for name in names:
        for seed in range(seeds):
            nominal, machine, log, held = untuned_logs(name, seed)
            began = time.perf_counter()
            result = sc.identify(log, nominal, validate=held, plots=False)
            rows.append({"machine": name, "seed": seed, "inside_3sigma": _inside(result, machine),
                         "held_out_pct": result.report["validation"]["torque_rms_error_pct"],
                         "s": time.perf_counter() - began})
            print(f"{name:22s} seed {seed}: {100 * rows[-1]['inside_3sigma']:5.1f} % within 3 sigma, held-out "
                  f"{rows[-1]['held_out_pct']:.2f} % RMS, {rows[-1]['s']:.1f} s", flush=True)
    return rows


def _fresh(folder):
    if folder.exists():
        shutil.rmtree(folder)
    return folder


def closed_loop(names, out):
    rows = []
    for name in names:
        arguments, noise, _ = UNTUNED[name]
        nominal, machine = newcomer(**arguments)
        folder = out / name
        folder.mkdir(parents=True, exist_ok=True)
        nominal_file, truth_file = folder / "nominal.yaml", folder / "truth.yaml"
        nominal_file.write_text(yaml.safe_dump(nominal.spec.to_dict() | {"name": f"{name}_nominal"}, sort_keys=False))
        truth_file.write_text(yaml.safe_dump(machine.spec.to_dict() | {"name": f"{name}_truth"}, sort_keys=False))
        on_machine = {"model": str(nominal_file), "plant.model": str(truth_file), "plant.noise_std": noise,
                      "outputs.plots": False}
        excitation = sc.load_scenario("excitation_electric").with_changes(on_machine)
        sc.run_scenario(excitation, progress=False).save(_fresh(folder / "excitation_run"))
        loop = folder / "excitation.yaml"  # the loop as it ran, for idim_iv
        loop.write_text(yaml.safe_dump(excitation.data, sort_keys=False))
        lissajous = sc.load_scenario("lissajous_electric")
        sc.run_scenario(lissajous.with_changes(on_machine), progress=False).save(_fresh(folder / "lissajous_run"))
        row = {"machine": name}
        tracking = {}
        for estimator in ("wls", "idim_iv"):
            began = time.perf_counter()
            result = sc.identify(folder / "excitation_run", nominal, out_dir=_fresh(folder / estimator),
                                 validate=folder / "lissajous_run", plots=False, estimator=estimator,
                                 scenario=str(loop) if estimator == "idim_iv" else None)
            row[estimator] = {"inside_3sigma": _inside(result, machine), "s": time.perf_counter() - began,
                              "held_out_pct": result.report["validation"]["torque_rms_error_pct"]}
            tracking[estimator] = lissajous.with_changes({"model": str(folder / estimator / "identified.yaml"),
                                                          "plant.model": str(truth_file), "outputs.plots": False})
        tracking["true"] = lissajous.with_changes({"model": str(truth_file), "outputs.plots": False})
        tracking["nominal"] = lissajous.with_changes({"model": str(nominal_file), "plant.model": str(truth_file),
                                                      "outputs.plots": False})
        error = {k: sc.run_scenario(v, progress=False).summary["max_error_after_settle_m"] for k, v in tracking.items()}
        row["tracking_um"] = {k: 1e6 * v for k, v in error.items()}
        row["against_true"] = {k: error[k] / error["true"] for k in ("wls", "idim_iv", "nominal")}
        print(f"{name:22s}: within 3 sigma wls {100 * row['wls']['inside_3sigma']:.1f} %, idim_iv "
              f"{100 * row['idim_iv']['inside_3sigma']:.1f} %; held-out {row['wls']['held_out_pct']:.2f} / "
              f"{row['idim_iv']['held_out_pct']:.2f} % RMS; Lissajous after settling: true "
              f"{row['tracking_um']['true']:.1f} um, wls x{row['against_true']['wls']:.2f}, idim_iv "
              f"x{row['against_true']['idim_iv']:.2f}, nominal x{row['against_true']['nominal']:.1f}", flush=True)
        rows.append(row)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="identification_study", help="output folder (default %(default)s)")
    parser.add_argument("--seeds", type=int, default=3, help="open-loop logs per machine (default 3)")
    parser.add_argument("--machines", help="comma-separated names of tests/identification/synthetic.py's UNTUNED")
    parser.add_argument("--no-loop", action="store_true", help="skip the closed-loop study")
    args = parser.parse_args(argv)
    names = args.machines.split(",") if args.machines else list(UNTUNED)
    unknown = sorted(set(names) - set(UNTUNED))
    if unknown:
        parser.error(f"--machines: unknown {unknown}; known: {sorted(UNTUNED)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = {"open_loop": open_loop(names, args.seeds)}
    if not args.no_loop:
        study["closed_loop"] = closed_loop(names, out)
    (out / "study.json").write_text(json.dumps(study, indent=2) + "\n")
    print(f"wrote {out / 'study.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
