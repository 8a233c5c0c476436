"""Tables of numbers in files: CSV (UTF-8, a header row) and Parquet, read and written with their metadata.

Machine logs (identification) and calibration measurements are such tables. A CSV file may carry
metadata as one comment line ``# srspm-ctrl: {JSON}`` before its header (other ``#`` lines are
comments); a Parquet file carries the same JSON in its schema metadata under ``srspm-ctrl``.
Every refusal is a :class:`~srspm_ctrl.errors.LogError` naming the file, the column and the row.
"""

import csv
import io
import json
from pathlib import Path

import numpy as np

from ..errors import LogError, short

__all__ = ["read_csv_columns", "read_parquet_columns", "read_columns", "read_metadata", "write_table"]

_META = "srspm-ctrl"


def read_csv_columns(path):
    """The columns of a CSV table, {header name: list of floats} (LogError naming the file, column and row).

    Lines starting with ``#`` are comments (the file's metadata, see :func:`read_metadata`).
    """
    path = Path(path)
    if path.is_dir():
        raise LogError("is a folder, not a CSV file", file=path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise LogError(f"cannot read the file: {exc.strerror or exc}", file=path) from None
    if b"\x00" in raw:
        raise LogError("not a text file (it holds NUL bytes): a CSV log is UTF-8 text", file=path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise LogError(f"not UTF-8 text (byte 0x{raw[exc.start]:02x} on line {line}): save the log as UTF-8",
                       file=path) from None
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
        rows = [row for row in rows if not (row and row[0].lstrip().startswith("#"))]
    except csv.Error as exc:
        raise LogError(f"not a readable CSV table ({exc})", file=path) from None
    if not rows:
        raise LogError("the file is empty", file=path)
    header = [h.strip() for h in rows[0]]
    body = rows[1:]
    width = len(header)
    for k, row in enumerate(body):
        if len(row) != width:
            raise LogError(f"{len(row)} fields where the header has {width}", file=path, row=k)
    columns = {}
    for j, name in enumerate(header):
        values = []
        for k, row in enumerate(body):
            try:
                values.append(float(row[j]))
            except ValueError:
                raise LogError(f"{short(row[j])} is not a number", file=path, column=name, row=k) from None
        columns[name] = values
    return columns


def read_parquet_columns(path):
    """The columns of a Parquet table, {name: ndarray} (LogError naming the file when it cannot be read)."""
    try:
        import pyarrow.parquet as pq
    except ImportError:  # pyarrow is optional (the test extra has it)
        raise LogError("reading Parquet needs pyarrow (pip install pyarrow)", file=path) from None
    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file
        raise LogError(f"not a readable Parquet file ({short(str(exc), 120)})", file=path) from None
    return {name: table.column(name).to_numpy() for name in table.column_names}


def read_columns(path):
    """The columns of a ``.csv`` or ``.parquet`` table, {name: (N,) float ndarray}."""
    path = Path(path)
    if not path.exists():
        raise LogError("no such file", file=path)
    columns = read_parquet_columns(path) if path.suffix.lower() == ".parquet" else read_csv_columns(path)
    return {name: np.asarray(values, dtype=float) for name, values in columns.items()}


def read_metadata(path):
    """The metadata (a dict, empty when there is none) of a table :func:`write_table` wrote."""
    path = Path(path)
    text = None
    try:
        if path.suffix.lower() == ".parquet":
            import pyarrow.parquet as pq

            raw = (pq.read_schema(path).metadata or {}).get(_META.encode())
            text = None if raw is None else raw.decode()
        else:
            with open(path, encoding="utf-8", errors="replace") as f:
                for line in f:
                    if not line.startswith("#"):
                        break
                    if line[1:].strip().startswith(_META + ":"):
                        text = line[1:].strip()[len(_META) + 1:]
    except (OSError, ImportError) as exc:
        raise LogError(f"cannot read the file's metadata: {short(str(exc), 120)}", file=path) from None
    if text is None:
        return {}
    try:
        meta = json.loads(text)
    except ValueError:
        raise LogError(f"its {_META} metadata is not JSON", file=path) from None
    if not isinstance(meta, dict):
        raise LogError(f"its {_META} metadata is not a mapping", file=path)
    return meta


def write_table(path, columns, metadata=None):
    """Write ``columns`` ({name: (N,) numbers}, in order) as CSV or Parquet (by the suffix), with ``metadata``.

    Numbers are written with 17 significant digits (they read back bit for bit).
    """
    path = Path(path)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names]) if names else np.zeros((0, 0))
    if path.suffix.lower() == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({n: data[:, j] for j, n in enumerate(names)})
        if metadata:
            table = table.replace_schema_metadata({_META: json.dumps(metadata)})
        pq.write_table(table, path)
        return path
    with open(path, "w", encoding="utf-8", newline="") as f:
        if metadata:
            f.write(f"# {_META}: {json.dumps(metadata)}\n")
        writer = csv.writer(f)
        writer.writerow(names)
        for row in data:
            writer.writerow([repr(float(v)) for v in row])
    return path
