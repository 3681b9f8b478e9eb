"""Outputs of a stream run: a JSON Lines log, an annotated mp4, a live window.

The log is written and flushed line by line (a crash or Ctrl-C leaves every finished frame
readable). The mp4 is written to a temporary file beside the target and renamed on close, so the
target is always a finalised, playable file (an mp4 without its index at the end is not).
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from egodist.atomic import FILE_MODE
from egodist.output.annotate import annotate
from egodist.results import ImageResult


class OutputError(RuntimeError):
    pass


class JsonlLog:
    """One JSON object per line, flushed per line. ``path`` None = stdout."""

    def __init__(self, path: str | os.PathLike | None, append: bool = False):
        self.path = None if path is None else Path(path)
        if self.path is None:
            self._fh = sys.stdout
        else:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                if append:
                    _cut_torn_line(self.path)
                self._fh = open(self.path, "a" if append else "w", encoding="utf-8")
            except OSError as exc:
                raise OutputError(f"{self.path}: cannot write ({exc.strerror})") from None

    def write(self, record: dict) -> None:
        try:
            self._fh.write(json.dumps(record, ensure_ascii=False, allow_nan=False) + "\n")
            self._fh.flush()
        except BrokenPipeError:
            if self.path is not None:
                raise
            # stdout's reader went away (| head): stop quietly, as Python's docs advise
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            raise OutputError("stdout was closed by the reader; stopping") from None

    def close(self) -> None:
        if self.path is not None and not self._fh.closed:
            self._fh.flush()
            os.fsync(self._fh.fileno())
            self._fh.close()


def _cut_torn_line(path: Path) -> None:
    """Drop an unfinished last line left by a killed run, so appending continues a valid log."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as fh:
        data = fh.read()
        if not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)


class VideoOut:
    """Annotated frames to an mp4 ('mp4v', OpenCV's always-available MPEG-4 Part 2 encoder).

    Opens on the first frame (size known then); OutputError if OpenCV cannot write it."""

    def __init__(self, path: str | os.PathLike, fps: float):
        self.path = Path(path)
        self.fps = fps if fps and fps > 0 else 30.0
        self._vw = None
        self._tmp: str | None = None
        self.frames = 0

    def write(self, image_bgr: np.ndarray) -> None:
        if self._vw is None:
            h, w = image_bgr.shape[:2]
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=self.path.suffix or ".mp4",
                                                 dir=self.path.parent)
            except OSError as exc:
                raise OutputError(f"{self.path}: cannot write ({exc.strerror})") from None
            os.close(fd)
            os.chmod(self._tmp, FILE_MODE)
            self._vw = cv2.VideoWriter(self._tmp, cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self._vw.isOpened():
                self.close(ok=False)
                raise OutputError(f"{self.path}: OpenCV cannot write an mp4v video here (codec or path)")
            self._size = (w, h)
        if image_bgr.shape[1::-1] != self._size:
            # OpenCV's writer silently drops frames of another size (an image folder of mixed sizes,
            # a stream that comes back at another resolution): fit them to the video's size.
            image_bgr = cv2.resize(image_bgr, self._size, interpolation=cv2.INTER_AREA)
        self._vw.write(image_bgr)
        self.frames += 1

    def close(self, ok: bool = True) -> None:
        if self._vw is not None:
            self._vw.release()
            self._vw = None
        if self._tmp is not None:
            tmp, self._tmp = self._tmp, None
            if ok and self.frames:
                os.replace(tmp, self.path)
            else:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(tmp)


def display_available() -> str | None:
    """None if a live window can open here, else the reason."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (DISPLAY and WAYLAND_DISPLAY are not set); use --video-out to save the annotated video"
    info = cv2.getBuildInformation()
    gui = [line for line in info.splitlines() if line.strip().startswith("GUI:")]
    if gui and gui[0].split(":", 1)[1].strip().upper() in ("NONE", "NO", ""):
        return "this OpenCV build has no GUI (opencv-python-headless?); install opencv-python, or use --video-out"
    return None


class LiveWindow:
    """cv2.imshow window; ``show`` returns False when the user pressed q or Esc or closed it."""

    title = "egodist"

    def __init__(self):
        reason = display_available()
        if reason:
            raise OutputError(f"--show: {reason}")
        try:
            cv2.namedWindow(self.title, cv2.WINDOW_NORMAL)
        except cv2.error as exc:
            raise OutputError(f"--show: cannot open a window ({exc.err})") from None

    def show(self, image_bgr: np.ndarray) -> bool:
        cv2.imshow(self.title, image_bgr)
        key = cv2.waitKey(1) & 0xFF
        if key in (ord("q"), 27):
            return False
        try:
            return cv2.getWindowProperty(self.title, cv2.WND_PROP_VISIBLE) >= 1
        except cv2.error:
            return False

    def close(self) -> None:
        with contextlib.suppress(cv2.error):
            cv2.destroyWindow(self.title)


def draw_frame(fr, min_score: float = 0.2) -> np.ndarray:
    """The frame annotated with smoothed distances, track ids and the frame time."""
    r = fr.result
    view = ImageResult(r.path, r.width, r.height, fr.display_people(), r.camera, r.backend, r.error)
    img = annotate(fr.frame.image_bgr, view, min_score)
    scale = max(img.shape[:2]) / 640
    for p, tid in zip(r.people, fr.track_ids):
        if tid is None or p.box is None:
            continue
        org = (int(p.box[0]) + 4, int(p.box[1]) + int(20 * scale))  # inside the box's top edge
        _text(img, f"id {tid}", org, 0.6 * scale)
    _text(img, f"frame {fr.frame.index}  t={fr.frame.timestamp_s:.2f}s", (6, img.shape[0] - 8), 0.5 * scale)
    return img


def _text(img, text, org, fs) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (0, 0, 0), 4, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (255, 255, 255), 1, cv2.LINE_AA)
