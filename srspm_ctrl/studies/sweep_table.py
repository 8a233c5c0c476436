"""The study's table: its columns, a row per point, and the CSV and Parquet codecs.

Cells are written so that :func:`read_table` gives the values back: numbers as ``repr``, booleans
as ``true``/``false``, lists and mappings as JSON, missing and non-finite values empty.
"""

import csv
import json
import math
from pathlib import Path

from ..core.json_values import jsonable
from ..simulation.results import STATUSES as RUN_STATUSES

__all__ = ["FIXED_COLUMNS", "TAIL_COLUMNS", "STATUSES", "read_table", "table_columns", "table_row", "status_counts",
           "write_parquet", "cell"]

FIXED_COLUMNS = ("point",)
TAIL_COLUMNS = ("status", "message", "seed", "wall_s")
STATUSES = (*RUN_STATUSES, "invalid")  # a point whose settings were refused before it ran is "invalid"


def cell(value):
    """The CSV text of a value (see the module docstring)."""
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


def table_columns(sweep, extra):
    """The table's columns: the point, the study's keys, its metrics, the ``extra`` ones, then the tail."""
    return [*FIXED_COLUMNS, *sweep.keys, *sweep.metrics, *extra, *TAIL_COLUMNS]


def table_row(sweep, point, outcome, extra):
    """The row of a :class:`~srspm_ctrl.studies.sweep_plan.SweepPoint` from its run's outcome."""
    summary = outcome.get("summary") or {}
    row = {"point": point.index, **{k: point.values[k] for k in sweep.keys}}
    for name in (*sweep.metrics, *extra):
        row[name] = summary.get(name)
    row.update(status=outcome["status"], message=outcome["message"], seed=point.seed,
               wall_s=outcome.get("wall_s"))
    return row


def status_counts(rows):
    """Points per status of the rows."""
    counts = {s: 0 for s in STATUSES}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    return counts


def write_parquet(out, columns, rows):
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
