"""Identification on machines it was not tuned to: the numbers docs/identification.md quotes, measured again.

    python tools/identification_study.py [--out DIR] [--seeds N] [--machines a,b] [--no-loop] [--loop-seeds N]
                                         [--estimators wls,idim_iv,didim]

Two studies on the machines of tests/identification/synthetic.py (``UNTUNED``):

- **open loop**: logs the machine would write following a random Fourier motion exactly (commanded efforts,
  noisy positions), ``--seeds`` of them per machine: the share of base parameters whose truth lies within
  the reported 3 sigma, the held-out effort error, the time.
- **closed loop** (``--no-loop`` skips it): the shipped excitation run on the machine by the nominal model's
  controller, with the machine's sensor noise (``--loop-seeds`` noise seeds); identified by every estimator
  (``--estimators``); the Lissajous curve then tracked with each identified model, the true one and the
  nominal one (error after settling).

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


def _coverage(result, machine):
    """Shares within the reported 3 sigma: of every base parameter against the truth, of those the report
    calls determined against the truth, and of every one against the truth in the model class
    (``Identification.in_model_class``: where the class cannot hold the machine, a peak at speeds the log
    never reaches, the value the estimate tends to)."""
    determined = np.array([b["determined"] for b in result.report["base_parameters"]])
    sigmas = _sigmas(result, machine)
    in_class = _sigmas(result, machine, result.in_model_class(machine))
    return {"inside_3sigma": float(np.mean(sigmas <= 3)),
            "inside_3sigma_determined": float(np.mean(sigmas[determined] <= 3)),
            "inside_3sigma_in_class": float(np.mean(in_class <= 3)), "determined": int(determined.sum())}


def _sigmas(result, machine, truth=None):
    """How many reported standard deviations each base parameter's estimate is from the truth."""
    truth = result.base.combination @ Regressor(machine).values() if truth is None else truth
    return np.abs(result.beta["estimate"] - truth) / np.maximum(result.beta_std, 1e-300)


def _outside(result, machine):
    """The base parameters outside 3 sigma: their description and how many sigmas off."""
    sigmas = _sigmas(result, machine)
    names = result.base.describe(3)
    return [(names[i], float(sigmas[i])) for i in np.flatnonzero(sigmas > 3)]


def open_loop(names, seeds):
    rows = []
    for name in names:
        for seed in range(seeds):
            nominal, machine, log, held = untuned_logs(name, seed)
            began = time.perf_counter()
            result = sc.identify(log, nominal, validate=held, plots=False)
            rows.append({"machine": name, "seed": seed, **_coverage(result, machine),
                         "held_out_pct": result.report["validation"]["torque_rms_error_pct"],
                         "s": time.perf_counter() - began})
            print(f"{name:22s} seed {seed}: {100 * rows[-1]['inside_3sigma']:5.1f} % within 3 sigma "
                  f"({100 * rows[-1]['inside_3sigma_in_class']:5.1f} % in class), held-out "
                  f"{rows[-1]['held_out_pct']:.2f} % RMS, {rows[-1]['s']:.1f} s", flush=True)
    return rows


def _fresh(folder):
    if folder.exists():
        shutil.rmtree(folder)
    return folder


def closed_loop(names, out, seeds=1, estimators=("wls", "idim_iv", "didim")):
    rows = []
    for name in names:
        for seed in range(seeds):
            rows.append(_closed_loop_case(name, seed, out / f"{name}_seed{seed}", estimators))
    return rows


