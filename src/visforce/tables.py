"""Result tables (sweeps, tuning studies) as CSV and Parquet, both written atomically.

:func:`write_table` writes one list of row dicts twice:

- ``STEM.csv``: one header line, then one line per row; a float is written with Python's shortest
  round-trip ``repr`` (so ``float(cell)`` gives the same float bit for bit, ``nan`` and ``inf``
  included), ``None`` (or a missing key) as an empty cell, a boolean as ``true``/``false``, a list
  or tuple as JSON, anything else with ``str``. This is the CSV format ``visforce sweep`` has
  always written.
- ``STEM.parquet`` (pyarrow): one typed column per name, chosen from the column's non-``None``
  values: ``int64`` when all are integers, ``float64`` when all are numbers and at least one is a
  float (integers are converted; NaN stays NaN, ``None`` is null), ``bool`` when all are booleans,
  else ``string`` (lists and tuples as JSON text, other values as in the CSV). A column with no
  value at all is ``float64``, all null. Every column is nullable: ``None`` is always null.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from visforce.runlog import atomic_write_bytes, atomic_write_text


def _plain(v: Any) -> Any:
    """NumPy scalars -> Python scalars (``np.float64`` is already a ``float``)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


def cell(v: Any) -> str:
    """The CSV text of one value (see the module docstring)."""
    v = _plain(v)
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)  # shortest round-trip representation: replays bit for bit
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list | tuple):
        return json.dumps(v)
    return str(v)


def csv_text(rows: Iterable[Mapping[str, Any]], columns: Sequence[str]) -> str:
    """The CSV text of ``rows`` restricted to ``columns`` (in that order), ``\\n`` line ends."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([cell(r.get(c)) for c in columns])
    return buf.getvalue()


def column_type(values: Sequence[Any]) -> str:
    """The Parquet type of one column: ``"int64"``, ``"float64"``, ``"bool"`` or ``"string"``."""
    present = [_plain(v) for v in values if v is not None]
    if not present:
        return "float64"
    if all(isinstance(v, bool) for v in present):
        return "bool"
    if any(isinstance(v, bool) for v in present):
        return "string"
    if all(isinstance(v, int) for v in present):
        return "int64"
    if all(isinstance(v, int | float) for v in present):
        return "float64"
    return "string"


def _text(v: Any) -> str | None:
    v = _plain(v)
    if v is None:
        return None
    if isinstance(v, list | tuple):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def parquet_bytes(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> bytes:
    """The Parquet file (bytes) of ``rows`` restricted to ``columns``, typed as documented."""
    import pyarrow as pa  # noqa: PLC0415 (keep imports of the CLI fast)
    import pyarrow.parquet as pq  # noqa: PLC0415

    arrays = []
    for c in columns:
        vals = [_plain(r.get(c)) for r in rows]
        kind = column_type(vals)
        if kind == "int64":
            arr = pa.array(vals, type=pa.int64())
        elif kind == "float64":
            arr = pa.array([None if v is None else float(v) for v in vals], type=pa.float64())
        elif kind == "bool":
            arr = pa.array(vals, type=pa.bool_())
        else:
            arr = pa.array([_text(v) for v in vals], type=pa.string())
        arrays.append(arr)
    table = pa.Table.from_arrays(arrays, names=list(columns))
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def write_table(
    rows: Sequence[Mapping[str, Any]], columns: Sequence[str], out_dir: Path, stem: str
) -> list[Path]:
    """Write ``out_dir/stem.csv`` and ``out_dir/stem.parquet``, each atomically.

    Parameters
    ----------
    rows : sequence of dict
        One dict per row; a key absent from a row is ``None`` there; keys not in ``columns`` are
        not written.
    columns : sequence of str
        The column names, in order (distinct).
    out_dir : Path
        Created if missing.
    stem : str
        The file name without its extension.

    Returns
    -------
    list of Path
        ``[csv_path, parquet_path]``.
    """
    if len(set(columns)) != len(columns):
        raise ValueError(f"duplicate column names in {list(columns)}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / f"{stem}.csv"
    pq_path = out_dir / f"{stem}.parquet"
    atomic_write_text(csv_path, csv_text(rows, columns))
    atomic_write_bytes(pq_path, parquet_bytes(rows, columns))
    return [csv_path, pq_path]
