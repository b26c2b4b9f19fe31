"""Export of result rows to CSV and Parquet.

Columns are the union of the rows' keys in first-seen order (rows from
:meth:`gaitopt.campaign.store.Store.rows` share their leading columns). Values that are not
scalars (``assumption_violations`` lists, nested dicts) are written as JSON text in both
formats, so that a column has one type.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gaitopt.errors import InputError


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(k for r in rows for k in r))


def _cell(v: Any) -> Any:
    if isinstance(v, list | dict | tuple):
        return json.dumps(v, sort_keys=True)
    return v


def to_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> None:
    """Write ``rows`` to the CSV file ``path`` (header row, empty cell for missing)."""
    cols = _columns(rows)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, restval="")
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else _cell(r.get(k)) for k in cols})


def to_parquet(rows: Sequence[dict[str, Any]], path: str | Path) -> None:
    """Write ``rows`` to the Parquet file ``path`` (needs pyarrow: ``gaitopt[dist]``)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise InputError("--export", str(path),
                         f"Parquet needs pyarrow ({exc}); pip install 'gaitopt[dist]'") from None
    cols = _columns(rows)
    data = {k: [_cell(r.get(k)) for r in rows] for k in cols}
    table = pa.table({k: _column_array(pa, v) for k, v in data.items()})
    pq.write_table(table, path)


def _column_array(pa: Any, values: list[Any]) -> Any:
    try:
        return pa.array(values)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        # mixed types in one column (e.g. an int where others are strings): keep it as text
        return pa.array([None if v is None else str(v) for v in values], type=pa.string())


def export(rows: Sequence[dict[str, Any]], path: str | Path) -> None:
    """Write ``rows`` to ``path``, format from its suffix: ``.csv`` or ``.parquet``."""
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        to_csv(rows, path)
    elif suffix in (".parquet", ".pq"):
        to_parquet(rows, path)
    else:
        raise InputError("--export", str(path), "unknown format; use FILE.csv or FILE.parquet")
