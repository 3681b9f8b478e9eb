"""The real MoveNet model on a real photo, with the network blocked."""

import socket

import cv2
import numpy as np
import pytest

import egodist.estimator as pipeline
from documented import astronaut_depth_m
from egodist.camera import CameraModel
from egodist.pose.movenet import MOVENET_SHA256, ModelError, MoveNet, bundled_model_bytes

pytestmark = pytest.mark.model_every_call  # these test the network: no rows remembered (tests/conftest.py)


def test_bundled_model_is_the_pinned_file():
    import hashlib

    assert hashlib.sha256(bundled_model_bytes()).hexdigest() == MOVENET_SHA256


def test_the_same_input_gives_the_same_rows_bit_for_bit_at_any_thread_count(astronaut_bgr):
    """What lets the suite run the network once per distinct input (tests/conftest.py)."""
    canvas = np.ascontiguousarray(cv2.resize(astronaut_bgr, (256, 256))[:, :, ::-1])
    rows = [MoveNet(input_size=256, num_threads=n)._infer(canvas) for n in (1, 2, 4, 2)]
    assert rows[0].shape == (6, 56) and rows[0][:, 55].max() > 0.2  # someone is found
    for r in rows[1:]:
        assert np.array_equal(r, rows[0])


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


def _poses_key(poses):
    return [(p.keypoints.tolist(), p.scores.tolist(), p.box, p.score) for p in poses]


def test_estimators_share_one_loaded_model_and_give_what_a_model_of_their_own_gives(astronaut_bgr):
    # One MoveNet per process for the same file, input size and threads (egodist.pose.spec.shared_model):
    # the commands' backends and the default Estimator ask for it; the tiles around it are each one's own.
    from egodist.pose.spec import BackendSpec, shared_model
    from egodist.pose.tiles import Tiled

    a, b = BackendSpec(tiles="auto").build(), BackendSpec(tiles="on", tile_px=256).build()
    assert a is not b and a.backend is b.backend  # two Tiled, one model
    assert BackendSpec(tiles="off").build() is a.backend
    cam = CameraModel.from_hfov(50.0, 512, 512)
    first, second = pipeline.Estimator(cam), pipeline.Estimator(cam)
    assert first.backend is not second.backend
    assert first.backend.backend is second.backend.backend is shared_model()
    # The shared model, sized for other images in between (its input tensor resized each time), gives
    # to the bit what a model loaded for this caller alone gives.
    own = MoveNet()
    wide = np.zeros((300, 900, 3), np.uint8)
    wide[:, 200:500] = cv2.resize(astronaut_bgr, (300, 300))
    want = [_poses_key(own(im)) for im in (astronaut_bgr, wide, astronaut_bgr)]
    got = [_poses_key(shared_model()(im)) for im in (astronaut_bgr, wide, astronaut_bgr)]
    assert got == want and want[0] == want[2] and want[0] != want[1]
    one, two = first.estimate(astronaut_bgr).to_dict(), second.estimate(astronaut_bgr).to_dict()
    alone = pipeline.Estimator(cam, Tiled(own, mode="auto")).estimate(astronaut_bgr).to_dict()
    assert one == two == alone and one["people"]


def test_another_model_file_input_size_or_thread_count_is_another_model(tmp_path):
    from egodist.pose.spec import shared_model

    default = shared_model()
    assert shared_model("movenet", None, 384) is default  # 384: the default input size, named
    other_size = shared_model(input_size=256)
    assert other_size is not default and other_size.input_size == 256 and shared_model(input_size=256) is other_size
    assert shared_model(threads=1) is not default
    path = tmp_path / "movenet.tflite"
    path.write_bytes(bundled_model_bytes())
    own_file = shared_model(model=path)
    assert own_file is not default and own_file.model_path == str(path)
    assert shared_model(model=str(path)) is own_file  # the same file however it is named
    path.write_bytes(bundled_model_bytes() + b"\0")  # the file replaced: loaded again
    assert shared_model(model=path) is not own_file


def test_a_model_that_cannot_load_is_not_kept(tmp_path):
    from egodist.pose.spec import shared_model

    path = tmp_path / "late.tflite"
    with pytest.raises(ModelError, match="cannot read model"):
        shared_model(model=path)
    path.write_bytes(bundled_model_bytes())  # there now: loaded, not the failure again
    assert shared_model(model=path).model_path == str(path)
    with pytest.raises(ValueError, match="multiple of 32"):
        shared_model(input_size=300)


def test_threads_calling_the_shared_model_at_once_get_their_own_images_results(astronaut_bgr):
    # A MoveNet call holds the model's lock (one LiteRT interpreter, one set of tensors): callers on
    # several threads with images of different sizes get exactly what they get one at a time.
    from concurrent.futures import ThreadPoolExecutor

    from egodist.pose.spec import shared_model

    model = shared_model()
    images = [astronaut_bgr, cv2.resize(astronaut_bgr, (640, 480)), np.ascontiguousarray(astronaut_bgr[:, ::-1]),
              cv2.resize(astronaut_bgr, (320, 320))] * 6
    alone = [_poses_key(model(im)) for im in images]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(lambda im: _poses_key(model(im)), images))
    assert together == alone
