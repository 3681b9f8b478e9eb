"""JSON Lines and CSV result files, written whole: rows go to a temporary file that replaces the
target only when the run closes it normally (an interrupted run leaves the old file, or none)."""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path
from typing import Any

from egodist.atomic import atomic_open
from egodist.results import CSV_COLUMNS, ImageResult


class _AtomicFile:
    def __init__(self, path: str | os.PathLike, newline: str | None = None):
        self.path = Path(path)
        self._cm = atomic_open(self.path, "w", encoding="utf-8", newline=newline)
        self._fh = self._cm.__enter__()

    def close(self, ok: bool = True) -> None:
        """Publish the file (ok) or throw it away."""
        if self._fh is None:
            return
        self._fh = None
        if ok:
            self._cm.__exit__(None, None, None)
        else:
            exc = RuntimeError("aborted")
            try:
                self._cm.__exit__(type(exc), exc, None)
            except RuntimeError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, et, ev, tb) -> None:
        self.close(ok=et is None)


class JsonlWriter(_AtomicFile):
    """One JSON object per line; ``write`` takes an ImageResult or a plain dict."""

    def write(self, record: ImageResult | dict[str, Any]) -> None:
        obj = record.to_dict() if hasattr(record, "to_dict") else record
        self._fh.write(json.dumps(obj, ensure_ascii=False, allow_nan=False) + "\n")


class CsvWriter(_AtomicFile):
    """One row per person (columns ``results.CSV_COLUMNS``)."""

    def __init__(self, path: str | os.PathLike, columns=CSV_COLUMNS):
        super().__init__(path, newline="")
        self._csv = csv.writer(self._fh, lineterminator="\n")
        self._csv.writerow(columns)

    def write(self, result: ImageResult) -> None:
        self._csv.writerows(result.csv_rows())
