"""The camera's pose from a TF tree (egodist.camera.extrinsics): pitch, roll and height of an optical frame
in the robot's base frame, checked against egodist.camera.frames's floor frame (REP 103), a moving head
on /tf, and the refusals."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egodist.camera.extrinsics import TransformError, TransformTree, camera_pose
from egodist.camera.frames import camera_to_floor

# REP 103's optical frame in its camera_link (x forward, y left, z up): z = x_link, x = -y_link, y = -z_link.
OPTICAL_IN_LINK = Rotation.from_matrix(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])).as_quat()


def robot(pitch_deg: float, height_m: float = 1.3, roll_deg: float = 0.0) -> TransformTree:
    """base_footprint -> torso_link (0.2 m ahead, 0.9 m up) -> camera_link (pitched down about y, rolled
    about x) -> camera_color_optical_frame, as a robot's URDF lays it out."""
    tree = TransformTree()
    tree.add("base_footprint", "torso_link", (0.2, 0.0, 0.9), (0, 0, 0, 1), static=True)
    # A positive rotation about REP 103's y turns x (forward) down: that is a downward pitch.
    link = Rotation.from_euler("ZYX", [0.0, pitch_deg, roll_deg], degrees=True).as_quat()
    tree.add("torso_link", "camera_link", (0.05, 0.0, height_m - 0.9), link, static=True)
    tree.add("camera_link", "camera_color_optical_frame", (0.0, 0.0, 0.0), OPTICAL_IN_LINK, static=True)
    return tree


@pytest.mark.parametrize("pitch", [0.0, 12.5, 35.0, -10.0])
def test_pitch_and_height_of_an_optical_frame_on_a_robot(pitch):
    pose = camera_pose(robot(pitch), "camera_color_optical_frame")
    assert pose.pitch_deg == pytest.approx(pitch, abs=1e-9)
    assert pose.roll_deg == pytest.approx(0.0, abs=1e-9)
    assert pose.height_m == pytest.approx(1.3, abs=1e-12)
    assert pose.origin == "tf:base_footprint->camera_color_optical_frame"


def test_the_tree_maps_points_as_egodist_geometry_puts_them_on_the_floor():
    # The same camera as egodist's floor frame describes it (pitch down, height): every optical-frame point
    # lands where camera_to_floor puts it, up to the camera's horizontal offset from base_footprint.
    tree = robot(20.0, 1.25)
    rot, p = tree.lookup("base_footprint", "camera_color_optical_frame")
    pts = np.array([[0.0, 0.0, 3.0], [0.5, 0.8, 4.0], [-1.0, -0.2, 2.0]])
    in_base = pts @ rot.T + p
    expected = camera_to_floor(pts, 1.25, 20.0) + np.array([p[0], p[1], 0.0])
    np.testing.assert_allclose(in_base, expected, atol=1e-12)


def test_roll_is_reported_apart_from_pitch():
    pose = camera_pose(robot(10.0, roll_deg=8.0), "camera_color_optical_frame")
    assert pose.pitch_deg == pytest.approx(10.0, abs=1e-9)
    assert abs(pose.roll_deg) == pytest.approx(8.0, abs=0.2)


def test_a_head_tilting_on_tf_gives_each_image_the_pose_at_its_stamp():
    tree = robot(0.0)
    # A tilt joint between camera_link and a head: camera_link itself moves on /tf (a pan-tilt head).
    for i in range(11):
        t = 100.0 + 0.1 * i
        q = Rotation.from_euler("y", 2.0 * i, degrees=True).as_quat()
        tree.add("torso_link", "camera_link", (0.05, 0.0, 0.4), q, t=t)
    assert camera_pose(tree, "camera_color_optical_frame", t=100.0).pitch_deg == pytest.approx(0.0, abs=1e-9)
    assert camera_pose(tree, "camera_color_optical_frame", t=100.52).pitch_deg == pytest.approx(10.0, abs=1e-9)
    assert camera_pose(tree, "camera_color_optical_frame").pitch_deg == pytest.approx(20.0, abs=1e-9)  # latest
    with pytest.raises(TransformError, match="from the image's stamp"):
        camera_pose(tree, "camera_color_optical_frame", t=105.0)  # 4 s after the last: too old to use


