"""Mutation check: break the code on purpose, one defect at a time, and show that a test fails for each.

    python tools/mutants.py [--only NAME ...] [--json FILE]

Each mutant is one source edit in a copy of the project (the working tree is never touched). The
test selection named for it must pass on the unmutated copy and fail on the mutated one; the
script prints a table (mutant, tests run, baseline passed, mutant killed, seconds) and exits 1 if
any mutant survives. ``tests/test_mutants.py`` runs it under the ``slow`` marker.
"""

import argparse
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
        '''        plant_spec = model.spec.with_overrides(data["plant"]["model_overrides"], file=file,
                                               key="plant.model_overrides")''',
        '''        model.spec.with_overrides(data["plant"]["model_overrides"], file=file, key="plant.model_overrides")
        plant_spec = model.spec''',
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
}

_COPY = ("srspm_ctrl", "tests", "models", "scenarios", "docs", "notebooks", "pyproject.toml")


def _copy(dest):
    for name in _COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
        elif src.exists():
            shutil.copy2(src, dest / name)


def _pytest(folder, tests):
    env = dict(os.environ, PYTHONPATH=str(folder), PYTHONDONTWRITEBYTECODE="1")
    check = subprocess.run([sys.executable, "-c", "import srspm_ctrl, sys; print(srspm_ctrl.__file__)"], cwd=folder,
                           env=env, capture_output=True, text=True)
    if not check.stdout.strip().startswith(str(folder)):
        raise RuntimeError(f"the copy's package is not the one imported: {check.stdout or check.stderr}")
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", "-m", "",
                           "-o", "addopts=", *tests], cwd=folder, env=env, capture_output=True, text=True)
    caught = [line for line in proc.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    return proc.returncode, caught


def run(names):
    rows = []
    with tempfile.TemporaryDirectory(prefix="srspm_mutants_") as tmp:
        for name in names:
            path, original, mutated, tests, what = MUTANTS[name]
            folder = Path(tmp) / name
            folder.mkdir()
            _copy(folder)
            start = time.perf_counter()
            baseline, _ = _pytest(folder, tests)
            target = folder / path
            text = target.read_text()
            if text.count(original) != 1:
                raise RuntimeError(f"mutant {name}: the original text occurs {text.count(original)} times in {path}")
            target.write_text(text.replace(original, mutated))
            code, caught = _pytest(folder, tests)
            rows.append({"mutant": name, "what": what, "tests": tests, "baseline_passed": baseline == 0,
                         "killed": code == 1 and any(line.startswith("FAILED") for line in caught),
                         "caught_by": caught, "seconds": round(time.perf_counter() - start, 1)})
            print(f"{name:<20} baseline {'pass' if baseline == 0 else 'FAIL'}  mutant "
                  f"{'killed' if rows[-1]['killed'] else 'SURVIVED'}  {rows[-1]['seconds']:>6.1f} s  {what}", flush=True)
            for line in caught:
                print(f"    {line[:150]}")
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", choices=sorted(MUTANTS), help="mutants to run (default: all)")
    parser.add_argument("--json", help="write the rows to this file")
    args = parser.parse_args(argv)
    rows = run(args.only or list(MUTANTS))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0 if all(r["baseline_passed"] and r["killed"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
