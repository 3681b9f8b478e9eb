"""Shared pieces of the calibration commands: reading samples, messages, exit statuses.

Exit statuses (docs/exit-status.md): 2 (``EXIT_USAGE``) for a refusal before any work, nothing
written: an input that cannot be read, too few usable rows for what was asked, a profile that
cannot be used, an output place that is unsafe (an input, a link, a folder, a device); 1
(``EXIT_REFUSED``) when the data were read and worked on but the result asked for cannot be trusted
(a fit that does not converge, an absurd parameter); 130 on Ctrl-C, with no output half-written.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import sys
from collections.abc import Sequence
from typing import Any

from egodist.calibration.samples import DEPTH_COLUMNS, SamplesError, SampleSet, SkipReport, read_samples
from egodist.errors import EXIT_SOME_FAILED, OutputError
from egodist.output.writers import finite_or_none
from egodist.safe_output import atomic_write_text, check_output, check_output_dir

EXIT_REFUSED = EXIT_SOME_FAILED  # the data were worked on, but the result asked for cannot be trusted


def positive_px(text: str) -> float:
    """argparse type for --f-scale: a positive number of pixels."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of pixels, got {text!r}")
    return v


def error(command: str, message: str, status: int = EXIT_REFUSED) -> int:
    print(f"egodist {command}: {message}", file=sys.stderr)
    return status


def check_outputs(command: str, outputs: list[tuple[str | None, str]], inputs: list[str], *,
                  folders: Sequence[tuple[str | None, str]] = ()) -> bool:
    """True when every output (path, flag) may be written; else prints why (naming the output and,
    when it is an input, that input) and returns False. Run before any work: nothing is written.

    Outputs may not be an input (however spelt, hard links included), a link, a folder, a device,
    a FIFO, nor the same file as another output (the second would replace the first)."""
    named = [(p, w) for p, w in outputs if p is not None]
    try:
        for path, what in folders:
            if path is not None:
                check_output_dir(path, what)
        for path, what in named:
            check_output(path, what, inputs=inputs)
        seen: dict[str, str] = {}
        for path, what in named:
            key = os.path.realpath(path)
            if key in seen:
                raise OutputError(f"{what} {path}: the same file as {seen[key]}; give each output its own name")
            seen[key] = f"{what} {path}"
    except OutputError as exc:
        error(command, str(exc))
        return False
    return True


def existing_files(paths) -> list[str]:
    """The paths among ``paths`` that name an existing file (a profile given by name, not a built-in)."""
    return [str(p) for p in paths if p and os.path.isfile(p)]


def load(command: str, paths: list[str], show_skipped: int) -> SampleSet | None:
    """The samples, with their notes and the rows skipped while reading on stderr; or None after
    printing why they cannot be read (the caller exits 2)."""
    try:
        samples = read_samples(paths)
    except SamplesError as exc:
        error(command, str(exc))
        return None
    for note in samples.notes:
        print(f"egodist {command}: note: {note}", file=sys.stderr)
    report_skips(command, samples.skipped, show_skipped, "while reading")
    return samples


def usable_rows(samples: SampleSet, depth: str) -> str:
    """'N usable row(s) of M (K skipped as malformed, J without a valid depth, L without a true distance)'."""
    import numpy as np

    ok, _ = samples.depth(depth)
    has_true = np.isfinite(samples.true_distance_m)
    total = len(samples) + len(samples.skipped)
    return (f"{int(np.sum(ok & has_true))} usable row(s) of {total} ({len(samples.skipped)} skipped as malformed, "
            f"{int(np.sum(~ok))} without a valid {DEPTH_COLUMNS[depth]}, "
            f"{int(np.sum(ok & ~has_true))} without a true_distance_m)")


def report_skips(command: str, skipped: SkipReport, limit: int, label: str = "") -> None:
    """Every skip is counted on stderr, with the first ``limit`` rows by file and line."""
    if len(skipped):
        for line in skipped.summary(limit, label).splitlines():
            print(f"egodist {command}: {line}", file=sys.stderr)


def today() -> str:
    """The UTC date; SOURCE_DATE_EPOCH (reproducible-builds convention) overrides the clock."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    t = _dt.datetime.fromtimestamp(int(epoch), _dt.UTC) if epoch else _dt.datetime.now(_dt.UTC)
    return t.date().isoformat()


def write_json(path: str, data: Any) -> None:
    """Strict JSON (no NaN or Infinity tokens, which JSON has not): non-finite numbers become null."""
    atomic_write_text(path, json.dumps(finite_or_none(data), indent=2, sort_keys=False, allow_nan=False) + "\n")


def add_skip_limit(parser) -> None:
    parser.add_argument("--show-skipped", type=int, default=5, metavar="N",
                        help="list the first N skipped rows by file and line (default 5; counts are always shown)")