def test_transforms_from_a_tfmessage_leading_slashes_and_bad_ones():
    def ts(parent, child, xyz, q):
        return NS(header=NS(frame_id=parent, stamp=NS(sec=5, nanosec=0)), child_frame_id=child,
                  transform=NS(translation=NS(x=xyz[0], y=xyz[1], z=xyz[2]),
                               rotation=NS(x=q[0], y=q[1], z=q[2], w=q[3])))

    down = Rotation.from_euler("y", 15, degrees=True).as_quat()
    msg = NS(transforms=[ts("/base_footprint", "cam_link", (0, 0, 1.1), down),
                         ts("cam_link", "cam_optical", (0, 0, 0), OPTICAL_IN_LINK),
                         ts("cam_link", "broken", (0, 0, math.nan), (0, 0, 0, 1)),
                         ts("cam_link", "zero", (0, 0, 0), (0, 0, 0, 0))])
    tree = TransformTree()
    assert tree.add_message(msg, static=True) == 2  # the NaN and the zero rotation are not transforms
    pose = camera_pose(tree, "/cam_optical")
    assert (pose.pitch_deg, pose.height_m, pose.base_frame) == (pytest.approx(15.0), pytest.approx(1.1),
                                                                "base_footprint")


def test_no_chain_names_both_frames_and_what_is_known():
    tree = robot(5.0)
    tree.add("map", "odom", (0, 0, 0), (0, 0, 0, 1), static=True)
    with pytest.raises(TransformError, match="from camera_color_optical_frame to odom") as err:
        camera_pose(tree, "camera_color_optical_frame", "odom")
    assert "base_footprint" in str(err.value)
    with pytest.raises(TransformError, match="no chain"):
        camera_pose(TransformTree(), "camera_color_optical_frame")


def test_the_scene_pitch_has_one_rule_given_then_the_cameras_own_then_level():
    from dataclasses import replace

    from egodist.camera import CameraModel
    from egodist.camera.extrinsics import scene_pitch_deg

    cam = CameraModel.from_intrinsics(600.0, 640, 480)
    assert scene_pitch_deg(None, None) == 0.0 and scene_pitch_deg(None, cam) == 0.0  # level, said nowhere else
    tilted = replace(cam, pitch_deg=12.5)  # a profile's pitch, or TF's as the estimator set it
    assert scene_pitch_deg(None, tilted) == 12.5
    assert scene_pitch_deg(-3.0, tilted) == -3.0 and scene_pitch_deg(0.0, tilted) == 0.0  # --pitch wins, 0 too


def test_the_camera_pitch_precedence_is_given_then_the_source_then_the_cameras_own():
    from dataclasses import replace

    import egodist
    from egodist.camera.extrinsics import camera_pitch_deg

    assert camera_pitch_deg(None, None, None) is None  # unknown: the distances take a level camera
    assert camera_pitch_deg(None, None, 4.0) == 4.0 and camera_pitch_deg(None, 9.0, 4.0) == 9.0
    assert camera_pitch_deg(0.0, 9.0, 4.0) == 0.0
    # The Estimator asks the same rule: --pitch over the frame's (TF's), that over a profile's own.
    profile = replace(egodist.HfovCamera(60).for_image(640, 480), pitch_deg=4.0)
    assert egodist.Estimator(camera=profile).camera_for(640, 480, source_pitch_deg=9.0).pitch_deg == 9.0
    assert egodist.Estimator(camera=profile).camera_for(640, 480).pitch_deg == 4.0
    assert egodist.Estimator(camera=profile, pitch_deg=2.0).camera_for(640, 480, source_pitch_deg=9.0).pitch_deg == 2.0
