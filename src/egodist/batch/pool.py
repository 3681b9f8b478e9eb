"""A pool of worker processes for a batch: each loads the model once and is sent its inputs two at a
time (the next waits in its pipe while it works on one, in order), so the pool always knows which
input a worker is on. A worker that dies (a decoder crash, the OOM
killer, kill -9) is replaced, and the input it was on gets a record saying so (``retry``: --resume
processes it again); the others go on. Workers ignore Ctrl-C (the terminal sends it to the whole
process group): the command stops them, after letting each finish the input it is on for a moment.
A worker ends with the command, also when the command is killed (Linux: PR_SET_PDEATHSIG; elsewhere
at its next read of the closed pipe)."""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from egodist.batch.work import Done, ImageJob, ImageSettings, ImageWorker, failed
from egodist.errors import EgodistError, OutputError

GRACE_S = 2.0  # on a stop: how long workers may take to finish the input they are on
MAX_FAILED_STARTS = 3  # workers dying before their first input, in a row: the pool gives up
PREFETCH = 2  # jobs sent ahead to each worker: the next one waits in its pipe while it works


class PoolError(EgodistError):
    """The workers cannot start (the model does not load in them, they die at once)."""


def _die_with_parent() -> None:
    with contextlib.suppress(Exception):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        if os.getppid() == 1:  # the parent died before the call
            os._exit(0)


