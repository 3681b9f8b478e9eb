"""What an RGB-D source yields before it becomes a stream ``Frame``.

An RGB-D source is an iterable of ``FrameRef`` (a timestamp and a name, with the decoding deferred
to ``load()`` so that frames the sampler passes over are never decoded) and ``Skip`` (something
in the source that could not be used, for example a bag message that does not deserialize).
``load()`` returns an ``RGBDFrame`` (the decoded colour + registered depth pair that
``egodist collect`` measures; ``sources.rgbd.stream`` turns it into a ``sources.base.Frame`` for
``egodist run``) or raises ``FrameError``: that frame is counted, named and passed over.
``sources.base.SourceError`` is for problems that stop the whole run (no such file, no depth
topic, colour and depth of different sizes).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from egodist.errors import EgodistError
from egodist.sources.base import Intrinsics, SourceError

if TYPE_CHECKING:
    from egodist.camera.extrinsics import CameraPose


class FrameError(EgodistError, ValueError):
    """One frame cannot be used. ``kind`` is a short label counted in the summary."""

    def __init__(self, message: str, kind: str = "corrupt"):
        super().__init__(message)
        self.kind = kind


@dataclass
class RGBDFrame:
    """One colour image and the depth image aligned (registered) to it.

    ``depth_m`` is float32 metres, same height and width as ``color_bgr``; 0 or NaN = no reading;
    None when the source was opened without depth (``egodist run`` on a colour-only bag)."""

    timestamp: float
    name: str
    color_bgr: np.ndarray
    depth_m: np.ndarray | None
    intrinsics: Intrinsics | None = None
    header: tuple[int, int, str] | None = None  # a ROS image's own header: (stamp sec, nanosec, frame_id)
    camera_pose: CameraPose | None = None  # the camera's pitch and height from the recording's TF


@dataclass(frozen=True)
class FrameRef:
    timestamp: float
    name: str
    load: Callable[[], RGBDFrame]


@dataclass(frozen=True)
class Skip:
    """Something in the source that was not usable, found while reading it."""

    name: str
    reason: str
    kind: str = "corrupt"


def check_frame(frame: RGBDFrame) -> RGBDFrame:
    """Refuse colour and depth images of different sizes: depth must be registered to colour.

    Raises SourceError (the whole recording is then unusable, not one frame)."""
    if frame.depth_m is None:
        return frame
    ch, cw = frame.color_bgr.shape[:2]
    dh, dw = frame.depth_m.shape[:2]
    if (ch, cw) != (dh, dw):
        raise SourceError(
            f"{frame.name}: colour is {cw}x{ch} but depth is {dw}x{dh}: the depth image is not "
            "aligned (registered) to the colour image. Record the depth registered to colour "
            "(RealSense: the aligned_depth_to_color topic or rs.align; OpenNI2/Xtion: depth "
            "registration on) and collect from that."
        )
    if frame.depth_m.ndim != 2:
        raise FrameError(f"{frame.name}: depth image has {frame.depth_m.shape[2]} channels, expected 1")
    return frame
