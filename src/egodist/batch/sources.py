"""A batch of recorded sources (``egodist run SOURCE... --jobs N``): one source stays in one worker
from its first frame to its last, so tracking and smoothing see it whole. Each source's frames are
appended and flushed, as they are processed, to its own part file (``OUT.partial.d/NNNNN.jsonl``);
a source that ends is written to the journal ``OUT.partial`` (one line: the source, its size and
mtime, the settings digest, its exit status and frame count). When the batch ends the log is the
parts joined in SOURCE order, exactly what one process would have written source after source.
``--resume`` skips the sources the journal has (same path, size and mtime) and processes the others
from their first frame again (a part left by a stopped source is replaced)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from egodist.batch.work import identity
from egodist.errors import OutputError
from egodist.output.writers import ResultFile
from egodist.safe_output import LineFile, check_output_dir, make_parent, new_temp, output_error, publish

PARTS_SUFFIX = ".d"


@dataclass(frozen=True)
class SourceJob:
    """Source ``index`` of the batch, written to ``part``."""

    index: int
    source: str
    part: str


@dataclass
class SourceDone:
    """How a source ended: ``status`` the exit status one ``egodist run SOURCE`` would have given
    (0 ended, 1 failed mid-way, 2 refused or did not open, 130 stopped), ``frames`` in its part,
    ``message`` a line for stderr (a worker that died); ``retry``: --resume processes it again."""

    index: int
    status: int
    frames: int
    message: str | None = None
    retry: bool = False

    @property
    def finished(self) -> bool:
        return self.status in (0, 1, 2) and not self.retry


def count_lines(path: str | os.PathLike) -> int:
    try:
        with open(path, "rb") as fh:
            return sum(chunk.count(b"\n") for chunk in iter(lambda: fh.read(1 << 20), b""))
    except OSError:
        return 0


class SourceBatch:
    """The journal and part files of a batch of sources writing the log ``out``."""

    def __init__(self, out: str | os.PathLike, sources: list[str], run: str, *, resume: bool):
        self.out = Path(out)
        self.sources = sources
        self.run = run
        self.file = ResultFile(self.out, "--out", keep=resume)
        assert self.file.partial is not None
        self.journal = self.file.partial
        self.parts = self.journal.with_name(self.journal.name + PARTS_SUFFIX)
        check_output_dir(self.parts, "--out")
        make_parent(self.parts / "x")
        self.done: dict[int, dict[str, Any]] = {}
        if resume:
            self._read()

    def part(self, index: int) -> str:
        return str(self.parts / f"{index:05d}.jsonl")

    def _read(self) -> None:
        from egodist.batch.journal import JournalError

        for raw in self.journal.read_bytes().splitlines():
            try:
                entry = json.loads(raw)
                i = self.sources.index(entry["source"])
            except (ValueError, KeyError, TypeError):
                continue
            if entry.get("run") != self.run:
                raise JournalError(f"{self.journal} was written with other settings (camera, method, model, ...) "
                                   f"than this command's: run it without --resume to start the batch again")
            ok = (entry.get("id") == identity(entry["source"]) and not entry.get("retry")
                  and Path(self.part(i)).is_file() and count_lines(self.part(i)) == entry.get("frames"))
            if ok:
                self.done[i] = entry
            else:
                self.done.pop(i, None)

    def jobs(self) -> list[SourceJob]:
        """The sources still to do (their stale parts removed)."""
        todo = []
        for i, s in enumerate(self.sources):
            if i in self.done:
                continue
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.part(i))
            todo.append(SourceJob(i, s, self.part(i)))
        return todo

    def add(self, d: SourceDone) -> None:
        entry = {"source": self.sources[d.index], "id": identity(self.sources[d.index]), "run": self.run,
                 "status": d.status, "frames": d.frames}
        if not d.finished:
            entry["retry"] = True
        self.file.write_line(json.dumps(entry, ensure_ascii=False))
        if d.finished:
            self.done[d.index] = entry

    def close(self, *, ok: bool, append: bool = False) -> None:
        """``ok``: the log written (or appended to) from the parts in source order, then the journal and
        parts removed; else all kept for --resume."""
        self.file.close(ok=False)
        if not ok:
            return
        if append and self.out.is_file():
            log = LineFile(self.out, append=True)
            try:
                for i in range(len(self.sources)):
                    with open(self.part(i), encoding="utf-8") as fh:
                        for block in iter(lambda: fh.readlines(1 << 20), []):
                            log.write_lines(block)
            finally:
                log.close()
        else:
            tmp = new_temp(self.out)
            try:
                with open(tmp, "wb") as dst:
                    for i in range(len(self.sources)):
                        with open(self.part(i), "rb") as src:
                            shutil.copyfileobj(src, dst, 1 << 20)
                    dst.flush()
                    os.fsync(dst.fileno())
                publish(tmp, self.out, "--out")
            except OSError as exc:
                raise output_error(self.out, exc) from None
            finally:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)
        try:
            shutil.rmtree(self.parts)
            os.unlink(self.journal)
        except OSError as exc:
            raise OutputError(f"{self.journal}: cannot remove after the batch ended ({exc.strerror})") from None
