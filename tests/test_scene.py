"""The social scene from synthetic projected skeletons: positions, orientations, zones, groups.

Tolerances: the distance comes from the paper's ear-torso cue (core), which on these skeletons
reads 5-17% short (the ear sits 7.5 cm beside the torso point, and a pitched camera foreshortens
the segment) and a 1.90 m person's longer ear-torso segment another 8% short (the cue assumes the
average adult); positions are therefore checked to 25% in distance and 1 degree in bearing, and
exactly against the back-projection of the depth the core reported. Orientations: 20 degrees for
front and profile views, 40 for backs (the shoulder line barely changes near a back view).
"""

import json
import math

import numpy as np
import pytest

from egodist.camera import CameraModel
from egodist.camera.frames import camera_to_floor
from egodist.estimator import people_from_poses
from egodist.results import ImageResult, PersonDistance
from egodist.scene import build_scene, hall_zone
from egodist.testing.people import skeleton_pose

W, H = 1280, 720
CAM = CameraModel.from_intrinsics(600.0, W, H)


def scene_of(people, camera_height_m=1.2, pitch_deg=0.0, **kw):
    """people: (x, y, yaw[, height]) on the floor -> (ImageResult, Scene)."""
    poses = [skeleton_pose(CAM, p[0], p[1], p[2], height_m=p[3] if len(p) > 3 else 1.75,
                           camera_height_m=camera_height_m, pitch_deg=pitch_deg) for p in people]
    result = ImageResult("synthetic.png", W, H, people_from_poses(poses, CAM, method="paper"))
    return result, build_scene(result, CAM, camera_height_m=camera_height_m, pitch_deg=pitch_deg, **kw)


def ang_err(a_deg, b_rad):
    return abs((a_deg - math.degrees(b_rad) + 180) % 360 - 180)


@pytest.mark.parametrize("h,pitch", [(1.2, 0.0), (1.5, 15.0), (1.0, -5.0)])
@pytest.mark.parametrize("x,y,yaw,height", [(2.0, 0.5, math.pi, 1.75), (3.5, -1.0, 1.2, 1.60), (5.0, 1.8, -2.0, 1.90)])
def test_positions(h, pitch, x, y, yaw, height):
    result, scene = scene_of([(x, y, yaw, height)], h, pitch)
    (p,) = scene.people
    true_d = math.hypot(x, y)
    assert p.distance_m == pytest.approx(true_d, rel=0.25)
    assert p.bearing_deg == pytest.approx(math.degrees(math.atan2(y, x)), abs=1.0)
    # Exactly where the core's depth puts it: back-projected, pitched, raised by the camera height.
    pd = result.people[0]
    expect = camera_to_floor(np.array(CAM.back_project(pd.depth_m, *pd.torso_xy)), h, pitch)
    np.testing.assert_allclose(p.position, expect, atol=1e-9)
    # The torso point is at shoulder height, give or take the depth error along the ray.
    assert p.position[2] == pytest.approx(0.818 * height, abs=0.15)
    assert p.zone == hall_zone(p.distance_m)


def test_position_without_camera_height_is_relative_to_camera():
    res, scene = scene_of([(3.0, 0.0, math.pi)], camera_height_m=1.2)
    # Without a height, z becomes the height above the camera; x and y are unchanged.
    no_h = build_scene(res, CAM)
    assert no_h.people[0].position[2] == pytest.approx(scene.people[0].position[2] - 1.2)
    assert no_h.people[0].position[:2] == pytest.approx(scene.people[0].position[:2])
    assert "at the camera" in no_h.to_dict()["frame"]


@pytest.mark.parametrize("yaw_deg,view,tol", [
    (180, "front", 20), (150, "front", 20), (-150, "front", 20),
    (90, "left side", 20), (-90, "right side", 20), (120, "left side", 20), (-60, "right side", 20),
    (0, "back", 40), (25, "back", 40),
])
@pytest.mark.parametrize("x,y", [(3.0, 0.0), (2.5, 1.2), (4.5, -1.8)])
def test_body_orientation(yaw_deg, view, tol, x, y):
    bearing = math.atan2(y, x)
    yaw = bearing + math.radians(yaw_deg)  # yaw relative to the viewing ray
    _, scene = scene_of([(x, y, yaw)])
    p = scene.people[0]
    assert ang_err(p.body_yaw_deg, yaw) <= tol
    assert p.view == view
    assert 0 < p.body_confidence <= 1


def test_head_orientation_follows_the_head():
    # Body faces the camera, head turned 70 degrees to the person's left.
    _, scene = scene_of([(3.0, 0.0, math.pi)])
    poses = [skeleton_pose(CAM, 3.0, 0.0, math.pi, head_yaw=math.pi - math.radians(70))]
    res = ImageResult("s", W, H, people_from_poses(poses, CAM))
    p = build_scene(res, CAM, camera_height_m=1.2).people[0]
    assert ang_err(p.head_yaw_deg, math.pi - math.radians(70)) <= 20
    assert ang_err(p.body_yaw_deg, math.pi) <= 30


