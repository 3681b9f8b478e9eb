"""A reader thread that decodes frames while the model runs.

Live sources drop the oldest waiting frame when the consumer falls behind (bounded latency, drops
counted; a dropped frame's events go on with the frame after it); files block the reader instead
(every frame processed). Errors raised by the source are handed to the consumer in order, after the
frames read before them.
"""

from __future__ import annotations

import threading
import time
from collections import deque

from egodist.sources.base import Frame

_END = object()


class FrameReader:
    """Iterate frames from ``source`` read on a background thread.

    Args:
        source: an iterable of Frame (see egodist.sources.video).
        maxsize: frames waiting at most; 1-2 keeps a live stream's latency to about a frame.
        drop: drop the oldest waiting frame when full (default: the source's ``live`` flag).
    """

    def __init__(self, source, maxsize: int = 2, drop: bool | None = None):
        self.source = source
        self.maxsize = max(1, maxsize)
        self.drop = bool(getattr(source, "live", False)) if drop is None else drop
        self.dropped = 0
        self.last_read_t = 0.0  # perf_counter() when the frame last returned by get() was read
        self._q: deque = deque()
        self._cv = threading.Condition()
        self._stop = False
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="egodist-reader", daemon=True)
        self._thread.start()

    def _put(self, item) -> bool:
        with self._cv:
            while not self.drop and len(self._q) >= self.maxsize and not self._stop and item is not _END:
                self._cv.wait(0.1)
            if self._stop and item is not _END:
                return False
            if self.drop and item is not _END and len(self._q) >= self.maxsize:
                old, _ = self._q.popleft()
                self.dropped += 1
                if old.events:  # what happened before the dropped frame (a reconnect) is said with the next
                    heir = (self._q[0] if self._q else item)[0]
                    heir.events = (*old.events, *heir.events)
            self._q.append(item)
            self._cv.notify_all()
            return True

    def _run(self) -> None:
        try:
            for frame in self.source:
                if not self._put((frame, time.perf_counter())):
                    break
        except BaseException as exc:  # handed to the consumer, raised there
            self._error = exc
        finally:
            self._put(_END)

    def get(self, timeout: float | None = None) -> Frame | None:
        """The next frame; None at the end or after ``timeout`` s (check ``done``); raises the source's error."""
        with self._cv:
            if not self._q:
                self._cv.wait_for(lambda: bool(self._q), timeout)
            if not self._q:
                return None
            item = self._q[0]
            if item is _END:
                if self._error is not None:
                    err, self._error = self._error, None
                    raise err
                return None
            self._q.popleft()
            self._cv.notify_all()
            frame, self.last_read_t = item
            return frame

    @property
    def done(self) -> bool:
        with self._cv:
            return bool(self._q) and self._q[0] is _END and self._error is None

    def __iter__(self):
        while True:
            f = self.get()
            if f is None:
                return
            yield f

    def close(self) -> None:
        """Stop reading and release the source (safe to call twice)."""
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        stop = getattr(self.source, "stop", None)
        if stop:
            stop()
        self._thread.join(timeout=5)
        close = getattr(self.source, "close", None)
        if close and not self._thread.is_alive():
            close()
