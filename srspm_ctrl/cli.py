"""Command-line interface: ``srspm-ctrl run | plan | animate | validate | list | info | codegen | compare |
excite | identify | export-bag | workspace | sweep | calibration-poses | measure | calibrate | cue``.

Thin by design: every subcommand is a call into the importable API.

Exit status: 0 success (including a stop the scenario asked for, such as reaching a
singularity, and a run that exceeded a limit: a warning names it, ``run --strict-limits`` makes it 1), 1 a run failed part-way (what it computed is still written), 2 an invalid file,
flag, log or output folder (nothing runs), 3 an internal error (a bug: please report it; set
``SRSPM_CTRL_DEBUG=1`` for the traceback). Every refusal is one line on standard error.
"""

import argparse
import contextlib
import json
import os
import re
import sys
import traceback
from pathlib import Path

from .errors import InputError, LogError, OutputError, PluginError, SpecError, SrspmError, short

__all__ = ["main", "build_parser"]

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERNAL = 0, 1, 2, 3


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


def _error(message):
    print(f"error: {message}", file=sys.stderr)


def _cmd_run(args):
    from .viz.figure_process import FigureProcess

    import numpy  # noqa: F401 - before the fork: both processes need it, neither imports it twice

    with contextlib.ExitStack() as stack:
        # forked first: it imports matplotlib while this process imports CasADi, reads the scenarios and runs them
        figures = None if args.no_plots else stack.enter_context(FigureProcess())
        from .scenarios.base import load_scenario
        from .core.output import plan_run_folders

        specs = [load_scenario(path) for path in args.scenarios]  # every file valid before anything runs
        targets = plan_run_folders(args.out, [spec.name for spec in specs])
        drawn = [spec.data.get("outputs", {}).get("plots", True) and not args.no_plots for spec in specs]
        if figures is not None and not any(drawn):
            figures.close()
        return _run_each(args, specs, targets, drawn, figures)


def _run_each(args, specs, targets, drawn, figures):
    from .scenarios.base import run_scenario
    from .core.output import write_run

    rows, status = [], EXIT_OK
    for spec, target, plots in zip(specs, targets, drawn):
        result = run_scenario(spec, progress=not args.quiet)

        def write(folder, result=result, plots=plots):
            files = result.save(folder) + (figures.plot(result, folder) if plots else [])
            if args.animate and len(result.t):
                files += result.animate(folder, speed=args.speed, fmt=args.format)
            return files

        written = write_run(target, write)
        if not args.quiet:
            for path in written:
                print(path)
        if result.status == "failed":
            _error(f"{spec.name}: run failed part-way: {result.message} (what it computed is in {target})")
            status = EXIT_FAILED
        for sentence in result.summary.get("exceeded_limits") or []:
            print(f"warning: {spec.name}: {sentence}", file=sys.stderr)
        for note in result.summary.get("notes") or []:
            print(f"note: {spec.name}: {note}", file=sys.stderr)
        if result.summary.get("exceeded_limits") and args.strict_limits:
            status = max(status, EXIT_FAILED)
        rows.append((spec.kind, [spec.name, result.status] + [_fmt(result.summary.get(k))
                                                              for k in spec.kind_object().table_columns]))
    for kind in dict.fromkeys(k for k, _ in rows):
        from .plugins import scenario_kinds

        columns = ["scenario", "status", *scenario_kinds.get(kind).table_columns]
        print(_table([r for k, r in rows if k == kind], columns))
    return status


def _cmd_animate(args):
    from .scenarios.runs import load_run

    folders = []
    for path in map(Path, args.runs):
        inner = sorted(p for p in path.iterdir() if (p / "result.npz").is_file()) if path.is_dir() else []
        if (path / "result.npz").is_file():
            folders.append(path)
        elif inner:
            folders += inner
        else:
            raise OutputError("not a run folder (summary.json and result.npz) nor a folder of them", path=path)
    runs = [load_run(folder) for folder in folders]  # every run readable before anything is written
    for folder, result in zip(folders, runs):
        if not len(result.t):
            _error(f"{folder}: the run has no samples to draw")
            continue
        for written in result.animate(folder, speed=args.speed, fmt=args.format, viewer=not args.no_viewer):
            print(written)
    return EXIT_OK


def _cmd_validate(args):
    from .analysis.margins import format_margins
    from .dynamics.model import load_model
    from .scenarios.base import reference_margins, scenario_from_dict
    from .spec.files import load_yaml
    from .spec.model_spec import ModelSpec

    status = EXIT_OK
    report = {}
    for path in args.files:
        try:
            data = load_yaml(path)
            if "mechanism" in data:
                spec = ModelSpec.from_dict(data, file=path)
                try:
                    load_model(spec).actuator_pivots  # the model's own checks (home pose, a regular workspace)
                except SpecError as exc:
                    raise type(exc)(exc.reason, file=path, key=exc.key) from None
                print(f"{path}: valid model '{spec.name}' (mechanism {spec.mechanism})")
            elif "kind" in data:
                spec = scenario_from_dict(data, file=path)
                print(f"{path}: valid scenario '{spec.name}' (kind {spec.kind})")
                planned = _planned_line(spec)
                if planned:
                    print(f"  {planned}")
                margins = reference_margins(spec)
                if margins is not None:
                    for line in format_margins(margins):
                        print(f"  smallest margin, {line}")
                    report[str(path)] = {"scenario": spec.name, "limit_margins": margins}
            elif "base" in data:
                status = max(status, _validate_sweep(data, path))
            else:
                raise SpecError("missing required key (a scenario file has 'kind', a model file 'mechanism', a "
                                "sweep file 'base')", file=path, key="kind")
        except (SpecError, InputError, PluginError) as exc:
            _error(str(exc))
            status = EXIT_INVALID
    if args.json:
        from .core.json_values import jsonable

        try:
            Path(args.json).write_text(json.dumps(jsonable(report), indent=2) + "\n")
        except OSError as exc:
            raise OutputError(f"cannot write the report: {exc.strerror or exc}", path=args.json) from None
    return status


def _planned_line(spec):
    """What a scenario's planned reference came to (``"planned on rss6: 1.403 s, ..."``), or None."""
    reference = spec.kind_object().reference(spec)
    info = (reference[0].info or {}) if reference else {}
    if "topp_duration_s" not in info:
        return None
    topp = info.get("topp") or {}
    where = f"planned on {info['plan_model']}" if info.get("plan_model") else "planned"
    if info.get("plan_file"):
        where = f"replayed from {info['plan_file']} ({where})"
    took = f" in {topp['plan_s']:.3g} s" if topp.get("plan_s") is not None and not info.get("plan_file") else ""
    headroom = (f", {100 * topp['topp_headroom']:g} % of each limit left to the feedback"
                if topp.get("topp_headroom") else "")
    return (f"reference {where}{took}: {info['topp_duration_s']:.6g} s long, worst limit violation between grid "
            f"points {_fmt(info.get('topp_max_violation_pct'))} %{headroom}")


