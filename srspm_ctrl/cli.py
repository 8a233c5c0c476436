"""Command-line interface: ``srspm-ctrl run | validate | list | info | codegen | compare``.

Thin by design: every subcommand is a call into the importable API.
Exit status: 0 success (including a stop the scenario asked for), 1 a run failed
part-way (what it computed is still written), 2 a file is invalid.
"""

import argparse
import json
import sys
from pathlib import Path

from .errors import SpecError, SrspmError

__all__ = ["main"]


def _table(rows, columns):
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(columns)]
    line = "  ".join(c.ljust(w) for c, w in zip(columns, widths))
    out = [line, "  ".join("-" * w for w in widths)]
    out += ["  ".join(v.ljust(w) for v, w in zip(r, widths)) for r in rows]
    return "\n".join(out)


def _fmt(value):
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


_TABLE_KEYS = {
    "free_fall": ["simulated_s", "wall_time_s", "e1_max", "e2_max", "e3_max", "energy_drift_pct"],
    "tracking": ["simulated_s", "wall_time_s", "realtime_factor", "max_error_m", "max_error_after_settle_m",
                 "rms_error_m", "clip_count", "controller_update_us"],
    "inverse_dynamics": ["motion_duration_s", "wall_time_s", "peak_tau", "peak_tau_time_s",
                         "peak_acceleration_m_s2", "fd_id_residual_max"],
}


def _cmd_run(args):
    from .scenario import load_scenario, run_scenario

    out_root = Path(args.out)
    rows, status = [], 0
    specs = []
    for path in args.scenarios:
        try:
            specs.append(load_scenario(path))
        except SpecError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    for spec in specs:
        out_dir = out_root if len(specs) == 1 else out_root / spec.name
        try:
            result = run_scenario(spec, progress=not args.quiet)
        except SpecError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        written = result.save(out_dir)
        if spec.data.get("outputs", {}).get("plots", True) and not args.no_plots:
            written += result.plot(out_dir)
        if result.status == "failed":
            status = 1
            print(f"{spec.name}: FAILED part-way: {result.message}", file=sys.stderr)
        elif result.status == "stopped":
            print(f"{spec.name}: stopped as the scenario asks: {result.message}", file=sys.stderr)
        if not args.quiet:
            print(f"{spec.name}: wrote {', '.join(p.name for p in written)} to {out_dir}", file=sys.stderr)
        keys = _TABLE_KEYS.get(result.kind, [])
        rows.append((result.kind, (spec.name, result.status, *[_fmt(result.summary.get(k)) for k in keys])))
    for kind in dict.fromkeys(k for k, _ in rows):  # one table per kind, in order of appearance
        print(f"[{kind}]")
        print(_table([r for k, r in rows if k == kind], ["scenario", "status", *_TABLE_KEYS.get(kind, [])]))
    return status


def _cmd_validate(args):
    from .scenario import scenario_from_dict
    from .spec import ModelSpec, load_yaml

    status = 0
    for path in args.files:
        try:
            data = load_yaml(path)
            if "mechanism" in data:
                spec = ModelSpec.from_dict(data, file=path)
                print(f"{path}: valid model '{spec.name}' (mechanism {spec.mechanism})")
            else:
                spec = scenario_from_dict(data, file=path)
                spec.model()  # the model it names must load too
                print(f"{path}: valid scenario '{spec.name}' (kind {spec.kind})")
        except SpecError as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 2
    return status


def _cmd_list(args):
    from .spec import list_resources, load_yaml, model_search_path, scenario_search_path

    for title, search in (("models", model_search_path()), ("scenarios", scenario_search_path())):
        print(f"{title}:")
        for name, path in list_resources(search).items():
            try:
                desc = load_yaml(path).get("description", "")
            except SpecError:
                desc = "(invalid file)"
            print(f"  {name:<22} {desc}  [{path}]")
    return 0


def _cmd_info(args):
    from .casadi_tools import operation_count
    from .model import load_model

    model = load_model(args.model)
    fns = model.task_functions
    info = {
        "model": model.spec.name,
        "mechanism": model.spec.mechanism,
        "coordinates": model.system.n,
        "loop_closures": model.system.m,
        "M_nnz": int(model.system.mass_matrix.nnz()),
        "J_eta_nnz": int(model.system.constraint_jacobian.nnz()),
        "ops": {name: operation_count(fns[name])
                for name in ("forward_dynamics", "inverse_dynamics", "mass_matrix", "fk_step")},
        "actuator_pivots": None if model.actuator_pivots is None else [list(p) for p in model.actuator_pivots],
        "pivot_growth": model.pivot_growth,
    }
    print(json.dumps(info, indent=2))
    return 0


