"""Shared pieces of the calibration commands: reading samples, messages, exit statuses."""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import sys
from typing import Any

from egodist.atomic import atomic_write_text
from egodist.calibration.samples import SampleSet, SamplesError, SkipReport, read_samples

EXIT_OK, EXIT_REFUSED = 0, 1


def positive_px(text: str) -> float:
    """argparse type for --f-scale: a positive number of pixels."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of pixels, got {text!r}")
    return v


def error(command: str, message: str) -> int:
    print(f"egodist {command}: {message}", file=sys.stderr)
    return EXIT_REFUSED


def load(command: str, paths: list[str]) -> SampleSet | None:
    """The samples, or None after printing why they cannot be read."""
    try:
        samples = read_samples(paths)
    except SamplesError as exc:
        error(command, str(exc))
        return None
    for note in samples.notes:
        print(f"egodist {command}: note: {note}", file=sys.stderr)
    return samples


def report_skips(command: str, skipped: SkipReport, limit: int, label: str = "") -> None:
    """Every skip is counted on stderr, with the first ``limit`` rows by file and line."""
    if len(skipped):
        for line in skipped.summary(limit, label).splitlines():
            print(f"egodist {command}: {line}", file=sys.stderr)


def today() -> str:
    """The UTC date; SOURCE_DATE_EPOCH (reproducible-builds convention) overrides the clock."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    t = _dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc) if epoch else _dt.datetime.now(_dt.timezone.utc)
    return t.date().isoformat()


def write_json(path: str, data: Any) -> None:
    atomic_write_text(path, json.dumps(data, indent=2, sort_keys=False, default=_jsonable) + "\n")


def _jsonable(v: Any) -> Any:
    import numpy as np

    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def add_skip_limit(parser) -> None:
    parser.add_argument("--show-skipped", type=int, default=5, metavar="N",
                        help="list the first N skipped rows by file and line (default 5; counts are always shown)")