def _cmd_plan(args):
    import yaml

    from .scenarios.base import load_scenario
    from .trajectories.time_optimal import PLAN_FORMAT, plan_document

    spec = load_scenario(args.scenario)
    reference = spec.kind_object().reference(spec)
    if reference is None:
        raise InputError(f"the scenario '{spec.name}' (kind {spec.kind}) follows no reference", argument="scenario")
    try:
        document = plan_document(reference[0], scenario=spec.name)
    except InputError as exc:
        raise SpecError(exc.reason, file=spec.file, key="trajectory.type") from None
    out = Path(args.out)
    if out.is_dir():
        raise OutputError("is a folder: give the plan file's name (e.g. plan.yaml)", path=out)
    if out.exists():  # only an earlier plan may be replaced, never a file of the user's
        try:
            earlier = yaml.safe_load(out.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, yaml.YAMLError):
            earlier = None
        if not isinstance(earlier, dict) or earlier.get("format") != PLAN_FORMAT:
            raise OutputError("exists and is not a plan file: choose another name (only an earlier plan is "
                              "replaced)", path=out)
    header = (f"# The timed reference of scenario '{spec.name}', planned on {document['plan_model']} by "
              "srspm-ctrl plan.\n# Track it from any scenario: trajectory: {type: planned, file: "
              f"{out.name}}}\n")
    text = header + yaml.safe_dump(document, sort_keys=False, default_flow_style=None, width=120)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(f".{out.name}.partial")
        partial.write_text(text, encoding="utf-8")
        partial.replace(out)
    except OSError as exc:
        raise OutputError(f"cannot write the plan: {exc.strerror or exc}", path=out) from None
    print(f"{out}: {_planned_line(spec)}")
    return EXIT_OK


def _validate_sweep(data, path):
    """A sweep file and every one of its points, validated as the sweep would (nothing runs)."""
    from .studies.sweep_plan import plan_sweep
    from .studies.sweep_spec import sweep_from_dict

    sweep = sweep_from_dict(data, file=path)
    plan = plan_sweep(sweep)  # each group built as the run would build it, each point checked against it
    invalid = plan.invalid
    for point in invalid[:5]:
        values = ", ".join(f"{k} = {_fmt(v)}" for k, v in point.values.items())
        _error(f"{path}: point {point.index} ({values}): {point.message}")
    if len(invalid) > 5:
        _error(f"{path}: {len(invalid) - 5} more invalid points")
    if invalid:
        return EXIT_INVALID
    print(f"{path}: valid study '{sweep.name}' ({sweep.n_points} points, every one valid; base scenario "
          f"'{sweep.base.name}')")
    return EXIT_OK


def _cmd_list(args):
    from . import plugins
    from .spec.files import list_resources, load_yaml, model_search_path, scenario_search_path

    for title, search in (("models", model_search_path()), ("scenarios", scenario_search_path())):
        print(f"{title}:")
        for name, path in list_resources(search).items():
            try:
                desc = load_yaml(path).get("description", "")
            except SpecError:
                desc = "(invalid file)"
            print(f"  {name:<24} {short(desc, 100) if desc else ''}  [{path}]")
    for title, registry in (("mechanisms", plugins.mechanisms), ("controllers", plugins.controllers),
                            ("trajectory types", plugins.trajectories), ("scenario kinds", plugins.scenario_kinds)):
        print(f"{title}: {', '.join(registry.names())}")
    return EXIT_OK


def _cmd_info(args):
    from .control.computed_torque import law_function
    from .core.casadi_tools import operation_count
    from .dynamics.model import load_model

    model = load_model(args.model)
    fns = model.task_functions
    info = {
        "model": model.spec.name,
        "mechanism": model.spec.mechanism,
        "coordinates": model.n_q,
        "task": model.n_task,
        "actuators": model.n_actuators,
        "actuator_unit": model.mechanism.actuator_unit,
        "loop_closures": model.system.m,
        "M_nnz": int(model.system.mass_matrix.nnz()),
        "J_eta_nnz": int(model.system.constraint_jacobian.nnz()),
        "ops": {name: operation_count(fns[name])
                for name in ("forward_dynamics", "inverse_dynamics", "mass_matrix", "fk_step")},
        "ops_control_law": operation_count(law_function(model, "actuator")),
        "home": model.mechanism.home.tolist(),
        "limits": [{"name": n, "lower": lo, "upper": hi, "unit": u} for n, lo, hi, u in model.limit_table],
        "actuator_pivots": None if model.actuator_pivots is None else [list(p) for p in model.actuator_pivots],
        "pivot_growth": model.pivot_growth,
        "drives": model.drives(),
        "controller_gains": _gain_meanings(),
    }
    print(json.dumps(info, indent=2))
    return EXIT_OK


def _gain_meanings():
    """Each registered controller's gain settings with what they mean and their units (kp is not always kp)."""
    from . import plugins

    out = {}
    for name in plugins.controllers.names():
        schema = plugins.controllers.get(name).Settings.schema()
        gains = {key: field.doc for key, field in schema.items()
                 if getattr(field, "kind", None) == "gain" and key != "tau_limit"}
        if gains:
            out[name] = gains
    return out


def _scenario_file(reference):
    """The scenario file a ``codegen`` argument names, or None when it names a model."""
    from .spec.files import find_resource, load_yaml, scenario_search_path

    try:
        path = find_resource(reference, scenario_search_path(), "scenario")
    except (SpecError, InputError):
        return None
    try:
        return path if "kind" in load_yaml(path) else None
    except SpecError:
        return None


def _cmd_codegen_scenario(args, path):
    from .scenarios.export import export_scenario

    result = export_scenario(str(path), args.out, controller=args.controller, precision=args.precision,
                             build=args.build, run_rt_s=args.run_rt, target=args.target,
                             reference=args.reference, name=args.name)
    for written in result["files"]:
        print(written)
    if result["dropped_settings"]:
        print(f"warning: --controller {args.controller} has no setting for the scenario's "
              f"{', '.join('controller.' + k for k in result['dropped_settings'])}: exported without them",
              file=sys.stderr)
    if result["latency"] is not None:
        lat = result["latency"]
        print(f"rt_loop: {lat['steps']} steps at {1 / lat['period_s']:g} Hz, step p50 {lat['p50_us']:.2f} us, "
              f"p99 {lat['p99_us']:.2f} us, max {lat['max_us']:.2f} us, {lat['deadline_misses']} deadline misses "
              f"(SCHED_FIFO {'on' if lat['sched_fifo'] else 'not permitted'}, mlockall "
              f"{'on' if lat['mlockall'] else 'not permitted'}"
              + (f"; the hypervisor took {lat['steal_ms']:.0f} ms" if lat.get("steal_ms") else "") + ")")
    if result["sizes"] is not None:
        size = result["sizes"]
        print(f"cortex-m7: flash {size['flash']} B (text {size['text']}, data {size['data']}), RAM {size['ram']} B "
              f"(bss {size['bss']}), stack of step at most {size['stack_step']} B")
    return EXIT_OK


