"""The calibration samples format: one CSV row per person per sampled frame.

Written by ``egodist collect`` (appending, flushed frame by frame), read by ``egodist fit``,
``analyze``, ``align`` and ``report``. Columns, in this order:

| column           | unit | meaning                                                                 |
|------------------|------|-------------------------------------------------------------------------|
| timestamp        | s    | source time of the frame (UNIX seconds, or seconds into a recording)    |
| source           |      | the recording / device the frame came from                              |
| frame            |      | frame name or index within the source                                   |
| person           |      | person index within the frame                                           |
| ear_side         |      | ``left`` or ``right``: the ear used for D_et                            |
| d_et_px          | px   | ear-to-torso pixel distance in the colour image                         |
| image_width      | px   | colour image width                                                      |
| image_height     | px   | colour image height                                                     |
| depth_pixel_m    | m    | depth at the torso pixel (single pixel); empty when invalid             |
| depth_patch_m    | m    | mean of the valid depths of the 5x5 patch around it; empty when none    |
| true_distance_m  | m    | laboratory sets: the distance at which the person stood; else empty     |
"""

from __future__ import annotations

import csv
import difflib
import math
import os
from dataclasses import astuple, dataclass, field, fields
from pathlib import Path

import numpy as np

from egodist.safe_output import LineFile, csv_line

COLUMNS = (
    "timestamp",
    "source",
    "frame",
    "person",
    "ear_side",
    "d_et_px",
    "image_width",
    "image_height",
    "depth_pixel_m",
    "depth_patch_m",
    "true_distance_m",
)


@dataclass(frozen=True)
class Sample:
    timestamp: float
    source: str
    frame: str
    person: int
    ear_side: str
    d_et_px: float
    image_width: int
    image_height: int
    depth_pixel_m: float = math.nan
    depth_patch_m: float = math.nan
    true_distance_m: float = math.nan

    def row(self) -> list[str]:
        cells = [_fmt(v) for v in astuple(self)]
        # Full precision for time: 6 significant digits would turn UNIX seconds into 1.7e+09.
        cells[0] = "" if math.isnan(self.timestamp) else repr(float(self.timestamp))
        return cells


assert tuple(f.name for f in fields(Sample)) == COLUMNS


def _fmt(v) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.6g}"
    return str(v)


