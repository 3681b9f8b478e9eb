"""The pipeline's side of the web view: the newest record and the newest video frame, handed over
without ever making the pipeline wait.

The run's sink calls :meth:`WebPublisher.publish` once per frame with the frame's JSON Lines record
(the very dict the log writes) and a ``draw`` callable giving the annotated image (the drawing of
``--video-out``). ``publish`` only swaps references under a lock and, when someone listens, wakes
the server. The annotated image is drawn and JPEG-encoded on the encoder's own thread, only while a
browser shows the video, and only when the encoder has finished the last one. So a slow or paused
browser costs frames, not a queue; with no browser connected a frame costs a lock and a few counters.
(``draw`` runs after the sink has returned: the frame's result must not change after ``publish``,
and in ``egodist run`` and ``egodist ros`` nothing changes it.)
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

# The video's long side at most (pixels): a phone shows no more, and a 1080p frame would cost 4x the encoding.
MAX_SIDE = 960
JPEG_QUALITY = 80
FPS_WINDOW_S = 2.0  # the rates in the run state are over this window
# The video to the browsers, at most (frames a second): enough to watch people move; drawing (~2 ms, the
# anti-aliased drawing of --video-out) and encoding every frame of a 30 fps run would cost ~6% of the
# process's CPU on two cores (benchmarks/web.py, docs/web.md).
MAX_VIDEO_FPS = 10.0


class WebPublisher:
    """Newest record, newest JPEG and the run's counters, shared by the pipeline and the server threads.

    Args:
        command: "run" or "ros" (shown on the page).
        source: what the frames come from (a file, camera, stream URL with its password masked, topic).
        max_video_fps: draw and encode at most this many frames a second for the browsers (None or 0: every
            frame the encoder can take).
    """

    def __init__(self, command: str, source: str, *, max_video_fps: float | None = MAX_VIDEO_FPS,
                 jpeg_quality: int = JPEG_QUALITY, max_side: int = MAX_SIDE):
        self.command, self.source = command, source
        self.max_video_fps = max_video_fps
        self._lock = threading.Lock()
        self.record: dict[str, Any] | None = None
        self.seq = 0  # records published so far (the record's generation)
        self.jpeg: bytes | None = None
        self.jpeg_seq = 0
        self.frames_drawn = 0  # annotated images drawn for the browsers (0 while nobody watches)
        self.dropped = 0
        self.latency_s: float | None = None
        self.ended = False
        self.video_error: str | None = None  # the last frame that could not be drawn, why (in the run state)
        self.video_viewers = 0  # set by the server (MJPEG clients)
        self.stream_listeners = 0  # set by the server (SSE clients)
        # the server's thread-safe wake-up: "state" (a new record), "video" (a new JPEG) or "all"
        self.on_change: Callable[[str], None] | None = None
        self._times: deque[tuple[float, int]] = deque(maxlen=4096)  # (monotonic time, dropped before it)
        self._last_draw = -1e9
        self._t0 = time.monotonic()
        self._cpu_last = (self._t0, _cpu_s())
        self._encoder = _Encoder(self, jpeg_quality, max_side)

    # -- the pipeline's thread
    def publish(self, record: dict[str, Any], draw: Callable[[], np.ndarray] | None = None,
                latency_s: float | None = None) -> None:
        """One frame's record (not copied: nobody changes it after this), and ``draw`` for its annotated
        image, called on the encoder's thread only when a browser shows the video and the encoder is free."""
        now = time.monotonic()
        dropped = int(record.get("dropped") or 0)
        with self._lock:
            self.record = record
            self.seq += 1
            self.dropped += dropped
            self.latency_s = latency_s
            self._times.append((now, dropped))
            watched = self.video_viewers > 0
            listened = self.stream_listeners > 0
        if watched and draw is not None and self._video_due(now) and self._encoder.idle():
            self._last_draw = now
            self.frames_drawn += 1
            self._encoder.submit(draw, self.seq)
        if listened:
            self._wake("state")

    def _video_due(self, now: float) -> bool:
        return not self.max_video_fps or now - self._last_draw >= 1.0 / self.max_video_fps

    def close(self) -> None:
        """The run ended: the page is told so; the encoder thread stops."""
        with self._lock:
            self.ended = True
        self._encoder.stop()
        self._wake("all")

    def _wake(self, what: str) -> None:
        cb = self.on_change
        if cb is not None:
            cb(what)

    def _jpeg_ready(self, data: bytes, seq: int) -> None:
        with self._lock:
            self.jpeg, self.jpeg_seq = data, seq
        self._wake("video")

    # -- the server's thread
    def latest(self) -> tuple[int, dict[str, Any] | None]:
        with self._lock:
            return self.seq, self.record

    def latest_jpeg(self) -> tuple[int, bytes | None]:
        with self._lock:
            return self.jpeg_seq, self.jpeg

    def viewers(self, *, video: int = 0, stream: int = 0) -> None:
        """The server counts its clients in (+1) and out (-1)."""
        with self._lock:
            self.video_viewers += video
            self.stream_listeners += stream

    def run_state(self) -> dict[str, Any]:
        """The run's state for the page. Called on the server's thread about once a second: the CPU share
        is since the last call, and the server's own CPU is that thread's."""
        now = time.monotonic()
        cpu = _cpu_s()
        server_cpu = time.clock_gettime(time.CLOCK_THREAD_CPUTIME_ID)
        t_last, cpu_last = self._cpu_last
        self._cpu_last = (now, cpu)
        with self._lock:
            window = [(t, d) for t, d in self._times if t >= now - FPS_WINDOW_S]
            span = min(FPS_WINDOW_S, now - self._t0)
            state = {
                "command": self.command, "source": self.source, "frames": self.seq, "dropped": self.dropped,
                "fps_processed": _r(len(window) / span) if span > 0 else None,
                "fps_in": _r((len(window) + sum(d for _, d in window)) / span) if span > 0 else None,
                "latency_ms": None if self.latency_s is None else round(1000 * self.latency_s, 1),
                "cpu_percent": _r(100 * (cpu - cpu_last) / (now - t_last)) if now > t_last else None,
                "cpu_cores": os.cpu_count(), "uptime_s": round(now - self._t0, 1),
                "viewers": {"video": self.video_viewers, "stream": self.stream_listeners},
                "video_frames": self.frames_drawn, "video_error": self.video_error, "ended": self.ended,
                # what the view itself has cost (CPU s since the start): the server's thread, the video's
                "web_cpu_s": {"server": round(server_cpu, 3), "video": round(self._encoder.cpu_s, 3)},
            }
        return state