def _cmd_codegen(args):
    from .deploy.export import export_model_c
    from .dynamics.model import load_model

    from .dynamics.kinematics import NEWTON

    scenario = _scenario_file(args.model)
    if scenario is not None:
        for flag, value in (("--fk-steps", args.fk_steps), ("--space", None if args.space == "actuator" else 1)):
            if value is not None:
                raise InputError("sets a model export; a scenario's export takes its controller's own settings (the "
                                 "scenario's controller section)", argument=flag)
        return _cmd_codegen_scenario(args, scenario)
    for flag, value, default in (("--controller", args.controller, None), ("--precision", args.precision, "double"),
                                 ("--run-rt", args.run_rt, None), ("--target", args.target, "host"),
                                 ("--reference", args.reference, "inside"), ("--name", args.name, None)):
        if value != default:
            raise InputError(f"exports a scenario's controller: give a tracking scenario, not the model "
                             f"{args.model!r}", argument=flag)

    fk_steps = NEWTON.warm_steps if args.fk_steps is None else args.fk_steps
    if fk_steps < 1 or fk_steps > 50:
        raise InputError(f"expected 1 to 50, got {fk_steps}", argument="--fk-steps")
    model = load_model(args.model)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise OutputError("is a file, not a folder", path=out)
    written = export_model_c(model, out, space=args.space, fk_steps=fk_steps)
    for path in written:
        print(path)
    if args.build:
        from .deploy.export import run_example

        try:
            print(run_example(out), end="")
        except SrspmError as exc:
            _error(str(exc))
            return EXIT_FAILED
    return EXIT_OK


def _cmd_compare(args):
    from .build.codegen import CodegenOptions
    from .dynamics.model import load_model
    from .studies.formulations import FORMULATIONS, compare, comparison_markdown

    model = load_model(args.model)
    if args.root_tracking:
        return _compare_root_tracking(model, args)
    names = _subset(args.formulations, FORMULATIONS, "formulation", "--formulations") if args.formulations else None
    _check_fall_options(args)
    runs = _with_flags(compare, model, args.out, duration=args.duration, output_steps=args.output_steps,
                       rtol=args.rtol, atol=args.atol, formulations=names, plots=not args.no_plots,
                       codegen=CodegenOptions(mode="off") if args.no_codegen else None, flags=("formulations",))
    print(comparison_markdown([r.entry for r in runs]), end="")
    print(f"wrote comparison.json, comparison.md and figures to {args.out}")
    return EXIT_OK


def _compare_root_tracking(model, args):
    from .dynamics.trackers import TRACKERS
    from .studies.root_tracking import compare_root_tracking, root_tracking_markdown

    if args.formulations:
        raise InputError("--formulations chooses dynamics formulations; with --root-tracking give --trackers",
                         argument="--formulations")
    trackers = _subset(args.trackers, TRACKERS, "tracker", "--trackers")
    _check_fall_options(args)
    entries = compare_root_tracking(model, args.out, duration=args.duration, output_steps=args.output_steps,
                                    rtol=args.rtol, atol=args.atol, trackers=trackers, plots=not args.no_plots,
                                    progress=lambda message: print(message, file=sys.stderr, flush=True))
    print(root_tracking_markdown(entries), end="")
    print(f"wrote root_tracking.json, root_tracking.md{'' if args.no_plots else ' and root_tracking_e1.png'} "
          f"to {args.out}")
    return EXIT_OK


def _cmd_excite(args):
    from .dynamics.model import load_model
    from .identification.excitation import excite

    from .identification.excitation import ExcitationSettings

    options = _given(args, ("duration", "harmonics", "base_frequency", "nodes", "seed", "max_iter"))
    settings = _with_flags(ExcitationSettings.from_options, flags=tuple(options), **options)
    model = load_model(args.model)
    _, report = _with_flags(excite, model, args.out, progress=lambda line: print(line, file=sys.stderr, flush=True),
                            plots=not args.no_plots, settings=settings, flags=tuple(options))
    base = report["baseline"]
    print(f"{model.spec.name}: condition number {report['condition_number']:.4g} ({base['scenario']}: "
          f"{base['condition_number']:.4g}, {base['ratio']:.3g} times higher), {report['base_parameters']} base "
          f"parameters, designed in {report['wall_s']:.1f} s")
    print(f"wrote excitation.yaml, excitation.json{'' if args.no_plots else ' and excitation.png'} to {args.out}")
    return EXIT_OK


def _cmd_workspace(args):
    from .analysis.workspace import workspace
    from .core.cluster import check_scheduler_address
    from .dynamics.model import load_model

    check_scheduler_address(args.scheduler, "--scheduler")

    overrides = None
    if args.leg_diameter is not None:
        if not (0 < args.leg_diameter < float("inf")):
            raise InputError(f"expected a finite number > 0, got {args.leg_diameter}", argument="--leg-diameter")
        overrides = {"limits": {"leg_diameter": args.leg_diameter}}
    from .analysis.workspace import WorkspaceSettings

    if args.resolution is not None and len(args.resolution) == 1:
        args.resolution = args.resolution[0]
    names = ("orientation_rpy_deg", "position", "box_min", "box_max", "resolution", "wrench", "gain_threshold",
             "configuration_threshold", "workers", "measures")
    options = _given(args, names)
    settings = _with_flags(WorkspaceSettings.from_options, flags=names, **options)
    try:
        model = load_model(args.model, overrides)
    except SpecError as exc:
        if overrides is None or exc.key != "home":
            raise
        raise InputError(f"with legs {args.leg_diameter:g} m thick the model's home pose is not valid: {exc.reason}",
                         argument="--leg-diameter") from None
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=None, unit="pose", unit_scale=True, desc=model.spec.name, file=sys.stderr,
                   disable=not sys.stderr.isatty())

    def progress(done, total):
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    try:
        wmap = _with_flags(workspace, model, settings, out_dir=args.out, plots=not args.no_plots,
                           scheduler=args.scheduler, progress=progress, flags=names)
    finally:
        if bar is not None:
            bar.close()
    s = wmap.summary
    lost = ", ".join(f"{k} {v:.4g}" for k, v in s["volume_lost"].items() if v > 0) or "none"
    ball = "n/a (home outside the box)" if s["safe_ball_radius"] is None else \
        f"{s['safe_ball_radius']:.4g} {s['safe_ball_unit']}{' (the box)' if s['safe_ball_limited_by_box'] else ''}"
    rate = f", {s['poses_per_s'] / 1e6:.3g} M poses/s" if s["poses_per_s"] else ""
    margin = "n/a" if s["min_singularity_margin"] is None else f"{s['min_singularity_margin']:.4g}"
    print(f"{model.spec.name}: {s['map']} map of {s['points']:,} poses, volume {s['volume']:.4g} {s['volume_unit']} "
          f"({100 * s['feasible_fraction']:.1f} % of the box), lost to: {lost}; safe ball {ball}; smallest "
          f"singularity margin {margin}; {s['wall_s']:.2f} s{rate}")
    print(f"wrote workspace.json, {s.get('points_file', 'points.parquet')}"
          f"{'' if args.no_plots else ', slice figures and workspace.html'} to {args.out}")
    return EXIT_OK


