"""Parameter sweeps and Monte Carlo studies of any scenario, run on Dask.

The engine, in order:

1. **Plan** (:func:`plan_sweep`): every point's scenario is made from the base and the point's
   values. Points are grouped by the values of the keys that shape what is built (the kind's
   ``runtime_keys`` of the scenario kind tells the others apart); each
   group's first valid point is validated whole, the rest by the group's
   :class:`~srspm_ctrl.scenarios.base.PreparedRuns` (cheaply). An invalid point is a row with
   ``status: invalid``; a misspelt varied key refuses the whole study, naming the key.
2. **Build once**: each group is prepared here (models built, compiled code built or loaded from
   the disk cache) before anything is sent; a worker process prepares each group once too
   (loading the compiled code from its machine's cache) and reuses it for all its points.
3. **Run** on a Dask cluster (a ``distributed.LocalCluster`` of one single-threaded worker
   process per core by default, or the scheduler given): points travel as scenario mappings in
   tasks of several points, never as compiled objects. A task lost with its worker is rerun by
   Dask on another.
4. **Write as results arrive**: a row per point in ``sweep.csv``, its ``summary.json`` under
   ``points/ID/``; at the end the table sorted by point (and ``sweep.parquet`` where pyarrow is
   installed), ``sweep.json``, ``sweep.md`` and the figures. ``resume`` skips the points the
   folder already holds.

The pieces: :mod:`~srspm_ctrl.studies.sweep_plan` (1), :mod:`~srspm_ctrl.studies.sweep_worker` (2, 3), :mod:`~srspm_ctrl.studies.sweep_dask` (3),
:mod:`~srspm_ctrl.studies.sweep_table` and :mod:`~srspm_ctrl.studies.sweep_folder` (4); this module drives them.

A point's result depends only on its scenario mapping: not on the worker, the grouping or the
order (its seed comes from the study's, see :mod:`srspm_ctrl.studies.sweep_spec`).
"""

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, SpecError, short
from .sweep_dask import run_on_dask
from .sweep_folder import MARKER, TableWriter, open_folder, write_json
from .sweep_plan import SweepPlan, plan_sweep
from .sweep_spec import SweepSpec, load_sweep, sweep_from_dict
from .sweep_table import FIXED_COLUMNS, STATUSES, read_table, status_counts, table_columns, table_row, write_parquet
from .sweep_worker import run_points, share_prepared

__all__ = ["run_sweep", "plan_sweep", "SweepPlan", "SweepResult", "run_points", "read_table", "FIXED_COLUMNS",
           "STATUSES"]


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
    done = open_folder(out, sweep, resume)
    plan = plan_sweep(sweep)
    pending = [p for p in plan.points if p.index not in done and p.status is None]
    extra = _extra_columns(plan)
    columns = table_columns(sweep, extra)
    first0 = time.perf_counter()
    first_row = _check_metrics(plan, pending, done, extra)  # runs one point here; refuses unknown metrics
    first_s = time.perf_counter() - first0
    writer = TableWriter(out, sweep, columns, done)
    record = _study_record(sweep)
    write_json(out / MARKER, record)
    rows = dict(done)
    bar = _Bar(sweep.n_points, len(done), sweep.name, progress)
    by_index = {p.index: p for p in plan.points}

    def accept(outcomes):
        """Write the rows of a task's points (one flush per task) as they arrive."""
        for outcome in outcomes:
            point = by_index[outcome["index"]]
            row = table_row(sweep, point, outcome, extra)
            rows[row["point"]] = row
            writer.add(row, outcome.get("summary"), flush=False)
            bar.add(row["status"])
        writer.flush()

    timings = {"prepare_s": plan.prepare_s, "first_point_s": 0.0, "cluster_s": 0.0, "dispatch_s": 0.0,
               "points_run": len(pending)}
    state = "finished"
    try:
        _dispatch(sweep, plan, pending, done, (first_row, first_s), workers, scheduler, accept, timings)
    except KeyboardInterrupt:
        state = "interrupted"
        raise
    finally:
        bar.close()
        ordered = [rows[i] for i in sorted(rows)]
        writer.finish(ordered)
        record.update(finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"), state=state if len(rows) == sweep.n_points
                      else "interrupted", counts=status_counts(ordered))
        write_json(out / MARKER, record)
    files = [out / "sweep.csv", out / MARKER]
    parquet = write_parquet(out, columns, ordered)
    if parquet is not None:
        files.append(parquet)
    from .sweep_report import write_report

    result = SweepResult(sweep=sweep, out=out, columns=columns, rows=ordered, counts=status_counts(ordered),
                         wall_s=time.perf_counter() - wall0, timings=timings)
    files += write_report(result, plan, plots=plots)
    result.files = files
    return result


def _study_record(sweep):
    """``sweep.json``'s first content: the study's identity and the state ``running``."""
    return {"name": sweep.name, "file": None if sweep.file is None else str(sweep.file), "digest": sweep.digest(),
            "base": sweep.base.name, "kind": sweep.base.kind, "keys": list(sweep.keys),
            "metrics": list(sweep.metrics), "points": sweep.n_points, "seed": sweep.seed,
            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "finished": None, "state": "running"}


def _dispatch(sweep, plan, pending, done, first, workers, scheduler, accept, timings):
    """Every point without a row: the invalid ones at once, the first one run already, the rest in this process
    (``workers == 0``) or on Dask; each row handed to ``accept`` as it arrives, the times put in ``timings``."""
    for p in plan.points:  # refused by validation: rows at once
        if p.index not in done and p.status == "invalid":
            accept([{"index": p.index, "status": "invalid", "message": p.message, "summary": None,
                     "wall_s": 0.0}])
    first_row, first_s = first
    if first_row is not None:
        accept([first_row])
        timings["first_point_s"] = first_s
        pending = [p for p in pending if p.index != first_row["index"]]
    if not pending:
        return
    if workers == 0 and scheduler is None:
        dispatch0 = time.perf_counter()
        payloads = {key: g.payload(sweep.base_file) for key, g in plan.groups.items() if g.representative is not None}
        for p in pending:
            payload = payloads[p.group]
            share_prepared(payload, plan.groups[p.group].prepared)
            accept(run_points(payload, [(p.index, p.data)]))
        timings["dispatch_s"] = time.perf_counter() - dispatch0
    else:
        timings["cluster_s"], timings["dispatch_s"] = run_on_dask(plan, pending, workers, scheduler, accept)


def _extra_columns(plan):
    """Summary keys the runs' kind and controller declare worth a column (beside the study's metrics)."""
    extra = []
    for group in plan.groups.values():
        extra += [m for m in group.extra_metrics if m not in extra]
    return extra


def _check_metrics(plan, pending, done, extra):
    """Run the first pending point here and refuse metrics its summary does not have (or that are not numbers).

    Returns that point's outcome (it is not run again), or None when nothing is pending or the
    study is resumed (its metrics were checked when it started).
    """
    sweep = plan.sweep
    if not pending or done:
        return None
    first = pending[0]
    group = plan.groups[first.group]
    payload = group.payload(sweep.base_file)
    share_prepared(payload, group.prepared)
    outcome = run_points(payload, [(first.index, first.data)])[0]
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
