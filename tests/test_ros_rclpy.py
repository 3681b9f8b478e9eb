"""``egodist ros`` against a real ROS 2 peer: ROS 2's own client library (rclpy on Fast DDS, Jazzy and Kilted)
is the camera driver and the consumer (tests/rclpy_peer.py, run by the Python of .venv-rclpy-<distro>, which
``make test`` makes; ``make rclpy`` makes them alone). egodist runs as ``python -m egodist ros`` on Cyclone DDS
in its own process, as on a robot. Loopback only: Fast DDS with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``,
Cyclone DDS with a loopback ``CYCLONEDDS_URI``, a random domain id per test; every wait bounded, both
processes killed in the end whatever happened.

The image: two copies of the astronaut photo side by side on a 640x480 canvas (an F-formation, so the join
goals have a pose), rgb8, with a CameraInfo of a 60-degree camera; egodist takes the camera from it."""

from __future__ import annotations

import json
import math
import os
import random
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
pytest.importorskip("cyclonedds")

import cv2  # noqa: E402

from egodist.ros.dds import loopback_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PHOTO = ROOT / "examples" / "data" / "astronaut.jpg"
PEER = Path(__file__).with_name("rclpy_peer.py")
W, H = 640, 480
FX = (W / 2) / math.tan(math.radians(60.0) / 2)  # what `--hfov 60` makes of a 640 px wide image
CX, CY = (W - 1) / 2, (H - 1) / 2
FRAME_ID = "camera_color_optical_frame"
IMAGE_TOPIC, INFO_TOPIC = "/camera/color/image_raw", "/camera/color/camera_info"
# What egodist's converter (src/egodist/ros/convert.py) publishes for tracked people in a group: each topic
# with its type, as the ROS graph must show it (plus /humans/bodies/<id>/skeleton2d per body).
PUBLISHED = {
    "/humans/bodies/tracked": "hri_msgs/msg/IdsList",
    "/humans/candidate_matches": "hri_msgs/msg/IdsMatch",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/humans/interactions/groups": "hri_msgs/msg/Group",
    "/egodist/detections": "vision_msgs/msg/Detection3DArray",
    "/people": "people_msgs/msg/People",
    "/egodist/markers": "visualization_msgs/msg/MarkerArray",
    "/egodist/join_goals": "geometry_msgs/msg/PoseArray",
    "/egodist/people_json": "std_msgs/msg/String",
}
SUBSCRIBED = {
    IMAGE_TOPIC: "sensor_msgs/msg/Image",
    INFO_TOPIC: "sensor_msgs/msg/CameraInfo",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
}


def peer_python(distro: str) -> Path:
    """The Python of the venv with ``distro``'s rclpy (``$EGODIST_RCLPY_<DISTRO>``, else .venv-rclpy-<distro>)."""
    return Path(os.environ.get(f"EGODIST_RCLPY_{distro.upper()}") or ROOT / f".venv-rclpy-{distro}" / "bin" / "python")


def _need_rclpy(distro: str) -> Path:
    py = peer_python(distro)
    if not py.exists():
        pytest.skip(f"no ROS 2 {distro} rclpy at {py} (make rclpy makes .venv-rclpy-{distro}; make test does too)")
    return py


def two_people() -> np.ndarray:
    """640x480 BGR: the photo twice, the left copy mirrored (the two face each other a little), feet low."""
    small = cv2.resize(cv2.imread(str(PHOTO)), (300, 300))
    canvas = np.full((H, W, 3), 128, np.uint8)
    canvas[180:, 20:320] = cv2.flip(small, 1)
    canvas[180:, 320:620] = small
    return canvas


def peer_env(domain: int) -> dict:
    """rclpy's environment: Fast DDS on loopback, the domain; nothing of egodist's (no PYTHONPATH to src)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CYCLONEDDS_URI", "RMW_IMPLEMENTATION")}
    return dict(env, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                RMW_IMPLEMENTATION="rmw_fastrtps_cpp")


def egodist_env(domain: int) -> dict:
    return dict(os.environ, CYCLONEDDS_URI=loopback_config(), ROS_DOMAIN_ID=str(domain),
                PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))


def random_domain() -> int:
    return random.SystemRandom().randrange(1, 230)


def _line(proc: subprocess.Popen, timeout_s: float) -> str | None:
    """The next line of ``proc``'s stdout, or None after ``timeout_s`` or at its end."""
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout_s):
            return None
    line = proc.stdout.readline()
    return line.strip() if line else None


