"""SOURCE argument -> RGB-D source: a ROS bag, a folder of colour + depth images, or a device.

``rgbd_kind`` is the one test of whether an argument names an RGB-D source; ``egodist run``'s
``sources.open.open_source`` and ``egodist collect`` both go through it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from egodist.camera.extrinsics import DEFAULT_BASE_FRAME
from egodist.sources.base import SourceError

DEVICES = "realsense[:SERIAL], openni2[:INDEX] (alias xtion)"
RGBDKind = Literal["bag", "folder", "realsense", "openni2"]
DEVICE_KINDS: dict[str, RGBDKind] = {"realsense": "realsense", "openni2": "openni2", "xtion": "openni2"}


def rgbd_kind(spec: str) -> RGBDKind | None:
    """What RGB-D source SOURCE names, or None (a video, an image folder, a missing path). An
    existing path wins over a device name."""
    from egodist.sources.rgbd.bag import is_bag
    from egodist.sources.rgbd.folder import folder_layout

    path = Path(spec)
    if path.exists():
        if is_bag(path):
            return "bag"
        if path.is_dir() and folder_layout(path) is not None:
            return "folder"
        return None
    return DEVICE_KINDS.get(spec.partition(":")[0].lower())


def open_rgbd(
    spec: str,
    *,
    depth_scale: float | None = None,
    tolerance: float = 0.02,
    fps: float | None = None,
    color_topic: str | None = None,
    depth_topic: str | None = None,
    size: tuple[int, int] = (640, 480),
    duration: float | None = None,
    require_depth: bool = True,
    base_frame: str = DEFAULT_BASE_FRAME,
):
    """The RGB-D source SOURCE names (an iterable of FrameRef and Skip, see ``sources.rgbd.frames``).

    ``require_depth=False`` (``egodist run``): a bag with a colour topic and no depth topic is
    accepted, its frames then have no depth. ``base_frame``: the robot's frame a bag's TF places the
    camera in (its pitch and height). SourceError naming SOURCE when it is none of these."""
    kind = rgbd_kind(spec)
    path = Path(spec)
    if kind == "bag":
        from egodist.sources.rgbd.bag import BagSource

        return BagSource(path, color_topic=color_topic, depth_topic=depth_topic, depth_scale=depth_scale,
                         tolerance=tolerance, require_depth=require_depth, base_frame=base_frame)
    if kind == "folder" or path.is_dir():  # a folder of no known layout: FolderSource says which it accepts
        from egodist.sources.rgbd.folder import FolderSource

        return FolderSource(path, depth_scale=depth_scale, tolerance=tolerance, fps=fps)
    if path.exists():
        raise SourceError(f"{path}: not a folder of RGB-D images or a ROS bag (.bag, or a ROS 2 bag folder)")
    arg = spec.partition(":")[2]
    if kind == "realsense":
        from egodist.sources.rgbd.devices import RealSenseSource

        return RealSenseSource(arg or None, size=size, fps=int(fps or 30), duration=duration)
    if kind == "openni2":
        from egodist.sources.rgbd.devices import OpenNI2Source

        try:
            index = int(arg or 0)
        except ValueError:
            raise SourceError(f"{spec}: the OpenNI2 device index must be a number") from None
        return OpenNI2Source(index, duration=duration)
    raise SourceError(f"{spec}: no such file or folder, and not a camera ({DEVICES})")
