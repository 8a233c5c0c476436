"""A study's output folder: refusing foreign folders, resuming the same study, writing rows as they arrive.

Every file is written beside its place and moved in when complete, so a reader never sees half a
file; ``sweep.json`` marks the folder as a study's and records its digest for ``--resume``.
"""

import csv
import json
import os
from pathlib import Path

from ..errors import OutputError, short
from ..core.json_values import jsonable
from .sweep_table import STATUSES, cell, read_table

__all__ = ["MARKER", "open_folder", "TableWriter", "write_json"]

MARKER = "sweep.json"


def _point_folder(out, index, width):
    return Path(out) / "points" / f"{index:0{width}d}"


def open_folder(out, sweep, resume):
    """Check the output folder; returns the rows it already holds (resume) by point index."""
    out = Path(out)
    for parent in [out, *out.parents]:
        if parent.exists() and not parent.is_dir():
            raise OutputError(f"cannot write a study here: {'it is' if parent == out else f'{parent} is'} a file",
                              path=out)
    if not out.exists() or not any(out.iterdir()):
        return {}
    marker = out / MARKER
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


class TableWriter:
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
                writer.writerow([cell(row.get(c)) for c in self.columns])
        os.replace(tmp, table)

    def add(self, row, summary, flush=True):
        if summary is not None:
            folder = _point_folder(self.out, row["point"], self.width)
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / ".summary.json.writing"
            tmp.write_text(json.dumps(summary, indent=1, allow_nan=False) + "\n", encoding="utf-8")
            os.replace(tmp, folder / "summary.json")
        self.csv.writerow([cell(row.get(c)) for c in self.columns])
        if flush:
            self.handle.flush()

    def flush(self):
        self.handle.flush()

    def finish(self, rows):
        self.handle.close()
        self._rewrite(self.out / "sweep.csv", rows)


def write_json(path, payload):
    tmp = Path(path).with_name(f".{Path(path).name}.writing")
    tmp.write_text(json.dumps(jsonable(payload), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    os.replace(tmp, path)
