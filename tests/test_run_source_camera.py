"""``egodist run`` on an RGB-D recording measures with the recording's own camera when given none,
reads a bag of colour alone (depth is optional for run), and ``collect`` still needs the depth."""

import json

import cv2
import numpy as np
import pytest

from egodist.camera import EAR_TORSO_LENGTH_M
from egodist.cli.main import main
from egodist.sources.rgbd.open import rgbd_kind
from rgbd_recordings import DEPTH, depth_image, to_u16, torso_of

FX, FY, CX, CY = 612.3, 611.8, 255.0, 256.5


def write_ros2_bag(path, bgr, n, *, depth=None, tf=()):
    """A ROS 2 bag: /camera/color/image_raw (rgb8) and /camera/color/camera_info with the intrinsics
    above, and /camera/aligned_depth_to_color/image_raw (16UC1 mm) when ``depth`` is given. ``tf``:
    (t, static, [(parent, child, xyz, quaternion xyzw), ...]) written to /tf_static or /tf at t."""
    pytest.importorskip("rosbags")
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    IMG, INFO = "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"
    h, w = bgr.shape[:2]

    def header(t):
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(t % 1 * 1e9)),
                                        frame_id="camera_color_optical_frame")

    def image(t, arr, encoding):
        data = np.ascontiguousarray(arr).view(np.uint8).reshape(-1)
        return T[IMG](header=header(t), height=h, width=w, encoding=encoding, is_bigendian=0,
                      step=data.size // h, data=data)

    k = np.array([FX, 0, CX, 0, FY, CY, 0, 0, 1], float)
    roi = T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    info = T[INFO](header=header(0), height=h, width=w, distortion_model="plumb_bob", d=np.zeros(5), k=k,
                   r=np.eye(3).ravel(), p=np.array([FX, 0, CX, 0, 0, FY, CY, 0, 0, 0, 1, 0], float),
                   binning_x=0, binning_y=0, roi=roi)
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    with Writer(path, version=9) as writer:
        c_info = writer.add_connection("/camera/color/camera_info", INFO, typestore=ts)
        c_img = writer.add_connection("/camera/color/image_raw", IMG, typestore=ts)
        c_dep = writer.add_connection("/camera/aligned_depth_to_color/image_raw", IMG, typestore=ts) \
            if depth is not None else None
        TF = "tf2_msgs/msg/TFMessage"
        c_tf = {static: writer.add_connection("/tf_static" if static else "/tf", TF, typestore=ts)
                for static in {st for _, st, _ in tf}}
        for t, static, edges in tf:
            stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=int(round(t % 1 * 1e9)))
            msg = T[TF](transforms=[T["geometry_msgs/msg/TransformStamped"](
                header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=parent), child_frame_id=child,
                transform=T["geometry_msgs/msg/Transform"](translation=T["geometry_msgs/msg/Vector3"](*xyz),
                                                           rotation=T["geometry_msgs/msg/Quaternion"](*q)))
                for parent, child, xyz, q in edges])
            writer.write(c_tf[static], int(round(t * 1e9)) - 1000, ts.serialize_cdr(msg, TF))
        for i in range(n):
            t = 100 + 0.5 * i
            ns = int(t * 1e9)
            if i == 0:  # CameraInfo after the first image: known before it all the same
                writer.write(c_img, ns, ts.serialize_cdr(image(t, rgb, "rgb8"), IMG))
                writer.write(c_info, ns + 1, ts.serialize_cdr(info, INFO))
            else:
                writer.write(c_info, ns, ts.serialize_cdr(info, INFO))
                writer.write(c_img, ns + 1, ts.serialize_cdr(image(t, rgb, "rgb8"), IMG))
            if c_dep is not None:
                writer.write(c_dep, ns + 2, ts.serialize_cdr(image(t + 0.004, depth, "16UC1"), IMG))
    return path


@pytest.fixture(scope="module")
def photo(astronaut_bgr, movenet):
    return {"bgr": astronaut_bgr, "torso": torso_of(movenet, astronaut_bgr)}