def _cmd_codegen(args):
    from .codegen import export_model_c, find_compiler
    from .model import load_model

    model = load_model(args.model)
    written = export_model_c(model, args.out, space=args.space, fk_steps=args.fk_steps)
    for path in written:
        print(path)
    if args.build:
        import subprocess

        cc = find_compiler()
        if cc is None:
            print("error: --build needs a C compiler (set CC)", file=sys.stderr)
            return 1
        out = Path(args.out)
        cmd = [cc, "-O2", "example.c", written[0].name, "-o", "example", "-lm"]
        subprocess.run(cmd, cwd=out, check=True)
        print(subprocess.run(["./example"], cwd=out, check=True, capture_output=True, text=True).stdout, end="")
    return 0


def _cmd_compare(args):
    from .codegen import CodegenOptions
    from .formulations import FORMULATIONS, compare, comparison_markdown
    from .model import load_model

    model = load_model(args.model)
    names = args.formulations.split(",") if args.formulations else FORMULATIONS
    runs = compare(model, args.out, duration=args.duration, output_steps=args.output_steps,
                   rtol=args.rtol, atol=args.atol, formulations=names, plots=not args.no_plots,
                   codegen=CodegenOptions(mode="off") if args.no_codegen else None)
    print(comparison_markdown([r.entry for r in runs]), end="")
    print(f"wrote comparison.json, comparison.md and figures to {args.out}")
    return 0


def build_parser():
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(prog="srspm-ctrl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run scenario files and write summary.json, result.npz and plots")
    run.add_argument("scenarios", nargs="+", help="scenario YAML files or shipped scenario names")
    run.add_argument("--out", default="out", help="output folder (one sub-folder per scenario when several)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", action="store_true", help="no progress bar or file list")
    run.set_defaults(func=_cmd_run)
    val = sub.add_parser("validate", help="check model or scenario files")
    val.add_argument("files", nargs="+")
    val.set_defaults(func=_cmd_validate)
    lst = sub.add_parser("list", help="list the shipped models and scenarios")
    lst.set_defaults(func=_cmd_list)
    info = sub.add_parser("info", help="sizes and operation counts of a model")
    info.add_argument("model", help="model name or path")
    info.set_defaults(func=_cmd_info)
    gen = sub.add_parser("codegen", help="export standalone C of a model's controller update and dynamics")
    gen.add_argument("model", help="model name or path")
    gen.add_argument("--out", required=True, help="output folder for the .c/.h, example.c and README.md")
    gen.add_argument("--space", choices=("actuator", "task"), default="actuator", help="where the PD acts")
    gen.add_argument("--fk-steps", type=int, default=8, help="Newton steps compiled into the update")
    gen.add_argument("--build", action="store_true", help="also compile and run example.c with the C compiler")
    gen.set_defaults(func=_cmd_codegen)
    cmp_ = sub.add_parser("compare", help="free fall in every dynamics formulation, side by side (report ch. 4-6)")
    cmp_.add_argument("model", help="model name or path (an SRSPM)")
    cmp_.add_argument("--out", required=True, help="output folder for comparison.json, comparison.md and figures")
    cmp_.add_argument("--duration", type=float, default=1.0, help="simulated time [s] (SPEC.md: 1 s)")
    cmp_.add_argument("--output-steps", type=int, default=100, help="output intervals")
    cmp_.add_argument("--rtol", type=float, default=1e-10, help="RKF45 relative tolerance (all formulations)")
    cmp_.add_argument("--atol", type=float, default=1e-12, help="RKF45 absolute tolerance (all formulations)")
    cmp_.add_argument("--formulations", help="comma-separated subset (default: all five)")
    cmp_.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    cmp_.add_argument("--no-codegen", action="store_true",
                      help="virtual machine only (compiling the configuration-space loops takes about 30 s once)")
    cmp_.set_defaults(func=_cmd_compare)
    return parser


def main(argv=None):
    """Entry point of ``srspm-ctrl``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SrspmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
