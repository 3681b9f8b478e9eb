"""egodist's results as ROS 2 messages (egodist.ros.convert) and `egodist run --bag-out`, read back with rosbags."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("rosbags")

from egodist.camera import CameraModel  # noqa: E402
from egodist.estimator import people_from_poses  # noqa: E402
from egodist.results import ImageResult  # noqa: E402
from egodist.ros.convert import (  # noqa: E402
    OPENPOSE18,
    Converter,
    PeopleFrame,
    body_id,
    person_id,
    position_camera,
    position_covariance,
)
from egodist.ros.types import typestore  # noqa: E402
from egodist.scene import scene_from_people  # noqa: E402
from egodist.sources.base import Frame  # noqa: E402
from egodist.stream.process import FrameResult  # noqa: E402
from egodist.stream.smooth import Smoothed  # noqa: E402
from egodist.testing.people import skeleton_pose  # noqa: E402

CAM = CameraModel.from_intrinsics(600.0, 640, 480)
STAMP = (1700000000, 123456789, "cam_optical")


def frame_result(placements, ids, *, smoothed=None, camera_height_m=1.2, pitch_deg=0.0):
    poses = [skeleton_pose(CAM, x=x, y=y, yaw=yaw, camera_height_m=camera_height_m, pitch_deg=pitch_deg)
             for x, y, yaw in placements]
    people = people_from_poses(poses, CAM)
    res = ImageResult("f.png", 640, 480, people, camera=CAM)
    fr = FrameResult(Frame(0, 0.0, np.zeros((480, 640, 3), np.uint8)), res, list(ids), smoothed or {})
    scene = scene_from_people(fr.display_people(), CAM, camera_height_m=camera_height_m, pitch_deg=pitch_deg,
                              ids=[i if i is not None else -1 for i in ids])
    return fr, scene


def by_topic(msgs):
    out: dict[str, list] = {}
    for topic, _, m in msgs:
        out.setdefault(topic, []).append(m)
    return out


def rotation(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("pitch", [0.0, 15.0])
def test_body_frame_of_a_person_facing_the_camera_points_x_at_the_camera_and_z_up(pitch):
    fr, scene = frame_result([(3.0, 0.5, math.pi + math.atan2(0.5, 3.0))], [7], pitch_deg=pitch)
    conv = Converter(typestore(), camera_frame_id="cam_optical")
    t = by_topic(conv.frame(fr, CAM, scene, STAMP))
    (tfm,) = t["/tf"]
    (ts,) = tfm.transforms
    assert ts.child_frame_id == "body_b00007" and ts.header.frame_id == "cam_optical"
    assert (ts.header.stamp.sec, ts.header.stamp.nanosec) == STAMP[:2]
    r = rotation(ts.transform.rotation)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.linalg.det(r) == pytest.approx(1.0)
    o = np.array([ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z])
    to_camera = -o / np.linalg.norm(o)
    assert float(r[:, 0] @ to_camera) > 0.9  # body x points back at the camera
    up = np.array([0.0, -math.cos(math.radians(pitch)), -math.sin(math.radians(pitch))])  # floor up, optical
    assert float(r[:, 2] @ up) == pytest.approx(1.0, abs=1e-6)
    # origin at the hip midpoint: hips 0.93 m above the floor = 0.27 m below a 1.2 m camera (level camera)
    if pitch == 0.0:
        assert o[1] == pytest.approx(0.27, abs=0.08)
    # a person turned away: body x points away from the camera
    fr2, scene2 = frame_result([(3.0, 0.5, math.atan2(0.5, 3.0))], [7], pitch_deg=pitch)
    (ts2,) = by_topic(Converter(typestore()).frame(fr2, CAM, scene2, STAMP))["/tf"][0].transforms
    assert float(rotation(ts2.transform.rotation)[:, 0] @ to_camera) < -0.9


def test_skeleton2d_is_normalised_in_openpose_order_with_the_neck_between_the_shoulders():
    fr, scene = frame_result([(3.0, 0.0, math.pi)], [3])
    (sk,) = by_topic(Converter(typestore()).frame(fr, CAM, scene, STAMP))["/humans/bodies/b00003/skeleton2d"]
    assert len(sk.skeleton) == 18 and sk.header.frame_id == "cam_optical"
    pose = fr.result.people[0].pose
    for k, name in enumerate(OPENPOSE18):
        pt = sk.skeleton[k]
        if name == "neck":
            xy = (pose.point("left_shoulder")[0] + pose.point("right_shoulder")[0]) / 2
        else:
            xy, c = pose.point(name)
            assert pt.c == pytest.approx(c, abs=1e-6)
        assert (pt.x, pt.y) == pytest.approx((xy[0] / 640, xy[1] / 480), abs=1e-6)
    # facing the camera, the person's right shoulder (OpenPose 2) is on the image's left
    assert sk.skeleton[2].x < sk.skeleton[5].x


def test_detection_covariance_lies_along_the_viewing_ray():
    fr, scene = frame_result([(4.0, 1.5, math.pi)], [1])
    (arr,) = by_topic(Converter(typestore()).frame(fr, CAM, scene, STAMP))["/egodist/detections"]
    (det,) = arr.detections
    (hyp,) = det.results
    assert hyp.hypothesis.class_id == "person" and det.id == "b00001"
    pos = hyp.pose.pose.position
    p = np.array([pos.x, pos.y, pos.z])
    cov = np.asarray(hyp.pose.covariance).reshape(6, 6)[:3, :3]
    w, v = np.linalg.eigh(cov)
    assert abs(float(v[:, -1] @ (p / np.linalg.norm(p)))) == pytest.approx(1.0, abs=1e-9)
    person = fr.result.people[0]
    lo, hi = person.interval68_m
    assert math.sqrt(w[-1]) == pytest.approx((hi - lo) / 2 * np.linalg.norm(p) / p[2], rel=1e-6)
    assert w[-1] > 10 * w[0]
    assert p[2] == pytest.approx(person.depth_m)
    assert 0.3 < det.bbox.size.x < 1.0 and 1.2 < det.bbox.size.y < 2.2  # body-sized
    # the pure function agrees
    assert np.allclose(position_covariance(p, person.depth_sd68_m, person.depth_m), cov)


def test_markers_are_deleted_when_a_track_ends_and_its_person_match_withdrawn():
    conv = Converter(typestore())
    fr, scene = frame_result([(3.0, 0.5, math.pi), (3.0, -0.5, math.pi)], [1, 2])
    first = by_topic(conv.frame(fr, CAM, scene, STAMP))
    (m1,) = first["/egodist/markers"]
    assert {(m.ns, m.id, m.action) for m in m1.markers} >= {("egodist/bodies", 1, 0), ("egodist/bodies", 2, 0)}
    label = next(m for m in m1.markers if m.ns == "egodist/labels" and m.id == 1)
    assert label.text.endswith(")") and " m (" in label.text
    assert [(x.id1, x.id2, x.confidence) for x in first["/humans/candidate_matches"]] == \
        [("b00001", "p00001", 1.0), ("b00002", "p00002", 1.0)]
    assert first["/humans/bodies/tracked"][0].ids == ["b00001", "b00002"]
    fr2, scene2 = frame_result([(3.0, 0.5, math.pi)], [1])
    second = by_topic(conv.frame(fr2, CAM, scene2, STAMP))
    (m2,) = second["/egodist/markers"]
    deleted = {(m.ns, m.id) for m in m2.markers if m.action == 2}
    # A group the two formed (the fixed detector groups people 1 m apart) goes with its second member.
    groups = {(m.ns, m.id) for m in m1.markers if m.ns == "egodist/groups" and m.action == 0}
    assert deleted == {("egodist/bodies", 2), ("egodist/labels", 2)} | groups
    assert [(x.id1, x.confidence) for x in second["/humans/candidate_matches"]] == [("b00002", 0.0)]
    assert second["/humans/bodies/tracked"][0].ids == ["b00001"]
    (m3,) = by_topic(conv.finish(STAMP))["/egodist/markers"]
    assert {(m.ns, m.id, m.action) for m in m3.markers} == {("egodist/bodies", 1, 2), ("egodist/labels", 1, 2)}


def test_people_in_the_camera_frame_and_on_the_floor_with_height_and_pitch():
    sm = {5: Smoothed(4.0, 0.3, (3.7, 4.3), (3.4, 4.6), -0.5, 3, 0.0)}
    for pitch in (0.0, 20.0):
        fr, scene = frame_result([(4.0, 1.0, math.pi)], [5], smoothed=sm, pitch_deg=pitch)
        (ppl,) = by_topic(Converter(typestore()).frame(fr, CAM, scene, STAMP))["/people"]
        (p,) = ppl.people
        assert ppl.header.frame_id == "cam_optical" and p.name == "b00005"
        assert p.position.z == pytest.approx(4.0)  # the smoothed depth, along the optical axis
        assert p.velocity.z == pytest.approx(-0.5)  # the smoother's rate, along the ray
        floor = Converter(typestore(), people_frame=PeopleFrame("base_footprint", 1.2, pitch))
        (ppl2,) = by_topic(floor.frame(fr, CAM, scene, STAMP))["/people"]
        (q,) = ppl2.people
        assert ppl2.header.frame_id == "base_footprint"
        assert (ppl2.header.stamp.sec, ppl2.header.stamp.nanosec) == STAMP[:2]
        # torso point of a 1.75 m person 1.43 m above the floor, on the floor near (x, y) = (4 * 4/d..., 1)
        assert q.position.z == pytest.approx(1.43, abs=0.12)
        assert math.hypot(q.position.x, q.position.y) == pytest.approx(
            math.hypot(*scene.people[0].position[:2]), rel=0.15)
        assert q.position.y > 0.5  # to the robot's left (REP 103)
        assert q.velocity.x < 0  # coming closer


def test_groups_name_persons_and_join_goals_face_the_o_space_centre():
    # two people facing each other across 1.2 m: one F-formation
    fr, scene = frame_result([(3.0, 0.6, -math.pi / 2), (3.0, -0.6, math.pi / 2)], [1, 2])
    assert scene.groups, "the scene should hold one group"
    conv = Converter(typestore(), people_frame=PeopleFrame("base_footprint", 1.2, 0.0))
    t = by_topic(conv.frame(fr, CAM, scene, STAMP))
    (g,) = t["/humans/interactions/groups"]
    assert sorted(g.members) == [person_id(1), person_id(2)] and body_id(1) not in g.members
    (goals,) = t["/egodist/join_goals"]
    (pose,) = goals.poses
    c = scene.groups[0].centre
    yaw = 2 * math.atan2(pose.orientation.z, pose.orientation.w)
    want = math.atan2(c[1] - pose.position.y, c[0] - pose.position.x)
    assert math.cos(yaw - want) == pytest.approx(1.0, abs=1e-6)
    assert pose.position.z == pytest.approx(0.0, abs=1e-9)
    disc = [m for m in t["/egodist/markers"][0].markers if m.ns == "egodist/groups"]
    assert len(disc) == 1 and disc[0].header.frame_id == "base_footprint"


def test_every_message_serialises_with_rosbags_cdr():
    ts = typestore()
    fr, scene = frame_result([(3.0, 0.6, -math.pi / 2), (3.0, -0.6, math.pi / 2)], [1, 2])
    msgs = Converter(ts).frame(fr, CAM, scene, STAMP)
    for _, msgtype, m in msgs:
        raw = ts.serialize_cdr(m, msgtype)
        assert ts.deserialize_cdr(raw, msgtype) is not None
    assert {mt for _, mt, _ in msgs} >= {"hri_msgs/msg/IdsList", "tf2_msgs/msg/TFMessage", "hri_msgs/msg/Skeleton2D",
                                         "hri_msgs/msg/Group", "vision_msgs/msg/Detection3DArray",
                                         "people_msgs/msg/People", "visualization_msgs/msg/MarkerArray",
                                         "geometry_msgs/msg/PoseArray", "std_msgs/msg/String"}


def test_position_camera_back_projects_at_the_depth():
    fx, fy, cx, cy = CAM.intrinsics()
    p = position_camera(CAM, 2.0, (cx + 60.0, cy))
    assert p == pytest.approx([2.0 * 60.0 / fx, 0.0, 2.0])


def read_bag(path):
    from rosbags.highlevel import AnyReader

    with AnyReader([path], default_typestore=typestore()) as reader:
        out: dict[str, list] = {}
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
        return out


def test_bag_out_of_a_ros2_bag_has_every_topic_stamped_as_its_images(tmp_path, astronaut_bgr, movenet):
    from egodist.cli.main import main
    from test_run_source_camera import write_ros2_bag

    src = write_ros2_bag(tmp_path / "rec", astronaut_bgr, 3)
    out = tmp_path / "people_bag"
    assert main(["run", str(src), "--bag-out", str(out), "--people-frame", "base_footprint", "--camera-height",
                 "1.2", "--quiet"]) == 0
    got = read_bag(out)
    src_msgs = read_bag(src)
    src_stamps = [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in src_msgs["/camera/color/image_raw"]]
    for topic in ("/humans/bodies/tracked", "/tf", "/egodist/detections", "/people", "/egodist/join_goals",
                  "/egodist/people_json"):
        assert len(got[topic]) == 3, topic
    assert len(got["/egodist/markers"]) == 4  # 3 frames and the deletions at the end
    for topic in ("/humans/bodies/tracked", "/egodist/detections", "/people"):
        assert [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in got[topic]] == src_stamps
    assert {m.header.frame_id for _, m in got["/egodist/detections"]} == {"camera_color_optical_frame"}
    assert {m.header.frame_id for _, m in got["/people"]} == {"base_footprint"}
    assert all(len(m.detections) >= 1 for _, m in got["/egodist/detections"])
    # the input images and camera_info, byte for byte the source's
    assert len(got["/camera/color/image_raw"]) == 3 and len(got["/camera/color/camera_info"]) == 3
    assert bytes(got["/camera/color/image_raw"][0][1].data) == bytes(src_msgs["/camera/color/image_raw"][0][1].data)
    # the JSON is the --out record
    import json

    rec = json.loads(got["/egodist/people_json"][0][1].data)
    assert rec["frame"] == 0 and rec["people"]
    # never over an existing folder
    assert main(["run", str(src), "--bag-out", str(out), "--quiet"]) == 2


def test_bag_out_of_a_video(tmp_path, astronaut_bgr, movenet):
    import cv2

    from egodist.cli.main import main

    video = tmp_path / "v.avi"
    h, w = astronaut_bgr.shape[:2]
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (w, h))
    for _ in range(4):
        vw.write(astronaut_bgr)
    vw.release()
    out = tmp_path / "vbag"
    assert main(["run", str(video), "--hfov", "60", "--bag-out", str(out), "--quiet"]) == 0
    got = read_bag(out)
    assert len(got["/egodist/detections"]) == 4 and "/camera/color/image_raw" not in got
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in got["/egodist/detections"]]
    assert stamps == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-3)  # the video's media time
    assert {m.header.frame_id for _, m in got["/people"]} == {"camera_optical_frame"}


def test_no_group_message_of_fewer_than_two_persons():
    # the same F-formation, one member not tracked yet (track id -1, a track's first frame): no hri Group
    fr, scene = frame_result([(3.0, 0.6, -math.pi / 2), (3.0, -0.6, math.pi / 2)], [1, -1])
    assert scene.groups and sorted(scene.groups[0].members) == [-1, 1]
    t = by_topic(Converter(typestore()).frame(fr, CAM, scene, STAMP))
    assert "/humans/interactions/groups" not in t


def test_people_and_join_goals_go_into_the_base_frame_by_the_frames_tf_pose():
    # The camera sits 0.3 m ahead and 0.2 m left of base_footprint, 1.2 m up, turned 30 degrees left: with
    # the frame's TF pose the People positions are the TF transform of the camera-frame ones (the floor
    # model alone would put them as if the camera were at the origin looking along x).
    from scipy.spatial.transform import Rotation

    from egodist.camera.extrinsics import TransformTree, camera_pose

    tree = TransformTree()
    link = Rotation.from_euler("z", 30, degrees=True).as_quat()
    optical = Rotation.from_matrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])).as_quat()
    tree.add("base_footprint", "camera_link", (0.3, 0.2, 1.2), link, static=True)
    tree.add("camera_link", "cam_optical", (0.0, 0.0, 0.0), optical, static=True)
    pose = camera_pose(tree, "cam_optical")
    sm = {5: Smoothed(3.0, 0.3, (2.7, 3.3), (2.4, 3.6), 0.0, 3, 0.0), 6: Smoothed(3.0, 0.3, (2.7, 3.3), (2.4, 3.6),
                                                                                  0.0, 3, 0.0)}
    fr, scene = frame_result([(3.0, 0.6, -math.pi / 2), (3.0, -0.6, math.pi / 2)], [5, 6], smoothed=sm)
    fr.frame = dataclasses.replace(fr.frame, camera_pose=pose)
    t = by_topic(Converter(typestore(), people_frame=PeopleFrame("base_footprint", 1.2, 0.0)).frame(
        fr, CAM, scene, STAMP))
    (ppl,) = t["/people"]
    in_camera = {p.name: p.position
                 for p in by_topic(Converter(typestore()).frame(fr, CAM, scene, STAMP))["/people"][0].people}
    rot, tr = tree.lookup("base_footprint", "cam_optical")
    for p in ppl.people:
        c = in_camera[p.name]
        np.testing.assert_allclose([p.position.x, p.position.y, p.position.z],
                                   rot @ np.array([c.x, c.y, c.z]) + tr, atol=1e-9)
    # The join goal: on the floor, facing the group's centre as the scene has it, turned by the camera's 30 degrees.
    (goals,) = t["/egodist/join_goals"]
    (g,) = goals.poses
    assert g.position.z == pytest.approx(0.0, abs=1e-6)
    c = scene.groups[0].centre
    want = math.atan2(c[1] - scene.groups[0].join_spot[1], c[0] - scene.groups[0].join_spot[0]) + math.radians(30)
    assert math.cos(2 * math.atan2(g.orientation.z, g.orientation.w) - want) == pytest.approx(1.0, abs=1e-6)
    # A people frame the pose is not in: the floor model, as before.
    other = Converter(typestore(), people_frame=PeopleFrame("odom", 1.2, 0.0)).frame(fr, CAM, scene, STAMP)
    from egodist.camera.frames import camera_to_floor

    for p in by_topic(other)["/people"][0].people:
        c = in_camera[p.name]
        np.testing.assert_allclose([p.position.x, p.position.y, p.position.z],
                                   camera_to_floor(np.array([c.x, c.y, c.z]), 1.2, 0.0), atol=1e-9)


def test_position_uncertainty_has_one_rule_for_the_scene_and_the_messages():
    # PersonDistance.depth_sd68_m: half the 68% interval, else depth_sd_m; the ROS covariance takes it as
    # it is (before: 10% of the depth when the interval was missing, while the scene took depth_sd_m).
    from egodist.results import PersonDistance

    with_iv = PersonDistance(0, None, 0.9, depth_m=4.0, depth_sd_m=0.5, interval68_m=(3.8, 4.4))
    sd_only = PersonDistance(0, None, 0.9, depth_m=4.0, depth_sd_m=0.5)
    neither = PersonDistance(0, None, 0.9, depth_m=4.0)
    assert with_iv.depth_sd68_m == pytest.approx(0.3) and sd_only.depth_sd68_m == 0.5 and neither.depth_sd68_m is None
    p = np.array([0.0, 0.0, 4.0])
    along = lambda c: math.sqrt(float(c[2, 2]))  # noqa: E731 - the ray is the optical axis here
    assert along(position_covariance(p, sd_only.depth_sd68_m, 4.0)) == pytest.approx(0.5)
    assert along(position_covariance(p, neither.depth_sd68_m, 4.0)) == pytest.approx(4.0)  # unknown, not 10%