def test_orientation_is_more_confident_in_profile_than_from_behind():
    _, prof = scene_of([(3.0, 0.0, math.pi / 2)])
    _, back = scene_of([(3.0, 0.0, 0.0)])
    assert prof.people[0].body_confidence > back.people[0].body_confidence


def test_hall_zones():
    assert [hall_zone(d) for d in (0.2, 0.449, 0.45, 1.0, 1.2, 3.0, 3.6, 8.0)] == [
        "intimate", "intimate", "personal", "personal", "social", "social", "public", "public"]


def test_zones_between_people_and_to_robot():
    _, scene = scene_of([(2.5, 0.0, math.pi / 2), (2.5, 1.0, -math.pi / 2), (6.0, -3.0, 0.0)])
    zones = {(pr.a, pr.b): pr for pr in scene.pairs}
    assert len(zones) == 3
    assert zones[(0, 1)].zone == "personal" and zones[(0, 1)].distance_m == pytest.approx(1.0, rel=0.25)
    assert zones[(0, 2)].zone == "public"
    assert scene.people[0].zone == "social" and scene.people[2].zone == "public"


def members(scene):
    return sorted(sorted(g.members) for g in scene.groups)


def test_face_to_face_pair():
    _, scene = scene_of([(3.0, -0.6, math.pi / 2), (3.0, 0.6, -math.pi / 2)])
    assert members(scene) == [[0, 1]]
    g = scene.groups[0]
    assert g.centre == pytest.approx((2.8, 0.0), abs=0.35)  # distance estimate is ~8% short
    assert 0.4 < g.radius_m < 0.9


def test_l_shape():
    # One faces +y, the other -x; their fronts meet at (3.0, 0.0).
    _, scene = scene_of([(3.0, -0.7, math.pi / 2), (3.7, 0.0, math.pi)])
    assert members(scene) == [[0, 1]]


def test_side_by_side():
    # Shoulder to shoulder, both turned 20 degrees in, facing a shared space in front (towards -x).
    _, scene = scene_of([(3.5, -0.35, math.pi - math.radians(20)), (3.5, 0.35, math.pi + math.radians(20))])
    assert members(scene) == [[0, 1]]


def test_circle_of_four_and_join_spot():
    c = np.array([3.5, 0.3])
    people = []
    for k in range(4):
        a = math.radians(45 + 90 * k)  # members at 45, 135, 225, 315 degrees around the centre
        p = c + 0.7 * np.array([math.cos(a), math.sin(a)])
        people.append((p[0], p[1], a + math.pi))
    _, scene = scene_of(people)
    assert members(scene) == [[0, 1, 2, 3]]
    g = scene.groups[0]
    # The join spot is on the o-space circle, in a gap between members, on the robot's side.
    spot = np.array(g.join_spot)
    assert np.linalg.norm(spot - np.array(g.centre)) == pytest.approx(g.radius_m, rel=1e-6)
    assert spot[0] < g.centre[0]
    assert 80 <= g.join_gap_deg <= 100


def test_passers_by_are_not_groups():
    # Walking the same way 2.5 m apart; back to back 1 m apart; two far apart facing away.
    for people in (
        [(3.0, -1.25, math.pi / 2), (3.0, 1.25, math.pi / 2)],
        [(3.0, -0.5, -math.pi / 2), (3.0, 0.5, math.pi / 2)],
        [(2.5, -2.0, 0.3), (6.0, 2.0, 0.0)],
    ):
        _, scene = scene_of(people)
        assert scene.groups == [], people
        assert all(p.group == -1 for p in scene.people)


def test_two_groups_and_a_loner():
    people = [(2.5, -1.6, math.pi / 2), (2.5, -0.6, -math.pi / 2),  # face-to-face pair
              (4.5, 1.0, math.pi / 2), (4.5, 2.2, -math.pi / 2), (5.1, 1.6, math.pi),  # triangle
              (3.0, 3.5, 0.0)]  # alone, looking away
    _, scene = scene_of(people)
    assert members(scene) == [[0, 1], [2, 3, 4]]
    assert scene.people[5].group == -1


def test_bystander_facing_away_is_not_a_member():
    # Face-to-face pair; a third person stands just outside their o-space, facing away from it.
    _, scene = scene_of([(3.0, -0.6, math.pi / 2), (3.0, 0.6, -math.pi / 2), (4.0, 0.0, 0.0)])
    assert members(scene) == [[0, 1]]


def test_scene_json_and_result_extra():
    result, scene = scene_of([(3.0, -0.6, math.pi / 2), (3.0, 0.6, -math.pi / 2)])
    result.extra["scene"] = scene.to_dict()
    text = json.dumps(result.to_dict(), allow_nan=False)
    d = json.loads(text)["scene"]
    assert d["schema"] == "egodist.scene/1"
    assert d["groups"][0]["members"] == [0, 1] and len(d["pairs"]) == 1
    assert {"position_m", "position_camera_m", "zone", "body_yaw_deg", "view"} <= set(d["people"][0])


