"""Mutation score per package: mutmut's mutants, each run against the package's tests, killed or surviving.

    python tools/mutation_score.py [PACKAGE ...] [--sample N] [--seed S] [--jobs J] [--json FILE]
                                   [--timeout SECONDS] [--list]

The mutants are mutmut's (its operators, through ``mutmut.mutation.file_mutation.create_mutations``:
numbers, names, operators, keywords, assignments, arguments, ...), one source edit each. mutmut's own
runner instruments a whole project and runs the whole suite to map tests to functions first, which here
takes as long as the suite; this script instead runs each mutant's package tests (``PACKAGES`` maps a
package, or a module of it, to the test files that test it) in a copy of the project with the mutant
applied, the working tree untouched. A mutant is killed when those tests fail (or exceed ``--timeout``,
a mutant that makes a loop endless); one they pass survives.

String mutants are left out (``[tool.mutmut] disable_mutation_types`` in ``pyproject.toml``): the
package's strings are messages, names and keys, whose every changed character a test need not pin.

Where a package has more mutants than ``--sample`` the score is that of a seeded random sample of them,
and says so. Survivors are printed with their diff, to be triaged: killed by a new test (asserting
physics or an independent computation, not the mutated line) or shown equivalent in
``tools/mutation_equivalent.json`` (``"file:line: mutated text": "why it changes nothing observable"``),
which the score then counts as killed-or-equivalent.

Prints a line per mutant and a table of scores per package; exits 1 when a package's baseline fails
(its tests must pass on the unmutated copy first).
"""

import argparse
import concurrent.futures
import difflib
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# package (or module) -> the tests that test it; the new areas first
PACKAGES = {
    "actuation": (["srspm_ctrl/mechanisms/actuation.py", "srspm_ctrl/simulation/plant.py",
                   "srspm_ctrl/simulation/sensors.py"],
                  ["tests/dynamics/test_actuation.py", "tests/simulation/test_real_machine.py",
                   "tests/simulation/test_sensors.py", "tests/simulation/test_plant.py",
                   # the encoders' readings (mechanisms/actuation.py), which calibration estimates
                   "tests/calibration/test_calibration.py::test_encoders_turn_readings_into_coordinates_and_a_list_of_"
                   "another_length_is_refused"]),
    "identification": (["srspm_ctrl/identification"], ["tests/identification"]),
    "calibration": (["srspm_ctrl/calibration"], ["tests/calibration"]),
    "cueing": (["srspm_ctrl/cueing"], ["tests/cueing"]),
    "analysis": (["srspm_ctrl/analysis"], ["tests/analysis"]),
    "planning": (["srspm_ctrl/planning"], ["tests/planning"]),
    "trajectories": (["srspm_ctrl/trajectories"], ["tests/trajectories", "tests/planning/test_plan_file.py",
                                                   "tests/mechanisms/test_delta.py", "tests/mechanisms/test_five_bar.py"]),
    "trackers": (["srspm_ctrl/dynamics/trackers.py", "srspm_ctrl/dynamics/kinematics.py"],
                 ["tests/simulation/test_trackers.py", "tests/dynamics/test_kinematics.py"]),
    "deploy": (["srspm_ctrl/deploy"], ["tests/deploy", "tests/build/test_codegen.py"]),
    "control": (["srspm_ctrl/control"], ["tests/control", "tests/simulation/test_real_machine.py",
                                         # the compiled controller's single-precision buffers (control/c_library.py)
                                         "tests/deploy/test_library.py::test_a_single_precision_export_stays_within_its_"
                                         "stated_bound_of_the_double_one",
                                         # the MPC's internal-effort term (control/mpc_qp.py) on the redundant ups8
                                         "tests/dynamics/test_redundancy.py::test_the_mpcs_plan_keeps_the_requested_"
                                         "preload_where_no_limit_binds"]),
    "build": (["srspm_ctrl/build"], ["tests/build", "tests/test_notices.py"]),
    "core": (["srspm_ctrl/core"], ["tests"]),
}
SHARED_TESTS = ["tests/test_public_names.py"]  # every package's exports, run with each package's tests
EQUIVALENT = ROOT / "tools" / "mutation_equivalent.json"


def _unplaced(key):
    """``"file:line: edit"`` without its line: ``(file, edit)``."""
    rel, _, rest = key.partition(":")
    return rel, rest.partition(": ")[2]


def _sources(paths):
    out = []
    for p in paths:
        path = ROOT / p
        out += sorted(path.rglob("*.py")) if path.is_dir() else [path]
    return [p for p in out if p.name != "__init__.py"]


