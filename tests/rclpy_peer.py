"""A real ROS 2 peer for ``egodist ros``: ROS 2's own client library (rclpy, on Fast DDS), run by the Python
of a venv that has it (``make rclpy``: .venv-rclpy-jazzy, .venv-rclpy-kilted), never by egodist's.

Two rclpy nodes in one process:

- ``camera``: a camera driver. It publishes ``sensor_msgs/Image`` (rgb8, the pixels of ``--image``, a .npy
  H x W x 3 uint8 RGB array) with the sensor-data QoS (best effort, keep last 5, volatile: what
  ``rclpy.qos.qos_profile_sensor_data`` is, and what camera drivers offer for images), and its
  ``sensor_msgs/CameraInfo`` (``--fx``, ``--cx``, ``--cy``) with the ROS 2 default QoS (reliable), each
  image stamped with the node's clock (the system time) and ``--frame-id``, at ``--rate`` Hz.
- ``consumer``: subscribes to egodist's MarkerArray, PoseArray (join goals) and ``people_json``
  (the types whose Python packages install from PyPI), and reads the ROS graph.

It waits until a subscriber has matched its image publisher (egodist has loaded its model and joined the
domain), then publishes. Two modes:

- ``check``: until ``--want`` people_json records with people have arrived (and, with ``--want-goals``,
  a PoseArray with a pose), then it reads egodist's endpoints from the graph, prints the line ``ready``
  and waits for the line ``gone`` on stdin (the test has stopped egodist), then for the node to leave
  the graph (at most ``--timeout`` in all).
- ``bench``: publishes for ``--warmup`` + ``--seconds`` and records when each people_json arrived.

Either way it writes what it saw to ``--out`` (JSON) and exits 0; 1 when a wait timed out (what it saw
is written all the same).
"""

from __future__ import annotations

import argparse
import array
import json
import select
import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray


def _stamp(msg_stamp) -> list[int]:
    return [int(msg_stamp.sec), int(msg_stamp.nanosec)]


def _endpoint(e) -> dict:
    q = e.qos_profile
    return {"node": e.node_name, "namespace": e.node_namespace, "type": e.topic_type,
            "reliability": q.reliability.name, "durability": q.durability.name}


class Peer:
    def __init__(self, args: argparse.Namespace):
        self.args = args
        self.camera = rclpy.create_node("camera")
        self.consumer = rclpy.create_node("consumer")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.camera)
        self.executor.add_node(self.consumer)
        rgb = np.load(args.image)
        self.height, self.width = int(rgb.shape[0]), int(rgb.shape[1])
        self.pixels = array.array("B", np.ascontiguousarray(rgb, dtype=np.uint8).tobytes())  # made once
        self.pub_image = self.camera.create_publisher(Image, args.image_topic, qos_profile_sensor_data)
        self.pub_info = self.camera.create_publisher(CameraInfo, args.info_topic, QoSProfile(depth=10))
        ns = args.egodist_ns.rstrip("/")
        self.sent: list[dict] = []  # stamp, wall time of the publish
        self.markers: list[dict] = []
        self.goals: list[dict] = []
        self.people: list[dict] = []
        self.consumer.create_subscription(MarkerArray, f"{ns}/egodist/markers", self._on_markers, 10)
        self.consumer.create_subscription(PoseArray, f"{ns}/egodist/join_goals", self._on_goals, 10)
        self.consumer.create_subscription(String, f"{ns}/egodist/people_json", self._on_people, 10)

    # -- the consumer
    def _on_markers(self, msg: MarkerArray) -> None:
        self.markers.append({"t": time.time(), "markers": [
            {"stamp": _stamp(m.header.stamp), "frame_id": m.header.frame_id, "ns": m.ns, "id": m.id,
             "type": m.type, "action": m.action, "text": m.text, "z": m.pose.position.z} for m in msg.markers]})

    def _on_goals(self, msg: PoseArray) -> None:
        self.goals.append({"t": time.time(), "stamp": _stamp(msg.header.stamp), "frame_id": msg.header.frame_id,
                           "poses": [[p.position.x, p.position.y, p.position.z] for p in msg.poses]})

    def _on_people(self, msg: String) -> None:
        rec = json.loads(msg.data)
        keep = {k: rec.get(k) for k in ("frame", "source_time_s", "timestamp_s", "dropped", "track_ids", "width",
                                        "height", "camera")}
        keep["people"] = [{k: p.get(k) for k in ("depth_m", "torso", "box", "score", "track_id", "keypoints")}
                          for p in rec.get("people", [])]
        keep["t"] = time.time()
        self.people.append(keep)

    # -- the camera
    def publish(self, i: int) -> None:
        now = self.camera.get_clock().now().to_msg()
        a = self.args
        info = CameraInfo()
        info.header.stamp, info.header.frame_id = now, a.frame_id
        info.width, info.height, info.distortion_model = self.width, self.height, "plumb_bob"
        info.d = [0.0] * 5
        info.k = [a.fx, 0.0, a.cx, 0.0, a.fx, a.cy, 0.0, 0.0, 1.0]
        info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        info.p = [a.fx, 0.0, a.cx, 0.0, 0.0, a.fx, a.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        img = Image()
        img.header.stamp, img.header.frame_id = now, a.frame_id
        img.height, img.width, img.encoding, img.is_bigendian, img.step = (self.height, self.width, "rgb8", 0,
                                                                           self.width * 3)
        img.data = self.pixels
        self.pub_info.publish(info)
        self.pub_image.publish(img)
        self.sent.append({"i": i, "stamp": _stamp(now), "t": time.time()})

    # -- the graph
    def egodist_in_graph(self) -> bool:
        return (self.args.node, self.args.egodist_ns) in self.consumer.get_node_names_and_namespaces()

    def graph(self) -> dict:
        c, a = self.consumer, self.args
        pubs = c.get_publisher_names_and_types_by_node(a.node, a.egodist_ns)
        subs = c.get_subscriber_names_and_types_by_node(a.node, a.egodist_ns)
        out = {"nodes": sorted([list(n) for n in c.get_node_names_and_namespaces()]),
               "publishers": {t: list(ty) for t, ty in pubs}, "subscribers": {t: list(ty) for t, ty in subs},
               "publisher_qos": {}, "subscriber_qos": {}}
        for t, _ in pubs:
            out["publisher_qos"][t] = [_endpoint(e) for e in c.get_publishers_info_by_topic(t)]
        for t, _ in subs:
            out["subscriber_qos"][t] = [_endpoint(e) for e in c.get_subscriptions_info_by_topic(t)]
        return out

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.01))

    def result(self, **extra) -> dict:
        return dict(sent=self.sent, markers=self.markers, goals=self.goals, people=self.people,
                    rmw=rclpy.get_rmw_implementation_identifier(), image_size=[self.width, self.height], **extra)


