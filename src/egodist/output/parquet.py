"""Parquet result files (``--out results.parquet``): one row per person, the CSV's columns with
types (numbers as float64 or int64, the others strings, an empty CSV cell as null), which pandas,
Polars, Spark and DuckDB read directly. Needs pyarrow (``pip install 'egodist[parquet]'``, also in
the ``ray`` extra); written whole through a temporary file and a rename, as every egodist file."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from egodist.errors import OutputError
from egodist.results import CSV_COLUMNS
from egodist.safe_output import new_temp, output_error, publish

PARQUET_SUFFIXES = (".parquet", ".pq")
INT_COLUMNS = frozenset({"person", "torso_column"})
# Numbers as float64; every other column (names, reasons, posture...) a string, so that a column the
# CSV gains later is kept as it is written rather than refused.
FLOAT_COLUMNS = frozenset({"score", "box_x1", "box_y1", "box_x2", "box_y2", "ear_x", "ear_y", "torso_x", "torso_y",
                           "d_et_px", "depth_m", "depth_lo68_m", "depth_hi68_m", "depth_lo95_m", "depth_hi95_m",
                           "range_m", "bearing_deg"})
ROW_GROUP = 50_000  # rows per row group: bounded memory on a large corpus


def is_parquet(path: str | os.PathLike | None) -> bool:
    return path is not None and str(path).lower().endswith(PARQUET_SUFFIXES)


def require_pyarrow(what: str = "--out") -> None:
    """OutputError (before any work) when pyarrow is missing."""
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise OutputError(f"{what}: Parquet output needs pyarrow: pip install 'egodist[parquet]'") from None


def _schema(columns: Sequence[str]):
    import pyarrow as pa

    def kind(c: str):
        if c in INT_COLUMNS:
            return pa.int64()
        return pa.float64() if c in FLOAT_COLUMNS else pa.string()

    return pa.schema([(c, kind(c)) for c in columns])


def _cell(value: Any, column: str) -> Any:
    if value is None or value == "":
        return None
    if column in INT_COLUMNS:
        return int(value)
    return float(value) if column in FLOAT_COLUMNS else str(value)


def write_parquet(path: str | os.PathLike, rows: Iterable[Sequence[Any]], columns: Sequence[str] = CSV_COLUMNS) -> int:
    """Write ``rows`` (cells as the CSV writer takes them) to ``path``; returns the rows written."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    target = Path(path)
    schema = _schema(columns)
    tmp = new_temp(target)
    n = 0
    try:
        with pq.ParquetWriter(tmp, schema) as writer:
            chunk: list[Sequence[Any]] = []

            def flush() -> None:
                cols = [[_cell(r[i], c) for r in chunk] for i, c in enumerate(columns)]
                writer.write_table(pa.Table.from_arrays([pa.array(v, type=schema.field(i).type)
                                                         for i, v in enumerate(cols)], schema=schema))
                chunk.clear()

            for row in rows:
                chunk.append(row)
                n += 1
                if len(chunk) >= ROW_GROUP:
                    flush()
            if chunk or n == 0:
                flush()
        publish(tmp, target, "--out")
    except OSError as exc:
        raise output_error(target, exc) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    return n
