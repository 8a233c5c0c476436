"""Parameter sweeps and Monte Carlo studies of any scenario, run on Dask.

The engine, in order:

1. **Plan** (:func:`plan_sweep`): every point's scenario is made from the base and the point's
   values. Points are grouped by the values of the keys that shape what is built (the kind's
   :meth:`~srspm_ctrl.scenarios.base.ScenarioKind.runtime_keys` tells the others apart); each
   group's first valid point is validated whole, the rest by the group's
   :class:`~srspm_ctrl.scenarios.base.PreparedRuns` (cheaply). An invalid point is a row with
   ``status: invalid``; a misspelt varied key refuses the whole study, naming the key.
2. **Build once**: each group is prepared here (models built, compiled code built or loaded from
   the disk cache) before anything is sent; a worker process prepares each group once too
   (loading the compiled code from its machine's cache) and reuses it for all its points.
3. **Run** on a Dask cluster (a :class:`~distributed.LocalCluster` of one single-threaded worker
   process per core by default, or the scheduler given): points travel as scenario mappings in
   tasks of several points, never as compiled objects. A task lost with its worker is rerun by
   Dask on another.
4. **Write as results arrive**: a row per point in ``sweep.csv``, its ``summary.json`` under
   ``points/ID/``; at the end the table sorted by point (and ``sweep.parquet`` where pyarrow is
   installed), ``sweep.json``, ``sweep.md`` and the figures. ``resume`` skips the points the
   folder already holds.

A point's result depends only on its scenario mapping: not on the worker, the grouping or the
order (its seed comes from the study's, see :mod:`srspm_ctrl.studies.sweep_spec`).
"""

import csv
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ClusterError, InputError, OutputError, SpecError, SrspmError, UnknownKeyError, short
from ..scenarios.base import scenario_from_dict
from ..simulation.results import jsonable
from .sweep_spec import SweepSpec, load_sweep, sweep_from_dict

__all__ = ["run_sweep", "plan_sweep", "SweepPlan", "SweepResult", "run_points", "read_table", "FIXED_COLUMNS",
           "STATUSES"]

FIXED_COLUMNS = ("point",)
TAIL_COLUMNS = ("status", "message", "seed", "wall_s")
STATUSES = ("completed", "stopped", "failed", "invalid")
_EXTRA_METRICS = ("final_error_m", "predicted_stable", "predicted_spectral_radius")  # tabulated for computed torque
_MARKER = "sweep.json"
_MAX_TASK_POINTS = 64


# -- planning -----------------------------------------------------------------------------------------------
@dataclass
class Group:
    """Points that share everything built: one representative validated whole, one PreparedRuns."""

    key: str
    indices: list
    representative: dict = None
    runtime: tuple = ()
    prepared: object = None

    def payload(self, base_file):
        """What a worker needs to prepare the same group: plain data, no compiled objects.

        Its ``key`` names what is prepared (the representative, its file and the runtime keys), so
        a process that prepared it for one study reuses it for another with the same structure.
        """
        content = {"data": self.representative, "file": None if base_file is None else str(base_file),
                   "runtime": list(self.runtime)}
        digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()
        return {"key": digest, **content}


@dataclass
class SweepPlan:
    """Every point's scenario mapping and status before anything runs.

    Attributes
    ----------
    sweep : SweepSpec
    points : list of dict
        Per point: ``index``, ``values``, ``seed``, ``data`` (its scenario mapping), ``group``
        (key) and, for a point refused by validation, ``status: invalid`` and ``message``.
    groups : dict
        Group key -> :class:`Group`.
    prepare_s : float
        Wall time of validating and preparing (building, compiling) [s].
    """

    sweep: SweepSpec
    points: list
    groups: dict
    prepare_s: float = 0.0

    @property
    def invalid(self):
        return [p for p in self.points if p.get("status") == "invalid"]


def _touches(error_key, key):
    return bool(error_key) and (error_key == key or error_key.startswith(key + ".") or key.startswith(error_key + "."))


def _refuse_unknown(sweep, exc):
    """A misspelt varied key is the study's error (named where the study gives it), not a point's."""
    if isinstance(exc, UnknownKeyError):
        for key in sweep.keys:
            if _touches(exc.key, key):
                raise UnknownKeyError(f"{exc.reason} (a key of the base scenario, "
                                      f"{short(str(sweep.base_file or 'inline'), 120)})", file=sweep.file,
                                      key=sweep.where[key]) from None


