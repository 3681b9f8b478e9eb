"""The synthetic skeleton/projection helper (egodist.testing.people) and the floor frames."""

import math

import numpy as np
import pytest

from egodist.camera import CameraModel
from egodist.camera.frames import camera_to_floor, floor_to_camera
from egodist.pose.base import KP
from egodist.testing.people import make_skeleton, project, skeleton_pose

CAM = CameraModel.from_intrinsics(600.0, 1280, 720)


def test_skeleton_proportions():
    s = make_skeleton(1.75, 0.0)
    ls, rs = s[KP["left_shoulder"]], s[KP["right_shoulder"]]
    assert np.linalg.norm(ls - rs) == pytest.approx(0.38)
    assert np.linalg.norm(s[KP["left_hip"]] - s[KP["right_hip"]]) == pytest.approx(0.28)
    assert s[KP["left_ear"], 2] - ls[2] == pytest.approx(0.18)
    # Facing +x: nose in front, left side at +y (REP 103).
    assert s[KP["nose"], 0] > 0.05 and ls[1] > 0 and rs[1] < 0
    # Taller people scale; yaw rotates about z.
    assert make_skeleton(1.95, 0.0)[KP["nose"], 2] > s[KP["nose"], 2]
    t = make_skeleton(1.75, math.pi / 2)
    assert t[KP["nose"], 1] == pytest.approx(s[KP["nose"], 0]) and t[KP["left_shoulder"], 0] < 0


def test_head_yaw_turns_head_only():
    s = make_skeleton(1.75, 0.0, head_yaw=math.pi / 2)
    assert s[KP["nose"], 1] > 0.09  # nose now points to +y
    np.testing.assert_allclose(s[KP["left_shoulder"]], make_skeleton(1.75, 0.0)[KP["left_shoulder"]])


@pytest.mark.parametrize("h,pitch", [(None, 0.0), (1.2, 0.0), (1.5, 20.0), (0.8, -10.0)])
def test_frames_round_trip(h, pitch):
    p = np.array([[0.3, -0.2, 2.5], [-1.0, 0.4, 4.0]])
    np.testing.assert_allclose(floor_to_camera(camera_to_floor(p, h, pitch), h, pitch), p, atol=1e-12)


def test_pitch_sign_convention():
    # A camera pitched down 30 deg: its optical axis hits the floor in front of it.
    axis = camera_to_floor(np.array([0.0, 0.0, 1.0]), 1.0, 30.0)
    assert axis[0] == pytest.approx(math.cos(math.radians(30)))
    assert axis[2] == pytest.approx(1.0 - math.sin(math.radians(30)))
    # Image "right" is REP -y.
    assert camera_to_floor(np.array([1.0, 0.0, 0.0]))[1] == pytest.approx(-1.0)


def test_projection_matches_back_projection():
    pose = skeleton_pose(CAM, 3.0, 0.8, math.pi, camera_height_m=1.2)
    world = make_skeleton(1.75, math.pi) + np.array([3.0, 0.8, 0.0])
    cam_pts = floor_to_camera(world, 1.2)
    for i in (KP["nose"], KP["left_shoulder"], KP["right_ankle"]):
        u, v = pose.keypoints[i]
        back = CAM.back_project(cam_pts[i, 2], u, v)
        np.testing.assert_allclose(back, cam_pts[i], atol=1e-9)
    # Facing the camera: the person's left shoulder appears on the image's right.
    assert pose.keypoints[KP["left_shoulder"], 0] > pose.keypoints[KP["right_shoulder"], 0]


def test_visibility_front_back_profile():
    front = skeleton_pose(CAM, 3.0, 0.0, math.pi)
    back = skeleton_pose(CAM, 3.0, 0.0, 0.0)
    left_side = skeleton_pose(CAM, 3.0, 0.0, math.pi / 2)  # facing +y: left side to the camera
    seen = lambda p, n: p.scores[KP[n]] >= 0.2  # noqa: E731
    assert seen(front, "nose") and seen(front, "left_eye") and seen(front, "left_ear")
    assert not seen(back, "nose") and not seen(back, "left_eye") and seen(back, "left_ear")
    assert seen(left_side, "left_ear") and not seen(left_side, "right_ear")


def test_project_rejects_points_behind_camera_and_missing_intrinsics():
    with pytest.raises(ValueError, match="behind"):
        project(np.array([[0.0, 0.0, -1.0]]), CAM)
    with pytest.raises(ValueError, match="intrinsics"):
        project(np.array([[0.0, 0.0, 1.0]]), CameraModel())
