"""``egodist ros`` end to end over loopback DDS: the node runs as ``python -m egodist ros`` in its own
process (as on a robot); this test is the camera driver (a plain Cyclone DDS participant publishing
the real photo as sensor_msgs/Image or CompressedImage, with a CameraInfo) and the consumer of the
node's messages. Domain ids unique to the run; every wait bounded."""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
pytest.importorskip("cyclonedds")

import cv2  # noqa: E402

from egodist.cli.main import main  # noqa: E402
from egodist.ros.dds import Participant, loopback_config  # noqa: E402
from egodist.ros.qos import sensor_data_qos  # noqa: E402
from egodist.ros.types import typestore  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PHOTO = ROOT / "examples" / "data" / "astronaut.jpg"
FX = 612.3
FRAME_ID = "camera_color_optical_frame"
# At a 256 px model input MoveNet scores the astronaut 0.47 (0.27 at 384: below the tracker's 0.35 for
# starting a track), so she gets a body id, a TF frame and a People entry; node and estimate use the same.
MODEL = ("--input-size", "256")
# The pose model on every image (a live node otherwise takes key frames when the model falls behind, as on
# a loaded machine, and carries the keypoints between them by optical flow): for the tests that compare
# each image's depth with `egodist estimate` on it.
EVERY_FRAME = ("--every-frame",)
T = typestore("jazzy").types
OUT_TOPICS = {
    "/egodist/detections": "vision_msgs/msg/Detection3DArray",
    "/humans/bodies/tracked": "hri_msgs/msg/IdsList",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/people": "people_msgs/msg/People",
    "/egodist/markers": "visualization_msgs/msg/MarkerArray",
    "/humans/interactions/groups": "hri_msgs/msg/Group",
    "/egodist/join_goals": "geometry_msgs/msg/PoseArray",
}


def _env() -> dict:
    return dict(os.environ, CYCLONEDDS_URI=loopback_config(),
                PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))


def _node(domain: int, *extra: str, model: tuple[str, ...] = MODEL) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "egodist", "ros", "--domain-id", str(domain), *model, *extra],
                            env=_env(), stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)


def _stamp(i: int) -> tuple[int, int]:
    """The stamp of image ``i`` of a 20 Hz camera (odd nanoseconds: each one unique)."""
    return 100 + i // 20, (i % 20) * 50_000_000 + i


def _header(i: int):
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](*_stamp(i)),
                                    frame_id=FRAME_ID)


def _camera_info(fx: float):
    return T["sensor_msgs/msg/CameraInfo"](
        header=_header(0), height=512, width=512, distortion_model="plumb_bob", d=np.zeros(5),
        k=np.array([fx, 0, 256, 0, fx, 256, 0, 0, 1.0]), r=np.eye(3).ravel(),
        p=np.array([fx, 0, 256, 0, 0, fx, 256, 0, 0, 0, 1.0, 0]), binning_x=0, binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))


def _raw_image(i: int, encoding: str = "rgb8"):
    bgr = cv2.imread(str(PHOTO))
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    h, w = rgb.shape[:2]
    return T["sensor_msgs/msg/Image"](header=_header(i), height=h, width=w, encoding=encoding, is_bigendian=0,
                                      step=w * 3, data=rgb.ravel())


def _mono_image(i: int, encoding: str):
    gray = cv2.imread(str(PHOTO), cv2.IMREAD_GRAYSCALE)
    h, w = gray.shape
    if encoding == "mono16":
        data = (gray.astype("<u2") * 257).view(np.uint8).ravel()  # little-endian, the full 16-bit range
        return T["sensor_msgs/msg/Image"](header=_header(i), height=h, width=w, encoding="mono16", is_bigendian=0,
                                          step=w * 2, data=data.copy())
    return T["sensor_msgs/msg/Image"](header=_header(i), height=h, width=w, encoding="mono8", is_bigendian=0,
                                      step=w, data=gray.ravel().copy())


def _png(i: int):
    ok, buf = cv2.imencode(".png", cv2.imread(str(PHOTO)))
    assert ok
    return T["sensor_msgs/msg/CompressedImage"](header=_header(i), format="png", data=buf.ravel().copy())