def _r(v: float) -> float:
    return round(float(v), 1)


def _cpu_s() -> float:
    t = os.times()
    return t.user + t.system  # this process, every thread: the pipeline, the reader, the server


class _Encoder:
    """One thread drawing the newest annotated image and turning it into a JPEG; busy = the frame is skipped."""

    def __init__(self, owner: WebPublisher, quality: int, max_side: int):
        self.owner, self.quality, self.max_side = owner, quality, max_side
        self._cv = threading.Condition()
        self._job: tuple[Callable[[], np.ndarray], int] | None = None
        self._busy = False
        self._stop = False
        self._thread: threading.Thread | None = None
        self.cpu_s = 0.0  # this thread's CPU time so far (drawing and encoding)

    def idle(self) -> bool:
        with self._cv:
            return not self._busy and self._job is None

    def submit(self, draw: Callable[[], np.ndarray], seq: int) -> None:
        with self._cv:
            if self._thread is None:  # started at the first viewer: a run nobody watches has no such thread
                self._thread = threading.Thread(target=self._run, name="egodist-web-jpeg", daemon=True)
                self._thread.start()
            self._job = (draw, seq)
            self._cv.notify()

    def stop(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        if self._thread is not None:
            self._thread.join(timeout=5)

    def _run(self) -> None:
        import cv2

        while True:
            with self._cv:
                while self._job is None and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                assert self._job is not None
                (draw, seq), self._job = self._job, None
                self._busy = True
            try:
                image = draw()
                h, w = image.shape[:2]
                if max(h, w) > self.max_side:
                    s = self.max_side / max(h, w)
                    image = cv2.resize(image, (round(w * s), round(h * s)), interpolation=cv2.INTER_AREA)
                ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.quality])
                if ok:
                    self.owner._jpeg_ready(buf.tobytes(), seq)
            except Exception as exc:  # noqa: BLE001 - a frame that cannot be drawn costs that frame, not the run
                self.owner.video_error = f"{type(exc).__name__}: {exc}"
            finally:
                self.cpu_s = time.clock_gettime(time.CLOCK_THREAD_CPUTIME_ID)
                with self._cv:
                    self._busy = False