def _stdin_line(timeout_s: float) -> str | None:
    ready, _, _ = select.select([sys.stdin], [], [], max(timeout_s, 0.0))
    return sys.stdin.readline().strip() if ready else None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("check", "bench"))
    ap.add_argument("--image", required=True, help=".npy, H x W x 3 uint8 RGB")
    ap.add_argument("--fx", type=float, required=True)
    ap.add_argument("--cx", type=float, required=True)
    ap.add_argument("--cy", type=float, required=True)
    ap.add_argument("--rate", type=float, default=10.0)
    ap.add_argument("--frame-id", default="camera_color_optical_frame")
    ap.add_argument("--image-topic", default="/camera/color/image_raw")
    ap.add_argument("--info-topic", default="/camera/color/camera_info")
    ap.add_argument("--node", default="egodist")
    ap.add_argument("--egodist-ns", default="/")
    ap.add_argument("--want", type=int, default=5)
    ap.add_argument("--want-goals", action="store_true")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--warmup", type=float, default=3.0)
    ap.add_argument("--timeout", type=float, default=120.0)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()

    rclpy.init()
    peer = Peer(args)
    ok = False
    res: dict = {}
    deadline = time.monotonic() + args.timeout
    try:
        while peer.pub_image.get_subscription_count() == 0 and time.monotonic() < deadline:
            peer.spin_for(0.05)  # egodist loads its model, then joins the domain
        matched = peer.pub_image.get_subscription_count() > 0
        res["matched_s"] = args.timeout - (deadline - time.monotonic()) if matched else None
        res["in_graph_at_match"] = peer.egodist_in_graph()
        period = 1.0 / args.rate
        i, next_t = 0, time.monotonic()
        end = time.monotonic() + args.warmup + args.seconds if args.mode == "bench" else deadline
        res["publish_from"] = time.time()

        def done() -> bool:
            if args.mode == "bench":
                return False
            with_people = [p for p in peer.people if p["people"]]
            return len(with_people) >= args.want and (not args.want_goals or any(g["poses"] for g in peer.goals))

        while matched and time.monotonic() < end and not done():
            if time.monotonic() >= next_t:
                i += 1
                peer.publish(i)
                next_t += period
                if next_t < time.monotonic():  # the publisher fell behind: no burst to catch up
                    next_t = time.monotonic() + period
            peer.executor.spin_once(timeout_sec=max(min(next_t - time.monotonic(), 0.01), 0.0))
        res["publish_to"] = time.time()
        if args.mode == "bench":
            peer.spin_for(1.0)  # the last images' results
            ok = matched
        elif done():
            peer.spin_for(0.3)
            res["graph"] = peer.graph()
            print("ready", flush=True)
            line = None
            while line != "gone" and time.monotonic() < deadline:
                peer.spin_for(0.05)
                line = _stdin_line(0.05)
                if line == "":  # stdin closed
                    break
            while peer.egodist_in_graph() and time.monotonic() < deadline:
                peer.spin_for(0.05)
            res["left_graph"] = not peer.egodist_in_graph()
            res["nodes_after"] = sorted([list(n) for n in peer.consumer.get_node_names_and_namespaces()])
            ok = line == "gone" and res["left_graph"]
    finally:
        with open(args.out, "w", encoding="utf-8") as f:
            json.dump(peer.result(ok=ok, **res), f)
        peer.executor.shutdown()
        peer.camera.destroy_node()
        peer.consumer.destroy_node()
        rclpy.try_shutdown()
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
