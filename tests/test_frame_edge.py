"""A person the frame cuts: the keypoints a pose model marks at the image's edge for joints outside it
are not measured (egodist.distance.fused.at_frame_edge, EDGE_SIGMAS): the cues they end are reported as
refused, not combined, so they do not read the body short (docs/accuracy.md, "A person the frame cuts")."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from egodist.camera import CameraModel
from egodist.distance.fused import EDGE_REFUSAL, at_frame_edge, fused_distance
from egodist.pose.base import KP, box_iou
from skeletons import place, pose_of, standing, torso_depth

ANKLE_CUES = {"knee_ankle", "ear_ankle"}


def _edge_refused(cues) -> set[str]:
    return {c["cue"] for c in cues if c.get("rejected") == EDGE_REFUSAL and not c["used"]}


def _used(cues) -> set[str]:
    return {c["cue"] for c in cues if c["used"]}


def test_points_within_their_margin_of_the_border_or_beyond_it_are_at_the_edge():
    xy = np.array([[50.0, 50.0], [3.0, 50.0], [50.0, 97.0], [96.0, 10.0], [-4.0, 50.0], [50.0, 130.0],
                   [np.nan, 50.0], [10.0, 10.0]])
    margin = np.array([5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 12.0])
    got = at_frame_edge(xy, (100, 100), margin)
    # inside by 49 / 3 / 2 / 3 px, outside by 4 / 31 px, NaN, inside by 10 with a 12 px margin
    assert got.tolist() == [False, True, True, True, True, True, False, True]


def _feet_cut(depth_m: float, height_px: int):
    """A standing person 1.2 m below a level camera (fx 1000) whose frame is ``height_px`` tall, with the
    ankles where a pose model marks joints below the frame: on its last row."""
    pts = place(standing(), 0.3, depth_m)
    pose = pose_of(pts)
    kps = pose.keypoints.copy()
    ankles = [KP["left_ankle"], KP["right_ankle"]]
    kps[ankles, 1] = np.minimum(kps[ankles, 1], height_px - 1.0)
    cam = CameraModel.from_intrinsics(1000.0, 1280, height_px, cx=639.5, cy=359.5)
    return replace(pose, keypoints=kps), cam, torso_depth(pts)


def test_ankles_the_frame_cuts_off_are_refused_and_the_depth_holds():
    # At 2.5 m the feet are 440 px below the centre: a 720 px frame cuts them (80 px below its edge).
    pose, cam, truth = _feet_cut(2.5, 720)
    out = fused_distance(pose, cam)
    assert _edge_refused(out.cues) == ANKLE_CUES and {"shoulder_hip", "hip_knee"} <= _used(out.cues)
    assert abs(out.depth_m - truth) / truth < 0.08  # the torso's and thigh's prior bias (test_fusion)
    assert out.interval95_m[0] <= truth <= out.interval95_m[1]
    # The same keypoints in a frame that holds the ankles (nothing clamped): every cue, as before.
    whole, tall, _ = _feet_cut(2.5, 1280)
    seen = fused_distance(whole, tall)
    assert ANKLE_CUES <= _used(seen.cues) and not _edge_refused(seen.cues)
    # Without the rule the clamped ankles would shorten the shank and the height: the depth read far.
    clamped_in_tall = fused_distance(pose, tall)
    assert clamped_in_tall.depth_m > out.depth_m * 1.1


def test_a_joint_well_inside_the_frame_is_measured():
    # Feet 275 px below the centre, 85 px inside the 720 px frame; the ankle's noise at 4 m is ~18 px, so
    # EDGE_SIGMAS of it is well short of that.
    pose, cam, _ = _feet_cut(4.0, 720)
    out = fused_distance(pose, cam)
    assert ANKLE_CUES <= _used(out.cues) and not _edge_refused(out.cues)


def test_kitti_pedestrian_cut_by_the_bottom_edge(cli, shared_data, tmp_path):
    """kitti-more 000076: a pedestrian 4.83 m away whose feet the frame cuts (KITTI: truncated 0.28, box to
    the last row); MoveNet marks the ankles 6 px above the bottom edge. Before the rule the shank (15 px)
    and standing height read 6.59 m, the 95% interval 5.63-7.68 m (docs/accuracy.md)."""
    image = shared_data / "kitti-more" / "image_2" / "000076.png"
    if not image.exists():
        pytest.skip(f"{image} absent")
    out = tmp_path / "e.jsonl"
    assert cli("estimate", image, "--fx", "718.3351", "--quiet", "--out", out).rc == 0
    people = json.loads(out.read_text().splitlines()[0])["people"]
    cut = max(people, key=lambda p: box_iou(p["box"], (90.64, 186.57, 329.47, 373.0)))  # KITTI's box
    assert cut["box"][3] >= 373  # the person that reaches the bottom row
    assert _edge_refused(cut["cues"]) == ANKLE_CUES
    lo, hi = cut["interval95_m"]
    assert lo <= 4.83 <= hi
    assert abs(cut["depth_m"] / 4.83 - 1) < 0.25