def _with_flags(function, *args, flags=(), **kwargs):
    """Call ``function``; an :class:`InputError` naming one of ``flags`` (Python argument names) is renamed to
    its command-line flag (``box_min`` to ``--box-min``)."""
    try:
        return function(*args, **kwargs)
    except InputError as exc:
        if exc.argument in flags:
            raise InputError(exc.reason, argument="--" + exc.argument.replace("_", "-")) from None
        raise


def _given(args, names):
    """The options among ``names`` given on the command line (an unset flag leaves the settings' default)."""
    return {name: getattr(args, name) for name in names if getattr(args, name) is not None}


def _cmd_identify(args):
    from .dynamics.model import load_model
    from .identification.estimation import identify

    from .identification.estimation import IdentificationSettings

    if args.joints:
        args.joints = args.joints.split(",")
    if args.no_noise_compensation:
        args.noise_compensation = False
    options = _given(args, ("cutoff", "topic", "joints", "estimator", "stribeck_velocity", "noise_compensation",
                            "scenario"))
    settings = _with_flags(IdentificationSettings.from_options, flags=tuple(options), **options)
    model = load_model(args.model)
    if args.bounds is not None:  # a YAML file of bounds, refused naming the file and key
        from .identification.consistency import body_bounds
        from .spec.files import load_yaml

        bounds = load_yaml(args.bounds)
        try:
            body_bounds(model, bounds)
        except InputError as exc:
            raise SpecError(exc.reason, file=args.bounds, key=exc.argument.removeprefix("bounds.")) from None
        settings = IdentificationSettings.from_options(settings, bounds=bounds)
    result = identify(args.log, model, out_dir=args.out, validate=args.validate, settings=settings,
                      plots=not args.no_plots, progress=lambda line: print(line, file=sys.stderr, flush=True))
    report = result.report
    precise = sum(1 for v in report["relative_std"] if v < 0.01)
    line = (f"{model.spec.name}: {report['rank']} base parameters by {report['estimator']} ({precise} within 1 % "
            f"relative standard deviation, {len(report['undetermined'])} not told apart from zero at 3 sigma), "
            f"condition number "
            f"{report['condition_number']:.4g}, fit error "
            f"{report['fit_rms_error_pct']:.3g} % RMS")
    if "validation" in report:
        line += f", held-out error {report['validation']['torque_rms_error_pct']:.3g} % RMS"
    print(line + f", in {report['timings']['total_s']:.2f} s")
    print(("lack of fit: " if report["lack_of_fit"]["flag"] else "") + report["lack_of_fit"]["message"])
    print(f"wrote identified.yaml, identification.json{'' if args.no_plots else ' and figures'} to {args.out}")
    return EXIT_OK


@contextlib.contextmanager
def _as_invalid_input(file):
    """A pose of an input file the machine cannot take is an invalid file (exit 2), not a failed run."""
    from .errors import KinematicsError

    try:
        yield
    except KinematicsError as exc:
        message = str(exc)
        raise InputError(message if str(file) in message else f"{file}: {message}") from None


def _fixture(args):
    """The ``--fixture`` numbers as (2, 3), refused unless ``--kind fixture`` (which needs them)."""
    if (args.fixture is None) == (args.kind == "fixture"):
        raise InputError("give --fixture CX CY CZ AX AY AZ with --kind fixture, and only then",
                         argument="--fixture")
    return None if args.fixture is None else [args.fixture[:3], args.fixture[3:]]


def _cmd_calibration_poses(args):
    from .calibration.poses import calibration_poses, write_pose_selection
    from .dynamics.model import load_model

    model = load_model(args.model)
    selection = calibration_poses(model, args.count, kind=args.kind, tracker_frame=args.tracker_frame,
                                  fixture=_fixture(args), candidates=args.candidates, seed=args.seed)
    write_pose_selection(selection, args.out)
    print(f"{model.spec.name}: {len(selection.poses)} poses for {len(selection.identified)} identifiable "
          f"parameters, O1 {selection.O1:.4g} ({selection.O1 / selection.random_O1:.3g} times random poses' "
          f"{selection.random_O1:.4g}), O4 {selection.O4:.4g} (random {selection.random_O4:.4g})")
    print(f"wrote poses.csv and calibration_poses.json to {args.out}")
    return EXIT_OK


def _cmd_measure(args):
    from .calibration.measurements import read_poses, simulate_measurements, write_measurements
    from .dynamics.model import load_model

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".parquet"):
        raise InputError(f"expected a .csv or .parquet file, got {out.name!r}", argument="--out")
    if out.is_dir():
        raise OutputError("is a folder: give a .csv or .parquet file", path=out)
    model = load_model(args.model)
    poses = read_poses(args.poses)
    with _as_invalid_input(args.poses):
        meas = simulate_measurements(model, poses, kind=args.kind, fixture=_fixture(args), noise_std_m=args.noise_std,
                                     angle_noise_std_rad=args.angle_noise_std,
                                     reading_noise_std=args.reading_noise_std, outliers=args.outliers, seed=args.seed)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = out.with_name(f".{out.stem}.writing{out.suffix}")
    write_measurements(meas, staging, extra={"model": model.spec.name})
    os.replace(staging, out)  # never half a file under the final name
    print(f"{model.spec.name}: {len(meas)} poses measured ({meas.kind}, tracker noise {meas.noise_std_m:.3g} m), "
          f"wrote {out}")
    return EXIT_OK


