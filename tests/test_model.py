"""The real MoveNet model on a real photo, with the network blocked."""

import socket

import cv2
import numpy as np
import pytest

import egodist.estimator as pipeline
from documented import astronaut_depth_m
from egodist.camera import CameraModel
from egodist.pose.movenet import MOVENET_SHA256, ModelError, MoveNet, bundled_model_bytes


def test_bundled_model_is_the_pinned_file():
    import hashlib

    assert hashlib.sha256(bundled_model_bytes()).hexdigest() == MOVENET_SHA256


def test_astronaut_is_found_with_ears_and_shoulders(movenet, astronaut_bgr):
    poses = movenet(astronaut_bgr)
    assert len(poses) >= 1
    best = max(poses, key=lambda p: p.score)
    names = ("left_ear", "right_ear", "left_shoulder", "right_shoulder")
    assert max(best.point("left_ear")[1], best.point("right_ear")[1]) > 0.3
    assert min(best.point("left_shoulder")[1], best.point("right_shoulder")[1]) > 0.2
    # Keypoints lie inside the image and on the person (her face is in the upper middle).
    for n in names:
        x, y = best.point(n)[0]
        assert 0 <= x < 512 and 0 <= y < 512
    nose = best.point("nose")[0]
    assert 150 < nose[0] < 320 and 60 < nose[1] < 220


def test_astronaut_gets_the_documented_distance(movenet, astronaut_bgr):
    # `make run`'s 0.599 m at hfov 60, scaled to hfov 50 (0.74 m). 5%: this is MoveNet alone, without
    # the default tiles, on the lossless photo (0.770 m); the keypoints move by a pixel or two.
    cam = CameraModel.from_hfov(50.0, 512, 512)
    result = pipeline.Estimator(cam, movenet).estimate(astronaut_bgr)
    p = max(result.people, key=lambda p: p.score)
    assert p.reason is None
    assert p.depth_m == pytest.approx(astronaut_depth_m(50.0), rel=0.05)
    lo, hi = p.interval95_m
    assert lo < p.depth_m < hi


def test_model_runs_with_sockets_blocked(monkeypatch, astronaut_bgr):
    def no_network(*args, **kwargs):
        raise OSError("network access attempted")

    monkeypatch.setattr(socket, "socket", no_network)
    monkeypatch.setattr(socket, "create_connection", no_network)
    model = MoveNet()  # loads the model anew, from the installed wheel
    assert len(model(astronaut_bgr)) >= 1


@pytest.mark.parametrize("size", [256, 448])
def test_input_size_is_respected_and_coordinates_are_in_the_original_image(size, astronaut_bgr):
    # The same photo on a wider canvas: keypoints move by the offset, not by the model's scale.
    canvas = np.zeros((512, 1024, 3), np.uint8)
    canvas[:, 300:812] = astronaut_bgr
    model = MoveNet(input_size=size, min_person_score=0.1)
    a = max(model(astronaut_bgr), key=lambda p: p.score)
    b = max(model(canvas), key=lambda p: p.score)
    dx = b.point("nose")[0] - a.point("nose")[0]
    assert dx[0] == pytest.approx(300, abs=25) and abs(dx[1]) < 25


def test_own_model_path_errors(tmp_path):
    with pytest.raises(ModelError, match="cannot read model"):
        MoveNet(tmp_path / "missing.tflite")
    bad = tmp_path / "bad.tflite"
    bad.write_bytes(b"this is not a model")
    with pytest.raises(ModelError, match="not a TensorFlow Lite model"):
        MoveNet(bad)


def test_own_model_path_loads(tmp_path, astronaut_bgr):
    path = tmp_path / "movenet.tflite"
    path.write_bytes(bundled_model_bytes())
    assert len(MoveNet(path)(astronaut_bgr)) >= 1


def test_input_size_must_be_multiple_of_32():
    with pytest.raises(ValueError, match="multiple of 32"):
        MoveNet(input_size=300)


def test_top_level_estimate_api(astronaut_bgr):
    import egodist

    result = egodist.estimate(astronaut_bgr, camera=egodist.CameraModel.from_hfov(50, 512, 512))
    assert isinstance(result, egodist.ImageResult)
    assert any(isinstance(p, egodist.PersonDistance) and p.depth_m for p in result.people)
    assert result.to_dict()["schema"] == "egodist.estimate/1"


def test_one_person_reported_twice_is_kept_once(movenet, astronaut_bgr):
    # MoveNet sometimes emits the same person twice: the same face keypoints to the pixel, another
    # box and other limbs. Two real people side by side share no keypoint and are both kept.
    from dataclasses import replace

    from egodist.pose.base import drop_duplicates

    (real,) = [p for p in movenet(astronaut_bgr) if p.score == max(q.score for q in movenet(astronaut_bgr))]
    twin_kp = real.keypoints.copy()
    twin_kp[7:] += np.linspace(3, 50, 10)[:, None]  # arms and legs elsewhere, head identical
    twin = replace(real, keypoints=twin_kp, box=(real.box[0] + 25, real.box[1] + 40, real.box[2], real.box[3] + 40),
                   score=real.score * 0.9)
    assert drop_duplicates([twin, real]) == [real]

    canvas = np.full((480, 960, 3), 90, np.uint8)
    small = cv2.resize(astronaut_bgr, (400, 400))
    canvas[80:, 20:420] = small
    canvas[80:, 520:920] = small
    assert len(movenet(canvas)) == 2
