"""OpenPose JSON (BODY_25 and COCO-18): the paper's own points, Neck as the torso point."""

import json
from functools import partial

import pytest

from egodist.cli.main import main
from egodist.distance.profiles import XTION_PRO
from egodist.estimator import people_from_poses as _people_from_poses
from egodist.pose.openpose import OpenPoseError, poses_from_openpose, read_openpose_json

# These tests are about the paper's cue itself (Equation 1 on the ear-torso segment).
people_from_poses = partial(_people_from_poses, method="paper")

NECK, R_EAR, L_EAR = (320.0, 200.0), (300.0, 150.0), (345.0, 148.0)


def body25(neck=NECK, r_ear=R_EAR, l_ear=L_EAR, r_ear_c=0.9, l_ear_c=0.6):
    pts = [[0.0, 0.0, 0.0] for _ in range(25)]
    pts[0] = [322.0, 160.0, 0.9]  # nose
    pts[1] = [*neck, 0.95]
    pts[2] = [280.0, 205.0, 0.9]  # right shoulder
    pts[5] = [362.0, 203.0, 0.9]  # left shoulder: midpoint (321, 204) differs from the Neck
    pts[8] = [321.0, 330.0, 0.8]  # mid hip
    pts[17] = [*r_ear, r_ear_c]
    pts[18] = [*l_ear, l_ear_c]
    return [v for p in pts for v in p]


def coco18(neck=NECK, r_ear=R_EAR, l_ear=L_EAR):
    pts = [[0.0, 0.0, 0.0] for _ in range(18)]
    pts[0] = [322.0, 160.0, 0.9]
    pts[1] = [*neck, 0.95]
    pts[2] = [280.0, 205.0, 0.9]
    pts[5] = [362.0, 203.0, 0.9]
    pts[16] = [*r_ear, 0.9]
    pts[17] = [*l_ear, 0.6]
    return [v for p in pts for v in p]


@pytest.mark.parametrize("flat, layout", [(body25(), "openpose-body25"), (coco18(), "openpose-coco18")])
def test_neck_based_measurement(flat, layout, tmp_path):
    path = tmp_path / "frame_keypoints.json"
    path.write_text(json.dumps({"version": 1.3, "people": [{"pose_keypoints_2d": flat}]}))
    (pose,) = read_openpose_json(path)
    assert pose.layout == layout
    (p,) = people_from_poses([pose], XTION_PRO)
    assert p.torso_source == "neck"
    assert p.torso_xy == NECK
    assert p.ear_side == "right"  # the more confident ear
    d_et = ((R_EAR[0] - NECK[0]) ** 2 + (R_EAR[1] - NECK[1]) ** 2) ** 0.5
    assert p.d_et_px == pytest.approx(d_et)
    assert p.depth_m == pytest.approx(102.9426 / d_et)


def test_left_ear_when_more_confident():
    (pose,) = poses_from_openpose({"people": [{"pose_keypoints_2d": body25(r_ear_c=0.3, l_ear_c=0.8)}]})
    (p,) = people_from_poses([pose], XTION_PRO)
    assert p.ear_side == "left" and p.ear_xy == L_EAR


def test_missing_points_are_absent_not_zero():
    flat = body25(r_ear_c=0.0, l_ear_c=0.0)
    (pose,) = poses_from_openpose({"people": [{"pose_keypoints_2d": flat}]})
    (p,) = people_from_poses([pose], XTION_PRO)
    assert p.depth_m is None and p.reason == "no ear detected"


def test_bad_openpose_files(tmp_path):
    bad = tmp_path / "x_keypoints.json"
    bad.write_text("{")
    with pytest.raises(OpenPoseError, match="cannot read OpenPose JSON"):
        read_openpose_json(bad)
    bad.write_text(json.dumps({"people": [{"pose_keypoints_2d": [1.0] * 30}]}))
    with pytest.raises(OpenPoseError, match="expected 75"):
        read_openpose_json(bad)
    bad.write_text(json.dumps({"animals": []}))
    with pytest.raises(OpenPoseError, match="no 'people'"):
        read_openpose_json(bad)


def openpose_person():
    flat = body25()
    flat[9 * 3:9 * 3 + 3] = [300.0, 330.0, 0.8]  # right hip
    flat[12 * 3:12 * 3 + 3] = [342.0, 330.0, 0.8]  # left hip
    return {"people": [{"pose_keypoints_2d": flat}]}


@pytest.mark.parametrize("doc, match", [
    ({"people": [1]}, "person 0 is not a JSON object"),
    ({"people": [{"pose_keypoints_2d": ["a"] * 75}]}, "not a list of numbers"),
])
def test_malformed_openpose_is_an_openpose_error(doc, match):
    with pytest.raises(OpenPoseError, match=match):
        poses_from_openpose(doc)


def test_a_bad_openpose_file_does_not_stop_the_others(tmp_path):
    kp = tmp_path / "kp"
    kp.mkdir()
    (kp / "a_keypoints.json").write_text(json.dumps(openpose_person()))
    (kp / "b_keypoints.json").write_text('{"people": [1]}')
    (kp / "c_keypoints.json").write_text(json.dumps(openpose_person()))
    out = tmp_path / "o.jsonl"
    assert main(["estimate", "--keypoints", str(kp), "--image-size", "640x480", "--hfov", "60", "--out", str(out),
                 "--quiet"]) == 1
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["error"] is None for r in recs] == [True, False, True]