def _cmd_calibrate(args):
    from .calibration.estimation import calibrate, write_calibration
    from .calibration.measurements import read_measurements
    from .dynamics.model import load_model

    model = load_model(args.model)
    meas = read_measurements(args.measurements, model.n_actuators).with_noise(
        noise_std_m=args.noise_std, angle_noise_std_rad=args.angle_noise_std, reading_noise_std=args.reading_noise_std)
    with _as_invalid_input(args.measurements):
        result = calibrate(meas, model, tracker_frame=args.tracker_frame, probe_frame=args.probe_frame,
                           loss=args.loss, held_out=args.held_out, seed=args.seed)
    write_calibration(result, args.out, plots=not args.no_plots)
    s = result.summary()
    held = ("" if s["held_out_error_m"] is None else
            f", held-out pose error {s['held_out_error_m'] * 1e6:.3g} um (drawing: "
            f"{s['held_out_error_before_m'] * 1e6:.3g} um)")
    print(f"{model.spec.name}: {len(s['identified'])} of {len(s['parameters'])} parameters identified from "
          f"{s['poses_fitted']} poses in {result.seconds:.2f} s, O1 {s['observability']['O1']:.4g}{held}")
    for name, entry in s["not_identifiable"].items():
        print(f"  {entry['reason']}")
    print(f"wrote calibrated.yaml, calibration.json{'' if args.no_plots else ' and calibration.png'} to {args.out}")
    return EXIT_OK


def _cmd_cue(args):
    import json as json_

    from .analysis.margins import format_margins, limit_margins
    from .core.json_values import jsonable
    from .core.output import MARKERS, write_run
    from .cueing.cue import cue, plot_cueing, telemetry_of
    from .cueing.algorithms import ALGORITHMS
    from .dynamics.model import load_model
    from .trajectories.waypoints import waypoints

    if args.algorithm not in ALGORITHMS:
        raise InputError(f"expected one of {sorted(ALGORITHMS)}, got {args.algorithm!r}", argument="--algorithm")
    settings = {"name": args.algorithm}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        try:
            settings[key] = float(value)
        except ValueError:
            raise InputError(f"expected KEY=NUMBER, got {item!r}", argument="--set") from None
        if not sep:
            raise InputError(f"expected KEY=NUMBER, got {item!r}", argument="--set")
    model = load_model(args.model)
    telemetry = telemetry_of(args.telemetry, topic=args.topic)
    result = cue(telemetry, settings, head=args.head, rate=args.rate, model=model)
    reference = waypoints(result.rows, "clamped")
    margins = limit_margins(model, reference, result.telemetry.duration)
    summary = {**result.summary(), "model": model.spec.name, "limit_margins": margins,
               "within_limits": all(entry["margin"] >= 0 for entry in margins.values())}

    def write(folder):
        (folder / "cueing.json").write_text(json_.dumps(jsonable(summary), indent=2) + "\n")
        header = "t,x,y,z,roll_deg,pitch_deg,yaw_deg\n"
        (folder / "motion.csv").write_text(header + "\n".join(",".join(repr(float(v)) for v in row)
                                                             for row in result.rows) + "\n")
        files = [folder / "cueing.json", folder / "motion.csv"]
        if not args.no_plots:
            plot_cueing(result, folder / "cueing.png")
            files.append(folder / "cueing.png")
        return files

    write_run(Path(args.out), write, marker=MARKERS["cue"])
    err = summary["perceived_error_rms"]
    print(f"{model.spec.name}: {args.algorithm} on {result.telemetry.name} ({result.telemetry.duration:.3g} s): "
          f"perceived error RMS {err['total_specific_force']:.3g} m/s^2, {err['total_angular_velocity']:.3g} rad/s "
          f"({err['in_thresholds']:.3g} perception thresholds); "
          f"{'within' if summary['within_limits'] else 'OUTSIDE'} the machine's limits")
    for line in format_margins(margins):
        print(f"  {line}")
    print(f"wrote cueing.json, motion.csv{'' if args.no_plots else ' and cueing.png'} to {args.out}")
    return EXIT_OK


def _cmd_export_bag(args):
    from .identification.logs import export_bag

    joints = args.joints.split(",") if args.joints else None
    path = export_bag(args.run, args.out, topic=args.topic, storage=args.storage, joint_names=joints)
    print(f"wrote the ROS 2 bag {path} ({args.storage} storage, sensor_msgs/msg/JointState on {args.topic})")
    return EXIT_OK


def _subset(value, known, what, flag):
    """The comma-separated names of ``value`` (all of ``known`` when empty), each one of ``known``."""
    names = value.split(",") if value else list(known)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"unknown {what} {unknown[0]!r}; known: {list(known)}", argument=flag)
    return names


def _check_fall_options(args):
    for flag, value in (("--duration", args.duration), ("--rtol", args.rtol), ("--atol", args.atol)):
        if not value > 0 or value != value or value == float("inf"):
            raise InputError(f"expected a finite number > 0, got {value}", argument=flag)
    if not 1 <= args.output_steps <= 200_000:
        raise InputError(f"expected 1 to 200000, got {args.output_steps}", argument="--output-steps")


def _cmd_sweep(args):
    from .core.cluster import check_scheduler_address
    from .studies.sweep import run_sweep

    check_scheduler_address(args.scheduler, "--scheduler")

    try:
        result = run_sweep(args.sweep, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                           progress=not args.quiet, plots=not args.no_plots)
    except KeyboardInterrupt:
        _error(f"interrupted; the points that finished are in {args.out}/sweep.csv (--resume continues)")
        return 130
    except SrspmError as exc:
        if isinstance(exc, (SpecError, InputError, OutputError, PluginError)):
            raise
        _error(f"{exc} (the points that finished are in {args.out}/sweep.csv; --resume continues)")
        return EXIT_FAILED
    counts = ", ".join(f"{n} {s}" for s, n in result.counts.items() if n)
    if not args.quiet:
        for path in result.files:
            print(path)
    print(f"{result.sweep.name}: {len(result.rows)} points ({counts}) in {result.wall_s:.1f} s; table "
          f"{result.out / 'sweep.csv'}, report {result.out / 'sweep.md'}")
    return EXIT_OK


