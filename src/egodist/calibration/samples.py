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
import io
import math
import os
from dataclasses import astuple, dataclass, fields
from pathlib import Path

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
    """Appends sample rows to a CSV file; each ``write_frame`` is flushed and fsynced.

    A crash loses at most the frame being written: rows of earlier frames are on disk whole,
    and a torn last line (kill -9 mid-write) is cut off when the file is opened again."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        _truncate_torn_tail(self.path)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._fh = open(self.path, "a", encoding="utf-8", newline="")
        self._csv = csv.writer(self._fh, lineterminator="\n")
        if new:
            self._csv.writerow(COLUMNS)
            self._sync()

    def write_frame(self, samples: list[Sample]) -> None:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for s in samples:
            w.writerow(s.row())
        self._fh.write(buf.getvalue())  # one write per frame: a frame is on disk whole or cut off as torn
        self._sync()

    def _sync(self) -> None:
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> SampleWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _truncate_torn_tail(path: Path) -> None:
    """Cut a last line that has no newline (a write interrupted by a crash)."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as fh:
        fh.seek(0, os.SEEK_END)
        size = fh.tell()
        fh.seek(max(0, size - 65536))
        tail = fh.read()
        if tail.endswith(b"\n"):
            return
        cut = tail.rfind(b"\n")
        fh.truncate(size - len(tail) + cut + 1 if cut >= 0 else 0)
