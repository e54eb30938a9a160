# Copyright 2026 The uav_ls_rl authors
# SPDX-License-Identifier: Apache-2.0
"""The results table: ``results.csv`` (read back on resume) and ``results.parquet``.

Both are rewritten whole, each to a temporary name and renamed, after every finished row,
so that a reader, a crash or Ctrl-C never sees half a table; the CSV is the one read back.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

from uav_ls_rl.errors import UserError
from uav_ls_rl.files import atomic_write, atomic_write_text, read_user_file
from uav_ls_rl.sweep.runs import COLUMNS, TYPES

CSV_NAME = "results.csv"
PARQUET_NAME = "results.parquet"
#: Columns of the first version's table (up to ``finished_utc``), which a rerun reads on.
MIN_COLUMNS = COLUMNS.index("finished_utc") + 1
#: The largest results.csv a rerun reads back.
MAX_TABLE_BYTES = 512 * 1024 * 1024


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _value(text: str, column: str) -> Any:
    kind = TYPES.get(column, str)
    if text == "" and kind is not str:
        return None
    if kind is bool:
        return text == "true"
    return kind(text)


def csv_text(rows: list[dict[str, Any]]) -> str:
    """The rows as CSV text, columns in :data:`COLUMNS` order, empty cells for None."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([_text(row.get(column)) for column in COLUMNS])
    return buffer.getvalue()


def read_rows(out: str | os.PathLike) -> list[dict[str, Any]]:
    """The rows of ``out/results.csv`` (none if there is no table yet), typed."""
    path = Path(out) / CSV_NAME
    if not path.exists():
        return []
    text = read_user_file(path, "results table", MAX_TABLE_BYTES).decode("utf-8", "replace")
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    # A table of an earlier version has the first columns of this one: the rest are empty.
    if len(header) < MIN_COLUMNS or tuple(header) != COLUMNS[:len(header)]:
        raise UserError(f"{path}: not a sweep results table of this version (its columns "
                        f"differ); use another --out folder")
    rows = []
    for number, cells in enumerate(reader, start=2):
        if len(cells) != len(header):
            raise UserError(f"{path}: line {number} has {len(cells)} cells, not "
                            f"{len(header)}")
        try:
            texts = dict(zip(header, cells))   # a column the table lacks: an empty cell
            rows.append({c: _value(texts.get(c, ""), c) for c in COLUMNS})
        except ValueError:
            raise UserError(f"{path}: line {number} holds a value of the wrong type") \
                from None
    return rows


def arrow_table(rows: list[dict[str, Any]]):
    """The rows as a ``pyarrow.Table`` with one typed column per entry of :data:`COLUMNS`."""
    import pyarrow as pa

    types = {int: pa.int64(), float: pa.float64(), bool: pa.bool_(), str: pa.string()}
    schema = pa.schema([(c, types[TYPES.get(c, str)]) for c in COLUMNS])
    return pa.Table.from_pylist([{c: row.get(c) for c in COLUMNS} for row in rows],
                                schema=schema)


def write_table(out: str | os.PathLike, rows: list[dict[str, Any]]) -> None:
    """Write ``results.csv`` then ``results.parquet``, each atomically."""
    import pyarrow.parquet as pq

    out = Path(out)
    atomic_write_text(out / CSV_NAME, csv_text(rows))
    table = arrow_table(rows)
    atomic_write(out / PARQUET_NAME, lambda tmp: pq.write_table(table, tmp))


def summary_lines(rows: list[dict[str, Any]]) -> list[str]:
    """Per method: runs ok, ratio median and minimum, and for training the time to 99%."""
    import numpy as np

    lines = []
    for label in sorted({row["method"] for row in rows}):
        group = [row for row in rows if row["method"] == label]
        ok = [row for row in group if row["status"] == "ok"]
        line = f"{label}: {len(ok)}/{len(group)} ok"
        if ok:
            ratios = np.array([100 * row["ratio"] for row in ok])
            line += f", % of optimum median {np.median(ratios):.2f}, min {ratios.min():.2f}"
        if any(row["method_name"] == "train" for row in group):
            times = np.array([row["time_to_99_s"] for row in ok
                              if row["time_to_99_s"] is not None])
            line += f"; reached 99% in {len(times)}/{len(group)}"
            if len(times):
                line += (f", time to 99% median {np.median(times):.1f} s, p90 "
                         f"{np.percentile(times, 90):.1f} s, max {times.max():.1f} s")
        lines.append(line)
    return lines