def test_people_without_distance_are_skipped_with_reason():
    pose = skeleton_pose(CAM, 3.0, 0.0, math.pi)
    pose.scores[1:] = 0.0  # only the nose: no body segment to measure a distance from
    res = ImageResult("s", W, H, people_from_poses([pose, skeleton_pose(CAM, 3.0, 1.0, math.pi)], CAM))
    scene = build_scene(res, CAM)
    assert [p.index for p in scene.people] == [1]
    assert scene.skipped[0]["index"] == 0 and "ear" in scene.skipped[0]["reason"]


def test_track_ids_name_people_and_members():
    poses = [skeleton_pose(CAM, 3.0, -0.6, math.pi / 2), skeleton_pose(CAM, 3.0, 0.6, -math.pi / 2)]
    res = ImageResult("s", W, H, people_from_poses(poses, CAM))
    scene = build_scene(res, CAM, camera_height_m=1.2, ids=[17, 42])
    assert [p.id for p in scene.people] == [17, 42] and scene.groups[0].members == [17, 42]


def test_camera_without_intrinsics_is_a_clear_error():
    res = ImageResult("s", W, H, [])
    with pytest.raises(ValueError, match="intrinsics"):
        build_scene(res, CameraModel())


def test_birdseye_plot_png(tmp_path):
    from egodist.output.birdseye import save_scene_plot

    _, scene = scene_of([(3.0, -0.6, math.pi / 2), (3.0, 0.6, -math.pi / 2), (5.0, 2.0, 0.0)])
    out = tmp_path / "b" / "scene.png"
    save_scene_plot(scene, out)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    import cv2

    img = cv2.imread(str(out))
    assert img.shape[0] >= 400 and img.std() > 10


def test_back_view_with_swapped_left_right_labels_is_still_a_back():
    # Pose estimators often label a person seen from behind as if seen from the front.
    from egodist.pose.base import KP

    pose = skeleton_pose(CAM, 3.0, 0.0, 0.0)
    for a, b in (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"), ("left_ear", "right_ear"),
                 ("left_elbow", "right_elbow"), ("left_wrist", "right_wrist"), ("left_knee", "right_knee"),
                 ("left_ankle", "right_ankle")):
        i, j = KP[a], KP[b]
        pose.keypoints[[i, j]] = pose.keypoints[[j, i]]
        pose.scores[[i, j]] = pose.scores[[j, i]]
    res = ImageResult("s", W, H, people_from_poses([pose], CAM))
    p = build_scene(res, CAM, camera_height_m=1.2).people[0]
    assert p.view == "back" and ang_err(p.body_yaw_deg, 0.0) <= 40


def test_birdseye_legend_zones_and_group_ids():
    from egodist.output.birdseye import plot_scene

    _, scene = scene_of([(3.0, -0.6, math.pi / 2), (3.0, 0.6, -math.pi / 2), (5.0, 2.0, 0.0)])
    (g,) = scene.groups
    assert g.group_id == 0 and scene.to_dict()["groups"][0]["group_id"] == 0
    assert [p["group_id"] for p in scene.to_dict()["people"]] == [0, 0, None]
    ax = plot_scene(scene).axes[0]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for what in ("person", "orientation", "o-space", "centre", "join spot", "field of view", "Hall"):
        assert any(what in t for t in legend), (what, legend)
    texts = {t.get_text() for t in ax.texts}
    assert f"G{g.group_id}" in texts  # the JSON's group_id, written at the centre
    assert {"intimate", "personal", "social"} <= texts


def test_the_torso_is_back_projected_once_along_the_ray_the_estimator_measured():
    """With lens distortion the record keeps the captured torso pixel; the scene (and the ROS messages)
    place the person along PersonDistance.torso_ray, the ray through the undistorted point the depth
    was measured on, so raw and smoothed positions are depth x that one ray."""
    from dataclasses import replace

    from egodist.camera import Distortion
    from egodist.camera.undistort import undistort_points

    lens = replace(CAM, distortion=Distortion("plumb_bob", (-0.2, 0.05, 0.001, -0.001, 0.0)))
    pose = skeleton_pose(CAM, 3.0, 1.2, math.pi, camera_height_m=1.2)
    (p,) = people_from_poses([pose], lens, method="fused")
    assert p.depth_m is not None and p.torso_ray is not None and p.torso_ray[2] == 1.0
    # the captured torso pixel, undistorted, is on the same ray
    u, v = undistort_points(np.array([p.torso_xy]), lens)[0]
    np.testing.assert_allclose(p.torso_ray[:2], ((u - lens.cx) / lens.fx, (v - lens.cy) / lens.fy), atol=1e-6)
    np.testing.assert_allclose(p.position_camera(), np.array(p.torso_ray) * p.depth_m)
    np.testing.assert_allclose(p.position_camera(2.0), np.array(p.torso_ray) * 2.0)
    assert p.range_m == pytest.approx(float(np.linalg.norm(p.position_camera())), rel=1e-9)
    scene = build_scene(ImageResult("d.png", W, H, [p]), lens, camera_height_m=1.2)
    np.testing.assert_allclose(scene.people[0].position_camera, p.position_camera(), atol=1e-12)
    assert PersonDistance(0, None, 0.9, depth_m=3.0).position_camera() is None  # no ray: no position
