"""Behaviour found wrong in review, pinned down: alignment for every method, whole-or-nothing
outputs, malformed OpenPose files, output names that never collide, arrays of any pixel type,
RGB-D sampling after a gap, mixed frame sizes in an annotated video, the smoother's floor."""

import dataclasses
import json
import os
import stat

import cv2
import numpy as np
import pytest

from egodist.camera import Alignment, CameraModel, HfovCamera
from egodist.cli.main import main
from egodist.estimator import Estimator, people_from_poses
from egodist.pose.openpose import OpenPoseError, poses_from_openpose


def openpose_person():
    from test_openpose import body25

    flat = body25()
    flat[9 * 3:9 * 3 + 3] = [300.0, 330.0, 0.8]  # right hip
    flat[12 * 3:12 * 3 + 3] = [342.0, 330.0, 0.8]  # left hip
    return {"people": [{"pose_keypoints_2d": flat}]}


@pytest.mark.parametrize("method", ["paper", "fused", "torso"])
def test_alignment_applies_to_every_method(method):
    (pose,) = poses_from_openpose(openpose_person())
    base = CameraModel.from_hfov(60, 640, 480)
    al = dataclasses.replace(base, alignment=Alignment(0.9, 0.05))
    (p0,) = people_from_poses([pose], base, method=method)
    (p1,) = people_from_poses([pose], al, method=method)
    assert p1.depth_m == pytest.approx(0.9 * p0.depth_m + 0.05)
    assert p1.interval68_m[0] == pytest.approx(0.9 * p0.interval68_m[0] + 0.05)
    assert p1.interval95_m[1] == pytest.approx(0.9 * p0.interval95_m[1] + 0.05)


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


def test_an_interrupted_run_leaves_the_previous_output_and_keeps_finished_records(tmp_path, monkeypatch, capsys):
    from egodist.estimator import Estimator as est

    kp = tmp_path / "kp"
    kp.mkdir()
    for n in "abc":
        (kp / f"{n}_keypoints.json").write_text(json.dumps(openpose_person()))
    out = tmp_path / "o.jsonl"
    out.write_text("OLD\n")
    real_one, calls = est._estimate_job, []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_one(*a, **k)

    monkeypatch.setattr(est, "_estimate_job", interrupted)
    assert main(["estimate", "--keypoints", str(kp), "--image-size", "640x480", "--hfov", "60", "--out", str(out),
                 "--quiet"]) == 130
    assert out.read_text() == "OLD\n"
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".o.jsonl")] == []
    kept = [json.loads(line) for line in (tmp_path / "o.jsonl.partial").read_text().splitlines()]
    assert [r["image"] for r in kept] == [str(kp / "a_keypoints.json")]  # the one finished before Ctrl-C
    assert "o.jsonl.partial" in capsys.readouterr().err


def test_same_names_in_subfolders_get_their_own_annotated_images(tmp_path, astronaut_bgr):
    for sub, grey in (("s1", 50), ("s2", 200)):
        (tmp_path / "frames" / sub).mkdir(parents=True)
        img = astronaut_bgr.copy()
        img[:20, :20] = grey
        cv2.imwrite(str(tmp_path / "frames" / sub / "000.png"), img)
    cv2.imwrite(str(tmp_path / "frames" / "000.jpg"), astronaut_bgr)
    ann = tmp_path / "ann"
    assert main(["estimate", str(tmp_path / "frames"), "--hfov", "50", "--annotate", str(ann), "--quiet",
                 "--out", str(tmp_path / "o.jsonl")]) == 0
    assert sorted(p.relative_to(ann).as_posix() for p in ann.rglob("*.png")) == ["000.png", "s1/000.png", "s2/000.png"]
    assert cv2.imread(str(ann / "s1" / "000.png"))[5, 5, 0] == 50
    assert cv2.imread(str(ann / "s2" / "000.png"))[5, 5, 0] == 200


def test_arrays_of_any_pixel_type(movenet, astronaut_bgr):
    est = Estimator(HfovCamera(60), movenet)
    ref = est.estimate(astronaut_bgr).people[0].depth_m
    deep = est.estimate(astronaut_bgr.astype(np.uint16) * 257).people
    assert deep and deep[0].depth_m == pytest.approx(ref, rel=0.02)
    grey = cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2GRAY)
    assert est.estimate(grey).width == 512  # converted, not an IndexError


def test_rgbd_sampling_restarts_after_a_gap():
    from egodist.sources.rgbd.frames import FrameRef, RGBDFrame
    from egodist.sources.rgbd.stream import RGBDStream

    times = [i / 30 for i in range(60)] + [12 + i / 30 for i in range(60)]
    img, depth = np.zeros((8, 8, 3), np.uint8), np.ones((8, 8), np.float32)

    class Fake:
        live, name, total = False, "fake", len(times)

        def __iter__(self):
            for t in times:
                yield FrameRef(t, f"{t:.3f}", lambda t=t: RGBDFrame(t, f"{t:.3f}", img, depth))

    stream = RGBDStream.__new__(RGBDStream)
    stream.source, stream.live, stream.name = Fake(), False, "f"
    stream.fps, stream.sample_fps, stream.total = 30.0, 1.0, None
    kept = [round(f.timestamp_s, 2) for f in stream]
    assert kept == [0.0, 1.0, 12.0, 13.0]


def test_video_out_fits_frames_of_another_size(tmp_path):
    from egodist.output.video import VideoOut

    path = tmp_path / "v.mp4"
    v = VideoOut(path, 10)
    for shape in [(480, 640)] * 5 + [(240, 320)] * 5:
        v.write(np.full((*shape, 3), 100, np.uint8))
    v.close()
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 10 == v.frames
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_the_smoother_keeps_each_methods_own_floor():
    from egodist.distance.methods import SYSTEMATIC_LOG_SD
    from egodist.stream.process import Pipeline

    for method in ("paper", "fused"):
        proc = Pipeline(Estimator(HfovCamera(60), object(), method=method), tracker=object())
        assert proc.smoother.floor_log_sd == SYSTEMATIC_LOG_SD[method]
    assert SYSTEMATIC_LOG_SD["fused"] < SYSTEMATIC_LOG_SD["paper"]
