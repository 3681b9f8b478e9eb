"""JSON Lines and CSV result files of a batch.

Each record is appended and flushed as soon as its input is done, to ``TARGET.partial``; when the
batch ends normally that file is renamed to ``TARGET``. An interrupted or killed batch therefore
leaves ``TARGET`` as it was and every finished record in ``TARGET.partial`` (each line whole). The
partial file is locked while written, so a second egodist writing the same target is refused, and
the next run over a dead one's partial file simply starts it again. ``-``, a FIFO or a character
device are streamed to directly.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from egodist.errors import OutputError
from egodist.results import CSV_COLUMNS, ImageResult
from egodist.safe_output import LineFile, check_output, csv_line, cut_torn_line, is_stream_target, output_error, publish

PARTIAL_SUFFIX = ".partial"


def partial_path(target: str | os.PathLike) -> Path:
    t = Path(target)
    return t.with_name(t.name + PARTIAL_SUFFIX)


class ResultFile:
    """Lines to ``path`` (see the module doc). ``close(ok)`` publishes (ok) or keeps the partial file."""

    def __init__(self, path: str | os.PathLike, what: str = "--out", *, keep: bool = False):
        """``keep``: continue the partial file a stopped run left (its unfinished last line cut),
        rather than start it again."""
        self.target = Path(path) if str(path) != "-" else None
        self.partial: Path | None = None
        self._written = 0
        self._lines: LineFile | None
        if self.target is None or is_stream_target(self.target):
            self._lines = LineFile(self.target)
            return
        self.partial = partial_path(self.target)
        check_output(self.partial, what)
        self._lines = LineFile(self.partial, truncate=False)
        fd = self._lines._fd
        assert fd is not None  # a regular file: LineFile holds its descriptor
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{what} {self.target}: another egodist process is writing it "
                              f"({self.partial} is locked)") from None
        except ImportError:  # not POSIX: no lock, the rest holds
            pass
        try:
            if keep:
                cut_torn_line(fd)
            else:
                os.ftruncate(fd, 0)
        except OSError as exc:
            raise output_error(self.partial, exc) from None

    @property
    def name(self) -> str:
        return str(self.target) if self.target is not None else "stdout"

    @property
    def records(self) -> int:
        """Lines written so far (a CSV's header included)."""
        return self._written

    def write_line(self, line: str) -> None:
        assert self._lines is not None, "write after close"
        self._lines.write_line(line)
        self._written += 1

    def close(self, ok: bool = True) -> Path | None:
        """Publish the file (ok) or leave the finished lines in the partial file; returns where the
        lines are (None for a stream)."""
        if self._lines is None:
            return None
        lines, self._lines = self._lines, None
        try:
            lines.close()
        except OutputError:
            if ok:
                raise
        if self.partial is None:
            return None
        if ok:
            assert self.target is not None  # a partial file has a target
            publish(str(self.partial), self.target, "output")
            return self.target
        return self.partial

    def discard(self) -> None:
        """Close and remove the partial file (nothing worth keeping was written)."""
        part = self.partial
        with contextlib.suppress(OutputError):
            self.close(ok=False)
        if part is not None:
            with contextlib.suppress(OSError):
                os.unlink(part)


def finite_or_none(obj: Any) -> Any:
    """``obj`` with NumPy values made plain and every non-finite float replaced by None, recursively
    (JSON has no NaN or Infinity). Other values are returned as they are."""
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite_or_none(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    return obj


def json_line(obj: dict[str, Any]) -> str:
    """One JSON object as a line; a non-finite number (a bug upstream) becomes null rather than
    costing the record, and every other record of the run."""
    try:
        return json.dumps(obj, ensure_ascii=False, allow_nan=False)
    except ValueError:
        return json.dumps(finite_or_none(obj), ensure_ascii=False, allow_nan=False)


class JsonlWriter(ResultFile):
    """One JSON object per line; ``write`` takes an ImageResult or a plain dict."""

    def write(self, record: ImageResult | dict[str, Any]) -> None:
        obj = record.to_dict() if isinstance(record, ImageResult) else record
        self.write_line(json_line(obj))


class CsvWriter(ResultFile):
    """One row per person (columns ``results.CSV_COLUMNS``)."""

    def __init__(self, path: str | os.PathLike, columns=CSV_COLUMNS, what: str = "--csv"):
        super().__init__(path, what)
        self.write_line(csv_line(columns))

    def write(self, result: ImageResult) -> None:
        self.write_rows(result.csv_rows())

    def write_rows(self, rows) -> None:
        for row in rows:
            self.write_line(csv_line(finite_or_none(list(row))))


class JsonlLog:
    """One JSON object per line, each line written whole and flushed. ``path`` None or ``-`` = stdout;
    a FIFO or character device is streamed to. With ``append`` an unfinished last line (a killed
    run) is cut first, so the log continues valid."""

    def __init__(self, path: str | os.PathLike | None, append: bool = False, inputs=()):
        if path is not None and str(path) != "-":
            check_output(path, "--out", inputs=inputs, stream_ok=True)
        self._lines = LineFile(path, append=append)
        self.path = self._lines.path

    def write(self, record: dict) -> None:
        try:
            self._lines.write_line(json_line(record))
        except BrokenPipeError:
            raise OutputError("stdout was closed by the reader; stopping") from None

    def close(self) -> None:
        self._lines.close()
