"""``egodist ros``: a ROS 2 node: camera images in over DDS, people's distances out as ROS 2 messages."""

from __future__ import annotations

import argparse
import os
import sys
import threading

from egodist.camera import CameraError
from egodist.camera.extrinsics import scene_pitch_deg
from egodist.cli import _args
from egodist.cli._args import (
    CAMERA_FLAGS,
    add_camera_arguments,
    add_pose_arguments,
    add_scene_arguments,
    add_tf_arguments,
    camera_from_args,
    check_scene_arguments,
    path_arg,
)

EXAMPLES = """examples:
  egodist ros --image-topic /camera/color/image_raw --camera-info-topic /camera/color/camera_info
      a RealSense (realsense2_camera) on a robot: the camera from its camera_info
  egodist ros --image-topic /camera/color/image_raw --hfov 60 --camera-height 1.2 --pitch 10 \\
          --people-frame base_footprint
      a camera without camera_info; /people and join goals on the floor below the camera
  egodist ros --image-topic /camera/image_raw/compressed --compressed --domain-id 7 --namespace front
      JPEG images (image_transport's compressed); topics under /front/humans/..., /front/egodist/...
  egodist ros --image-topic /camera/color/image_raw --hfov 60 --web 0.0.0.0:8080
      watch the node from a laptop or phone on the robot's network: http://ROBOT:8080/ (docs/web.md)
  egodist ros --params-file egodist.yaml
      parameters from a ROS 2 parameters file:  egodist: {ros__parameters: {image_topic: ..., hfov: 60}}
      (keys are the flag names with underscores; a flag on the command line wins)

Out, per processed image, stamped with the image's header (stamp and frame_id): /humans/bodies/tracked,
/tf (body_<id> frames), /humans/bodies/<id>/skeleton2d, /humans/candidate_matches,
/humans/interactions/groups, /egodist/detections, /people, /egodist/markers, /egodist/join_goals,
/egodist/people_json (docs/ros.md). Images are read with the sensor-data QoS (best effort); the newest
image is always the one processed, older ones are dropped and counted. Bad messages are reported on
stderr and skipped. With no camera flag the camera comes from camera_info; none within
--camera-info-timeout is a refusal (exit 2). Ctrl-C or SIGTERM: markers deleted, exit 130.
Needs the 'ros' extra (pip install 'egodist[ros]'): Cyclone DDS speaks to ROS 2 nodes on the
same domain whose RMW is Cyclone DDS or Fast DDS (both speak DDS-RTPS); set CYCLONEDDS_URI as usual.
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "ros",
        help="a ROS 2 node: image topic in, ROS4HRI bodies, detections, people and markers out",
        description="A ROS 2 node over Cyclone DDS: each image of a camera topic gives the people's distances "
                    "as ROS 2 messages.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r = p.add_argument_group("ROS 2")
    r.add_argument("--image-topic", metavar="TOPIC", help="sensor_msgs/Image (rgb8, bgr8, mono8, mono16) topic")
    r.add_argument("--compressed", action="store_true",
                   help="the image topic is sensor_msgs/CompressedImage (jpeg or png)")
    r.add_argument("--camera-info-topic", metavar="TOPIC",
                   help="sensor_msgs/CameraInfo topic (default: the image topic's sibling camera_info)")
    r.add_argument("--camera-info-timeout", type=_args.SECONDS, default=5.0, metavar="S",
                   help="with no camera flag: seconds to wait for a usable camera_info (default 5)")
    r.add_argument("--namespace", default="", metavar="NS",
                   help="put the output topics under /NS (not /tf); default: none")
    r.add_argument("--domain-id", type=_args.int_range(0, 232), default=None, metavar="N",
                   help="DDS domain id (default: $ROS_DOMAIN_ID, else 0)")
    r.add_argument("--ros-distro", choices=("jazzy", "humble"), default="jazzy",
                   help="message definitions of this ROS 2 distro (default jazzy)")
    r.add_argument("--node-name", default="egodist", metavar="NAME", help="the node's name (default egodist)")
    r.add_argument("--params-file", type=path_arg, metavar="FILE.yaml",
                   help="ROS 2 parameters YAML: NODE_NAME: {ros__parameters: {flag_name: value}}; flags win")
    r.add_argument("--people-frame", metavar="FRAME",
                   help="give /people and join goals in this floor frame (REP 103, origin below the camera at "
                        "--camera-height, --pitch), not the camera frame")
    r.add_argument("--camera-frame", metavar="FRAME", default="camera_optical_frame",
                   help="frame_id for images whose header has none (default: %(default)s)")
    r.add_argument("--lost-after", type=_args.SECONDS, default=2.0, metavar="S",
                   help="report the camera lost after S seconds without an image (default 2); the node waits on")
    r.add_argument("--max-frames", type=_args.FRAMES, metavar="N", help="stop after N processed images")
    r.add_argument("--quiet", action="store_true", help="no summary on stderr")
    _args.add_web_argument(r)
    add_camera_arguments(p)
    add_pose_arguments(p)
    add_scene_arguments(p)
    _args.add_budget_arguments(p)
    add_tf_arguments(p, "the robot")
    t = p.add_argument_group("tracking and smoothing")
    t.add_argument("--no-track", action="store_true", help="no ids and no smoothing: raw per-frame values only")
    t.add_argument("--lost-s", type=_args.SECONDS, default=1.0, metavar="S",
                   help="an unseen person keeps the id this long (default 1)")
    p.set_defaults(func=run, _parser=p)
    return p


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def apply_params_file(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """Values of a ROS 2 parameters YAML into ``args`` where the command line left the default.
    CameraError (a usage error) for a file that cannot be read or a key that is no flag."""
    import yaml

    path = args.params_file
    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except (OSError, yaml.YAMLError) as exc:
        raise CameraError(f"--params-file {path}: {exc}") from None
    if not isinstance(doc, dict):
        raise CameraError(f"--params-file {path}: not a ROS 2 parameters file (NODE: {{ros__parameters: ...}})")
    params: dict = {}
    for key in ("/**", args.node_name, "/" + args.node_name.lstrip("/")):
        sect = doc.get(key)
        if isinstance(sect, dict) and isinstance(sect.get("ros__parameters"), dict):
            params.update(sect["ros__parameters"])
    if not params:
        raise CameraError(f"--params-file {path}: no '{args.node_name}: {{ros__parameters: ...}}' (or '/**') in it")
    actions = {a.dest: a for a in parser._actions}
    camera_on_line = any(getattr(args, k, None) is not None for k in CAMERA_FLAGS)
    for key, value in params.items():
        dest = str(key).replace("-", "_")
        act = actions.get(dest)
        if act is None or dest in ("help", "params_file", "func", "_parser"):
            raise CameraError(f"--params-file {path}: unknown parameter {key!r} (the flags' names with underscores)")
        if dest in CAMERA_FLAGS and camera_on_line:
            continue
        if getattr(args, dest) != act.default:  # given on the command line: the flag wins
            continue
        v: object
        try:
            if act.nargs == 0:  # store_true
                if not isinstance(value, bool):
                    raise ValueError("must be true or false")
                v = value
            else:
                text = ",".join(str(x) for x in value) if isinstance(value, list) else str(value)
                v = act.type(text) if callable(act.type) else text
                if act.choices is not None and v not in act.choices:
                    raise ValueError(f"must be one of {', '.join(map(str, act.choices))}")
        except (argparse.ArgumentTypeError, ValueError) as exc:
            raise CameraError(f"--params-file {path}: {key}: {exc}") from None
        setattr(args, dest, v)


def run(args: argparse.Namespace) -> int:
    from egodist.errors import EXIT_USAGE

    try:
        if args.params_file:
            apply_params_file(args, args._parser)
        if not args.image_topic:
            raise CameraError("--image-topic is needed (or image_topic in --params-file)")
        from egodist.ros.graph import check_node_name

        try:
            check_node_name(args.node_name, "/" + args.namespace.strip("/"))
        except ValueError as exc:
            raise CameraError(f"--node-name/--namespace: {exc}") from None
        camera = camera_from_args(args)
        if camera is not None:
            check_scene_arguments(args, camera)
    except CameraError as exc:
        _say(f"egodist ros: {exc}")
        return EXIT_USAGE
    web_sock = None
    if args.web:
        from egodist.web.server import WebError, bind

        try:  # before DDS and the model: a port in use costs nothing
            web_sock = bind(*args.web)
        except WebError as exc:
            _say(f"egodist ros: {exc}")
            return EXIT_USAGE
    try:
        return _run(args, camera, web_sock)
    finally:
        if web_sock is not None:
            web_sock.close()


def _run(args: argparse.Namespace, camera, web_sock) -> int:
    from egodist.batch.one_source import install_stop_handlers
    from egodist.cli._run_settings import scene_settings_from_args
    from egodist.cli.run import _processor, _Refused
    from egodist.errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE
    try:
        import cyclonedds  # noqa: F401
        import rosbags  # noqa: F401
    except ImportError:
        _say("egodist ros: needs Cyclone DDS and rosbags: pip install 'egodist[ros]'")
        return EXIT_USAGE
    from egodist.ros.convert import Converter, PeopleFrame
    from egodist.ros.dds import Participant, node_config
    from egodist.ros.node import NoCamera, NodeConfig, RosNode, sibling_camera_info
    from egodist.ros.types import typestore

    domain = args.domain_id
    if domain is None:
        env = os.environ.get("ROS_DOMAIN_ID", "").strip()
        domain = int(env) if env.isdigit() and int(env) <= 232 else 0
    info_topic = args.camera_info_topic or sibling_camera_info(args.image_topic)
    frames_origin = None if camera is not None else f"camera_info:{info_topic}"

    class _Src:  # what _processor reads of a source: a camera, live (key frames when the model lags)
        fps = 30.0
        live = True

    try:
        processor = _processor(args, _Src(), camera, frames_origin, scene=scene_settings_from_args(args, messages=True))
    except (_Refused, CameraError) as exc:
        _say(f"egodist ros: {exc}")
        return EXIT_USAGE
    people = (PeopleFrame(args.people_frame, args.camera_height, scene_pitch_deg(args.pitch))
              if args.people_frame else None)
    converter = Converter(typestore(args.ros_distro), people_frame=people, camera_frame_id=args.camera_frame)
    config = NodeConfig(image_topic=args.image_topic, camera_info_topic=info_topic, compressed=args.compressed,
                        namespace=args.namespace, camera_info_timeout_s=args.camera_info_timeout,
                        lost_after_s=args.lost_after, max_frames=args.max_frames,
                        pitch_given=args.pitch is not None, base_frame=args.base_frame or None)
    web = server = None
    sinks = []
    if web_sock is not None:
        from egodist.web.publisher import WebPublisher
        from egodist.web.server import WebError, serve

        web = WebPublisher("ros", args.image_topic)
        try:
            server = serve(web, web_sock)
        except WebError as exc:
            _say(f"egodist ros: {exc}")
            return EXIT_USAGE
        sinks.append(_web_sink(web, args.min_score))
    # CYCLONEDDS_URI as the user set it, after egodist's compatibility settings (Fast DDS 3 peers: ros/dds.py)
    participant = Participant(domain, args.ros_distro, config=node_config(os.environ.get("CYCLONEDDS_URI")))
    node = RosNode(participant, processor, converter, config, _say, camera_given=camera is not None,
                   node_name=args.node_name, sinks=sinks)
    if not args.quiet:
        _say(f"egodist ros: node {args.node_name} on domain {domain}: {args.image_topic}"
             f"{' (compressed)' if args.compressed else ''} -> {node.topic('/humans/bodies/tracked')}, ...")
    if server is not None:
        _say(f"egodist ros: live view at {server.url}")
    stop = threading.Event()
    restore = install_stop_handlers(stop)
    try:
        stats = node.spin(stop)
    except NoCamera as exc:
        _say(f"egodist ros: {exc}")
        return EXIT_USAGE
    finally:
        restore()
        node.graph.close()  # on every way out, the node leaves the ROS graph
        if web is not None and server is not None:
            web.close()
            server.close()
    if not args.quiet:
        bad = ", ".join(f"{n} {k}" for k, n in sorted(node.report.counts.items()))
        _say(f"egodist ros: {stats.frames} images processed, {stats.dropped} dropped, {stats.people} person "
             f"detections" + (f"; skipped: {bad}" if bad else "") + (" (interrupted)" if stats.interrupted else ""))
    return EXIT_INTERRUPTED if stats.interrupted else EXIT_OK


def _web_sink(web, min_score: float):
    """The node's record, with its scene (the node always builds one; its people_json has none), to the
    web view; the annotated frame drawn only when a browser shows it, as --video-out draws it."""
    from egodist.output.video import draw_frame

    def sink(fr, record: dict, scene) -> None:
        rec = record if scene is None else {**record, "scene": scene.to_dict()}
        web.publish(rec, lambda: draw_frame(fr, min_score), latency_s=fr.total_s)

    return sink