def _speed(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive playback speed, got {text!r}")
    return value


def _animation_flags(parser, switch=None):
    if switch:
        parser.add_argument(switch, action="store_true", help="also write animation.mp4 (or .gif) and viewer.html")
    parser.add_argument("--speed", type=_speed, default=1.0, help="simulated seconds per second of playback "
                                                                  "(default 1: real time; long runs play faster)")
    parser.add_argument("--format", choices=("auto", "mp4", "gif"), default="auto",
                        help="auto: MP4 when imageio-ffmpeg is installed, else GIF")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad flag in one line (exit 2) instead of usage text plus a line, and reads
    ``-1e3`` as a number (argparse's own rule knows ``-1000`` and ``-1.5`` only)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message):
        raise InputError(f"{message} (see {self.prog} --help)")


def build_parser():
    """The argument parser (exposed for documentation and tests)."""
    parser = _Parser(prog="srspm-ctrl", description=" ".join(__doc__.split("\n\n")[0].split()))
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (_add_run, _add_plan, _add_animate, _add_validate, _add_list, _add_info, _add_codegen, _add_compare,
                _add_excite, _add_identify, _add_export_bag, _add_workspace, _add_sweep, _add_calibration,
                _add_cue):  # the --help order
        add(sub)
    return parser


def _add_run(sub):
    """The ``run`` command's arguments."""
    run = sub.add_parser("run", help="run scenario files and write summary.json, result.npz and plots")
    run.add_argument("scenarios", nargs="+", help="scenario YAML files or shipped scenario names")
    run.add_argument("--out", default="out", help="output folder: one scenario writes into it, several write one "
                                                 "sub-folder each (named after the scenario)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", action="store_true", help="no progress bar or file list")
    run.add_argument("--strict-limits", action="store_true",
                     help="exit 1 when a run exceeds a limit (status limits_exceeded; by default a warning, exit 0)")
    _animation_flags(run, "--animate")
    run.set_defaults(func=_cmd_run)


def _add_plan(sub):
    """The ``plan`` command's arguments."""
    plan = sub.add_parser("plan", help="plan a scenario's model-dependent reference (time_optimal) once and write "
                                       "it as a file any scenario can track (trajectory type planned)")
    plan.add_argument("scenario", help="scenario YAML file or shipped scenario name")
    plan.add_argument("--out", required=True, help="the plan file to write (YAML; an earlier plan is replaced, "
                                                   "any other file refused)")
    plan.set_defaults(func=_cmd_plan)


def _add_animate(sub):
    """The ``animate`` command's arguments."""
    anim = sub.add_parser("animate", help="animation.mp4 (or .gif) and viewer.html of finished runs")
    anim.add_argument("runs", nargs="+", help="run folders (summary.json, result.npz), or folders of them")
    anim.add_argument("--no-viewer", action="store_true", help="the animation only")
    _animation_flags(anim)
    anim.set_defaults(func=_cmd_animate)


def _add_validate(sub):
    """The ``validate`` command's arguments."""
    val = sub.add_parser("validate", help="check model, scenario or sweep files (what run or sweep would refuse, "
                                          "refused first)")
    val.add_argument("files", nargs="+")
    val.add_argument("--json", help="also write each scenario's smallest margin to every limit (limit_margins) to "
                                    "this JSON file")
    val.set_defaults(func=_cmd_validate)


def _add_list(sub):
    """The ``list`` command's arguments."""
    lst = sub.add_parser("list", help="the shipped models and scenarios, and the registered plug-ins")
    lst.set_defaults(func=_cmd_list)


def _add_info(sub):
    """The ``info`` command's arguments."""
    info = sub.add_parser("info", help="sizes, limits and operation counts of a model")
    info.add_argument("model", help="model name or path")
    info.set_defaults(func=_cmd_info)


def _add_codegen(sub):
    """The ``codegen`` command's arguments."""
    gen = sub.add_parser("codegen", help="export standalone C: a tracking scenario's controller as a library "
                                         "(init/step, no heap), or a model's computed-torque update and dynamics")
    gen.add_argument("model", help="a tracking scenario (name or path): its controller as a C library; or a model "
                                   "(name or path): its computed-torque update, dynamics and example.c")
    gen.add_argument("--out", required=True, help="output folder (new, empty, or an earlier export's)")
    gen.add_argument("--controller", default=None, help="with a scenario: another controller type (computed_torque, "
                                                        "gravity_pd, mpc, a plug-in's), its defaults")
    gen.add_argument("--precision", choices=("double", "single"), default="double", help="casadi_real (scenario)")
    gen.add_argument("--reference", choices=("inside", "stream"), default="inside",
                     help="with a scenario: the library generates the trajectory (inside), or takes a preview "
                          "window of poses, rates and accelerations every step (stream)")
    gen.add_argument("--run-rt", type=float, default=None, metavar="SECONDS",
                     help="with --build: run the 1 kHz harness rt_loop this long (latency.json)")
    gen.add_argument("--target", choices=("host", "cortex-m7"), default="host",
                     help="cortex-m7: compile and link the single-precision library with arm-none-eabi-gcc "
                          "(sizes.json)")
    gen.add_argument("--space", choices=("actuator", "task"), default="actuator", help="where the PD acts")
    gen.add_argument("--name", default=None, help="a scenario export's C prefix (default MODEL_SCENARIO)")
    gen.add_argument("--fk-steps", type=int, default=None,
                     help="Newton steps compiled into the update (1 to 50; default: the controllers' warm_steps, 8)")
    gen.add_argument("--build", action="store_true", help="also build: a scenario's libraries and rt_loop (make), a "
                                                          "model's example.c (compiled and run)")
    gen.set_defaults(func=_cmd_codegen)


def _add_compare(sub):
    """The ``compare`` command's arguments."""
    cmp_ = sub.add_parser("compare", help="free fall in every dynamics formulation (report ch. 4-6), or with "
                                           "every root tracker (--root-tracking, ch. 3), side by side")
    cmp_.add_argument("model", help="model name or path (any model: the configuration-space formulations on a 6-UPS)")
    cmp_.add_argument("--out", required=True, help="output folder for comparison.json, comparison.md and figures "
                                                   "(root_tracking.* with --root-tracking)")
    cmp_.add_argument("--duration", type=float, default=1.0, help="simulated time [s] (the reference fall: 1 s)")
    cmp_.add_argument("--output-steps", type=int, default=100, help="output intervals")
    cmp_.add_argument("--rtol", type=float, default=1e-10, help="RKF45 relative tolerance (all formulations)")
    cmp_.add_argument("--atol", type=float, default=1e-12, help="RKF45 absolute tolerance (all formulations)")
    cmp_.add_argument("--formulations", help="comma-separated subset (default: every one the model has: all five on a "
                                                "6-UPS, the extended model's two on any other)")
    cmp_.add_argument("--root-tracking", action="store_true",
                      help="compare the root trackers and angular-velocity formulations instead (report ch. 3; "
                           "any mechanism): root_tracking.json, .md and the e1 figure")
    cmp_.add_argument("--trackers", help="with --root-tracking: comma-separated subset (default: all four)")
    cmp_.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    cmp_.add_argument("--no-codegen", action="store_true",
                      help="virtual machine only (compiling the configuration-space loops takes about 30 s once)")
    cmp_.set_defaults(func=_cmd_compare)


def _add_excite(sub):
    """The ``excite`` command's arguments."""
    exc = sub.add_parser("excite", help="design an identification excitation (a Fourier series within the "
                                         "model's limits, best-conditioned regressor): excitation.yaml, .json")
    exc.add_argument("model", help="model name or path")
    exc.add_argument("--out", required=True, help="output folder for excitation.yaml (a tracking scenario), "
                                                  "excitation.json and excitation.png")
    exc.add_argument("--duration", type=float, help="length of the motion [s] (default 10)")
    exc.add_argument("--harmonics", type=int, help="harmonics per task coordinate (default 10)")
    exc.add_argument("--base-frequency", type=float, help="[Hz]; the duration must be whole periods (default "
                                                          "1 / duration)")
    exc.add_argument("--nodes", type=int, help="optimiser nodes over one period (default 100; the limits are then "
                                               "checked at 1 kHz)")
    exc.add_argument("--seed", type=int, help="seed of the starting coefficients (default 0)")
    exc.add_argument("--max-iter", type=int, help="IPOPT iterations per solve (default 80)")
    exc.add_argument("--no-plots", action="store_true", help="skip the PNG figure")
    exc.set_defaults(func=_cmd_excite)


def _add_identify(sub):
    """The ``identify`` command's arguments."""
    ide = sub.add_parser("identify", help="identify a model's inertial and friction parameters from a log: "
                                          "identified.yaml (a model file), identification.json, figures")
    ide.add_argument("log", help="a run folder, a CSV or Parquet file (t, theta_i, tau_i or current_i) or a ROS 2 "
                                 "bag (folder, or its .mcap / .db3 file) of sensor_msgs/msg/JointState")
    ide.add_argument("--model", required=True, help="the nominal model, name or path (its structure; its numbers "
                                                    "seed what the log cannot see)")
    ide.add_argument("--out", required=True, help="output folder")
    ide.add_argument("--validate", help="a held-out log: the identified model's effort prediction error on it")
    ide.add_argument("--cutoff", type=float, default=None, help="filter cutoff [Hz] (default: chosen from the "
                                                                "log's band by hold-out)")
    ide.add_argument("--topic", default="/joint_states", help="a bag's JointState topic (default /joint_states)")
    ide.add_argument("--joints", help="a bag's joint names in actuator order, comma-separated (default the "
                                      "messages' order)")
    ide.add_argument("--estimator", help="the estimate reported and made physical: ols (ordinary) or wls "
                                         "(weighted per actuator, the default) least squares, idim_iv "
                                         "(instruments from the identified model simulated in the log's loop) or "
                                         "didim (that simulated loop's efforts matched to the log's)")
    ide.add_argument("--bounds", help="a YAML file of bounds on the bodies the consistent estimate holds: {body: "
                                      "{mass: [lo, hi], com_min: [x, y, z], com_max: [x, y, z], ellipsoid: {center: "
                                      "[x, y, z], semi_axes: [a, b, c]}}} (kg; m from the body's origin, along its "
                                      "axes; the ellipsoid holds all of the body's mass)")
    ide.add_argument("--scenario", help="the scenario the log was taken with, name or path (idim_iv and didim "
                                        "simulate its loop; default a run folder's own)")
    ide.add_argument("--stribeck-velocity", type=float, help="the actuators' Stribeck velocity [m/s or rad/s] "
                                                             "(default chosen from the log)")
    ide.add_argument("--no-noise-compensation", action="store_true", help="leave the bias the positions' noise "
                                                                          "puts into the fit (the plain estimate)")
    ide.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    ide.set_defaults(func=_cmd_identify, noise_compensation=None)


def _add_export_bag(sub):
    """The ``export-bag`` command's arguments."""
    bag = sub.add_parser("export-bag", help="write a tracking run as a ROS 2 bag of sensor_msgs/msg/JointState "
                                            "(measured positions and rates, commanded efforts)")
    bag.add_argument("run", help="a run folder written by srspm-ctrl run")
    bag.add_argument("--out", required=True, help="the bag to create (a new folder: metadata.yaml and the storage "
                                                  "file, ROS 2's layout)")
    bag.add_argument("--topic", default="/joint_states", help="topic (default /joint_states)")
    bag.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="storage (default mcap)")
    bag.add_argument("--joints", help="joint names, comma-separated (default actuator1 .. actuatorM)")
    bag.set_defaults(func=_cmd_export_bag)


def _add_workspace(sub):
    """The ``workspace`` command's arguments."""
    ws = sub.add_parser("workspace", help="map where a model can go: every pose of a grid classified by every limit "
                                          "and scored (workspace.json, the points, slices, workspace.html)")
    ws.add_argument("model", help="model name or path")
    ws.add_argument("--out", required=True, help="output folder (new, empty, or an earlier map's)")
    where = ws.add_mutually_exclusive_group()
    where.add_argument("--orientation-rpy-deg", type=float, nargs=3, metavar=("R", "P", "Y"),
                       help="map positions at this orientation [deg] (the default: level)")
    where.add_argument("--position", type=float, nargs=3, metavar=("X", "Y", "Z"),
                       help="map orientations (roll, pitch, yaw) at this position [m]")
    ws.add_argument("--box-min", type=float, nargs="+", help="the box's lower corner: 3 values (positions [m] or "
                                                             "angles [deg]), or 6 for a 6-D map; a lower-mobility "
                                                             "model's one per task coordinate (a Gibbs component c "
                                                             "as the angle 2 atan(c) [deg]); default the model "
                                                             "file's workspace box")
    ws.add_argument("--box-max", type=float, nargs="+", help="the box's upper corner")
    ws.add_argument("--resolution", type=int, nargs="+", help="cells per axis, one value or one per axis "
                                                              "(default 64 in 3-D, 10 in 6-D, 512 in 2-D)")
    ws.add_argument("--wrench", type=float, nargs=6, metavar="W",
                    help="payload wrench on the platform: fx fy fz [N] mx my mz [N m], world axes (default none)")
    ws.add_argument("--leg-diameter", type=float, default=None,
                    help="legs' diameter [m] for the clearance limit (default the model file's limits.leg_diameter)")
    ws.add_argument("--gain-threshold", type=float, help="gain-type singularity threshold (default 1e-3)")
    ws.add_argument("--configuration-threshold", type=float,
                    help="configuration-space singularity threshold (default 1e-3)")
    ws.add_argument("--workers", type=int, default=None, help="map on a local Dask cluster of this many worker "
                                                              "processes (default: in this process, both cores)")
    ws.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    ws.add_argument("--measures", default=None, help="where the singularity measures and scores are computed: "
                                                     "within_limits (the default: where every limit holds, the "
                                                     "other poses' binding constraint the most violated limit) or "
                                                     "everywhere")
    ws.add_argument("--no-plots", action="store_true", help="skip the slice figures and workspace.html")
    ws.add_argument("--quiet", action="store_true", help="no progress bar")
    ws.set_defaults(func=_cmd_workspace)


def _add_sweep(sub):
    """The ``sweep`` command's arguments."""
    sw = sub.add_parser("sweep", help="a parameter sweep or Monte Carlo study of a scenario, run on Dask")
    sw.add_argument("sweep", help="sweep YAML file or shipped sweep name (scenarios/sweeps/)")
    sw.add_argument("--out", required=True, help="output folder: new or empty, or the same study's with --resume")
    sw.add_argument("--workers", type=int, default=None,
                    help="worker processes of the local Dask cluster (default: one per core; 0: in this process)")
    sw.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler (tcp://HOST:PORT)")
    sw.add_argument("--resume", action="store_true", help="finish the study the folder holds, skipping its rows")
    sw.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    sw.add_argument("--quiet", action="store_true", help="no progress bar or file list")
    sw.set_defaults(func=_cmd_sweep)


def _add_calibration(sub):
    """The kinematic calibration's commands: ``calibration-poses``, ``measure``, ``calibrate``."""
    def noise(parser, default):
        parser.add_argument("--noise-std", type=float, default=default, help="the tracker's position noise [m]"
                            + (" (default 1e-5)" if default else " (default the file's, else 1e-5)"))
        parser.add_argument("--angle-noise-std", type=float, help="the probe's orientation noise [rad] (default "
                                                                  + ("noise-std / 0.1 m)" if default else
                                                                     "the file's, else 1e-4)"))
        parser.add_argument("--reading-noise-std", type=float, default=1e-7 if default else None,
                            help="the encoders' noise [m or rad] (default " + ("1e-7)" if default else
                                                                                "the file's, else 1e-7)"))

    def kind(parser):
        parser.add_argument("--kind", choices=("pose", "targets", "fixture"), default="pose",
                            help="what is measured: pose (a 6-D probe, default), targets (3-D points) or fixture "
                                 "(the readings alone, a fixture holding a platform point: self-calibration)")
        parser.add_argument("--fixture", type=float, nargs=6, metavar=("CX", "CY", "CZ", "AX", "AY", "AZ"),
                            help="--kind fixture: the fixture's centre in the base frame and the platform point it "
                                 "holds, platform frame [m]")

    poses = sub.add_parser("calibration-poses", help="choose measurement poses for a kinematic calibration: "
                                                     "poses.csv and calibration_poses.json (observability O1, O4)")
    poses.add_argument("model", help="the model, name or path")
    poses.add_argument("--count", type=int, required=True, help="how many poses")
    poses.add_argument("--out", required=True, help="output folder")
    kind(poses)
    poses.add_argument("--tracker-frame", action="store_true", help="the tracker's frame will be estimated too")
    poses.add_argument("--candidates", type=int, default=2000, help="feasible candidate poses (default 2000)")
    poses.add_argument("--seed", type=int, default=0)
    poses.set_defaults(func=_cmd_calibration_poses)
    meas = sub.add_parser("measure", help="simulate a tracker and the encoders on a model at given poses: a "
                                          "measurements file calibrate reads")
    meas.add_argument("poses", help="a poses table (x, y, z, roll, pitch, yaw; CSV or Parquet)")
    meas.add_argument("--model", required=True, help="the machine as it really is, name or path")
    meas.add_argument("--out", required=True, help="the measurements file (.csv or .parquet)")
    kind(meas)
    noise(meas, 1e-5)
    meas.add_argument("--outliers", type=float, default=0.0, help="fraction of poses the tracker gets 1 mm wrong")
    meas.add_argument("--seed", type=int, default=0)
    meas.set_defaults(func=_cmd_measure)
    cal = sub.add_parser("calibrate", help="calibrate a model's geometry and encoders from measured poses: "
                                           "calibrated.yaml (a model file), calibration.json, calibration.png")
    cal.add_argument("measurements", help="a measurements table (CSV or Parquet)")
    cal.add_argument("--model", required=True, help="the nominal model, name or path")
    cal.add_argument("--out", required=True, help="output folder")
    noise(cal, None)
    cal.add_argument("--tracker-frame", action="store_true", help="estimate the tracker's frame (else the "
                                                                   "measurements are in the base frame)")
    cal.add_argument("--probe-frame", action="store_true", help="estimate the probe's frame on the platform")
    cal.add_argument("--loss", choices=("huber", "squared"), default="huber", help="huber (robust, default) or "
                                                                                   "squared")
    cal.add_argument("--held-out", type=float, default=0.2, help="fraction of the poses kept out of the fit to "
                                                                 "measure the calibrated model (default 0.2)")
    cal.add_argument("--seed", type=int, default=0, help="which poses are held out")
    cal.add_argument("--no-plots", action="store_true", help="skip calibration.png")
    cal.set_defaults(func=_cmd_calibrate)


def _add_cue(sub):
    """The ``cue`` command's arguments."""
    cue = sub.add_parser("cue", help="motion cueing: a vehicle's motion (telemetry or a shipped manoeuvre) as a "
                                     "platform motion: cueing.json, motion.csv (waypoint rows), cueing.png")
    cue.add_argument("telemetry", help="a telemetry file (CSV or Parquet: t, f_x, f_y, f_z, omega_x, omega_y, "
                                       "omega_z; or a ROS 2 bag of sensor_msgs/msg/Imu) or a shipped manoeuvre "
                                       "(lane_change, braking, slalom, take_off)")
    cue.add_argument("--model", required=True, help="the machine, name or path (its limits are checked)")
    cue.add_argument("--algorithm", default="classical_washout", help="classical_washout (default), "
                                                                      "optimal_washout or mpc_cueing")
    cue.add_argument("--set", action="append", metavar="KEY=VALUE", help="an algorithm setting (repeatable)")
    cue.add_argument("--head", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                     help="the driver's head in the platform frame [m] (default the model file's cueing.head, else "
                          "the origin)")
    cue.add_argument("--rate", type=float, default=50.0, help="cueing rate [Hz] (default 50)")
    cue.add_argument("--topic", default="/imu", help="a bag's Imu topic (default /imu)")
    cue.add_argument("--out", required=True, help="output folder")
    cue.add_argument("--no-plots", action="store_true", help="skip cueing.png")
    cue.set_defaults(func=_cmd_cue)


def main(argv=None):
    """Entry point of ``srspm-ctrl``; returns the exit status (never raises, never prints a traceback)."""
    try:
        args = build_parser().parse_args(argv)
        from .notices import set_notices

        set_notices(True, live=not getattr(args, "quiet", False))
        return args.func(args)
    except (SpecError, InputError, OutputError, PluginError, LogError) as exc:
        _error(str(exc))
        return EXIT_INVALID
    except SrspmError as exc:
        _error(str(exc))
        return EXIT_FAILED
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
    except BrokenPipeError:  # the reader went away (``srspm-ctrl info M | head``): nothing more to say
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # the interpreter's final flush must not fail again
        except (OSError, ValueError, AttributeError):  # no file descriptor behind stdout
            pass
        return EXIT_OK
    except Exception as exc:  # noqa: BLE001 - a bug must still end in one line, not a traceback
        if os.environ.get("SRSPM_CTRL_DEBUG"):
            traceback.print_exc()
        _error(f"internal error {type(exc).__name__}: {short(str(exc), 200)} (a bug: please report it; "
               "SRSPM_CTRL_DEBUG=1 shows the traceback)")
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
