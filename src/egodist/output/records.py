"""JSON Lines records back into typed results: the inverse of the writers' ``to_dict``.

``read_results(path)`` gives one ``ImageResult`` per record of ``egodist estimate``, ``run`` or ``ros``
(``people_json``) logs, with ``ImageResult.from_dict`` (so ``r.to_dict()`` is the record again: a stream's
frame, track and scene keys ride in ``extra``). A line that is not such a record is named with its
file and line number (``RecordError``); a torn last line (a run killed mid-write) is skipped, as the
log's own ``--append`` does.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

from egodist.errors import EgodistError
from egodist.results import ImageResult


class RecordError(EgodistError, ValueError):
    """A JSON Lines file, or one of its lines, that is not an egodist record."""


def iter_results(path: str | os.PathLike) -> Iterator[ImageResult]:
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").split("\n")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordError(f"{p}: cannot read ({exc})") from None
    torn = lines[-1] != ""  # the file does not end with a newline: its last line may be cut short
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError as exc:
            if torn and n == len(lines):
                return  # a run killed mid-line: everything before it is whole
            raise RecordError(f"{p}:{n}: not JSON ({exc})") from None
        try:
            yield ImageResult.from_dict(rec)
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            raise RecordError(f"{p}:{n}: not an egodist record ({exc})") from None


def read_results(path: str | os.PathLike) -> list[ImageResult]:
    """Every record of a JSON Lines log as an ``ImageResult`` (RecordError names a bad line)."""
    return list(iter_results(path))