def records(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_run_on_a_bag_uses_its_camera_info_when_given_no_camera(tmp_path, photo):
    depth = to_u16(depth_image(photo["bgr"].shape, photo["torso"]), 1000)
    bag = write_ros2_bag(tmp_path / "rec", photo["bgr"], 3, depth=depth)
    assert rgbd_kind(str(bag)) == "bag"
    out = tmp_path / "x.jsonl"
    assert main(["run", str(bag), "--out", str(out), "--quiet"]) == 0
    recs = records(out)
    assert len(recs) == 3
    for r in recs:
        assert r["camera"]["fx"] == FX
        assert r["camera"]["source"] == "bag:/camera/color/camera_info"  # where the camera came from
        assert r["camera"]["k"] == pytest.approx(FX * EAR_TORSO_LENGTH_M, abs=1e-4)
        assert r["people"][0]["sensor_depth_m"]["pixel"] == pytest.approx(DEPTH, abs=1e-3)
    assert recs[0]["people"][0]["depth_m"] is not None

    # A camera flag wins over the bag's intrinsics.
    out2 = tmp_path / "y.jsonl"
    assert main(["run", str(bag), "--fx", "500", "--out", str(out2), "--quiet"]) == 0
    assert {r["camera"]["fx"] for r in records(out2)} == {500.0}
    assert {r["camera"]["source"] for r in records(out2)} == {"--fx 500"}
    assert main(["run", str(bag), "--hfov", "90", "--out", str(out2), "--quiet"]) == 0
    assert {r["camera"]["fx"] for r in records(out2)} == {256.0}  # (512 / 2) / tan(45 deg)


def test_run_reads_a_bag_of_colour_alone_and_collect_refuses_it(tmp_path, photo, capsys):
    bag = write_ros2_bag(tmp_path / "colour_only", photo["bgr"], 2)
    out = tmp_path / "x.jsonl"
    assert main(["run", str(bag), "--out", str(out), "--quiet"]) == 0
    recs = records(out)
    assert [r["frame"] for r in recs] == [0, 1]
    for r in recs:
        assert r["camera"]["fx"] == FX
        (p,) = r["people"]
        assert p["depth_m"] is not None and "sensor_depth_m" not in p  # no depth image: no sensor reading
    capsys.readouterr()
    assert main(["collect", str(bag), "--out", str(tmp_path / "s.csv"), "--quiet"]) == 2
    assert "no depth image topic found" in capsys.readouterr().err
    assert not (tmp_path / "s.csv").exists()


def test_collect_has_no_method_flag(tmp_path, capsys):
    assert main(["collect", str(tmp_path), "--out", str(tmp_path / "s.csv"), "--method", "paper"]) == 2
    assert "unrecognized arguments: --method" in capsys.readouterr().err


def test_one_detection_of_rgbd_sources(tmp_path):
    flat = tmp_path / "flat"
    flat.mkdir()
    (flat / "a_color.png").write_bytes(b"")
    assert rgbd_kind(str(flat)) is None  # colour files alone are an image folder, not RGB-D
    (flat / "a_depth.png").write_bytes(b"")
    assert rgbd_kind(str(flat)) == "folder"
    assert rgbd_kind("realsense:123") == "realsense"
    assert rgbd_kind("xtion") == "openni2"
    assert rgbd_kind(str(tmp_path / "missing.mp4")) is None


def _camera_on_robot(pitch_deg: float, height_m: float = 1.3):
    """base_footprint -> camera_link (pitched down) -> camera_color_optical_frame, as TF edges."""
    from scipy.spatial.transform import Rotation

    optical = Rotation.from_matrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])).as_quat()
    link = Rotation.from_euler("y", pitch_deg, degrees=True).as_quat()
    return [("base_footprint", "camera_link", (0.1, 0.0, height_m), tuple(link)),
            ("camera_link", "camera_color_optical_frame", (0.0, 0.0, 0.0), tuple(optical))]


def test_run_on_a_bag_takes_the_camera_pitch_and_height_from_its_tf(tmp_path, photo):
    # The static TF says the camera looks 15 degrees down from 1.3 m: the distances are those of --pitch 15,
    # the scene's floor is at 1.3 m, and every record says where the camera pointed.
    bag = write_ros2_bag(tmp_path / "tf", photo["bgr"], 3, tf=[(100.0, True, _camera_on_robot(15.0))])
    out, given, level = tmp_path / "tf.jsonl", tmp_path / "given.jsonl", tmp_path / "level.jsonl"
    assert main(["run", str(bag), "--out", str(out), "--quiet", "--scene"]) == 0
    assert main(["run", str(bag), "--out", str(given), "--quiet", "--pitch", "15", "--camera-height", "1.3",
                 "--scene"]) == 0
    assert main(["run", str(bag), "--out", str(level), "--quiet", "--pitch", "0"]) == 0
    tf, pitched, flat = records(out), records(given), records(level)
    for r, g, f in zip(tf, pitched, flat, strict=True):
        assert r["camera"]["pitch_deg"] == pytest.approx(15.0, abs=1e-6)
        assert r["camera_pose"] == {"pitch_deg": 15.0, "roll_deg": 0.0, "height_m": 1.3,
                                    "base_frame": "base_footprint", "camera_frame": "camera_color_optical_frame"}
        assert r["people"][0]["depth_m"] == g["people"][0]["depth_m"]
        assert r["scene"]["people"] == g["scene"]["people"]
        assert f["camera"]["pitch_deg"] == 0.0  # --pitch wins over TF
    assert tf[0]["people"][0]["depth_m"] != flat[0]["people"][0]["depth_m"]  # the pitch changed the distance


def test_a_moving_head_on_tf_and_a_tree_that_does_not_reach_the_base(tmp_path, photo, capsys):
    # The camera tilts on /tf (a pan-tilt head): 0, 10, 20 degrees at the three images' stamps.
    tilt = [(100.0 + 0.5 * i, False, _camera_on_robot(10.0 * i)[:1]) for i in range(3)]
    fixed = [(100.0, True, _camera_on_robot(0.0)[1:])]
    bag = write_ros2_bag(tmp_path / "head", photo["bgr"], 3, tf=fixed + tilt)
    out = tmp_path / "head.jsonl"
    assert main(["run", str(bag), "--out", str(out), "--quiet"]) == 0
    assert [round(r["camera"]["pitch_deg"], 6) for r in records(out)] == [0.0, 10.0, 20.0]
    # A base frame the tree does not have: said once, in the first frame's events; the pitch stays unknown.
    assert main(["run", str(bag), "--out", str(out), "--quiet", "--base-frame", "base_link"]) == 0
    recs = records(out)
    assert [r["camera"]["pitch_deg"] for r in recs] == [None, None, None]
    assert any("no chain of transforms from camera_color_optical_frame to base_link" in e for e in recs[0]["events"])
    assert not any("TF" in e for r in recs[1:] for e in r["events"])