def _kill(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        try:
            p.communicate(timeout=10)
        except (subprocess.TimeoutExpired, ValueError, OSError):
            pass


@pytest.fixture(scope="module")
def image_files(tmp_path_factory) -> tuple[Path, Path, list[dict]]:
    """The image as PNG (for ``egodist estimate``) and as .npy RGB (for the driver), and estimate's people."""
    d = tmp_path_factory.mktemp("rclpy")
    bgr = two_people()
    png, npy, out = d / "two.png", d / "two.npy", d / "estimate.jsonl"
    assert cv2.imwrite(str(png), bgr)
    np.save(npy, np.ascontiguousarray(cv2.imread(str(png))[:, :, ::-1]))  # the PNG's pixels, as rgb8
    subprocess.run([sys.executable, "-m", "egodist", "estimate", str(png), "--hfov", "60", "--out", str(out)],
                   env=egodist_env(0), capture_output=True, text=True, timeout=180, check=True)
    people = json.loads(out.read_text().splitlines()[0])["people"]
    assert len(people) == 2, people
    return png, npy, sorted(people, key=lambda p: p["torso"][0])


def _stamp_s(stamp: list[int]) -> float:
    return stamp[0] + stamp[1] * 1e-9


@pytest.fixture(params=["jazzy", "kilted"])
def rclpy_python(request) -> tuple[str, Path]:
    """(distro, the Python of its rclpy venv); a skip, before anything else is set up, where it is absent."""
    return request.param, _need_rclpy(request.param)


def test_rclpy_camera_driver_and_consumer(rclpy_python, image_files, tmp_path: Path) -> None:
    distro, py = rclpy_python
    _, npy, estimated = image_files
    domain = random_domain()
    out = tmp_path / "peer.json"
    node = subprocess.Popen(
        [sys.executable, "-m", "egodist", "ros", "--domain-id", str(domain), "--image-topic", IMAGE_TOPIC,
         "--camera-info-topic", INFO_TOPIC, "--camera-info-timeout", "120", "--camera-height", "1.2",
         "--people-frame", "base_footprint"],
        env=egodist_env(domain), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    peer = subprocess.Popen(
        [str(py), str(PEER), "check", "--image", str(npy), "--fx", repr(FX), "--cx", repr(CX), "--cy", repr(CY),
         "--rate", "10", "--frame-id", FRAME_ID, "--image-topic", IMAGE_TOPIC, "--info-topic", INFO_TOPIC,
         "--want", "6", "--want-goals", "--timeout", "150", "--out", str(out)],
        env=peer_env(domain), stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 160
        line = None
        while line != "ready" and time.monotonic() < deadline and peer.poll() is None:
            line = _line(peer, 1.0)
        assert line == "ready", f"the rclpy peer did not get egodist's results; node: {node.poll()}"
        node.send_signal(signal.SIGINT)
        _, err = node.communicate(timeout=60)
        assert peer.stdin is not None
        peer.stdin.write("gone\n")
        peer.stdin.flush()
        _, peer_err = peer.communicate(timeout=60)
    finally:
        _kill(node, peer)
    res = json.loads(out.read_text())
    assert peer.returncode == 0, peer_err[-3000:]
    assert node.returncode == 130, err
    assert "Traceback" not in err, err
    # the camera came from the driver's CameraInfo (reliable writer, egodist's best-effort reader)
    assert f"camera from {INFO_TOPIC}: fx 554.256 fy 554.256 cx 319.5 cy 239.5 (640x480)" in err, err
    assert res["rmw"] == "rmw_fastrtps_cpp"

    # -- the ROS graph, as rclpy sees it: the node, each topic with its one type, the QoS
    g = res["graph"]
    assert ["egodist", "/"] in g["nodes"]
    bodies = sorted({t for p in res["people"] for t in (p["track_ids"] or []) if t is not None})
    assert len(bodies) == 2, res["people"]
    expected = dict(PUBLISHED, **{f"/humans/bodies/b{t:05d}/skeleton2d": "hri_msgs/msg/Skeleton2D" for t in bodies})
    assert g["publishers"] == {t: [ty] for t, ty in expected.items()}
    assert g["subscribers"] == {t: [ty] for t, ty in SUBSCRIBED.items()}
    # per topic (`ros2 topic info -v`): egodist's one endpoint with its type and QoS. Jazzy names its node;
    # Kilted's graph cache does not join a topic's endpoints with egodist's announcement (it names them
    # _CREATED_BY_BARE_DDS_APP_ while listing them under the node above): docs/ros.md
    owner = "egodist" if distro == "jazzy" else "_CREATED_BY_BARE_DDS_APP_"
    for t, eps in g["publisher_qos"].items():
        assert [(e["reliability"], e["durability"], e["type"], e["node"]) for e in eps] == [
            ("RELIABLE", "VOLATILE", expected[t], owner)], t
    sub_qos = {t: [(e["reliability"], e["durability"], e["node"]) for e in eps]
               for t, eps in g["subscriber_qos"].items() if t != IMAGE_TOPIC and t != INFO_TOPIC}
    assert sub_qos == {"/tf": [("RELIABLE", "VOLATILE", owner)], "/tf_static": [("RELIABLE", "TRANSIENT_LOCAL", owner)]}
    for t in (IMAGE_TOPIC, INFO_TOPIC):  # the camera's topics: egodist's best-effort reader (the driver has none)
        assert [(e["reliability"], e["durability"], e["node"]) for e in g["subscriber_qos"][t]] == [
            ("BEST_EFFORT", "VOLATILE", owner)], t
    assert res["left_graph"] and ["egodist", "/"] not in res["nodes_after"]  # withdrawn when it stopped

    # -- the messages carry the images' stamps
    sent = {tuple(s["stamp"]) for s in res["sent"]}
    sent_s = np.array(sorted(_stamp_s(list(s)) for s in sent))
    assert len(sent) == len(res["sent"]) >= 6
    goals = res["goals"]
    assert goals and all(tuple(m["stamp"]) in sent and m["frame_id"] == "base_footprint" for m in goals)
    with_pose = [m for m in goals if m["poses"]]
    assert with_pose
    for m in with_pose:
        for x, _, z in m["poses"]:
            assert z == pytest.approx(0.0, abs=1e-6) and x > 0  # on the floor, in front of the camera
    markers = [mk for m in res["markers"] for mk in m["markers"]]
    assert markers and all(tuple(mk["stamp"]) in sent for mk in markers)
    assert {mk["id"] for mk in markers if mk["ns"] == "egodist/bodies" and mk["action"] == 0} == set(bodies)
    assert all(mk["frame_id"] == FRAME_ID for mk in markers if mk["ns"] != "egodist/groups")
    assert any(mk["ns"] == "egodist/groups" and mk["frame_id"] == "base_footprint" for mk in markers)
    people = res["people"]
    frames = [p["frame"] for p in people]
    assert frames == sorted(set(frames))
    for p in people:  # source_time_s: the image's stamp (rounded to 0.1 ms)
        assert np.min(np.abs(sent_s - p["source_time_s"])) <= 5.1e-5, p["source_time_s"]
    assert {round(_stamp_s(m["stamp"]), 4) for m in with_pose} <= {p["source_time_s"] for p in people}

    # -- egodist's depths on this image equal `egodist estimate` on it with the same camera, on the images
    # the pose model ran on (a live node takes key frames when the model falls behind: the others carry
    # the keypoints by optical flow, egodist.stream.keyframes)
    with_people = [p for p in people if p["people"] and p.get("key_frame", True)]
    assert len(with_people) >= 4
    for p in with_people:
        got = sorted(p["people"], key=lambda q: q["torso"][0])
        assert [q["depth_m"] for q in got] == pytest.approx([e["depth_m"] for e in estimated], abs=1.5e-3)
        for q, e in zip(got, estimated):
            assert q["torso"] == pytest.approx(e["torso"], abs=0.02)


def test_node_config_puts_the_users_cyclonedds_uri_after_egodists() -> None:
    """``egodist ros`` configures Cyclone DDS with :data:`COMPATIBILITY` and then the user's CYCLONEDDS_URI
    (read by Cyclone DDS: an unknown element in it is refused), never instead of it."""
    from cyclonedds.core import DDSException
    from cyclonedds.domain import Domain

    from egodist.ros.dds import COMPATIBILITY, node_config

    assert node_config(None) == node_config("  ") and COMPATIBILITY in node_config(None)
    user = loopback_config()
    cfg = node_config(user)
    assert cfg.index(COMPATIBILITY) < cfg.index(user)
    dom = Domain(random_domain(), cfg)
    del dom
    with pytest.raises(DDSException):
        Domain(random_domain(), node_config("<General><NoSuchElement>1</NoSuchElement></General>"))
