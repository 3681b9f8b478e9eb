"""RGB-D recordings and cameras (the sources of ``egodist collect``) as a stream for ``egodist run``.

The colour image is the frame; the aligned depth image rides along in ``Frame.depth_m`` (float32
metres; None for a bag of colour alone) and the source's intrinsics, when it has them, in
``Frame.intrinsics``. ``egodist run`` then reports the depth sensor's reading at each person's
torso point beside the RGB estimate, and uses the source's intrinsics when no camera is given.
"""

from __future__ import annotations

from collections.abc import Iterator

from egodist.camera.extrinsics import DEFAULT_BASE_FRAME
from egodist.sources.base import Frame, Intrinsics
from egodist.sources.rgbd.frames import FrameError, Skip
from egodist.sources.rgbd.open import open_rgbd

NOMINAL_FPS = 30.0  # frame times for recordings whose files carry none


class RGBDStream:
    """Frames of an RGB-D source; unusable frames become events on the next frame, as in a video."""

    def __init__(self, spec: str, *, sample_fps: float | None = None, base_frame: str = DEFAULT_BASE_FRAME):
        self.source = open_rgbd(spec, require_depth=False, base_frame=base_frame)
        self.live = bool(getattr(self.source, "live", False))
        self.name = getattr(self.source, "name", spec)
        self.fps = float(getattr(self.source, "fps", None) or NOMINAL_FPS)
        self.sample_fps = sample_fps
        self.total = getattr(self.source, "total", None)

    @property
    def intrinsics(self) -> Intrinsics | None:
        """The colour camera's intrinsics as far as the source knows them yet (a bag: from the
        start; a RealSense: once it runs)."""
        return getattr(self.source, "intrinsics", None)

    def __iter__(self) -> Iterator[Frame]:
        events: list[str] = []
        told_tf = False
        t0 = None
        next_keep = 0.0
        step = 1.0 / self.sample_fps if self.sample_fps else 0.0
        for i, item in enumerate(self.source):
            if isinstance(item, Skip):
                events.append(f"{item.name}: {item.reason}; skipped")
                continue
            t = item.timestamp if item.timestamp is not None else i / self.fps
            t0 = t if t0 is None else t0
            if t - t0 + 1e-9 < next_keep:
                continue  # sampled out (--fps): never decoded
            next_keep = (t - t0) + step  # from the frame kept: no burst after a gap in the recording
            try:
                rgbd = item.load()
            except FrameError as exc:
                events.append(f"{exc}; skipped")
                continue
            note = getattr(self.source, "tf_note", None)
            if note is not None and not told_tf:
                events.append(note)  # said once: the recording's TF does not place this camera
                told_tf = True
            yield Frame(i, t - t0, rgbd.color_bgr, rgbd.name, tuple(events), source_time_s=item.timestamp,
                        depth_m=rgbd.depth_m, intrinsics=rgbd.intrinsics, camera_pose=rgbd.camera_pose,
                        extra={"ros_header": rgbd.header} if rgbd.header is not None else {})
            events = []

    def stop(self) -> None:
        stop = getattr(self.source, "stop", None)
        if stop:
            stop()

    def close(self) -> None:
        close = getattr(self.source, "close", None)
        if close:
            close()