def _two_people(i: int):
    """Two copies of the photo side by side on a 1024x576 canvas, the left one mirrored (facing each other
    a little), feet at the bottom: ``egodist scene`` makes one F-formation of them (--hfov 60,
    --camera-height 1.2)."""
    small = cv2.resize(cv2.imread(str(PHOTO)), (460, 460))
    canvas = np.full((576, 1024, 3), 128, np.uint8)
    canvas[116:, 52:512] = cv2.flip(small, 1)
    canvas[116:, 512:972] = small
    rgb = np.ascontiguousarray(canvas[:, :, ::-1])
    return T["sensor_msgs/msg/Image"](header=_header(i), height=576, width=1024, encoding="rgb8", is_bigendian=0,
                                      step=1024 * 3, data=rgb.ravel())


def _jpeg(i: int, truncate: bool = False):
    data = np.frombuffer(PHOTO.read_bytes(), np.uint8)
    if truncate:
        data = data[: data.size // 3]
    return T["sensor_msgs/msg/CompressedImage"](header=_header(i), format="jpeg", data=data.copy())


@functools.cache
def _estimate_depth(*extra: str) -> float:
    """``egodist estimate``'s depth of the photo with the node's model flags (run in this process, once
    per set of flags: the same input gives the same record)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "estimate.jsonl"
        assert main(["estimate", str(PHOTO), "--fx", str(FX), *MODEL, *extra, "--quiet", "--out", str(out)]) == 0
        lines = out.read_text().splitlines()
    people = json.loads(lines[0])["people"]
    assert len(people) == 1
    return float(people[0]["depth_m"])


class Consumer:
    def __init__(self, dds: Participant):
        self.subs = {t: dds.subscriber(t, ty) for t, ty in OUT_TOPICS.items()}
        self.got: dict[str, list] = {t: [] for t in OUT_TOPICS}

    def poll(self) -> None:
        for t, s in self.subs.items():
            self.got[t] += s.take(n=100)


def _drain(consumer: Consumer, quiet_s: float = 0.3, most_s: float = 3.0) -> None:
    """Take what is still on its way once the node has exited (its finish waits for the reliable readers'
    acks, so it is here or nearly): until nothing new has come for ``quiet_s``, at most ``most_s``."""
    end = time.monotonic() + most_s
    count = -1
    quiet_from = time.monotonic()
    while time.monotonic() < end:
        consumer.poll()
        now = sum(len(v) for v in consumer.got.values())
        if now != count:
            count, quiet_from = now, time.monotonic()
        elif time.monotonic() - quiet_from >= quiet_s:
            return
        time.sleep(0.05)


def _run_camera(domain: int, proc: subprocess.Popen, compressed: bool, bad, stop_after: int | None = None,
                sig: int = signal.SIGINT, image=None, pause: tuple[int, float] | None = None, before=None):
    """Publish like a camera driver: bad input first (``bad``: (topic kind, message) list, sent once the
    node is up; ``before(domain)`` is called then too), then good images (``image(i)``, default the photo)
    at 20 Hz until the node exits (or ``stop_after`` detections, then ``sig``). ``pause``: (n, s): after
    n detections the camera goes quiet for s seconds, once."""
    dds = Participant(domain, "jazzy", config=loopback_config())
    consumer = Consumer(dds)
    img_type = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
    img_topic = "/camera/color/image_raw/compressed" if compressed else "/camera/color/image_raw"
    pub_img = dds.publisher(img_topic, img_type, sensor_data_qos())
    pub_info = dds.publisher("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo")
    sent: set[tuple[int, int]] = set()
    deadline = time.monotonic() + 150
    while pub_img.matched() == 0 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the node loads its model, then joins the domain
    for kind, msg in bad:
        for _ in range(3):
            (pub_info if kind == "info" else pub_img).publish(msg)
            time.sleep(0.15)
    if before is not None:
        before(domain)
    i, interrupted, paused = 1, False, pause is None
    while proc.poll() is None and time.monotonic() < deadline:
        pub_info.publish(_camera_info(FX))
        msg = image(i) if image is not None else _jpeg(i) if compressed else _raw_image(i)
        pub_img.publish(msg)
        sent.add(_stamp(i))
        i += 1
        time.sleep(0.05)  # 20 Hz, as a camera driver might; the node takes the newest image
        consumer.poll()
        if stop_after and not interrupted and len(consumer.got["/egodist/detections"]) >= stop_after:
            proc.send_signal(sig)
            interrupted = True
        if pause is not None and not paused and len(consumer.got["/egodist/detections"]) >= pause[0]:
            paused = True
            quiet_end = time.monotonic() + pause[1]
            while time.monotonic() < quiet_end and proc.poll() is None:
                consumer.poll()
                time.sleep(0.05)
    _drain(consumer)
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    return consumer.got, sent, err


def _check_messages(got, sent) -> None:
    depth = _estimate_depth()
    dets = got["/egodist/detections"]
    assert dets, "no Detection3DArray"
    with_person = [d for d in dets if d.detections]
    assert with_person
    for d in with_person:
        assert len(d.detections) == 1
        z = d.detections[0].results[0].pose.pose.position.z
        assert z == pytest.approx(depth, abs=0.0015)  # estimate's depth_m is rounded to 1 mm
        assert d.detections[0].results[0].hypothesis.class_id == "person"
    for topic in ("/egodist/detections", "/humans/bodies/tracked", "/people"):
        assert got[topic], topic
        for m in got[topic]:
            assert (m.header.stamp.sec, m.header.stamp.nanosec) in sent
            assert m.header.frame_id == FRAME_ID
    tfs = [tr for m in got["/tf"] for tr in m.transforms]
    assert tfs and all(tr.header.frame_id == FRAME_ID and tr.child_frame_id.startswith("body_b") for tr in tfs)
    assert any(m.ids for m in got["/humans/bodies/tracked"])
    assert any(p.name.startswith("b") for m in got["/people"] for p in m.people)
    assert got["/egodist/markers"]


def test_raw_images_bad_encoding_and_zero_k_are_skipped() -> None:
    domain = 1 + (os.getpid() + 31) % 200
    proc = _node(domain, "--image-topic", "/camera/color/image_raw", "--camera-info-topic",
                 "/camera/color/camera_info", "--max-frames", "8", "--camera-info-timeout", "60", *EVERY_FRAME)
    bad = [("info", _camera_info(0.0)), ("info", _camera_info(FX)), ("image", _raw_image(0, encoding="yuv422"))]
    got, sent, err = _run_camera(domain, proc, False, bad)
    assert proc.returncode == 0, err
    assert "fx=0" in err and "yuv422" in err, err
    assert "8 images processed" in err
    assert "Traceback" not in err
    _check_messages(got, sent)


def test_compressed_images_truncated_jpeg_and_sigint() -> None:
    domain = 1 + (os.getpid() + 67) % 200
    proc = _node(domain, "--image-topic", "/camera/color/image_raw/compressed", "--compressed",
                 "--camera-info-topic", "/camera/color/camera_info", "--camera-info-timeout", "60", *EVERY_FRAME)
    got, sent, err = _run_camera(domain, proc, True, [("info", _camera_info(FX)), ("image", _jpeg(0, truncate=True))],
                                 stop_after=6)
    assert proc.returncode == 130, err
    assert "does not decode" in err, err
    assert "Traceback" not in err
    _check_messages(got, sent)
    # the clean shutdown: the last MarkerArray deletes the bodies' markers
    last = got["/egodist/markers"][-1]
    assert last.markers and all(m.action == 2 for m in last.markers)


@pytest.fixture(scope="module")
def waiting_for_camera_info():
    """One node run for two tests: a node given an image topic and no camera, whose camera_info never
    comes. ``ros2 node list`` reads ros_discovery_info: this test reads it while the node waits (its four
    readers: image, camera_info, /tf_static and /tf) and after it has ended. Returns (exit status, stderr,
    seconds it ran, the discovery samples seen)."""
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from egodist.ros.dds import from_dds
    from egodist.ros.graph import DISCOVERY_TOPIC, DISCOVERY_TYPE, discovery_qos
    from egodist.ros.types import idl_type

    domain = 1 + (os.getpid() + 127) % 200
    dom = Domain(domain, loopback_config())  # kept alive: the config holds while it lives
    dp = DomainParticipant(domain)
    reader = DataReader(dp, Topic(dp, DISCOVERY_TOPIC, idl_type(DISCOVERY_TYPE, "jazzy")), qos=discovery_qos())
    t0 = time.monotonic()
    proc = _node(domain, "--image-topic", "/cam/image_raw", "--camera-info-timeout", "2",
                 "--node-name", "egodist_graph", "--namespace", "lab")
    seen = []
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        for s in reader.take(N=16):
            if type(s).__name__ != "InvalidSample":
                seen.append(from_dds(s, "jazzy"))
        time.sleep(0.02)
    _, err = proc.communicate(timeout=30)
    ran_s = time.monotonic() - t0
    for s in reader.take(N=16):
        if type(s).__name__ != "InvalidSample":
            seen.append(from_dds(s, "jazzy"))
    del dom
    return proc.returncode, err, ran_s, seen


def test_no_camera_info_and_no_camera_flag_exits_2(waiting_for_camera_info) -> None:
    code, err, ran_s, _ = waiting_for_camera_info
    assert code == 2, err
    assert "/cam/camera_info" in err and "within 2 s" in err and "does not guess" in err
    assert ran_s >= 2.0


def test_the_node_is_in_the_ros_graph_while_it_runs(waiting_for_camera_info) -> None:
    """The running node announces itself in ros_discovery_info, with its four readers, and withdraws
    when it ends."""
    _, _, _, seen = waiting_for_camera_info
    with_node = [n for info in seen for n in info.node_entities_info_seq if n.node_name == "egodist_graph"]
    assert with_node, seen
    assert with_node[0].node_namespace == "/lab" and len(with_node[0].reader_gid_seq) == 4
    assert not any(n.node_name == "egodist_graph" for n in seen[-1].node_entities_info_seq)  # withdrawn at the end


RAW = ("--image-topic", "/camera/color/image_raw", "--camera-info-topic", "/camera/color/camera_info",
       "--camera-info-timeout", "60")


def _stamps(msgs) -> set[tuple[int, int]]:
    return {(m.header.stamp.sec, m.header.stamp.nanosec) for m in msgs}


@pytest.fixture(scope="module")
def mono_from_a_params_file(tmp_path_factory):
    """One node run for two tests: the node set up by a ROS 2 parameters file alone (topics, timeout,
    frame count, model input), sent mono8 and mono16 images in turn. Returns (exit status, messages, stamps
    sent, stderr, the encoding sent at each stamp)."""
    params = tmp_path_factory.mktemp("params") / "egodist.yaml"
    params.write_text("egodist_p:\n  ros__parameters:\n    image_topic: /camera/color/image_raw\n"
                      "    camera_info_topic: /camera/color/camera_info\n    camera_info_timeout: 60\n"
                      "    max_frames: 8\n    input_size: 256\n")
    domain = 1 + (os.getpid() + 139) % 200
    proc = _node(domain, "--params-file", str(params), "--node-name", "egodist_p", model=())
    sent_enc: dict[tuple[int, int], str] = {}

    def mono(i: int):
        enc = "mono8" if i % 2 else "mono16"
        sent_enc[_stamp(i)] = enc
        return _mono_image(i, enc)

    got, sent, err = _run_camera(domain, proc, False, [], image=mono)
    return proc.returncode, got, sent, err, sent_enc


def test_params_file_drives_the_node(mono_from_a_params_file) -> None:
    code, got, sent, err, _ = mono_from_a_params_file
    assert code == 0, err
    assert "8 images processed" in err, err
    assert "Traceback" not in err
    dets = got["/egodist/detections"]
    assert 1 <= len(dets) <= 8 and _stamps(dets) <= sent
    assert any(d.detections for d in dets)  # 256 px input: the astronaut is found (at 384 she is not tracked)


def test_params_file_unknown_key_exits_2(tmp_path: Path) -> None:
    params = tmp_path / "egodist.yaml"
    params.write_text("egodist_p:\n  ros__parameters:\n    image_topic: /cam/image_raw\n    frame_rate_hz: 30\n")
    proc = _node(1 + (os.getpid() + 149) % 200, "--params-file", str(params), "--node-name", "egodist_p")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert "frame_rate_hz" in err and "unknown parameter" in err, err


def test_sigterm_ends_the_node_like_sigint(pitch_from_tf_static) -> None:
    code, got, _, err = pitch_from_tf_static
    assert code == 130, err
    assert "(interrupted)" in err and "Traceback" not in err, err
    last = got["/egodist/markers"][-1]
    assert last.markers and all(m.action == 2 for m in last.markers)


@pytest.fixture(scope="module")
def lost_and_wrong_type():
    """One node run for two tests: first a std_msgs/String writer on the image topic's DDS name, then the
    camera's images; once the first detection is back the camera goes quiet for 1.5 s (past --lost-after),
    then sends again. The node must have neither reported the String nor stopped, and must say the
    camera was lost and is back."""
    domain = 1 + (os.getpid() + 157) % 200
    # The camera goes quiet once the first detection is back: the node must not have reached its last
    # frame by then, also on a loaded machine where the detections come back late.
    proc = _node(domain, *RAW, "--lost-after", "0.5", "--max-frames", "6")
    keep: list = []

    def wrong_type(domain: int) -> None:
        # Cyclone DDS does not match a writer and a reader of different types, so the node gets nothing of it
        other = Participant(domain, "jazzy")  # the camera's Domain (loopback config) is alive in this process
        pub = other.publisher("/camera/color/image_raw", "std_msgs/msg/String", sensor_data_qos())
        for _ in range(10):
            pub.publish(T["std_msgs/msg/String"](data="not an image"))
            time.sleep(0.05)
        keep.append(other)

    got, sent, err = _run_camera(domain, proc, False, [], pause=(1, 1.5), before=wrong_type)
    return proc.returncode, got, sent, err


def test_lost_camera_is_reported_and_waited_for(lost_and_wrong_type) -> None:
    code, got, sent, err = lost_and_wrong_type
    assert code == 0, err
    lost = err.find("camera lost")
    assert lost >= 0, err
    again = err.find("again after", lost)
    assert again > lost, err  # images back: said, after the loss
    assert "6 images processed" in err and "Traceback" not in err
    assert len(got["/egodist/detections"]) >= 3


def test_wrong_type_on_the_image_topic_is_no_crash(lost_and_wrong_type) -> None:
    """A std_msgs/String writer on the image topic's DDS name (rt/camera/color/image_raw) is no crash and
    no report, and the correct images that follow are processed."""
    code, got, sent, err = lost_and_wrong_type
    assert code == 0, err
    assert "6 images processed" in err and "Traceback" not in err, err
    assert "skipped:" not in err, err  # nothing to report: the String never reached the node
    assert _stamps(got["/egodist/detections"]) <= sent


def test_mono8_mono16_and_png_images(mono_from_a_params_file) -> None:
    code, got, sent, err, sent_enc = mono_from_a_params_file
    assert code == 0, err
    assert "8 images processed" in err and "skipped" not in err, err
    with_person = [d for d in got["/egodist/detections"] if d.detections]
    assert {sent_enc[s] for s in _stamps(with_person)} == {"mono8", "mono16"}

    domain = 1 + (os.getpid() + 173) % 200
    proc = _node(domain, "--image-topic", "/camera/color/image_raw/compressed", "--compressed",
                 "--camera-info-topic", "/camera/color/camera_info", "--camera-info-timeout", "60", "--max-frames", "3")
    got, sent, err = _run_camera(domain, proc, True, [], image=_png)
    assert proc.returncode == 0, err
    assert "3 images processed" in err and "skipped" not in err, err
    assert any(d.detections for d in got["/egodist/detections"])
    assert _stamps(got["/egodist/detections"]) <= sent


@pytest.fixture(scope="module")
def two_people_with_web():
    """One node run for two tests: two people facing each other in every image, the people and join goals
    in base_footprint, and the live web view on (where the 'web' extra is installed), polled while the node
    runs. ``seen`` is None without the web extra: the group test still runs, the web view's skips."""
    import importlib.util
    import re
    import threading
    import urllib.request

    web = importlib.util.find_spec("aiohttp") is not None
    domain = 1 + (os.getpid() + 179) % 200
    proc = _node(domain, "--image-topic", "/camera/color/image_raw", "--hfov", "60", "--camera-height", "1.2",
                 "--people-frame", "base_footprint", "--max-frames", "12", *(["--web", "127.0.0.1:0"] if web else []))
    seen: list[dict] | None = [] if web else None

    def watch(_domain: int) -> None:
        assert proc.stderr is not None
        url = None
        for line in proc.stderr:  # said before the node spins
            m = re.search(r"live view at (http://\S+)", line)
            if m:
                url = m.group(1)
                break
        assert url, "no 'live view at' on stderr"

        def poll() -> None:
            while proc.poll() is None:
                try:
                    with urllib.request.urlopen(url + "api/state", timeout=2) as r:
                        rec = json.loads(r.read())
                except OSError:
                    return
                if rec and rec.get("scene") and rec["scene"]["people"] and seen is not None:
                    seen.append(rec)
                time.sleep(0.1)

        threading.Thread(target=poll, daemon=True).start()

    got, sent, err = _run_camera(domain, proc, False, [], image=_two_people, before=watch if web else None)
    return proc.returncode, got, sent, err, seen


def test_two_people_make_a_group_with_a_join_goal(two_people_with_web) -> None:
    code, got, sent, err, _ = two_people_with_web
    assert code == 0, err
    assert "Traceback" not in err
    groups = got["/humans/interactions/groups"]
    assert groups, err
    for g in groups:
        assert (g.header.stamp.sec, g.header.stamp.nanosec) in sent
        assert len(g.members) == 2 and len(set(g.members)) == 2
    ids = {p.name for m in got["/people"] for p in m.people}
    assert {m for g in groups for m in g.members} <= {"p" + n[1:] for n in ids}  # the bodies b00007 in /people
    goals = [m for m in got["/egodist/join_goals"] if m.poses]
    assert goals and all(m.header.frame_id == "base_footprint" for m in goals)
    stamps_with_group = _stamps(groups)
    assert stamps_with_group & _stamps(goals)  # a group's frame has its join goal
    for m in goals:
        for pose in m.poses:  # on the floor, in front of the camera
            assert pose.position.z == pytest.approx(0.0, abs=1e-6) and pose.position.x > 0


@pytest.fixture(scope="module")
def pitch_from_tf_static():
    """One node run for two tests. A robot_state_publisher's /tf_static (transient local, published once,
    before the node reads it): base_footprint -> camera_link, 15 degrees down at 1.3 m -> the optical frame
    of the images; the node then measures as `egodist estimate --pitch 15` does. After 4 detections the
    node gets SIGTERM. Returns (exit status, messages, stamps sent, stderr)."""
    from scipy.spatial.transform import Rotation

    from egodist.ros.qos import tf_static_qos

    domain = 1 + (os.getpid() + 211) % 200
    held = []

    def publish_tf_static(domain: int) -> None:
        dds = Participant(domain, "jazzy")  # joins the domain the camera's participant configured (loopback)
        pub = dds.publisher("/tf_static", "tf2_msgs/msg/TFMessage", tf_static_qos())
        optical = Rotation.from_matrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])).as_quat()
        link = Rotation.from_euler("y", 15.0, degrees=True).as_quat()

        def edge(parent, child, xyz, q):
            return T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](*_stamp(0)), frame_id=parent),
                child_frame_id=child, transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](*xyz), rotation=T["geometry_msgs/msg/Quaternion"](*q)))

        pub.publish(T["tf2_msgs/msg/TFMessage"](transforms=[
            edge("base_footprint", "camera_link", (0.1, 0.0, 1.3), link),
            edge("camera_link", FRAME_ID, (0.0, 0.0, 0.0), optical)]))
        held.append(dds)  # the writer stays up (and its sample available) while the node runs

    proc = _node(domain, *RAW, *EVERY_FRAME)
    got, sent, err = _run_camera(domain, proc, False, [("info", _camera_info(FX))], before=publish_tf_static,
                                 stop_after=4, sig=signal.SIGTERM)
    return proc.returncode, got, sent, err