class SampleWriter:
    """Appends sample rows to a CSV file (``atomic.LineFile``); each ``write_frame`` is one write and
    an fsync.

    A crash loses at most the frame being written: rows of earlier frames are on disk whole, a failed
    write is cut back to the last whole frame (``OutputError``), and a torn last line (kill -9
    mid-write) is cut off when the file is opened again."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._file = LineFile(self.path, append=True)
        if self._file.size == 0:
            self._file.write_lines([csv_line(COLUMNS)], fsync=True)

    def write_frame(self, samples: list[Sample]) -> None:
        self._file.write_lines([csv_line(s.row()) for s in samples], fsync=True)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> SampleWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --- reading ------------------------------------------------------------------------------------
# Numeric columns and how an empty cell is taken: the depth and true-distance cells are empty by
# design when there is no reading, so empty -> NaN there; every other numeric cell is required.
_FLOAT_COLUMNS = ("timestamp", "d_et_px", "depth_pixel_m", "depth_patch_m", "true_distance_m")
_INT_COLUMNS = ("person", "image_width", "image_height")
_OPTIONAL = ("depth_pixel_m", "depth_patch_m", "true_distance_m")
DEPTH_COLUMNS = {"patch": "depth_patch_m", "pixel": "depth_pixel_m"}
# Plausible magnitudes: a finite value beyond these is not a reading (a corrupt or misplaced cell) and
# the row is skipped; it would otherwise overflow the fit's arithmetic (1e308 * 1e308) or an int64.
MAX_ABS = {"d_et_px": 1e6, "depth_pixel_m": 1e4, "depth_patch_m": 1e4, "true_distance_m": 1e4}
MAX_IMAGE_SIDE = 1_000_000
MAX_PERSON = 2**31


class SamplesError(ValueError):
    """A samples file that cannot be read at all (missing file, missing column); names the file."""


@dataclass(frozen=True)
class SkippedRow:
    file: str
    line: int  # 1-based line number in the file (the header is line 1)
    reason: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.reason}"


@dataclass
class SkipReport:
    """Every row left out, with its reason; ``counts`` groups them by reason category."""

    rows: list[SkippedRow] = field(default_factory=list)

    def add(self, file: str, line: int, reason: str) -> None:
        self.rows.append(SkippedRow(file, int(line), reason))

    @property
    def counts(self) -> dict[str, int]:
        # The category is the reason up to the first ':' ("d_et_px not a number: 'abc'" -> "d_et_px not a number").
        out: dict[str, int] = {}
        for r in self.rows:
            key = r.reason.split(":", 1)[0]
            out[key] = out.get(key, 0) + 1
        return dict(sorted(out.items()))

    def __len__(self) -> int:
        return len(self.rows)

    def summary(self, limit: int = 5, label: str = "") -> str:
        """One line per reason with its count, then the first ``limit`` rows by file and line."""
        if not self.rows:
            return "no rows skipped"
        lines = [f"{len(self.rows)} row(s) skipped{' ' + label if label else ''}:"]
        lines += [f"  {n:6d}  {k}" for k, n in self.counts.items()]
        lines += [f"  e.g. {r}" for r in self.rows[:limit]]
        if 0 < limit < len(self.rows):
            lines.append(f"  ... and {len(self.rows) - limit} more")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"count": len(self.rows), "by_reason": self.counts,
                "rows": [{"file": r.file, "line": r.line, "reason": r.reason} for r in self.rows]}


@dataclass
class SampleSet:
    """Typed columns of the rows read (one array element per kept row), and what was skipped.

    ``file_index`` indexes ``files``; ``line`` is the row's line number in that file, so every
    later skip (empty depth, D_et <= a) can still name file and line."""

    files: list[str]
    file_index: np.ndarray
    line: np.ndarray
    timestamp: np.ndarray
    source: np.ndarray
    frame: np.ndarray
    person: np.ndarray
    ear_side: np.ndarray
    d_et_px: np.ndarray
    image_width: np.ndarray
    image_height: np.ndarray
    depth_pixel_m: np.ndarray
    depth_patch_m: np.ndarray
    true_distance_m: np.ndarray
    skipped: SkipReport = field(default_factory=SkipReport)
    notes: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.d_et_px.shape[0])

    @property
    def has_true_distance(self) -> bool:
        return bool(np.isfinite(self.true_distance_m).any())

    def where(self, i: int | np.integer) -> tuple[str, int]:
        return self.files[int(self.file_index[i])], int(self.line[i])

    def depth(self, kind: str = "patch") -> tuple[np.ndarray, SkipReport]:
        """The chosen depth column and a mask of the usable rows, with a counted reason per other row.

        No per-row fallback from patch to pixel: the torso pixel is the centre of its own 5x5 patch,
        so when the patch has no valid depth the pixel has none either, and mixing the two estimators
        in one fit would only hide which one was used."""
        if kind not in DEPTH_COLUMNS:
            raise ValueError(f"depth must be one of {sorted(DEPTH_COLUMNS)}, got {kind!r}")
        col = DEPTH_COLUMNS[kind]
        values = getattr(self, col)
        report = SkipReport()
        ok = np.isfinite(values) & (values > 0)
        for i in np.flatnonzero(~ok):
            v = values[i]
            why = "empty or NaN" if np.isnan(v) else ("infinite" if np.isinf(v) else f"<= 0: {v:g}")
            report.add(*self.where(i), f"{col} {why}")
        return ok, report

    def to_dict(self) -> dict:
        return {"files": self.files, "rows": len(self), "skipped": self.skipped.to_dict(), "notes": self.notes}


def read_samples(paths: str | os.PathLike | list) -> SampleSet:
    """Read one or more samples CSV files into one ``SampleSet``.

    A file that is missing, empty, or lacks a column raises ``SamplesError`` naming the file and the
    column. A row that cannot be used (wrong field count, text in a number field, NaN or missing
    D_et, non-positive image size) is skipped and recorded with file, line and reason; empty or NaN
    depth / true-distance cells are kept as NaN (the collector writes them empty when there is no
    reading) and are dealt with by the command that needs them."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise SamplesError("no samples files given")
    cols: dict[str, list] = {c: [] for c in COLUMNS}
    file_index: list[int] = []
    lines: list[int] = []
    skipped = SkipReport()
    notes: list[str] = []
    for fi, path in enumerate(paths):
        name = str(path)
        try:
            fh = open(path, encoding="utf-8-sig", newline="")  # -sig: a spreadsheet's BOM is not part of a name
        except FileNotFoundError:
            raise SamplesError(f"{name}: samples file not found") from None
        except OSError as exc:
            raise SamplesError(f"{name}: cannot read samples file ({exc.strerror})") from None
        with fh:
            reader = csv.reader(fh)
            try:
                header = next(reader, None)
            except (csv.Error, UnicodeDecodeError) as exc:
                raise SamplesError(f"{name}:1: cannot parse the header ({exc})") from None
            if not header:
                raise SamplesError(f"{name}: empty file, expected a header line with columns {', '.join(COLUMNS)}")
            header = [h.strip() for h in header]
            pos = _column_positions(name, header)
            extra = [h for h in header if h not in COLUMNS]
            if extra:
                notes.append(f"{name}: ignored unknown column(s) {', '.join(map(repr, extra))}")
            try:
                for cells in reader:
                    lineno = reader.line_num
                    if not cells or cells == [""]:
                        continue  # blank line
                    if len(cells) != len(header):
                        skipped.add(name, lineno, f"field count: expected {len(header)} fields, got {len(cells)}")
                        continue
                    row, why = _parse_row(cells, pos)
                    if row is None:
                        skipped.add(name, lineno, why or "unreadable row")
                        continue
                    for c in COLUMNS:
                        cols[c].append(row[c])
                    file_index.append(fi)
                    lines.append(lineno)
            except (csv.Error, UnicodeDecodeError) as exc:
                raise SamplesError(f"{name}:{reader.line_num}: cannot parse CSV ({exc})") from None
    arr = {c: np.asarray(cols[c], dtype=float) for c in _FLOAT_COLUMNS}
    arr.update({c: np.asarray(cols[c], dtype=np.int64) for c in _INT_COLUMNS})
    arr.update({c: np.asarray(cols[c], dtype=object) for c in ("source", "frame", "ear_side")})
    return SampleSet(files=[str(p) for p in paths], file_index=np.asarray(file_index, dtype=np.int64),
                     line=np.asarray(lines, dtype=np.int64), skipped=skipped, notes=notes, **arr)


