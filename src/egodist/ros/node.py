"""``egodist ros``: images in over DDS, egodist's results out as ROS 2 messages (docs/ros.md).

:class:`RosNode` subscribes to a camera's ``sensor_msgs/Image`` (or ``CompressedImage``) with the
sensor-data QoS and to its ``camera_info``; each time round its loop it takes every image waiting,
keeps the newest and counts the others as dropped (latency stays bounded when the model is slower
than the camera), runs the ``egodist run`` pipeline on it (a ``Pipeline``: pose, distance,
tracking, smoothing; the scene) and publishes the :class:`~egodist.ros.convert.Converter`'s messages
stamped with the image's own header. Publishers are made per topic when a topic first has a message.

Bad input never stops the node: an unknown encoding, an image that does not decode, a camera_info
with a zero K, bytes that are not the topic's type: each is counted and reported on stderr (at most
once per :data:`REPORT_EVERY_S` per kind, with the count since). A camera that goes quiet is reported
after ``lost_after_s`` and waited for.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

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
from egodist.sources.base import Frame, Intrinsics

REPORT_EVERY_S = 5.0
IMAGE_ENCODINGS = ("rgb8", "bgr8", "mono8", "mono16")


class BadMessage(ValueError):
    """A message the node cannot use: ``kind`` is the counter it goes into."""

    def __init__(self, kind: str, text: str):
        super().__init__(text)
        self.kind = kind


def image_to_bgr(msg: Any) -> np.ndarray:
    """A ``sensor_msgs/Image`` (rgb8, bgr8, mono8, mono16) as uint8 BGR."""
    import cv2

    from egodist.sources.images import to_bgr8

    enc = str(msg.encoding).lower()
    if enc not in IMAGE_ENCODINGS:
        raise BadMessage("bad_encoding", f"image encoding {msg.encoding!r} is not one of {', '.join(IMAGE_ENCODINGS)}")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    ch, size = {"rgb8": (3, 1), "bgr8": (3, 1), "mono8": (1, 1), "mono16": (1, 2)}[enc]
    data = np.asarray(msg.data, dtype=np.uint8)
    if h <= 0 or w <= 0 or step < w * ch * size or data.size < step * (h - 1) + w * ch * size:
        raise BadMessage("bad_image", f"{w}x{h} {enc} image with step {step} and {data.size} bytes of data")
    if data.size < step * h:
        data = np.concatenate([data, np.zeros(step * h - data.size, np.uint8)])
    rows = data[: step * h].reshape(h, step)[:, : w * ch * size]
    if enc == "mono16":
        return to_bgr8(rows.view(">u2" if msg.is_bigendian else "<u2").reshape(h, w).astype(np.uint16))
    img = rows.reshape(h, w, ch)
    if enc == "rgb8":
        return cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    if enc == "mono8":
        return cv2.cvtColor(img[:, :, 0], cv2.COLOR_GRAY2BGR)
    return np.ascontiguousarray(img)


def compressed_to_bgr(msg: Any) -> np.ndarray:
    """A ``sensor_msgs/CompressedImage`` (jpeg or png; ``format`` as image_transport writes it) as BGR."""
    import cv2

    from egodist.sources.images import to_bgr8

    fmt = str(msg.format).lower()
    if fmt and "jpeg" not in fmt and "jpg" not in fmt and "png" not in fmt:
        raise BadMessage("bad_encoding", f"compressed format {msg.format!r} is neither jpeg nor png")
    data = np.asarray(msg.data, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if img is None:
        raise BadMessage("bad_image", f"compressed image ({msg.format or 'no format'}, {data.size} bytes) does not "
                                      "decode (truncated or corrupt)")
    return to_bgr8(img)


def camera_info_intrinsics(msg: Any, topic: str) -> Intrinsics:
    """The intrinsics of a ``sensor_msgs/CameraInfo``; BadMessage for a zero or non-finite K."""
    k = [float(v) for v in np.asarray(msg.k, dtype=float).ravel()]
    if len(k) != 9:
        raise BadMessage("bad_camera_info", f"{topic}: K has {len(k)} values, not 9")
    fx, fy, cx, cy = k[0], k[4], k[2], k[5]
    if not all(math.isfinite(v) for v in (fx, fy, cx, cy)) or fx <= 0 or fy <= 0:
        raise BadMessage("bad_camera_info", f"{topic}: K has fx={fx:g}, fy={fy:g} (an uncalibrated camera?); "
                                            "ignored")
    d = [float(v) for v in np.asarray(msg.d, dtype=float).ravel()]
    distortion = None
    if d and any(v != 0 for v in d):
        try:
            distortion = Distortion(str(msg.distortion_model) or "plumb_bob", tuple(d))
        except CameraError as exc:
            raise BadMessage("bad_camera_info", f"{topic}: {exc}; ignored") from None
    return Intrinsics(fx, fy, cx, cy, int(msg.width), int(msg.height), distortion, origin=f"camera_info:{topic}")


def take_raw(sub: Any, n: int = 64) -> list[bytes]:
    """Up to ``n`` waiting samples of a :class:`egodist.ros.dds.Subscriber` as CDR bytes (not decoded:
    the node decodes only the newest image, with rosbags, and a sample that does not decode is
    reported, not raised from inside the DDS library)."""
    from cyclonedds._clayer import ddspy_take
    from cyclonedds.core import InstanceState, SampleState, ViewState

    ret = ddspy_take(sub.reader._ref, SampleState.Any | ViewState.Any | InstanceState.Any, n)
    if isinstance(ret, int):
        return []
    return [bytes(data) for data, info in ret if info.valid_data]


class Reporter:
    """Counts problems by kind and says them on stderr, at most once per ``every_s`` per kind."""

    def __init__(self, say: Callable[[str], None], every_s: float = REPORT_EVERY_S):
        self.say, self.every_s = say, every_s
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._since: dict[str, int] = {}

    def __call__(self, kind: str, text: str) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1
        now = time.monotonic()
        if now - self._last.get(kind, -math.inf) >= self.every_s:
            more = self._since.get(kind, 0)
            self.say(text + (f" ({more} more like it since the last report)" if more else ""))
            self._last[kind], self._since[kind] = now, 0
        else:
            self._since[kind] = self._since.get(kind, 0) + 1


@dataclass
class NodeConfig:
    image_topic: str
    camera_info_topic: str
    compressed: bool = False
    namespace: str = ""
    camera_info_timeout_s: float = 5.0
    lost_after_s: float = 2.0
    max_frames: int | None = None  # the scene's height, pitch and min score: the Pipeline's SceneSettings
    pitch_given: bool = False  # --pitch: else the camera's pitch (and height) from TF, in base_frame
    base_frame: str | None = DEFAULT_BASE_FRAME


@dataclass
class NodeStats:
    frames: int = 0
    dropped: int = 0
    people: int = 0
    published: dict[str, int] = field(default_factory=dict)
    interrupted: bool = False


# With key frames: at most this many images wait while the model runs on one (4 at 30 Hz: 130 ms).
KEYFRAME_BACKLOG = 4


class NoCamera(CameraError):
    """No camera flag and no usable camera_info within the timeout."""


def sibling_camera_info(image_topic: str) -> str:
    """``/camera/color/image_raw`` -> ``/camera/color/camera_info`` (image_transport's convention)."""
    base = image_topic.rstrip("/").rsplit("/", 1)[0]
    return (base or "") + "/camera_info"


class RosNode:
    """The node's loop over one participant. ``processor``: a Pipeline with SceneSettings (its estimator's
    camera None = from camera_info); ``converter``: a Converter; ``say``: where reports go; ``sinks``: more
    outputs, each called per processed image with (FrameResult, its JSON record, its Scene), as the
    web view (``--web``) is."""

    def __init__(self, participant: Any, processor: Any, converter: Any, config: NodeConfig,
                 say: Callable[[str], None], camera_given: bool, node_name: str = "egodist",
                 sinks: list[Callable[[Any, dict, Any], None]] | None = None):
        from egodist.ros.graph import GraphAnnouncer
        from egodist.ros.qos import sensor_data_qos, tf_qos, tf_static_qos

        self.participant, self.processor, self.converter, self.config = participant, processor, converter, config
        self.sinks = list(sinks or [])
        self._backlog: list[Any] = []  # images waiting, with key frames (next_image)
        self.say, self.report = say, Reporter(say)
        self.camera_given = camera_given
        self.store = converter.typestore
        self.image_type = "sensor_msgs/msg/CompressedImage" if config.compressed else "sensor_msgs/msg/Image"
        self.image_sub = participant.subscriber(config.image_topic, self.image_type, sensor_data_qos())
        # camera_info: drivers publish it reliable or best effort; a best-effort reader matches both
        self.info_sub = participant.subscriber(config.camera_info_topic, "sensor_msgs/msg/CameraInfo",
                                               sensor_data_qos())
        # TF: the camera's pitch and height on the robot at each image (egodist.camera.extrinsics), unless --pitch
        self.tf = TransformTree()
        self.tf_subs: list[tuple[Any, bool]] = []
        if config.base_frame and not config.pitch_given:
            self.tf_subs = [(participant.subscriber("/tf_static", TF_MESSAGE, tf_static_qos()), True),
                            (participant.subscriber("/tf", TF_MESSAGE, tf_qos()), False)]
        self._tf_said: str | None = None
        # ros_discovery_info: `ros2 node list` / `ros2 topic list` see the node and its endpoints
        self.graph = GraphAnnouncer(participant, node_name=node_name,
                                    namespace="/" + config.namespace.strip("/"))
        self.graph.update()
        self.intrinsics: Intrinsics | None = None
        self.publishers: dict[str, Any] = {}
        self.stats = NodeStats()
        self._last_stamp: tuple[int, int, str] | None = None
        self._t0 = time.monotonic()
        self._last_t: float | None = None

    # -- topics
    def topic(self, name: str) -> str:
        """A converter topic under the namespace (``/tf`` stays ``/tf``: TF is one tree per robot)."""
        ns = self.config.namespace.strip("/")
        return name if not ns or name == "/tf" else f"/{ns}{name}"

    def publish(self, topic: str, msgtype: str, msg: Any) -> None:
        t = self.topic(topic)
        pub = self.publishers.get(t)
        if pub is None:
            pub = self.publishers[t] = self.participant.publisher(t, msgtype)
            self.graph.update()  # the new writer, announced
        pub.publish(msg)
        self.stats.published[t] = self.stats.published.get(t, 0) + 1

    # -- input
    def poll_camera_info(self) -> None:
        for raw in take_raw(self.info_sub, 16)[-1:]:
            try:
                msg = self.store.deserialize_cdr(raw, "sensor_msgs/msg/CameraInfo")
                intr = camera_info_intrinsics(msg, self.config.camera_info_topic)
            except BadMessage as exc:
                self.report(exc.kind, f"egodist ros: {exc}")
                continue
            except Exception as exc:  # noqa: BLE001 - bytes that are not a CameraInfo
                self.report("undecodable", f"egodist ros: {self.config.camera_info_topic}: a message that does not "
                                           f"decode as CameraInfo ({type(exc).__name__}); ignored")
                continue
            if intr != self.intrinsics and self.intrinsics is None and not self.camera_given:
                self.say(f"egodist ros: camera from {self.config.camera_info_topic}: fx {intr.fx:g} fy {intr.fy:g} "
                         f"cx {intr.cx:g} cy {intr.cy:g} ({intr.width}x{intr.height}"
                         f"{', ' + intr.distortion.model if intr.distortion else ''})")
            self.intrinsics = intr

    def poll_tf(self) -> None:
        for sub, static in self.tf_subs:
            for raw in take_raw(sub, 256):
                try:
                    self.tf.add_message(self.store.deserialize_cdr(raw, TF_MESSAGE), static=static)
                except Exception as exc:  # noqa: BLE001 - bytes that are not a TFMessage
                    self.report("undecodable", f"egodist ros: {sub.topic}: a message that does not decode as "
                                               f"TFMessage ({type(exc).__name__}); ignored")

    def camera_pose(self, frame_id: str, t: float | None) -> CameraPose | None:
        """The camera's pose in the base frame from TF at the image's stamp; None (said once per
        reason, and again when it changes) while TF does not connect them."""
        if not self.tf_subs:
            return None
        self.poll_tf()
        try:
            pose = camera_pose(self.tf, frame_id, str(self.config.base_frame), t)
        except TransformError as exc:
            why = str(exc).split(" (frames known")[0]
            if why != self._tf_said:
                self.say(f"egodist ros: {exc}: camera pitch unknown (a level camera assumed) until TF has it; "
                         "--pitch gives it")
                self._tf_said = why
            return None
        if self._tf_said != "ok":
            self.say(f"egodist ros: camera pose from TF ({pose.origin}): pitch {pose.pitch_deg:.1f} deg, "
                     f"height {pose.height_m:.2f} m")
            self._tf_said = "ok"
        return pose

    def wait_for_camera(self, stop: threading.Event) -> None:
        """With no camera flag: block until a usable camera_info arrives; NoCamera after the timeout."""
        deadline = time.monotonic() + self.config.camera_info_timeout_s
        while self.intrinsics is None and not stop.is_set():
            self.poll_camera_info()
            if self.intrinsics is not None:
                return
            if time.monotonic() >= deadline:
                raise NoCamera(f"no usable camera_info on {self.config.camera_info_topic} within "
                               f"{self.config.camera_info_timeout_s:g} s, and no camera flag: egodist does not guess a "
                               "camera; give --camera-info-topic, or --fx/--hfov/--K/--intrinsics (docs/camera.md)")
            time.sleep(0.02)

    def next_image(self) -> tuple[np.ndarray, tuple[int, int, str]] | None:
        """The newest decodable image waiting (older ones counted as dropped), or None. With key frames
        (the pipeline's ``keyframes``) the oldest of the newest ``KEYFRAME_BACKLOG`` instead: the frames
        that came while the model ran on a key frame are cheap (optical flow), so they wait, not drop."""
        raws = take_raw(self.image_sub)
        if getattr(self.processor, "keyframes", None) is not None:
            self._backlog.extend(raws)
            over = max(len(self._backlog) - KEYFRAME_BACKLOG, 0)
            self.stats.dropped += over
            del self._backlog[:over]
            raws, self._backlog = self._backlog[:1], self._backlog[1:]
        for i in range(len(raws) - 1, -1, -1):  # newest first; an undecodable newest falls back to the one before
            try:
                msg = self.store.deserialize_cdr(raws[i], self.image_type)
                img = compressed_to_bgr(msg) if self.config.compressed else image_to_bgr(msg)
            except BadMessage as exc:
                self.report(exc.kind, f"egodist ros: {self.config.image_topic}: {exc}; skipped")
                continue
            except Exception as exc:  # noqa: BLE001 - bytes that are not this type
                self.report("undecodable", f"egodist ros: {self.config.image_topic}: a message that does not decode "
                                           f"as {self.image_type} ({type(exc).__name__}); skipped")
                continue
            self.stats.dropped += i
            hdr = msg.header
            fid = str(hdr.frame_id) or self.converter.camera_frame_id
            return img, (int(hdr.stamp.sec), int(hdr.stamp.nanosec), fid)
        return None

    # -- processing
    def process(self, img: np.ndarray, stamp: tuple[int, int, str], dropped: int) -> None:
        h, w = img.shape[:2]
        intr = self.intrinsics
        if intr is not None and not self.camera_given:
            if intr.width and intr.height and (intr.width, intr.height) != (w, h):
                self.report("size_mismatch", f"egodist ros: camera_info is {intr.width}x{intr.height} but the image is "
                                             f"{w}x{h}: image skipped (is --camera-info-topic the image's sibling?)")
                return
            if not intr.width or not intr.height:
                intr = Intrinsics(intr.fx, intr.fy, intr.cx, intr.cy, w, h, intr.distortion, intr.origin)
        t_stamp = stamp[0] + stamp[1] * 1e-9
        t = t_stamp if t_stamp > 0 else time.monotonic() - self._t0
        if self._last_t is not None and t <= self._last_t:  # a driver without stamps, or a clock jump
            t = self._last_t + 1e-3
        self._last_t = t
        pose = self.camera_pose(stamp[2], t_stamp if t_stamp > 0 else None)
        frame = Frame(index=self.stats.frames, timestamp_s=t, image_bgr=img, name=self.config.image_topic,
                      extra={"ros_header": stamp}, source_time_s=t_stamp if t_stamp > 0 else None,
                      intrinsics=None if self.camera_given else intr, camera_pose=pose)
        fr = self.processor.process(frame, dropped)  # the pipeline: camera, distances, tracks and scene
        record = fr.record()  # once, for /egodist/people_json and every sink
        for topic, msgtype, msg in self.converter.frame(fr, fr.camera, fr.scene, stamp, record=record):
            self.publish(topic, msgtype, msg)
        for sink in self.sinks:
            sink(fr, record, fr.scene)
        self._last_stamp = stamp
        self.stats.frames += 1
        self.stats.people += len(fr.result.people)

    def spin(self, stop: threading.Event) -> NodeStats:
        """Process images until ``stop`` is set or ``max_frames`` are done; NoCamera when there is none."""
        if not self.camera_given:
            self.wait_for_camera(stop)
        last_image = time.monotonic()
        lost = False
        dropped_before = 0
        try:
            while not stop.is_set():
                self.poll_camera_info()
                got = self.next_image()
                if got is None:
                    quiet = time.monotonic() - last_image
                    if not lost and quiet >= self.config.lost_after_s:
                        lost = True
                        self.say(f"egodist ros: no image on {self.config.image_topic} for {quiet:.1f} s: camera lost, "
                                 "waiting for it")
                    time.sleep(0.002)
                    continue
                if lost:
                    self.say(f"egodist ros: images on {self.config.image_topic} again after "
                             f"{time.monotonic() - last_image:.1f} s")
                    lost = False
                last_image = time.monotonic()
                self.process(got[0], got[1], self.stats.dropped - dropped_before)
                dropped_before = self.stats.dropped
                if self.config.max_frames is not None and self.stats.frames >= self.config.max_frames:
                    break
            self.stats.interrupted = stop.is_set()
        finally:
            self.finish()
        return self.stats

    def finish(self, flush_s: float = 1.0) -> None:
        """The converter's last messages (DELETE markers, withdrawn matches), then wait (bounded) until
        the reliable readers have them."""
        if self._last_stamp is not None:
            for topic, msgtype, msg in self.converter.finish(self._last_stamp):
                self.publish(topic, msgtype, msg)
            self._last_stamp = None
        from cyclonedds.util import duration

        deadline = time.monotonic() + flush_s
        for pub in self.publishers.values():
            left = max(deadline - time.monotonic(), 0.0)
            try:
                pub.writer.wait_for_acks(duration(seconds=left))
            except Exception:  # noqa: BLE001 - a reader that went away: nothing more to flush
                pass
        self.graph.close()  # the node leaves the graph