def _serve(conn: Connection, make: Callable[[], Any], process: str) -> None:
    """A worker: build the processor, then process each job sent until None or the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent()
    with contextlib.suppress(Exception):
        import cv2

        cv2.setNumThreads(1)  # decoding and resizing: one thread, the model has its own
    try:
        worker = make()
    except Exception as exc:  # noqa: BLE001 - a model that does not load: said by the command
        conn.send(("failed", f"{type(exc).__name__}: {exc}" if not isinstance(exc, EgodistError) else str(exc)))
        return
    conn.send(("ready", os.getpid()))
    fn = getattr(worker, process)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            result = fn(job)
        except OutputError as exc:
            conn.send(("output-error", str(exc)))
            continue
        except MemoryError:
            conn.send(("bug", "out of memory while processing it"))
            continue
        except Exception as exc:  # noqa: BLE001 - a bug met on this input: named in its record, the batch goes on
            conn.send(("bug", f"internal error: {type(exc).__name__}: {exc}"))
            continue
        try:
            conn.send(("done", result))
        except (BrokenPipeError, OSError):
            return


def _worker_context():
    """Workers fork from a server process that has imported the batch code and holds no model and no
    threads (never fork a process that holds model threads): a worker starts in milliseconds, not the
    second a fresh interpreter takes to import numpy, OpenCV and egodist, and so does its replacement.
    On Linux only: elsewhere a fresh interpreter per worker (Windows has no fork; on macOS a process
    that has loaded system frameworks, as OpenCV does there, may crash in a forked child)."""
    if not sys.platform.startswith("linux") or "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["egodist.batch.work"])
    return ctx


def _image_worker(settings: ImageSettings) -> ImageWorker:
    return ImageWorker(settings)


@dataclass
class _Slot:
    proc: Any
    conn: Connection
    jobs: deque = field(default_factory=deque)  # sent, not yet done: the first is the one it is on
    ready: bool = False

    @property
    def job(self) -> Any:
        return self.jobs[0] if self.jobs else None


def _how_it_died(proc) -> str:
    code = proc.exitcode
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"killed by {name}"
    return f"exit status {code}"


class Pool:
    """``jobs`` worker processes, each running ``make()`` once and then ``make().<process>(job)`` per job.

    ``run(todo)`` yields the results in the order they finish; ``close()`` stops the workers.
    ``on_crash(job, how)`` makes the record of a job whose worker died."""

    def __init__(self, jobs: int, make: Callable[[], Any], *, process: str = "process",
                 on_crash: Callable[[Any, str], Any] | None = None, grace_s: float = GRACE_S):
        self.size = jobs
        self.make = make
        self.process = process
        self.on_crash = on_crash or (lambda job, how: failed(job, how, retry=True))
        self.grace_s = grace_s
        self.slots: list[_Slot] = []
        self.crashes = 0
        self._ctx = _worker_context()
        self._failed_starts = 0
        self._queue: deque = deque()

    def _start(self) -> _Slot:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_serve, args=(child, self.make, self.process), daemon=True)
        proc.start()
        child.close()
        return _Slot(proc, parent)

    def run(self, todo: list[Any]) -> Iterator[Any]:
        queue = deque(todo)
        self._queue = queue
        while len(self.slots) < min(self.size, len(queue)):
            self.slots.append(self._start())
        while queue or any(s.jobs for s in self.slots):
            waitables: list[Any] = [s.conn for s in self.slots] + [s.proc.sentinel for s in self.slots]
            ready = set(wait(waitables, timeout=1.0))
            got = []
            for i, slot in enumerate(list(self.slots)):
                if slot.conn in ready or slot.proc.sentinel in ready:
                    got += self._receive(slot)
                self._feed(self.slots[i], queue)  # before the results are handed on: no worker waits for them
            yield from got

    def _feed(self, slot: _Slot, queue: deque) -> None:
        """Keep PREFETCH jobs sent to a ready worker, so it never waits for the next one."""
        while slot.ready and len(slot.jobs) < PREFETCH and queue:
            job = queue.popleft()
            slot.jobs.append(job)
            try:
                slot.conn.send(job)
            except (BrokenPipeError, OSError):
                return  # it died: its sentinel says so at the next wait

    def _receive(self, slot: _Slot) -> list[Any]:
        """The messages a worker sent, or its death handled; returns the results to hand on."""
        out = []
        try:
            while slot.conn.poll():
                kind, value = slot.conn.recv()
                if kind == "ready":
                    slot.ready = True
                    self._failed_starts = 0
                elif kind == "failed":
                    raise PoolError(value)
                elif kind == "output-error":
                    slot.jobs.popleft()
                    raise OutputError(value)
                elif kind == "bug":
                    out.append(self.on_crash(slot.jobs.popleft(), value))
                else:
                    slot.jobs.popleft()
                    out.append(value)
        except (EOFError, OSError):
            pass
        if slot.proc.is_alive():
            return out
        slot.proc.join()
        how = _how_it_died(slot.proc)
        i = self.slots.index(slot)
        with contextlib.suppress(OSError):
            slot.conn.close()
        if not slot.jobs and not slot.ready:
            self._failed_starts += 1
            if self._failed_starts >= MAX_FAILED_STARTS:
                raise PoolError(f"the worker processes die as they start ({how})")
        self.slots[i] = self._start()
        if slot.jobs:
            job = slot.jobs.popleft()  # the one it was on; those sent after it go back to the queue
            self._queue.extendleft(reversed(slot.jobs))
            self.crashes += 1
            out.append(self.on_crash(job, f"the worker processing it stopped ({how}); the other inputs went on, "
                                          f"and --resume processes it again"))
        return out

    def drain(self) -> list[Any]:
        """On a stop: the results of the inputs the workers are on, those that finish within the grace time
        (the jobs queued behind them are not waited for)."""
        got = []
        end = time.monotonic() + self.grace_s
        for s in self.slots:
            while len(s.jobs) > 1:
                s.jobs.pop()
        while any(s.jobs and s.proc.is_alive() for s in self.slots) and time.monotonic() < end:
            busy = [s for s in self.slots if s.jobs and s.proc.is_alive()]
            ready = set(wait([s.conn for s in busy], timeout=max(0.0, end - time.monotonic())))
            for s in busy:
                if s.conn not in ready:
                    continue
                try:
                    kind, value = s.conn.recv()
                except Exception:  # noqa: BLE001 - a pipe cut by the interrupt: that result is lost
                    s.jobs.clear()
                    continue
                if kind == "done":
                    got.append(value)
                    s.jobs.popleft()
                elif kind != "ready":
                    s.jobs.clear()
        return got

    def close(self) -> None:
        """Stop every worker: asked first, then terminated, then killed."""
        slots, self.slots = self.slots, []
        for s in slots:
            with contextlib.suppress(OSError, ValueError):
                s.conn.send(None)
        end = time.monotonic() + 1.0
        for s in slots:
            s.proc.join(timeout=max(0.0, end - time.monotonic()))
        for s in slots:
            if s.proc.is_alive():
                s.proc.terminate()
                s.proc.join(timeout=1.0)
            if s.proc.is_alive():
                s.proc.kill()
                s.proc.join()
            with contextlib.suppress(OSError):
                s.conn.close()


def image_pool(settings: ImageSettings, jobs: int) -> Pool:
    import functools

    return Pool(jobs, functools.partial(_image_worker, settings))


def run_images(pool: Pool, todo: list[ImageJob]) -> Iterator[Done]:
    yield from pool.run(todo)