def test_the_camera_pitch_comes_from_the_robots_tf_static(pitch_from_tf_static) -> None:
    _, got, _, err = pitch_from_tf_static
    assert "Traceback" not in err, err
    assert "camera pose from TF (tf:base_footprint->camera_color_optical_frame): pitch 15.0 deg, height 1.30 m" in err
    pitched, level = _estimate_depth("--pitch", "15"), _estimate_depth()
    assert abs(pitched - level) > 0.003  # the pitch matters for this photo
    zs = [d.detections[0].results[0].pose.pose.position.z for d in got["/egodist/detections"] if d.detections]
    assert zs and all(z == pytest.approx(pitched, abs=0.0015) for z in zs[1:])


def test_the_web_view_shows_the_nodes_record_with_its_scene(two_people_with_web) -> None:
    code, _, _, err, seen = two_people_with_web
    if seen is None:
        pytest.skip("--web needs the 'web' extra (aiohttp)")
    assert code == 0, err
    assert seen, "the web view never showed a record with a scene"
    rec = seen[-1]
    assert rec["image"] == "/camera/color/image_raw" and len(rec["people"]) == 2
    assert {p["id"] for p in rec["scene"]["people"]} <= {t for t in rec["track_ids"] if t is not None} | \
        {-1 - p["index"] for p in rec["people"]}
