"""The stream loop: reader thread -> Pipeline -> sinks, until the source ends or ``stop`` is set."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from egodist.sources.base import SourceError
from egodist.stream.process import FrameResult, Pipeline
from egodist.stream.reader import FrameReader

# Latencies kept for the summary (a bounded window: memory stays flat on endless streams).
LATENCY_WINDOW = 10_000


@dataclass
class RunStats:
    frames: int = 0
    people: int = 0
    with_distance: int = 0
    dropped: int = 0
    events: int = 0
    error: str | None = None
    interrupted: bool = False
    wall_s: float = 0.0
    pose_s: float = 0.0
    # read -> written (includes waiting in the queue), and dequeued -> written (the model and the rest; with
    # the model a frame ahead, also the wait for the loop to finish the frame before)
    latency_s: deque = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))
    service_s: deque = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))

    @property
    def fps(self) -> float:
        return self.frames / self.wall_s if self.wall_s > 0 else 0.0

    def percentile_ms(self, q: float, which: str = "latency") -> float | None:
        values = self.latency_s if which == "latency" else self.service_s
        if not values:
            return None
        v = sorted(values)
        return 1000 * v[min(len(v) - 1, int(round(q / 100 * (len(v) - 1))))]


Sink = Callable[[FrameResult], "bool | None"]  # returns False to stop the run


class _Frames:
    """The reader's frames for the loop, one at a time: (frame, dropped since the last, read at, taken at,
    None); None when none came within ``timeout``; ``_END`` at the end; raises the source's error."""

    def __init__(self, reader: FrameReader):
        self.reader, self._last_dropped = reader, 0

    def get(self, timeout: float) -> tuple | None:
        frame = self.reader.get(timeout=timeout)
        if frame is None:
            return _END if self.reader.done else None
        dropped, self._last_dropped = self.reader.dropped - self._last_dropped, self.reader.dropped
        return frame, dropped, self.reader.last_read_t, time.perf_counter(), None

    def close(self) -> None:
        pass


_END = ("end",)


class _Raised(NamedTuple):
    """An error met in the model's thread, raised in the loop's in its turn."""

    error: BaseException


class _PosesAhead(_Frames):
    """The pose model ahead of the rest, in its own threads: with the model on every frame its poses
    depend on the frame alone (Pipeline.detect). The model's inference releases the GIL, so a frame's
    distances, tracking and outputs run while the model works on the next ones, and a file takes about
    the longer of the two per frame rather than their sum. One thread per instance of the model in
    ``Pipeline.models``, each on the next frame the reader has, at most two frames a thread ahead of the
    loop; frames, the source's error and the model's own come out in the reader's order; the model's
    result is the fifth field."""

    def __init__(self, reader: FrameReader, processor: Pipeline):
        super().__init__(reader)
        self._processor = processor
        self._reading = threading.Lock()  # one thread takes the reader's next frame at a time: numbered in order
        self._taken = 0  # frames (and the end, or an error) taken from the reader
        self._given = 0  # ... given to the loop
        self._ended = False  # the reader's end or an error met: nothing more is read
        self._ready: dict[int, object] = {}  # number -> item, until the loop takes it
        self._changed = threading.Condition()  # guards the counters, _ended and _ready
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._work, args=(model,), name=f"egodist-pose-{i}", daemon=True)
                         for i, model in enumerate(processor.models)]
        for t in self._threads:
            t.start()

    def _work(self, model) -> None:
        room = self._room
        while not self._stop.is_set():
            item, number = None, -1
            with self._reading:  # the check and the read together: a frame's number is its place in the reader
                with self._changed:
                    if self._ended:
                        return
                    free = room()
                if free:
                    try:
                        item = super().get(timeout=0.1)
                    except BaseException as exc:  # the source's: raised in the loop, in its turn
                        item = _Raised(exc)
                    if item is not None:
                        with self._changed:
                            number, self._taken = self._taken, self._taken + 1
                            self._ended = item is _END or isinstance(item, _Raised)
            if not free:
                with self._changed:
                    self._changed.wait_for(lambda: room() or self._stop.is_set(), timeout=0.1)
                continue
            if item is None:
                continue
            if not isinstance(item, _Raised) and item is not _END:
                try:
                    item = (*item[:4], self._processor.detect(item[0], model))
                except BaseException as exc:  # the model's: raised in the loop, in its turn, and no more read
                    item = _Raised(exc)
                    with self._changed:
                        self._ended = True
            with self._changed:
                self._ready[number] = item
                self._changed.notify_all()

    def _room(self) -> bool:
        """Fewer than two frames a thread read and not yet given to the loop (under ``_changed``)."""
        return self._taken - self._given < 2 * len(self._threads)

    def get(self, timeout: float) -> tuple | None:
        with self._changed:
            if not self._changed.wait_for(lambda: self._given in self._ready, timeout=timeout):
                return None
            item = self._ready.pop(self._given)
            self._given += 1
            self._changed.notify_all()
        if isinstance(item, _Raised):
            raise item.error
        return item  # type: ignore[return-value]

    def close(self) -> None:
        self._stop.set()
        with self._changed:
            self._changed.notify_all()
        for t in self._threads:
            t.join()  # at most the model's call on the frame each has


def run_stream(source, processor: Pipeline, sinks: list[Sink], *, stop: threading.Event | None = None,
               queue_size: int = 2, report: Callable[[str], None] = print, max_frames: int | None = None,
               progress=None, stats: RunStats | None = None) -> RunStats:
    """Process ``source`` until it ends, ``stop`` is set, a sink returns False or max_frames.
    ``stats``: the RunStats to fill (a caller that shows them while the run goes on), else a new one.
    With the pose model on every frame (no key frames) it runs ahead in its own threads, one for each
    of ``processor.models`` (``_PosesAhead``); the records are the same.

    Latency is measured from the moment the reader thread had the frame to the moment every sink
    returned. A source error (e.g. a stream that does not come back) ends the run with
    ``stats.error`` set; frames before it are all delivered."""
    stop = stop or threading.Event()
    stats = stats if stats is not None else RunStats()
    reader = FrameReader(source, maxsize=queue_size)
    frames: _Frames | None = None
    t_start = time.perf_counter()
    try:
        frames = _PosesAhead(reader, processor) if processor.keyframes is None else _Frames(reader)
        while not stop.is_set():
            try:
                item = frames.get(timeout=0.1)
            except SourceError as exc:
                stats.error = str(exc)
                report(f"egodist run: {exc}")
                break
            if item is None:
                continue
            if item is _END:
                break
            frame, dropped, t_ready, t_got, detected = item
            for e in frame.events:
                stats.events += 1
                report(f"egodist run: {e}")
            if dropped:
                stats.dropped += dropped
            fr = processor.process(frame, dropped, detected)
            go_on = True
            for sink in sinks:
                if sink(fr) is False:
                    go_on = False
            stats.frames += 1
            stats.people += len(fr.result.people)
            stats.with_distance += sum(p.depth_m is not None for p in fr.result.people)
            stats.pose_s += fr.pose_s
            t_done = time.perf_counter()
            stats.latency_s.append(t_done - t_ready)
            stats.service_s.append(t_done - t_got)
            if progress is not None:
                progress(stats, fr)
            if not go_on or (max_frames is not None and stats.frames >= max_frames):
                break
    except KeyboardInterrupt:
        stats.interrupted = True
    finally:
        stats.wall_s = time.perf_counter() - t_start
        if frames is not None:
            frames.close()
        reader.close()
        stats.dropped = reader.dropped
    if stop.is_set():
        stats.interrupted = True
    return stats
