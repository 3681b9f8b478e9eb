"""ROS 1 (.bag) and ROS 2 (folder with metadata.yaml; sqlite3 or mcap) recordings, read with the
pure-Python ``rosbags`` library (the ``bags`` extra): no ROS installation needed.

Colour: sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8, mono16) or sensor_msgs/CompressedImage
(JPEG/PNG). Depth: sensor_msgs/Image 16UC1 / mono16 (millimetres, REP 118) or 32FC1 (metres),
aligned to the colour image. Colour and depth are paired by nearest header stamp; intrinsics come
from the colour stream's sensor_msgs/CameraInfo (its first message, read when the bag is opened).
Depth is needed by ``egodist collect``; ``egodist run`` also reads a bag of colour alone.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from functools import partial
from pathlib import Path

import cv2
import numpy as np

from egodist.camera import CameraError, Distortion
from egodist.camera.extrinsics import (
    DEFAULT_BASE_FRAME,
    TF_MESSAGE,
    CameraPose,
    TransformError,
    TransformTree,
    camera_pose,
)
from egodist.sources.base import Intrinsics, SourceError
from egodist.sources.images import _truncation, to_bgr8
from egodist.sources.rgbd.depth import depth_from_raw
from egodist.sources.rgbd.frames import FrameError, FrameRef, RGBDFrame, Skip, check_frame
from egodist.sources.rgbd.timing import pair_streams

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
DEPTH_ENCODINGS = {"16UC1", "mono16", "32FC1"}
# encoding -> (dtype, channels)
ENCODINGS = {
    "rgb8": (np.uint8, 3), "bgr8": (np.uint8, 3), "rgba8": (np.uint8, 4), "bgra8": (np.uint8, 4),
    "mono8": (np.uint8, 1), "8UC1": (np.uint8, 1), "8UC3": (np.uint8, 3),
    "mono16": (np.uint16, 1), "16UC1": (np.uint16, 1), "32FC1": (np.float32, 1),
}


def _rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise SourceError(
            "reading ROS bags needs the rosbags library: pip install 'egodist[bags]'  (or: pip install rosbags)"
        ) from None
    return AnyReader, Stores, get_typestore


def is_bag(path: Path) -> bool:
    return (path.is_file() and path.suffix in (".bag", ".db3", ".mcap")) or (path / "metadata.yaml").is_file()


def _bag_paths(path: Path) -> list[Path]:
    if path.is_file() and path.suffix in (".db3", ".mcap") and (path.parent / "metadata.yaml").is_file():
        return [path.parent]
    return [path]


# -- message -> array ---------------------------------------------------------------------------
def image_to_array(msg) -> np.ndarray:
    """A sensor_msgs/Image as a numpy array (h, w) or (h, w, c), honouring step and endianness."""
    enc = msg.encoding
    if enc not in ENCODINGS:
        raise FrameError(f"unsupported image encoding {enc!r} (supported: {', '.join(ENCODINGS)})")
    dtype, ch = ENCODINGS[enc]
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    row = w * ch * dt.itemsize
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0:
        raise FrameError(f"image message is {w}x{h}")
    if step < row:
        raise FrameError(f"image step {step} is smaller than a row of {w} {enc} pixels ({row} bytes)")
    if data.size < step * (h - 1) + row:
        raise FrameError(f"image message holds {data.size} bytes, a {w}x{h} {enc} image needs {step * h}")
    if data.size < step * h:  # the last row's padding may be absent
        data = np.concatenate([data, np.zeros(step * h - data.size, np.uint8)])
    rows = data[: step * h].reshape(h, step)[:, :row]
    arr = np.ascontiguousarray(rows).view(dt).astype(np.dtype(dtype), copy=False)
    return arr.reshape(h, w) if ch == 1 else arr.reshape(h, w, ch)


def color_to_bgr(msg, msgtype: str) -> np.ndarray:
    """A colour Image or CompressedImage message as BGR uint8."""
    if msgtype == COMPRESSED:
        data = bytes(msg.data)
        cut = _truncation(data)
        if cut:
            raise FrameError(f"compressed image: {cut}")
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if img is None:
            raise FrameError(f"compressed image ({msg.format or 'no format'}) does not decode")
        return img
    arr = image_to_array(msg)
    enc = msg.encoding
    if enc == "rgb8":
        return cv2.cvtColor(arr, cv2.COLOR_RGB2BGR)
    if enc == "rgba8":
        return cv2.cvtColor(arr, cv2.COLOR_RGBA2BGR)
    if enc in DEPTH_ENCODINGS - {"mono16"}:
        raise FrameError(f"{enc} is a depth encoding, not colour")
    return to_bgr8(arr)  # bgr8, bgra8, mono8, mono16


def depth_to_metres(msg, units_per_metre: float = 1000.0) -> np.ndarray:
    if msg.encoding not in DEPTH_ENCODINGS:
        raise FrameError(f"depth encoding {msg.encoding!r} is not one of {sorted(DEPTH_ENCODINGS)}")
    return depth_from_raw(image_to_array(msg), units_per_metre)


def intrinsics_from_camera_info(msg, topic: str | None = None) -> Intrinsics | None:
    """K, D and distortion_model of a CameraInfo (ROS 1 K/D or ROS 2 k/d); None without a usable K.
    A D the model does not take (an unknown model, a wrong count) leaves the distortion out."""
    k = getattr(msg, "k", None)
    if k is None:
        k = getattr(msg, "K", None)
    if k is None or len(k) != 9 or not k[0] > 0:
        return None
    d = getattr(msg, "d", None)
    if d is None:
        d = getattr(msg, "D", None)
    distortion = None
    if d is not None and len(d) and any(d):
        try:
            distortion = Distortion(str(getattr(msg, "distortion_model", "") or "plumb_bob"),
                                    tuple(float(c) for c in d))
        except CameraError:
            distortion = None
    return Intrinsics(float(k[0]), float(k[4]), float(k[2]), float(k[5]), int(msg.width), int(msg.height),
                      distortion=distortion, origin=f"bag:{topic}" if topic else "bag")


def _stamp(msg, logtime_ns: int) -> float:
    s = msg.header.stamp
    t = int(s.sec) + int(s.nanosec) * 1e-9
    return t if t > 0 else logtime_ns * 1e-9  # some recorders leave header stamps at 0


# -- the source ---------------------------------------------------------------------------------
class BagSource:
    live = False
    timed = True

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        color_topic: str | None = None,
        depth_topic: str | None = None,
        depth_scale: float | None = None,
        tolerance: float = 0.02,
        require_depth: bool = True,
        base_frame: str = DEFAULT_BASE_FRAME,
    ):
        self.path = Path(path)
        self.base_frame = base_frame
        self.tf = TransformTree()  # /tf_static and /tf as read so far: the camera's pitch and height
        self.tf_note: str | None = None  # why the recording's TF gives no camera pose (said once)
        self.name = self.path.resolve().name
        self.depth_scale = depth_scale or 1000.0
        self.tolerance = tolerance
        self.intrinsics: Intrinsics | None = None
        AnyReader, Stores, get_typestore = _rosbags()
        self._typestore = get_typestore(Stores.ROS2_HUMBLE)  # for bags without embedded definitions
        with self._open() as reader:
            self.topics = {n: (t.msgtype, t.msgcount) for n, t in reader.topics.items()}
            self.color_topic, self.depth_topic = self._choose(reader, color_topic, depth_topic, require_depth)
            self.info_topic = self._info_topic()
            self.intrinsics = self._first_intrinsics(reader)
        self.tf_topics = {n: n == "/tf_static" for n, (t, _) in self.topics.items()
                          if t == TF_MESSAGE and n in ("/tf", "/tf_static")}
        self.total = self.topics[self.color_topic][1]

    def _open(self):
        AnyReader, _, _ = _rosbags()
        try:
            from rosbags.highlevel import AnyReaderError

            reader = AnyReader(_bag_paths(self.path), default_typestore=self._typestore)
            reader.open()
        except (AnyReaderError, FileNotFoundError, OSError) as exc:
            raise SourceError(f"{self.path}: cannot open as a ROS bag ({exc})") from None
        return _Closing(reader)

    def _first_encoding(self, reader, topic: str) -> str | None:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in reader.messages(connections=conns):
            try:
                return reader.deserialize(raw, conn.msgtype).encoding
            except Exception:  # noqa: BLE001 - a bad first message: try the next one
                continue
        return None

    def _first_intrinsics(self, reader) -> Intrinsics | None:
        """The first usable CameraInfo of the colour stream: known before the first frame is read."""
        if self.info_topic is None:
            return None
        conns = [c for c in reader.connections if c.topic == self.info_topic]
        for conn, _, raw in reader.messages(connections=conns):
            try:
                intr = intrinsics_from_camera_info(reader.deserialize(raw, conn.msgtype), self.info_topic)
            except Exception:  # noqa: BLE001 - a bad message: try the next one
                continue
            if intr is not None:
                return intr
        return None

    def _choose(self, reader, color_topic, depth_topic, require_depth: bool) -> tuple[str, str | None]:
        images = {n: t for n, (t, _) in self.topics.items() if t in (IMAGE, COMPRESSED)}
        for given, what in ((color_topic, "colour"), (depth_topic, "depth")):
            if given is not None and given not in images:
                raise SourceError(f"{self.path}: no image topic {given!r} ({what}); image topics: "
                                  f"{', '.join(sorted(images)) or 'none'}")
        colors: list[str] = []
        depths: list[str] = []
        for name, typ in sorted(images.items()):
            if typ == COMPRESSED:
                if "compressedDepth" not in name:
                    colors.append(name)
                continue
            enc = self._first_encoding(reader, name)
            (depths if enc in DEPTH_ENCODINGS else colors).append(name)
        if depth_topic is None and (depths or require_depth):
            depth_topic = _pick(depths, "depth", self.path, "--depth-topic", prefer="aligned")
        if color_topic is None:
            color_topic = _pick([c for c in colors if c != depth_topic], "colour", self.path, "--color-topic")
        if depth_topic is not None and self.topics[depth_topic][0] != IMAGE:
            raise SourceError(f"{self.path}: depth topic {depth_topic} is {self.topics[depth_topic][0]}; "
                              "collect reads depth from sensor_msgs/Image (16UC1 or 32FC1)")
        return color_topic, depth_topic

    def _info_topic(self) -> str | None:
        base = self.color_topic.removesuffix("/compressed")
        sibling = base.rsplit("/", 1)[0] + "/camera_info"
        if self.topics.get(sibling, (None,))[0] == CAMERA_INFO:
            return sibling
        infos = [n for n, (t, _) in self.topics.items() if t == CAMERA_INFO and "depth" not in n]
        return infos[0] if len(infos) == 1 else None

    def __iter__(self) -> Iterator[FrameRef | Skip]:
        with self._open() as reader:
            wanted = {self.color_topic, self.depth_topic, self.info_topic, *self.tf_topics}
            conns = [c for c in reader.connections if c.topic in wanted]
            skips: list[Skip] = []
            counter = {"color": 0}

            def events():
                for conn, logtime, raw in reader.messages(connections=conns):
                    label = f"{conn.topic} message at {logtime / 1e9:.6f} s"
                    try:
                        msg = reader.deserialize(raw, conn.msgtype)
                        if conn.topic == self.info_topic:
                            self.intrinsics = intrinsics_from_camera_info(msg, self.info_topic) or self.intrinsics
                            continue
                        if conn.topic in self.tf_topics:
                            self.tf.add_message(msg, static=self.tf_topics[conn.topic])
                            continue
                        t = _stamp(msg, logtime)
                    except Exception as exc:  # noqa: BLE001 - untrusted bytes; any failure = a bad message
                        why = f"does not deserialize as {conn.msgtype} ({type(exc).__name__}: {exc})"
                        skips.append(Skip(label, why))
                        continue
                    if conn.topic == self.color_topic:
                        counter["color"] += 1
                        yield "color", t, (counter["color"] - 1, conn.msgtype, msg, self._camera_pose(msg, t))
                    else:
                        yield "depth", t, msg

            # Colour alone (no depth topic): nothing to wait for, every image is its own frame.
            pairs = (pair_streams(events(), self.tolerance) if self.depth_topic is not None
                     else ((t, payload, None) for _, t, payload in events()))
            for t, (i, msgtype, cmsg, pose), dmsg in pairs:
                while skips:
                    yield skips.pop(0)
                name = f"{i:06d}"
                yield FrameRef(t, name, partial(self._load, t, name, cmsg, msgtype, dmsg, pose))
            yield from skips

    def _camera_pose(self, msg, t: float) -> CameraPose | None:
        """The colour camera's pose in the base frame at this image (its header's frame_id), from the
        TF read so far; None (and ``tf_note`` says why, once) when the recording's TF does not have it."""
        if not self.tf_topics:
            return None
        frame = str(getattr(getattr(msg, "header", None), "frame_id", "") or "")
        try:
            if not frame:
                raise TransformError(f"{self.color_topic}: images without a header frame_id")
            return camera_pose(self.tf, frame, self.base_frame, t)
        except TransformError as exc:
            if self.tf_note is None:
                self.tf_note = f"{self.path}: {exc}: camera pitch and height unknown from TF"
            return None

    def _load(self, t, name, cmsg, ctype, dmsg, pose=None) -> RGBDFrame:
        label = f"{self.color_topic} {name} (t={t:.6f})"
        if dmsg is None and self.depth_topic is not None:
            raise FrameError(f"{label}: no depth message on {self.depth_topic} within {self.tolerance} s",
                             "missing depth")
        try:
            color = color_to_bgr(cmsg, ctype)
        except FrameError as exc:
            raise FrameError(f"{label}: {exc}", exc.kind) from None
        depth = None
        if dmsg is not None:
            try:
                depth = depth_to_metres(dmsg, self.depth_scale)
            except FrameError as exc:
                raise FrameError(f"{self.depth_topic} at t={t:.6f}: {exc}", exc.kind) from None
        intr = self.intrinsics
        if intr is not None and (intr.width, intr.height) != (color.shape[1], color.shape[0]):
            intr = None  # camera_info of another resolution: not this image's intrinsics
        hdr = getattr(cmsg, "header", None)
        header = ((int(hdr.stamp.sec), int(hdr.stamp.nanosec), str(hdr.frame_id)) if hdr is not None else None)
        return check_frame(RGBDFrame(t, name, color, depth, intr, header, pose))


class _Closing:
    def __init__(self, reader):
        self.reader = reader

    def __enter__(self):
        return self.reader

    def __exit__(self, *exc):
        self.reader.close()


def _pick(cands: list[str], what: str, path: Path, flag: str, prefer: str | None = None) -> str:
    if len(cands) == 1:
        return cands[0]
    if not cands:
        raise SourceError(f"{path}: no {what} image topic found")
    if prefer:
        preferred = [c for c in cands if prefer in c]
        if len(preferred) == 1:
            return preferred[0]
    raw = [c for c in cands if c + "/compressed" in cands]  # same stream raw and compressed: take raw
    if len(raw) == 1 and len(cands) == 2:
        return raw[0]
    raise SourceError(f"{path}: several {what} topics ({', '.join(cands)}): choose one with {flag}")