def _structure(values, keys):
    return json.dumps({k: values[k] for k in sorted(keys) if k in values}, sort_keys=True, default=str)


def plan_sweep(sweep, prepare=True):
    """Validate every point and prepare every group (see the module docstring).

    Parameters
    ----------
    sweep : SweepSpec
    prepare : bool
        Build each group's :class:`~srspm_ctrl.scenarios.base.PreparedRuns` (False: validate only).

    Returns
    -------
    SweepPlan

    Raises
    ------
    SpecError
        A varied key that the base scenario does not have (naming the study's file and key).
    """
    start = time.perf_counter()
    kind = sweep.base.kind_object()
    varied = set(sweep.keys)
    if kind.seed_key:
        varied.add(kind.seed_key)
    runtime = set(kind.runtime_keys(sweep.base, varied))
    points = []
    for index, values, seed in sweep.points():
        points.append({"index": index, "values": values, "seed": seed, "data": sweep.point_data(values, seed)})
    seeded = {p["index"]: p["values"] for p in points}
    if kind.seed_key and kind.seed_key not in sweep.keys:
        seeded = {p["index"]: {**p["values"], kind.seed_key: p["seed"]} for p in points}
    queue = _group(points, seeded, varied - runtime)
    groups = {}
    while queue:
        group = queue.pop(0)
        members = [points[i] for i in group.indices]
        rep_spec = _representative(sweep, group, members, varied - runtime)
        if rep_spec is None:
            groups[group.key] = group
            continue
        own = set(kind.runtime_keys(rep_spec, varied))
        if not own >= runtime:  # this group's controller (say) treats fewer keys as runtime: split it
            sub = _group(members, seeded, varied - own, prefix=group.key)
            if len(sub) > 1:
                queue = sub + queue
                continue
        group.runtime = tuple(sorted(own & varied))
        groups[group.key] = group
        if not prepare:
            continue
        try:
            group.prepared = kind.prepare(rep_spec, set(group.runtime))
        except SpecError as exc:
            _refuse_unknown(sweep, exc)
            for p in members:
                p.setdefault("status", "invalid")
                p.setdefault("message", str(exc))
            group.representative = None
            continue
        for p in members:
            if "status" in p:
                continue
            try:
                group.prepared.check(p["data"], sweep.base_file)
            except SpecError as exc:
                _refuse_unknown(sweep, exc)
                p.update(status="invalid", message=str(exc))
    return SweepPlan(sweep=sweep, points=points, groups=groups, prepare_s=time.perf_counter() - start)


def _representative(sweep, group, members, structural):
    """The group's scenario, validated whole: the base with the group's structural values (its runtime
    values the base's own), else its first point that validates; None when none does (all invalid)."""
    first = members[0]
    candidates = [sweep.point_data({k: v for k, v in first["values"].items() if k in structural}, first["seed"])]
    candidates += [p["data"] for p in members]
    for n, data in enumerate(candidates):
        try:
            spec = scenario_from_dict(data, file=sweep.base_file)
        except SpecError as exc:
            _refuse_unknown(sweep, exc)
            if n:
                members[n - 1].update(status="invalid", message=str(exc))
            continue
        group.representative = data
        return spec
    return None


def _group(points, values, structural, prefix=""):
    """Groups of points (positions in ``points``' index order) by the values of the structural keys."""
    out = {}
    for p in points:
        key = prefix + "|" + _structure(values[p["index"]], structural)
        out.setdefault(key, Group(key=key, indices=[]))
        out[key].indices.append(p["index"])
        p["group"] = key
    return list(out.values())


# -- running points (the same code in this process and in a worker) -----------------------------------------
_PREPARED = {}  # group key -> PreparedRuns, per process (a worker keeps its groups between tasks)


def _prepared(group):
    if group["key"] not in _PREPARED:
        spec = scenario_from_dict(group["data"], file=group["file"])
        _PREPARED[group["key"]] = spec.kind_object().prepare(spec, set(group["runtime"]))
    return _PREPARED[group["key"]]


def warm(groups):
    """Prepare ``groups`` (payloads) in this process: what a worker does before its first task."""
    for group in groups:
        _prepared(group)
    return len(_PREPARED)


