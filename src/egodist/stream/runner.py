"""The stream loop: reader thread -> Pipeline -> sinks, until the source ends or ``stop`` is set."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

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
    # read -> written (includes waiting in the queue), and dequeued -> written (processing only)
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


def run_stream(source, processor: Pipeline, sinks: list[Sink], *, stop: threading.Event | None = None,
               queue_size: int = 2, report: Callable[[str], None] = print, max_frames: int | None = None,
               progress=None, stats: RunStats | None = None) -> RunStats:
    """Process ``source`` until it ends, ``stop`` is set, a sink returns False or max_frames.
    ``stats``: the RunStats to fill (a caller that shows them while the run goes on), else a new one.

    Latency is measured from the moment the reader thread had the frame to the moment every sink
    returned. A source error (e.g. a stream that does not come back) ends the run with
    ``stats.error`` set; frames before it are all delivered."""
    stop = stop or threading.Event()
    stats = stats if stats is not None else RunStats()
    reader = FrameReader(source, maxsize=queue_size)
    last_dropped = 0
    t_start = time.perf_counter()
    try:
        while not stop.is_set():
            try:
                frame = reader.get(timeout=0.1)
            except SourceError as exc:
                stats.error = str(exc)
                report(f"egodist run: {exc}")
                break
            if frame is None:
                if reader.done:
                    break
                continue
            t_ready, t_got = reader.last_read_t, time.perf_counter()
            dropped, last_dropped = reader.dropped - last_dropped, reader.dropped
            for e in frame.events:
                stats.events += 1
                report(f"egodist run: {e}")
            if dropped:
                stats.dropped += dropped
            fr = processor.process(frame, dropped)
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
        reader.close()
        stats.dropped = reader.dropped
    if stop.is_set():
        stats.interrupted = True
    return stats
