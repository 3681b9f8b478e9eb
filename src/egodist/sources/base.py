"""What every frame source gives: ``Frame`` objects, and ``SourceError`` when it cannot go on.

A source (``Source``) is an iterable of Frame with ``name`` and ``live`` attributes, and optionally
``fps``, ``total``, ``stop()`` and ``close()``: video files, image folders, cameras and streams
(``sources.video``), RGB-D recordings and devices (``sources.rgbd``). ``sources.open.open_source``
picks one from a command-line argument.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from egodist.camera import CameraModel, Distortion
from egodist.errors import EgodistError

if TYPE_CHECKING:
    from egodist.camera.extrinsics import CameraPose


class SourceError(EgodistError, RuntimeError):
    """A source that cannot be opened or read any more; ``str()`` names it and says why."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a source's colour image, in pixels (from a bag's CameraInfo, a RealSense,
    TUM RGB-D's published calibration). ``distortion``: the lens distortion, when the source knows
    it; ``origin``: where they came from, as the outputs' camera.source says it ("bag:/topic",
    "tum:freiburg1", "realsense", "openni2")."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: Distortion | None = None
    origin: str | None = None

    def to_camera(self, origin: str | None = None) -> CameraModel:
        """These intrinsics as the camera: k = fx * L (the pinhole model, no fitted profile), with the
        lens distortion; ``origin`` (else the source's own, else "source") names it in the records."""
        cam = CameraModel.from_intrinsics(self.fx, self.width, self.height, fy=self.fy, cx=self.cx, cy=self.cy)
        return replace(cam, distortion=self.distortion, origin=origin or self.origin or "source")

    def to_dict(self) -> dict:
        d: dict[str, Any] = {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                             "width": self.width, "height": self.height}
        if self.distortion is not None:
            d["distortion"] = {"model": self.distortion.model, "coeffs": list(self.distortion.coeffs)}
        return d


@dataclass
class Frame:
    """One image of a stream.

    index: position in the source (0-based; gaps mean frames were skipped, sampled out or dropped).
    timestamp_s: seconds since the source started (file: media time; live: arrival time).
    image_bgr: uint8 BGR (OpenCV's convention).
    name: a per-frame name where there is one (the file of an image folder).
    events: what happened between the previous frame and this one (skipped frames, reconnects).
    extra: anything a source wants to hand to the sinks with the frame; passed along untouched.
    source_time_s: the source's own clock for this frame, to line the log up with other records:
        a video file's media position (s), a live source's capture time (Unix epoch s), an image
        file's modification time (epoch s), an RGB-D recording's message stamp; None if unknown.
    depth_m: an RGB-D source's depth image registered to ``image_bgr`` (float32 metres, 0 or NaN =
        no reading); None for colour-only sources and RGB-D recordings without depth.
    intrinsics: the colour camera's intrinsics at this image's size, when the source knows them.
    camera_pose: the camera's pitch, roll and height on the robot at this image, when the source
        knows them (a ROS bag's or the ROS node's TF; egodist.camera.extrinsics).
    """

    index: int
    timestamp_s: float
    image_bgr: np.ndarray
    name: str | None = None
    events: tuple[str, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    source_time_s: float | None = None
    depth_m: np.ndarray | None = None
    intrinsics: Intrinsics | None = None
    camera_pose: CameraPose | None = None


@runtime_checkable
class Source(Protocol):
    """A stream of frames. Optional: ``fps`` (nominal rate), ``total`` (frame count, None when
    unknown), ``stop()`` (ask a live reader to end; called from another thread) and ``close()``."""

    name: str
    live: bool

    def __iter__(self) -> Iterator[Frame]: ...