def run_points(group, points):
    """Run points of one group; never raises for a point (its failure is its row).

    Parameters
    ----------
    group : dict
        :meth:`Group.payload`.
    points : list of (int, dict)
        Point index and scenario mapping.

    Returns
    -------
    list of dict
        Per point ``index``, ``status``, ``message``, ``summary`` (JSON types) and ``wall_s``.
    """
    prepared = _prepared(group)
    out = []
    for index, data in points:
        start = time.perf_counter()
        summary = None
        try:
            checked = prepared.check(data, group["file"])
            result = prepared.run(checked)
            summary = result.summary_dict()
            status, message = result.status, result.message
        except SpecError as exc:
            status, message = "invalid", str(exc)
        except SrspmError as exc:
            status, message = "failed", str(exc)
        except Exception as exc:  # noqa: BLE001 - a bug in one point is that point's row, not the study's end
            status, message = "failed", f"internal error {type(exc).__name__}: {short(str(exc), 200)}"
        out.append({"index": index, "status": status, "message": message, "summary": summary,
                    "wall_s": time.perf_counter() - start})
    return out


# -- the table ----------------------------------------------------------------------------------------------
def _cell(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(jsonable(value))
    return str(value)


def _parse(text):
    if text == "":
        return None
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text[:1] in "[{":
        try:
            return json.loads(text)
        except ValueError:
            pass
    return text


def read_table(path):
    """The rows of a ``sweep.csv`` as dicts of parsed values (a cut-off last line is left out)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.reader(handle)
        try:
            header = next(reader)
        except StopIteration:
            return []
        rows = []
        for record in reader:
            if len(record) != len(header):
                continue  # the line an interrupted run was writing
            rows.append({k: _parse(v) for k, v in zip(header, record)})
    return rows


@dataclass
class SweepResult:
    """A finished study.

    Attributes
    ----------
    sweep : SweepSpec
    out : Path
    columns : list of str
    rows : list of dict
        One per point, sorted by point, parsed values.
    counts : dict
        Points per status.
    wall_s : float
        Wall time of the call [s].
    files : list of Path
    timings : dict
        ``prepare_s`` (validating and building, here), ``first_point_s`` (the point run here to check
        the metrics), ``cluster_s`` (starting the cluster and preparing its workers), ``dispatch_s``
        (from the first task sent to the last row written: the throughput's clock), ``points_run``
        (points run in this call) [s].
    """

    sweep: SweepSpec
    out: Path
    columns: list
    rows: list
    counts: dict
    wall_s: float
    files: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)

    def column(self, name):
        """One column as a numpy array (object dtype when it is not all numbers; None where empty)."""
        values = [r.get(name) for r in self.rows]
        try:
            return np.array([np.nan if v is None else v for v in values], dtype=float)
        except (TypeError, ValueError):
            return np.array(values, dtype=object)


def _columns(sweep, extra):
    return [*FIXED_COLUMNS, *sweep.keys, *sweep.metrics, *extra, *TAIL_COLUMNS]


def _row(sweep, point, outcome, extra):
    summary = outcome.get("summary") or {}
    row = {"point": point["index"], **{k: point["values"][k] for k in sweep.keys}}
    for name in (*sweep.metrics, *extra):
        row[name] = summary.get(name)
    row.update(status=outcome["status"], message=outcome["message"], seed=point["seed"],
               wall_s=outcome.get("wall_s"))
    return row


# -- the output folder --------------------------------------------------------------------------------------
def _point_folder(out, index, width):
    return Path(out) / "points" / f"{index:0{width}d}"


def _open_folder(out, sweep, resume):
    """Check the output folder; returns the rows it already holds (resume) by point index."""
    out = Path(out)
    for parent in [out, *out.parents]:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"cannot write a study here: {'it is' if parent == out else f'{parent} is'} a file",
                              path=out)
    if not out.exists() or not any(out.iterdir()):
        return {}
    marker = out / _MARKER
    if not marker.is_file():
        raise OutputError("the folder holds files that are not a srspm-ctrl study (no sweep.json): choose a new or "
                          "empty folder", path=out)
    try:
        record = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise OutputError(f"cannot read sweep.json: {exc}", path=out) from None
    if not resume:
        raise OutputError(f"the folder holds the study {short(record.get('name'))}: pass --resume to finish it, or "
                          "choose a new or empty folder", path=out)
    if record.get("digest") != sweep.digest():
        raise OutputError(f"the folder holds a different study ({short(record.get('name'))}, other base, keys, values "
                          "or seed): --resume continues the same study only", path=out)
    done = {}
    table = out / "sweep.csv"
    if table.is_file():
        for row in read_table(table):
            if row.get("status") in STATUSES and isinstance(row.get("point"), int):
                done[row["point"]] = row
    return done


class _Writer:
    """Appends rows to ``sweep.csv`` and writes each point's ``summary.json`` as results arrive."""

    def __init__(self, out, sweep, columns, done):
        self.out = Path(out)
        self.sweep = sweep
        self.columns = columns
        self.width = max(6, len(str(sweep.n_points - 1)))
        self.out.mkdir(parents=True, exist_ok=True)
        table = self.out / "sweep.csv"
        fresh = not table.is_file() or not done
        if not fresh:
            with table.open(newline="", encoding="utf-8") as handle:
                header = next(csv.reader(handle), [])
            fresh = header != columns
        if fresh:  # the table is (re)started from the rows kept, in the current columns
            self._rewrite(table, done.values())
        self.handle = table.open("a", newline="", encoding="utf-8")
        self.csv = csv.writer(self.handle)

    def _rewrite(self, table, rows):
        tmp = table.with_name(".sweep.csv.writing")
        with tmp.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(self.columns)
            for row in sorted(rows, key=lambda r: r["point"]):
                writer.writerow([_cell(row.get(c)) for c in self.columns])
        os.replace(tmp, table)

    def add(self, row, summary, flush=True):
        if summary is not None:
            folder = _point_folder(self.out, row["point"], self.width)
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / ".summary.json.writing"
            tmp.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n", encoding="utf-8")
            os.replace(tmp, folder / "summary.json")
        self.csv.writerow([_cell(row.get(c)) for c in self.columns])
        if flush:
            self.handle.flush()

    def flush(self):
        self.handle.flush()

    def finish(self, rows):
        self.handle.close()
        self._rewrite(self.out / "sweep.csv", rows)


def _write_json(path, payload):
    tmp = Path(path).with_name(f".{Path(path).name}.writing")
    tmp.write_text(json.dumps(jsonable(payload), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _parquet(out, columns, rows):
    """``sweep.parquet`` beside the table when pyarrow is installed (None otherwise)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return None
    data = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        if any(isinstance(v, (list, dict)) for v in values):
            values = [None if v is None else json.dumps(v) for v in values]
        elif any(isinstance(v, float) for v in values) and all(v is None or isinstance(v, (int, float))
                                                               and not isinstance(v, bool) for v in values):
            values = [None if v is None else float(v) for v in values]
        data[c] = values
    path = Path(out) / "sweep.parquet"
    try:
        pq.write_table(pa.table(data), path)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None
    return path


# -- the engine ---------------------------------------------------------------------------------------------
class _Bar:
    """Points done / failed / invalid with an ETA (tqdm, on a terminal only)."""

    def __init__(self, total, initial, label, enabled):
        self.bar = None
        self.counts = {s: 0 for s in STATUSES}
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=label, unit="pt", file=sys.stderr, disable=None,
                            leave=False, mininterval=0.2, dynamic_ncols=True)

    def add(self, status):
        self.counts[status] = self.counts.get(status, 0) + 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"failed {self.counts['failed']}, invalid {self.counts['invalid']}", refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _task_points(sweep, n_pending, workers):
    if sweep.task_points:
        return sweep.task_points
    return int(max(1, min(_MAX_TASK_POINTS, math.ceil(n_pending / (8 * max(workers, 1))))))


def _client(workers, scheduler):
    """``(client, cluster or None, workers, owned)``: a LocalCluster of ``workers`` processes, or the given scheduler."""
    import logging

    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        if isinstance(scheduler, Client):
            client, owned = scheduler, False
        else:
            owned = True
            try:
                client = Client(scheduler, timeout="30s")
            except (OSError, ValueError, TimeoutError) as exc:
                raise ClusterError(f"cannot reach the Dask scheduler {short(str(scheduler))}: {short(str(exc), 160)}")\
                    from None
        n = len(client.scheduler_info().get("workers", {}))
        if not n:
            if owned:
                client.close()
            raise ClusterError(f"the Dask scheduler {short(str(scheduler))} has no workers")
        return client, None, n, owned
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                               silence_logs=logging.ERROR)
    except (OSError, RuntimeError, TimeoutError) as exc:
        raise ClusterError(f"cannot start a local Dask cluster of {workers} worker processes: "
                           f"{short(str(exc), 160)}") from None
    return Client(cluster), cluster, workers, True


def run_sweep(sweep, out, *, workers=None, scheduler=None, resume=False, progress=True, plots=True):
    """Run a study and write its table, its points' summaries, a report and figures into ``out``.

    Parameters
    ----------
    sweep : SweepSpec, dict, str or Path
        A validated study, a study mapping, or a sweep file (path or shipped name).
    out : str or Path
        Output folder: new or empty, or (``resume``) one holding the same study.
    workers : int, optional
        Worker processes of the local Dask cluster (default: one per core). ``0`` runs the points
        in this process, one after the other, without Dask (the reference a cluster's rows equal).
    scheduler : str or distributed.Client, optional
        An existing Dask cluster (``tcp://HOST:PORT``) instead of a local one. Its workers must be
        able to import srspm_ctrl and read the study's files at the same paths; each machine
        compiles the study's code once into its own cache (``SRSPM_CTRL_CACHE``).
    resume : bool
        Continue a study the folder holds (the same one: base, keys, values and seed), running
        only the points without a row.
    progress : bool
        A progress bar on a terminal.
    plots : bool
        Write the figures.

    Returns
    -------
    SweepResult

    Raises
    ------
    SpecError
        An invalid study (nothing runs, nothing is written).
    OutputError
        An unusable folder (checked before anything runs).
    InputError
        ``workers`` negative or not an integer.
    """
    wall0 = time.perf_counter()
    if not isinstance(sweep, SweepSpec):
        sweep = sweep_from_dict(sweep) if isinstance(sweep, dict) else load_sweep(sweep)
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 0):
        raise InputError(f"expected a whole number of workers >= 0, got {short(workers)}", argument="workers")
    if workers is None:
        workers = os.cpu_count() or 1
    out = Path(out)
    done = _open_folder(out, sweep, resume)
    plan = plan_sweep(sweep)
    pending = [p for p in plan.points if p["index"] not in done and "status" not in p]
    extra = _extra_columns(plan, done)
    columns = _columns(sweep, extra)
    first0 = time.perf_counter()
    first_row = _check_metrics(plan, pending, done, extra)  # runs one point here; refuses unknown metrics
    first_s = time.perf_counter() - first0
    writer = _Writer(out, sweep, columns, done)
    started = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    record = {"name": sweep.name, "file": None if sweep.file is None else str(sweep.file), "digest": sweep.digest(),
              "base": sweep.base.name, "kind": sweep.base.kind, "keys": list(sweep.keys),
              "metrics": list(sweep.metrics), "points": sweep.n_points, "seed": sweep.seed, "started": started,
              "finished": None, "state": "running"}
    _write_json(out / _MARKER, record)
    rows = dict(done)
    bar = _Bar(sweep.n_points, len(done), sweep.name, progress)
    by_index = {p["index"]: p for p in plan.points}

    def accept(outcomes):
        """Write the rows of a task's points (one flush per task) as they arrive."""
        for outcome in outcomes:
            point = by_index[outcome["index"]]
            row = _row(sweep, point, outcome, extra)
            rows[row["point"]] = row
            writer.add(row, outcome.get("summary"), flush=False)
            bar.add(row["status"])
        writer.flush()

    timings = {"prepare_s": plan.prepare_s, "first_point_s": 0.0, "cluster_s": 0.0, "dispatch_s": 0.0,
               "points_run": len(pending)}
    state = "finished"
    try:
        for p in plan.points:  # refused by validation: rows at once
            if p["index"] not in done and p.get("status") == "invalid":
                accept([{"index": p["index"], "status": "invalid", "message": p["message"], "summary": None,
                         "wall_s": 0.0}])
        if first_row is not None:
            accept([first_row])
            timings["first_point_s"] = first_s
            pending = [p for p in pending if p["index"] != first_row["index"]]
        if pending:
            if workers == 0 and scheduler is None:
                dispatch0 = time.perf_counter()
                payloads = {key: g.payload(sweep.base_file) for key, g in plan.groups.items()
                            if g.representative is not None}
                for p in pending:
                    payload = payloads[p["group"]]
                    _PREPARED.setdefault(payload["key"], plan.groups[p["group"]].prepared)
                    accept(run_points(payload, [(p["index"], p["data"])]))
                timings["dispatch_s"] = time.perf_counter() - dispatch0
            else:
                timings["cluster_s"], timings["dispatch_s"] = _run_on_dask(plan, pending, workers, scheduler, accept)
    except KeyboardInterrupt:
        state = "interrupted"
        raise
    finally:
        bar.close()
        ordered = [rows[i] for i in sorted(rows)]
        writer.finish(ordered)
        record.update(finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"), state=state if len(rows) == sweep.n_points
                      else "interrupted", counts=_counts(ordered))
        _write_json(out / _MARKER, record)
    files = [out / "sweep.csv", out / _MARKER]
    parquet = _parquet(out, columns, ordered)
    if parquet is not None:
        files.append(parquet)
    from .sweep_report import write_report

    result = SweepResult(sweep=sweep, out=out, columns=columns, rows=ordered, counts=_counts(ordered),
                         wall_s=time.perf_counter() - wall0, timings=timings)
    files += write_report(result, plan, plots=plots)
    result.files = files
    return result


def _counts(rows):
    counts = {s: 0 for s in STATUSES}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return counts


def _extra_columns(plan, done):
    """The prediction columns when the runs report them (computed torque): known from a group's controller."""
    for group in plan.groups.values():
        if group.representative is None:
            continue
        controller = group.representative.get("controller", {}) if isinstance(group.representative, dict) else {}
        if plan.sweep.base.kind == "tracking" and controller.get("type", "computed_torque") == "computed_torque":
            return [c for c in _EXTRA_METRICS if c not in plan.sweep.metrics]
    return []


def _check_metrics(plan, pending, done, extra):
    """Run the first pending point here and refuse metrics its summary does not have (or that are not numbers).

    Returns that point's outcome (it is not run again), or None when nothing is pending or the
    study is resumed (its metrics were checked when it started).
    """
    sweep = plan.sweep
    if not pending or done:
        return None
    first = pending[0]
    group = plan.groups[first["group"]]
    payload = group.payload(sweep.base_file)
    _PREPARED.setdefault(payload["key"], group.prepared)
    outcome = run_points(payload, [(first["index"], first["data"])])[0]
    summary = outcome["summary"]
    if summary is None:
        return outcome
    for name in sweep.metrics:
        if name not in summary:
            numeric = sorted(k for k, v in summary.items() if isinstance(v, (int, float)))
            raise SpecError(f"{name!r} is not in a run's summary; numeric keys: {numeric}", file=sweep.file,
                            key="metrics")
        value = summary[name]
        if value is not None and not isinstance(value, (int, float)):
            raise SpecError(f"{name!r} is {short(value)}, not a number", file=sweep.file, key="metrics")
    return outcome


def _run_on_dask(plan, pending, workers, scheduler, accept):
    """Submit the pending points in tasks and accept their rows as they complete.

    Returns
    -------
    startup_s, dispatch_s : float
        Starting the cluster and preparing its workers; sending the tasks to the last row [s].
    """
    from dask.distributed import as_completed

    start = time.perf_counter()
    client, cluster, n_workers, owned = _client(workers, scheduler)
    try:
        payloads = {key: g.payload(plan.sweep.base_file) for key, g in plan.groups.items()
                    if g.representative is not None}
        used = sorted({p["group"] for p in pending})
        client.run(warm, [payloads[k] for k in used])  # every worker prepares its groups in parallel
        startup = time.perf_counter() - start
        dispatch0 = time.perf_counter()
        size = _task_points(plan.sweep, len(pending), n_workers)
        futures = {}
        digest = plan.sweep.digest()[:10]
        for key in used:
            members = [p for p in pending if p["group"] == key]
            for i in range(0, len(members), size):
                chunk = members[i:i + size]
                future = client.submit(run_points, payloads[key], [(p["index"], p["data"]) for p in chunk],
                                       pure=False, retries=2, key=f"srspm-sweep-{digest}-{chunk[0]['index']}")
                futures[future] = chunk
        for future in as_completed(list(futures)):
            chunk = futures[future]
            try:
                outcomes = future.result()
            except Exception as exc:  # noqa: BLE001 - a task Dask gave up on (its workers kept dying): its rows say so
                reason = f"{type(exc).__name__}: {short(str(exc), 160)}"
                outcomes = [{"index": p["index"], "status": "failed", "message": f"the task was lost ({reason})",
                             "summary": None, "wall_s": None} for p in chunk]
            accept(outcomes)
        return startup, time.perf_counter() - dispatch0
    finally:
        if owned:
            client.close()
        if cluster is not None:
            cluster.close()