class _Mutants:
    """The single-edit mutants of one file (mutmut's operators), rendered one at a time on demand."""

    def __init__(self, path):
        from mutmut.mutation.file_mutation import create_mutations

        self.path, self.source = path, path.read_text()
        cwd = os.getcwd()
        os.chdir(ROOT)  # mutmut reads its configuration from the project's pyproject.toml
        try:
            self.module, self.mutations, *_ = create_mutations(str(path.relative_to(ROOT)), self.source)
        finally:
            os.chdir(cwd)

    def render(self, k):
        """``(line, mutated source, the changed lines in one line)`` of mutant ``k``."""
        from mutmut.mutation.file_mutation import deep_replace

        mutation = self.mutations[k]
        mutated = deep_replace(self.module, mutation.original_node, mutation.mutated_node).code
        lines = list(difflib.unified_diff(self.source.splitlines(), mutated.splitlines(), lineterm="", n=0))
        line = next((int(h.split()[1].split(",")[0][1:]) for h in lines if h.startswith("@@")), 0)
        diff = " / ".join(d[:1] + " " + d[1:].strip() for d in lines
                          if d[:1] in "+-" and not d.startswith(("+++", "---")))
        return line, mutated, diff[:300]


def _copy_project(where):
    ignore = shutil.ignore_patterns(".git", ".venv", "__pycache__", "out", "mutants", "*.egg-info", ".pytest_cache")
    for name in ("srspm_ctrl", "tests", "models", "scenarios", "notebooks", "docs", "benchmarks", "tools"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, where / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, where / name)


def _run_tests(folder, tests, timeout):
    """``(passed, seconds)`` of ``tests`` in the project copy ``folder`` (a timeout counts as failed)."""
    env = dict(os.environ, PYTHONPATH=str(folder), PYTHONDONTWRITEBYTECODE="1")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:randomly", "-p", "no:cacheprovider", "-n", "0",
           "-m", "not slow", "-o", "addopts=", *tests]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, time.perf_counter() - start
    return proc.returncode == 0, time.perf_counter() - start


def _one(job):
    relative, line, mutated, tests, timeout = job
    with tempfile.TemporaryDirectory(prefix="mutant_") as tmp:
        folder = Path(tmp)
        _copy_project(folder)
        (folder / relative).write_text(mutated)
        passed, seconds = _run_tests(folder, tests, timeout)
    return not passed, seconds


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("packages", nargs="*", help=f"packages to score (default all: {', '.join(PACKAGES)})")
    parser.add_argument("--sample", type=int, default=40, help="mutants per package at most (default 40)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    parser.add_argument("--jobs", type=int, default=2, help="mutants run at once (default 2)")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds a mutant's tests may take")
    parser.add_argument("--json", help="write the scores and survivors to this file")
    parser.add_argument("--list", action="store_true", help="only count each package's mutants")
    args = parser.parse_args(argv)
    unknown = [p for p in args.packages if p not in PACKAGES]
    if unknown:
        parser.error(f"unknown package {unknown[0]!r}; known: {', '.join(PACKAGES)}")
    recorded = json.loads(EQUIVALENT.read_text()) if EQUIVALENT.exists() else {}
    # matched by file and edit, not line: an edit above a recorded mutant moves it without changing it
    equivalent = {_unplaced(key) for key in recorded}
    report = {}
    for package in args.packages or list(PACKAGES):
        sources, tests = PACKAGES[package]
        tests = tests + [t for t in SHARED_TESTS if t not in tests]
        files = [_Mutants(path) for path in _sources(sources)]
        every = [(f, k) for f in files for k in range(len(f.mutations))]
        sample = every if len(every) <= args.sample else random.Random(args.seed).sample(every, args.sample)
        print(f"{package}: {len(every)} mutants, {'all' if sample is every else f'a sample of {len(sample)}'}",
              flush=True)
        if args.list:
            continue
        with tempfile.TemporaryDirectory(prefix="baseline_") as tmp:
            _copy_project(Path(tmp))
            ok, seconds = _run_tests(Path(tmp), tests, args.timeout)
        if not ok:
            print(f"{package}: its tests fail on the unmutated project ({seconds:.0f} s); no score", flush=True)
            return 1
        killed, survivors, started = 0, [], time.perf_counter()
        rendered = [(str(f.path.relative_to(ROOT)), *f.render(k)) for f, k in sample]
        jobs = [(rel, line, mutated, tests, args.timeout) for rel, line, mutated, _ in rendered]
        with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            for (rel, line, _, diff), (dead, seconds) in zip(rendered, pool.map(_one, jobs)):
                key = f"{rel}:{line}: {diff}"
                same = _unplaced(key) in equivalent
                if dead or same:
                    killed += 1
                else:
                    survivors.append(key)
                print(f"  {'killed  ' if dead else ('equivalent' if same else 'SURVIVED')} "
                      f"{rel}:{line} ({seconds:.0f} s): {diff}", flush=True)
        score = killed / len(sample) if sample else None
        report[package] = {"mutants": len(every), "sampled": len(sample), "sample": sample is not every,
                           "killed_or_equivalent": killed, "score": score, "survivors": survivors,
                           "wall_s": time.perf_counter() - started}
    if args.list:
        return 0
    print(f"\n{'package':16s} {'mutants':>8s} {'run':>5s} {'killed':>7s} {'score':>7s}")
    for package, r in report.items():
        print(f"{package:16s} {r['mutants']:8d} {r['sampled']:5d} {r['killed_or_equivalent']:7d} "
              f"{100 * r['score']:6.1f}%{' (sample)' if r['sample'] else ''}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
