"""Compilers and flags side by side on the toolkit's generated code (the report's Appendix B, Tables B.1 and B.2).

    python benchmarks/compilers.py [--json FILE] [--quick] [--compilers gcc clang] [--loops task configuration]

For gcc and clang (Debian's ``clang``) at ``-O1``, ``-O2``, ``-O3``, ``-O3 -march=native`` and
``-Ofast``, and for two loops -- the task-space free fall of the extended model (the toolkit's own)
and the configuration-space free fall (18 coordinates, the report's Table B.2 loop) -- it measures,
each in a fresh process with an empty compile cache and then again with it filled:

- ``compile_s``: the cold build minus the cached build (the C compiler's share of the start);
- ``run_s``: the integration of the 1 s fall, best of the runs, from the cached process;
- what the flags change in the results against ``-O3`` of the same compiler: the final height
  (``final_height_shift_m``), the loop closures' ``e1_max`` and the energy drift. ``-Ofast`` allows
  the compiler to reassociate and to drop IEEE semantics; this says what that costs in accuracy.

A compiler that is not installed is reported as skipped, with the reason. The JSON goes under the
benchmark key ``compilers``: one entry per loop, compiler and flags.
"""

import argparse
import json
import shutil
import subprocess
import sys
import tempfile

FLAGS = {"-O1": ["-O1"], "-O2": ["-O2"], "-O3": ["-O3"], "-O3 -march=native": ["-O3", "-march=native"],
         "-Ofast": ["-Ofast"]}
LOOPS = {"task": "extended_task", "configuration": "configuration"}

_RUN = r"""
import json, sys
import srspm_ctrl as sc
from srspm_ctrl.build.codegen import CodegenOptions
from srspm_ctrl.studies.formulations import compare
compiler, flags, cache, formulation, repeats = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3], sys.argv[4], int(sys.argv[5])
options = CodegenOptions(mode="on", compiler=compiler, flags=tuple(flags), cache=cache)
model = sc.load_model("srspm")
best = None
for _ in range(repeats):
    (run,) = compare(model, formulations=(formulation,), codegen=options, plots=False)
    entry = run.entry
    if best is None or entry["wall_s"] < best["wall_s"]:
        best = {"build_s": entry["build_s"], "wall_s": entry["wall_s"], "e1_max": entry["e1_max"],
                "energy_drift_pct": entry["energy_drift_pct"], "final_height_m": float(run.series["x"][-1, 2]),
                "status": entry["status"]}
    best["build_s"] = min(best["build_s"], entry["build_s"])
print(json.dumps(best))
"""


def _measure(compiler, flags, loop, repeats):
    with tempfile.TemporaryDirectory(prefix="srspm_compilers_") as cache:
        runs = []
        for k in range(2):  # cold: compiles into the empty cache; then cached
            out = subprocess.run([sys.executable, "-c", _RUN, compiler, json.dumps(flags), cache, LOOPS[loop],
                                  str(1 if k == 0 else repeats)], capture_output=True, text=True)
            if out.returncode != 0:
                return {"error": (out.stderr.strip().splitlines() or ["failed"])[-1][:300]}
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    cold, warm = runs
    return {"compile_s": max(cold["build_s"] - warm["build_s"], 0.0), "build_cached_s": warm["build_s"],
            "run_s": warm["wall_s"], "e1_max": warm["e1_max"], "energy_drift_pct": warm["energy_drift_pct"],
            "final_height_m": warm["final_height_m"], "status": warm["status"]}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write the figures (benchmark key 'compilers') to this file")
    parser.add_argument("--quick", action="store_true", help="one timed run each, the task loop only")
    parser.add_argument("--compilers", nargs="*", default=["gcc", "clang"])
    parser.add_argument("--loops", nargs="*", choices=sorted(LOOPS), default=None)
    args = parser.parse_args(argv)
    loops = args.loops or (["task"] if args.quick else ["task", "configuration"])
    repeats = 1 if args.quick else 3
    entries = []
    for loop in loops:
        for name in args.compilers:
            path = shutil.which(name)
            for label, flags in FLAGS.items():
                entry = {"loop": loop, "compiler": name, "flags": label}
                if path is None:
                    entry.update(skipped=f"{name} is not installed (Debian: apt-get install {name})")
                else:
                    entry.update(_measure(path, flags, loop, repeats))
                entries.append(entry)
                print(json.dumps(entry), file=sys.stderr, flush=True)
    for entry in entries:  # what the flags change against -O3 of the same compiler and loop
        ref = next((e for e in entries if e["loop"] == entry["loop"] and e["compiler"] == entry["compiler"]
                    and e["flags"] == "-O3" and "run_s" in e), None)
        if ref is not None and "run_s" in entry:
            entry["final_height_shift_m"] = entry["final_height_m"] - ref["final_height_m"]
            entry["speedup_vs_O3"] = ref["run_s"] / entry["run_s"]
    print(f"{'loop':<14}{'compiler':<9}{'flags':<19}{'compile [s]':>12}{'run [ms]':>10}{'vs -O3':>8}"
          f"{'height shift [m]':>18}{'e1_max':>10}{'drift [%]':>11}")
    for e in entries:
        if "run_s" not in e:
            print(f"{e['loop']:<14}{e['compiler']:<9}{e['flags']:<19}  {e.get('skipped') or e.get('error')}")
            continue
        print(f"{e['loop']:<14}{e['compiler']:<9}{e['flags']:<19}{e['compile_s']:>12.2f}{1e3 * e['run_s']:>10.2f}"
              f"{e['speedup_vs_O3']:>7.2f}x{e['final_height_shift_m']:>18.2e}{e['e1_max']:>10.1e}"
              f"{e['energy_drift_pct']:>11.1e}")
    if args.json:
        with open(args.json, "w") as handle:
            json.dump({"compilers": entries}, handle, indent=2)
    return entries


if __name__ == "__main__":
    main()
