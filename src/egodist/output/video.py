"""Outputs of a stream run that show it: an annotated mp4 and a live window (the JSON Lines log is
output.writers.JsonlLog).

The mp4 is written to a temporary file beside the target and renamed on close, so the
target is always a finalised, playable file (an mp4 without its index at the end is not).
"""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

import cv2
import numpy as np

from egodist.errors import OutputError
from egodist.output.annotate import annotate
from egodist.results import ImageResult
from egodist.safe_output import check_output, new_temp, output_error, publish

__all__ = ["VideoOut", "LiveWindow", "draw_frame", "display_available"]


class VideoOut:
    """Annotated frames to an mp4 ('mp4v', OpenCV's always-available MPEG-4 Part 2 encoder).

    Opens on the first frame (size known then); OutputError if OpenCV cannot write it."""

    def __init__(self, path: str | os.PathLike, fps: float, inputs=()):
        check_output(path, "--video-out", inputs=inputs)
        self.path = Path(path)
        self.fps = fps if fps and fps > 0 else 30.0
        self._vw: cv2.VideoWriter | None = None
        self._tmp: str | None = None
        self.frames = 0

    def write(self, image_bgr: np.ndarray) -> None:
        if self._vw is None:
            h, w = image_bgr.shape[:2]
            # the temporary file keeps the .mp4 ending: OpenCV picks the container from it
            self._tmp = new_temp(self.path, suffix=".tmp" + (self.path.suffix or ".mp4"))
            vw = self._vw = cv2.VideoWriter(self._tmp, cv2.VideoWriter.fourcc(*"mp4v"), self.fps, (w, h))
            if not vw.isOpened():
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
        """Finalise and publish the video (ok), or throw the temporary file away. OutputError when
        the finished file is not a playable video (OpenCV's writer does not report a full disk)."""
        if self._vw is not None:
            self._vw.release()
            self._vw = None
        if self._tmp is None:
            return
        tmp, self._tmp = self._tmp, None
        try:
            if ok and self.frames:
                problem = _unplayable(tmp, self.frames)
                if problem:
                    raise OutputError(f"{self.path}: the annotated video could not be written whole ({problem}); "
                                      f"nothing was published")
                publish(tmp, self.path, "--video-out")
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)


def _unplayable(path: str, frames: int) -> str | None:
    """Why the video at ``path`` cannot be played back, or None."""
    try:
        size = os.path.getsize(path)
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError as exc:
        return output_error(path, exc).args[0].split(": ", 1)[1]
    if size == 0:
        return "empty file: disk full?"
    cap = cv2.VideoCapture(path)
    try:
        if not cap.isOpened():
            return "OpenCV cannot open the finished file: disk full?"
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        if n < frames:
            return f"{n} of {frames} frames in the finished file: disk full?"
    finally:
        cap.release()
    return None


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
    # people are named by track id, as in the log's track_id and the scene's ids; "new" before a track has one
    tracked = any(tid is not None for tid in fr.track_ids)
    names = [f"#{tid}" if tid is not None else "new" for tid in fr.track_ids] if tracked else None
    img = annotate(fr.frame.image_bgr, view, min_score, names)
    scale = max(img.shape[:2]) / 640
    _text(img, f"frame {fr.frame.index}  t={fr.frame.timestamp_s:.2f}s", (6, img.shape[0] - 8 - int(16 * scale)),
          0.5 * scale)  # above the camera line
    return img


def _text(img, text, org, fs) -> None:
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (0, 0, 0), 4, cv2.LINE_AA)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (255, 255, 255), 1, cv2.LINE_AA)
