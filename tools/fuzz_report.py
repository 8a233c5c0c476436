"""Tally what the hostile-input generators of tests/test_fuzz.py produce (the figures of the hostile-input report).

    python tools/fuzz_report.py [--examples N] [--seed S]

Draws mutated model and scenario files and garbled bytes with the test suite's strategies, runs
``srspm-ctrl validate`` on each and ``srspm-ctrl run`` on the valid short scenarios (and on the
refused ones, which must be refused again), and prints how they split. Any traceback, internal
error, multi-line refusal or disagreement between validate and run is listed and makes the exit
status 1.
"""

import argparse
import json
import os
import sys
import tempfile
import warnings
from collections import Counter
from pathlib import Path

os.environ["SRSPM_CTRL_CODEGEN"] = "off"
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
warnings.filterwarnings("ignore")

from hypothesis import HealthCheck, given, seed, settings  # noqa: E402

import test_fuzz as fz  # noqa: E402
import srspm_ctrl as sc  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    tally, problems = Counter(), []

    def one(example):
        label, data = example
        with tempfile.TemporaryDirectory() as folder:
            path = fz._dump(data, folder)
            verdict, _, err = fz.cli("validate", path)
            try:
                fz.check_refusal(verdict, err)
            except AssertionError:
                problems.append((label, err))
                return
            tally[f"validate exit {verdict}"] += 1
            if not label.startswith("scenario:"):
                return
            if verdict == 0:
                spec = sc.load_scenario(path)
                if (spec.kind_object().duration(spec) or 0.0) > 0.05:
                    tally["valid, long: not run"] += 1
                    return
            code, _, run_err = fz.cli("run", path, "--out", Path(folder) / "out", "--quiet", "--no-plots")
            if "Traceback" in run_err or "internal error" in run_err or (verdict == 2) != (code == 2):
                problems.append((label, f"validate {verdict}, run {code}: {run_err}"))
            if verdict == 0:
                status = json.loads((Path(folder) / "out" / "summary.json").read_text())["status"]
                tally[f"valid and ran: exit {code}, {status}"] += 1
            else:
                tally["refused by run too (exit 2)"] += 1

    @seed(args.seed)
    @settings(max_examples=args.examples, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(fz.mutated())
    def files(example):
        one(example)

    @seed(args.seed)
    @settings(max_examples=args.examples // 5, deadline=None, suppress_health_check=list(HealthCheck), database=None)
    @given(fz.garbled())
    def garbage(raw):
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "input.yaml"
            path.write_bytes(raw)
            code, _, err = fz.cli("validate", path)
            try:
                fz.check_refusal(code, err)
                tally[f"garbled bytes: validate exit {code}"] += 1
            except AssertionError:
                problems.append(("garbled", err))

    files()
    garbage()
    for key, count in sorted(tally.items()):
        print(f"{count:6d}  {key}")
    print(f"{len(problems):6d}  problems")
    for label, err in problems[:20]:
        print(f"  {label}: {err.strip()[:300]}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
