"""SOURCE argument -> frame source: camera index, stream URL, RGB-D recording or device, image
folder or file, video file."""

from __future__ import annotations

import os
import re
from pathlib import Path

from egodist.camera.extrinsics import DEFAULT_BASE_FRAME
from egodist.sources.base import Source
from egodist.sources.images import IMAGE_SUFFIXES
from egodist.sources.rgbd.open import rgbd_kind
from egodist.sources.rgbd.stream import RGBDStream
from egodist.sources.video import ImageFolder, LiveCapture, VideoFile


def open_source(spec: str | os.PathLike | int, *, sample_fps: float | None = None, folder_fps: float = 30.0,
                open_timeout_s: float = 10.0, read_timeout_s: float = 5.0, give_up_s: float | None = 60.0,
                base_frame: str = DEFAULT_BASE_FRAME) -> Source:
    """The source a command-line argument names: digits = camera index, scheme:// = stream URL,
    an RGB-D recording or device (ROS bag, TUM RGB-D or colour+depth folder, realsense, openni2) =
    its colour frames with the depth alongside (and a bag's camera pose in ``base_frame`` from its
    TF), other folder or image file = image folder, anything else = video file."""
    text = str(spec)
    if isinstance(spec, int) or text.isdigit():
        return LiveCapture(int(text), open_timeout_s, read_timeout_s, give_up_s)
    if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*://", text):
        if text.startswith("file://"):
            return VideoFile(text[7:], sample_fps)
        return LiveCapture(text, open_timeout_s, read_timeout_s, give_up_s)
    if rgbd_kind(text) is not None:
        return RGBDStream(text, sample_fps=sample_fps, base_frame=base_frame)
    p = Path(text)
    if p.is_dir() or p.suffix.lower() in IMAGE_SUFFIXES:
        return ImageFolder([p], fps=folder_fps, sample_fps=sample_fps, name=text)
    return VideoFile(p, sample_fps)
