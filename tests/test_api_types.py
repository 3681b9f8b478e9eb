"""The public API's types: cameras, the typed result and its array views, estimate_many."""

import json
import math

import cv2
import numpy as np
import pytest

import egodist
from egodist.camera import CameraModel, HfovCamera
from egodist.distance.equation1 import Alignment, Equation1
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.methods import METHODS
from egodist.distance.profiles import XTION_PRO, Profile
from egodist.estimator import Estimator, people_from_poses
from egodist.results import ImageResult, PersonDistance
from egodist.scene import build_scene
from egodist.testing.people import skeleton_pose

CAM = CameraModel.from_intrinsics(600.0, 640, 480)


def test_an_hfov_camera_end_to_end(movenet, astronaut_bgr):
    est = Estimator(camera=HfovCamera(60), backend=movenet)
    assert isinstance(est.camera, HfovCamera) and not hasattr(est.camera, "k")
    result = est.estimate(astronaut_bgr)
    h, w = astronaut_bgr.shape[:2]
    assert isinstance(result.camera, CameraModel) and result.camera.image_size == (w, h)
    assert result.camera.fx == pytest.approx((w / 2) / math.tan(math.radians(30)))
    assert result.people and result.people[0].depth_m is not None
    rec = json.loads(json.dumps(result.to_dict()))
    assert rec["camera"]["name"] == "hfov" and rec["camera"]["fx"] == pytest.approx(result.camera.fx, abs=1e-3)
    scene = build_scene(result, camera_height_m=1.2)  # the result's own camera: none passed again
    assert [p.index for p in scene.people] == [p.index for p in result.people if p.depth_m is not None]


def test_every_method_returns_a_frozen_estimate():
    pose = skeleton_pose(CAM, x=4.0, y=0.3, yaw=math.pi)
    for fn in METHODS.values():
        est = fn(pose, CAM, 0.2)
        assert isinstance(est, DistanceEstimate) and est.depth_m is not None
        with pytest.raises(AttributeError):
            est.depth_m = 1.0  # type: ignore[misc]


def test_alignment_is_applied_once_for_every_method():
    from dataclasses import replace


    pose = skeleton_pose(CAM, x=4.0, y=0.3, yaw=math.pi)
    moved = Profile(CAM, replace(Equation1.of_camera(CAM), alignment=Alignment(1.5, 0.25)))
    for method in METHODS:
        (raw,) = people_from_poses([pose], CAM, method=method)
        (al,) = people_from_poses([pose], moved, method=method)
        assert al.depth_m == pytest.approx(1.5 * raw.depth_m + 0.25)
        assert al.depth_sd_m == pytest.approx(1.5 * raw.depth_sd_m)
        assert al.interval95_m == pytest.approx((1.5 * raw.interval95_m[0] + 0.25, 1.5 * raw.interval95_m[1] + 0.25))


def test_array_views_and_detections():
    poses = [skeleton_pose(CAM, x=3.0, y=0.5, yaw=math.pi), skeleton_pose(CAM, x=6.0, y=-1.0, yaw=math.pi)]
    people = people_from_poses(poses, CAM)
    people.append(PersonDistance(index=2, box=None, score=0.4, reason="no pose"))
    res = ImageResult("x.png", 640, 480, people, camera=CAM)
    assert res.depth_m.shape == (3,) and np.isnan(res.depth_m[2]) and res.depth_m[0] < res.depth_m[1]
    assert res.boxes.shape == (3, 4) and np.isnan(res.boxes[2]).all()
    assert res.boxes[0].tolist() == pytest.approx(list(poses[0].box))
    assert res.keypoints.shape == (3, 17, 3) and np.isnan(res.keypoints[2]).all()
    assert res.keypoints[1, :, 2].tolist() == pytest.approx(poses[1].scores.tolist())
    det = res.to_detections()  # the person without a box is left out: supervision needs finite boxes
    assert len(det) == 2 and det.data["index"].tolist() == [0, 1]
    assert det.data["depth_m"][1] == pytest.approx(people[1].depth_m)
    assert det.data["keypoints"].shape == (2, 17, 3) and det.class_id.tolist() == [0, 0]
    empty = ImageResult("e.png", 640, 480)
    assert empty.depth_m.shape == (0,) and empty.boxes.shape == (0, 4) and empty.keypoints.shape == (0, 17, 3)
    assert len(empty.to_detections()) == 0


def test_to_detections_names_the_extra_without_supervision(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "supervision", None)
    with pytest.raises(ImportError, match=r"pip install 'egodist\[track\]'"):
        ImageResult("e.png", 640, 480).to_detections()


def test_person_defaults_and_exports():
    assert PersonDistance(index=0, box=None, score=1.0).method == "fused"
    assert not hasattr(PersonDistance, "has_distance")
    for name in ("EgodistError", "CameraError", "ImageError", "ModelError", "SourceError", "OutputError", "Method"):
        assert name in egodist.__all__ and hasattr(egodist, name)
    assert issubclass(egodist.CameraError, egodist.EgodistError) and issubclass(egodist.CameraError, ValueError)


def test_estimate_many_carries_each_failure_in_its_result(tmp_path, astronaut_bgr, movenet):
    import cv2

    good = tmp_path / "good.png"
    cv2.imwrite(str(good), astronaut_bgr)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not a png")
    est = Estimator(XTION_PRO, movenet)  # 640x480 profile: a 512x512 image cannot be scaled
    out = list(est.estimate_many([(good, None), (bad, None), (tmp_path / "missing.png", None)]))
    assert [r.path for r, _ in out] == [str(good), str(bad), str(tmp_path / "missing.png")]
    assert all(r.error and r.path in r.error for r, _ in out)
    assert "aspect ratio" in out[0][0].error and out[0][0].width == 512  # read, then refused
    assert out[1][0].width is None and out[1][1] is None
    hfov = list(Estimator(HfovCamera(60), movenet).estimate_many([(good, None)]))
    (res, image), = hfov
    assert res.ok and image is not None and image.shape == astronaut_bgr.shape


def test_camera_of_a_result_is_its_own_else_the_estimators_at_its_size():
    import egodist
    from egodist.results import ImageResult

    est = egodist.Estimator(camera=egodist.HfovCamera(60), pitch_deg=5.0)
    own = est.camera_for(640, 480)
    assert est.camera_of(ImageResult("a.jpg", 640, 480, [], camera=own)) is own
    other = est.camera_of(ImageResult("b.jpg", 1280, 720, []))
    assert other.image_size == (1280, 720) and other.pitch_deg == 5.0
    with pytest.raises(egodist.CameraError, match="c.jpg"):
        est.camera_of(ImageResult("c.jpg", None, None, []))


def test_arrays_of_any_pixel_type(movenet, astronaut_bgr):
    est = Estimator(HfovCamera(60), movenet)
    ref = est.estimate(astronaut_bgr).people[0].depth_m
    deep = est.estimate(astronaut_bgr.astype(np.uint16) * 257).people
    assert deep and deep[0].depth_m == pytest.approx(ref, rel=0.02)
    grey = cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2GRAY)
    assert est.estimate(grey).width == 512  # converted, not an IndexError