def _closed_loop_case(name, seed, folder, estimators):
    arguments, noise, _ = UNTUNED[name]
    nominal, machine = newcomer(**arguments)
    folder.mkdir(parents=True, exist_ok=True)
    nominal_file, truth_file = folder / "nominal.yaml", folder / "truth.yaml"
    nominal_file.write_text(yaml.safe_dump(nominal.spec.to_dict() | {"name": f"{name}_nominal"}, sort_keys=False))
    truth_file.write_text(yaml.safe_dump(machine.spec.to_dict() | {"name": f"{name}_truth"}, sort_keys=False))
    on_machine = {"model": str(nominal_file), "plant.model": str(truth_file), "plant.noise_std": noise,
                  "plant.noise_seed": seed, "outputs.plots": False}
    excitation = sc.load_scenario("excitation_electric").with_changes(on_machine)
    sc.run_scenario(excitation, progress=False).save(_fresh(folder / "excitation_run"))
    loop = folder / "excitation.yaml"  # the loop as it ran, for the closed-loop estimators
    loop.write_text(yaml.safe_dump(excitation.data, sort_keys=False))
    lissajous = sc.load_scenario("lissajous_electric")
    sc.run_scenario(lissajous.with_changes(on_machine | {"plant.noise_seed": seed + 1000}),
                    progress=False).save(_fresh(folder / "lissajous_run"))
    row = {"machine": name, "seed": seed}
    tracking = {}
    for estimator in estimators:
        began = time.perf_counter()
        result = sc.identify(folder / "excitation_run", nominal, out_dir=_fresh(folder / estimator),
                             validate=folder / "lissajous_run", plots=False, estimator=estimator,
                             scenario=str(loop) if estimator in ("idim_iv", "didim") else None)
        row[estimator] = {**_coverage(result, machine), "outside": _outside(result, machine),
                          "s": time.perf_counter() - began,
                          "held_out_pct": result.report["validation"]["torque_rms_error_pct"]}
        tracking[estimator] = lissajous.with_changes({"model": str(folder / estimator / "identified.yaml"),
                                                      "plant.model": str(truth_file), "outputs.plots": False})
    tracking["true"] = lissajous.with_changes({"model": str(truth_file), "outputs.plots": False})
    tracking["nominal"] = lissajous.with_changes({"model": str(nominal_file), "plant.model": str(truth_file),
                                                  "outputs.plots": False})
    error = {k: sc.run_scenario(v, progress=False).summary["max_error_after_settle_m"] for k, v in tracking.items()}
    row["tracking_um"] = {k: 1e6 * v for k, v in error.items()}
    row["against_true"] = {k: error[k] / error["true"] for k in (*estimators, "nominal")}
    cells = "; ".join(f"{e} {100 * row[e]['inside_3sigma']:.1f} / {100 * row[e]['inside_3sigma_determined']:.1f} / "
                      f"{100 * row[e]['inside_3sigma_in_class']:.1f} % in 3 sigma (all / determined / in class), "
                      f"held-out {row[e]['held_out_pct']:.2f} %, "
                      f"x{row['against_true'][e]:.2f}, {row[e]['s']:.1f} s" for e in estimators)
    print(f"{name:22s} seed {seed}: {cells}; true {row['tracking_um']['true']:.1f} um, nominal "
          f"x{row['against_true']['nominal']:.1f}", flush=True)
    for e in estimators:
        for what, sigmas in row[e]["outside"]:
            print(f"    {e} outside: {sigmas:.2f} sigma  {what}", flush=True)
    return row


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="identification_study", help="output folder (default %(default)s)")
    parser.add_argument("--seeds", type=int, default=3, help="open-loop logs per machine (default 3)")
    parser.add_argument("--machines", help="comma-separated names of tests/identification/synthetic.py's UNTUNED")
    parser.add_argument("--no-loop", action="store_true", help="skip the closed-loop study")
    parser.add_argument("--loop-seeds", type=int, default=1, help="closed-loop noise seeds per machine (default 1)")
    parser.add_argument("--estimators", default="wls,idim_iv,didim", help="closed-loop estimators (default "
                                                                            "%(default)s)")
    args = parser.parse_args(argv)
    names = args.machines.split(",") if args.machines else list(UNTUNED)
    unknown = sorted(set(names) - set(UNTUNED))
    if unknown:
        parser.error(f"--machines: unknown {unknown}; known: {sorted(UNTUNED)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    study = {"open_loop": open_loop(names, args.seeds)}
    if not args.no_loop:
        study["closed_loop"] = closed_loop(names, out, args.loop_seeds, tuple(args.estimators.split(",")))
    (out / "study.json").write_text(json.dumps(study, indent=2) + "\n")
    print(f"wrote {out / 'study.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