def _column_positions(name: str, header: list[str]) -> dict[str, int]:
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        c = missing[0]
        unknown = [h for h in header if h not in COLUMNS]
        close = difflib.get_close_matches(c, unknown, n=1, cutoff=0.6)
        hint = f" (found {close[0]!r}: misnamed?)" if close else ""
        more = f"; also missing {', '.join(missing[1:])}" if len(missing) > 1 else ""
        raise SamplesError(f"{name}: missing column {c!r}{hint}{more}; expected columns: {', '.join(COLUMNS)}")
    return {c: header.index(c) for c in COLUMNS}


def _parse_row(cells: list[str], pos: dict[str, int]) -> tuple[dict | None, str | None]:
    row: dict = {}
    for c in COLUMNS:
        text = cells[pos[c]].strip()
        if c in _FLOAT_COLUMNS:
            if text == "":
                if c in _OPTIONAL:
                    row[c] = math.nan
                    continue
                return None, f"{c} empty"
            try:
                v = float(text)
            except ValueError:
                return None, f"{c} not a number: {text!r}"
            if c not in _OPTIONAL and not math.isfinite(v):
                return None, f"{c} not finite: {text!r}"
            if math.isfinite(v) and abs(v) > MAX_ABS.get(c, math.inf):
                return None, f"{c} out of range: {text!r} (beyond {MAX_ABS[c]:g})"
            if c == "true_distance_m" and not math.isnan(v) and not (0 < v < math.inf):
                return None, f"{c} not a positive finite distance: {text!r}"
            row[c] = v
        elif c in _INT_COLUMNS:
            try:
                v = int(text)
            except ValueError:
                return None, f"{c} not an integer: {text!r}"
            if c != "person" and v <= 0:
                return None, f"{c} not positive: {v}"
            if abs(v) > (MAX_PERSON if c == "person" else MAX_IMAGE_SIDE):
                return None, f"{c} out of range: {text!r}"
            row[c] = v
        else:
            row[c] = text
    return row, None
