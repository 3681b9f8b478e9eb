"""The batch's journal and its outputs: finished work is never lost, and ``--resume`` continues.

Every finished input is appended, as one whole line flushed at once, to ``TARGET.partial`` (TARGET:
the first file output, ``--out`` or else ``--csv``): its JSON Lines record, plus a ``_batch`` object
with what the other outputs need and what ``--resume`` matches: the input's path(s), their size and
mtime (ns), the run's settings digest, the CSV rows, and ``retry`` for an input whose worker died.
Lines are appended as inputs finish, in any order (workers run side by side); when the batch ends
every output is written from the journal in input order (JSON Lines, CSV, Parquet, each whole:
temporary file, then rename), and the journal is removed. A stopped batch (Ctrl-C, SIGTERM, kill -9
of the command or of a worker) leaves the journal, with an unfinished last line at most, which the
next ``--resume`` cuts. ``--resume`` takes an input as done when its newest line names the same
path, size and mtime, and was not a retry; everything else is processed (again). Text streams
(stdout, a FIFO) get the records in input order as they become available.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from egodist.batch.work import Done, identity
from egodist.errors import OutputError
from egodist.output.writers import CsvWriter, JsonlWriter, ResultFile, json_line
from egodist.results import CSV_COLUMNS
from egodist.safe_output import atomic_open, csv_line, is_stream_target

BATCH_KEY = "_batch"


def settings_digest(settings: dict[str, Any]) -> str:
    """A short digest of the options that change records: a journal is resumed only with the same."""
    text = json.dumps(settings, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Entry:
    """One journal line: where it is, and its ``_batch`` object."""

    offset: int
    length: int
    batch: dict[str, Any]


class JournalError(OutputError):
    """A journal that cannot be resumed (other settings, unreadable)."""


def _key(paths: Sequence[str | None]) -> tuple[str | None, ...]:
    return tuple(None if p is None else str(p) for p in paths)


class Journal:
    """``TARGET.partial`` (see the module doc), locked while written. ``resume`` keeps what a
    stopped run left; ``run`` is the settings digest every line carries."""

    def __init__(self, target: str | os.PathLike, what: str, run: str, *, resume: bool):
        self.run = run
        self.file = ResultFile(target, what, keep=resume)
        assert self.file.partial is not None  # a journal is a regular file
        self.path: Path = self.file.partial
        self.entries: dict[tuple[str | None, ...], Entry] = {}
        if resume:
            self._read()

    def _read(self) -> None:
        start = 0
        with open(self.path, "rb") as fh:
            for raw in fh:  # line by line: a long journal is never held whole
                here, start = start, start + len(raw)
                try:
                    batch = json.loads(raw)[BATCH_KEY]
                    key = _key(batch["key"])
                except (ValueError, KeyError, TypeError):
                    continue  # not a journal line (a hand edit): its input is processed again
                if batch.get("run") != self.run:
                    raise JournalError(f"{self.path} was written with other settings (camera, method, model, ...) "
                                       f"than this command's: run it without --resume to start the batch again")
                batch.pop("csv", None)  # read back from the file when the outputs are written
                self.entries[key] = Entry(here, len(raw), batch)

    def done(self, key: Sequence[str | None]) -> Entry | None:
        """The entry that makes this input done (same path, size and mtime; not a retry), or None."""
        e = self.entries.get(_key(key))
        if e is None or e.batch.get("retry"):
            return None
        if [identity(p) for p in key] != e.batch.get("id"):
            return None  # the file changed since: processed again
        return e

    def append(self, key: Sequence[str | None], done: Done) -> None:
        batch = {"key": list(key), "id": [identity(p) for p in key], "run": self.run, "csv": done.rows}
        if done.retry:
            batch["retry"] = True
        head = json_line(done.record)
        line = head[:-1] + f', "{BATCH_KEY}": ' + json.dumps(batch, ensure_ascii=False, allow_nan=False) + "}"
        offset = self._size()  # where this line starts: a stream output reads it back from there
        self.file.write_line(line)
        batch.pop("csv")
        self.entries[_key(key)] = Entry(offset, len(line.encode("utf-8")) + 1, batch)

    def _size(self) -> int:
        return os.stat(self.path).st_size

    def read(self, entry: Entry) -> tuple[dict[str, Any], list[list[Any]]]:
        """The record (without ``_batch``) and CSV rows of one entry."""
        with open(self.path, "rb") as fh:
            fh.seek(entry.offset)
            rec = json.loads(fh.read(entry.length))
        batch = rec.pop(BATCH_KEY)
        return rec, batch.get("csv") or []

    @property
    def count(self) -> int:
        return len(self.entries)


class BatchOutputs:
    """The outputs of an image batch: JSON Lines (``jsonl``; None when ``--out`` is Parquet), CSV,
    Parquet; files through the journal, streams in input order. ``keys`` are the inputs in order."""

    def __init__(self, keys: list[list[str | None]], *, jsonl: str | None, csv: str | None,
                 parquet: str | None, run: str, resume: bool):
        self.keys = keys
        self.targets = {"--out": jsonl, "--csv": csv, "parquet": parquet}
        self.journal: Journal | None = None
        self.streams: list[tuple[str, ResultFile]] = []
        self._pending: dict[int, tuple[dict[str, Any], list[list[Any]]] | None] = {}
        self._next = 0
        files = [(what, t) for what, t in (("--out", jsonl), ("--csv", csv), ("--out", parquet))
                 if t is not None and t != "-" and not is_stream_target(t)]
        try:
            if files:
                self.journal = Journal(files[0][1], files[0][0], run, resume=resume)
            if jsonl is not None and (jsonl == "-" or is_stream_target(jsonl)):
                self.streams.append(("jsonl", JsonlWriter(jsonl, "--out")))
            if csv is not None and (csv == "-" or is_stream_target(csv)):
                self.streams.append(("csv", CsvWriter(csv)))
        except OutputError:
            self.close(ok=False)
            raise
        self.retries = 0  # inputs whose worker died: the journal is kept after the outputs, for --resume
        self.done_before: list[int] = []
        if self.journal is not None and resume:
            for i, key in enumerate(keys):
                if self.journal.done(key) is not None:
                    self.done_before.append(i)
                    self._pending[i] = None  # in the journal: streams read it from there

    @property
    def kept_in(self) -> Path | None:
        return self.journal.path if self.journal is not None else None

    def record_of(self, index: int) -> dict[str, Any]:
        """The record of an input already done (from the journal)."""
        assert self.journal is not None
        entry = self.journal.done(self.keys[index])
        assert entry is not None
        return self.journal.read(entry)[0]

    def add(self, done: Done) -> None:
        """A finished input: into the journal at once, onto the streams when its turn comes."""
        if self.journal is not None:
            self.journal.append(self.keys[done.index], done)
        self.retries += done.retry
        if self.streams:
            self._pending[done.index] = (done.record, done.rows)
            self._flush_streams()

    def _flush_streams(self) -> None:
        while self._next in self._pending:
            item = self._pending.pop(self._next)
            if item is None:
                assert self.journal is not None
                entry = self.journal.entries[_key(self.keys[self._next])]
                item = self.journal.read(entry)
            self._write_streams(*item)
            self._next += 1

    def _write_streams(self, record: dict[str, Any], rows: list[list[Any]]) -> None:
        for kind, w in self.streams:
            if kind == "jsonl":
                assert isinstance(w, JsonlWriter)
                w.write(record)
            else:
                assert isinstance(w, CsvWriter)
                w.write_rows(rows)

    def close(self, *, ok: bool, say: Callable[[str], None] | None = None) -> None:
        """Streams closed; with ``ok`` every file output written from the journal and the journal
        removed (kept when a worker died on an input: ``--resume`` processes those again), else the
        journal kept. OutputError when an output cannot be written."""
        if ok:
            self._flush_streams()
        errors: list[OutputError] = []
        for _, w in self.streams:
            try:
                w.close(ok=ok)
            except OutputError as exc:
                errors.append(exc)
        self.streams = []
        journal, self.journal = self.journal, None
        if journal is not None:
            if ok and not errors:
                try:
                    self._publish(journal)
                except OutputError as exc:
                    errors.append(exc)
            try:
                journal.file.close(ok=False)
            except OutputError as exc:
                errors.append(exc)
            if ok and not errors and not self.retries:
                os.unlink(journal.path)
        if errors:
            raise errors[0]

    def _publish(self, journal: Journal) -> None:
        entries = []
        for key in self.keys:
            e = journal.entries.get(_key(key))
            if e is None:
                raise OutputError(f"{journal.path}: no record of {key[0] or key[1]} (a bug in egodist); "
                                  f"the journal is kept: run again with --resume")
            entries.append(e)

        def each() -> Iterable[tuple[dict[str, Any], list[list[Any]]]]:
            with open(journal.path, "rb") as fh:
                for e in entries:
                    fh.seek(e.offset)
                    rec = json.loads(fh.read(e.length))
                    batch = rec.pop(BATCH_KEY)
                    yield rec, batch.get("csv") or []

        jsonl, csv_path, parquet = self.targets["--out"], self.targets["--csv"], self.targets["parquet"]
        if jsonl is not None and jsonl != "-" and not is_stream_target(jsonl):
            with atomic_open(jsonl, "w", encoding="utf-8", newline="") as fh:
                for rec, _ in each():
                    fh.write(json_line(rec) + "\n")
        if csv_path is not None and csv_path != "-" and not is_stream_target(csv_path):
            with atomic_open(csv_path, "w", encoding="utf-8", newline="") as fh:
                fh.write(csv_line(CSV_COLUMNS))
                for _, rows in each():
                    for row in rows:
                        fh.write(csv_line(row))
        if parquet is not None:
            from egodist.output.parquet import write_parquet

            write_parquet(parquet, (row for _, rows in each() for row in rows))
