"""Key frames and optical flow (egodist.stream.keyframes, egodist.stream.flow): the pose model on key
frames only, each person's keypoints carried between them, on real-photo frames."""

import json

import numpy as np
import pytest

import streamkit as kit
from egodist.camera import HfovCamera
from egodist.distance.fused import fused_distance
from egodist.estimator import Estimator
from egodist.eval import box_iou
from egodist.sources.base import Frame
from egodist.stream.flow import FLOW_FLOOR_PX, carry, to_gray
from egodist.stream.keyframes import MIN_KEPT, KeyFrames
from egodist.stream.process import Pipeline


def _shifted(img, dx, dy):
    out = np.full_like(img, 90)
    h, w = img.shape[:2]
    out[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)] = img[max(-dy, 0):h - max(dy, 0),
                                                                        max(-dx, 0):w - max(dx, 0)]
    return out


@pytest.fixture(scope="module")
def walk():
    frames, _ = kit.walk_frames(40, size=(640, 480))
    return frames


def test_flow_follows_a_known_shift_and_grows_the_uncertainty(movenet, walk):
    a = walk[0]
    b = _shifted(a, 6, -3)
    (pose,) = [p for p in movenet(a) if p.score > 0.3][:1]
    (c,) = carry(to_gray(a), to_gray(b), [pose], 0.2)
    seen = c.pose.scores > 0
    assert c.kept >= 0.8 and seen.sum() >= 8  # the visible points (the astronaut is seen to the waist)
    moved = c.pose.keypoints[seen] - pose.keypoints[seen]
    np.testing.assert_allclose(np.median(moved, axis=0), (6, -3), atol=0.5)
    assert c.motion_px == pytest.approx(np.hypot(6, 3), abs=0.7)
    assert (c.pose.carried_sd_px[seen] >= FLOW_FLOOR_PX).all()
    x1, y1, x2, y2 = c.pose.box
    assert (x1 - pose.box[0], y1 - pose.box[1]) == (pytest.approx(6, abs=1.0), pytest.approx(-3, abs=1.0))
    # carried again: the uncertainty adds up, it never shrinks
    (c2,) = carry(to_gray(b), to_gray(_shifted(a, 12, -6)), [c.pose], 0.2)
    both = (c2.pose.scores > 0) & seen
    assert (c2.pose.carried_sd_px[both] > c.pose.carried_sd_px[both]).all()


def test_a_person_covered_up_is_lost_by_the_forward_backward_check(movenet, walk):
    a = walk[0]
    (pose,) = [p for p in movenet(a) if p.score > 0.3][:1]
    b = a.copy()
    x1, y1, x2, y2 = (int(v) for v in pose.box)
    b[max(y1, 0):y2, max(x1, 0):x2] = np.random.default_rng(0).integers(0, 255, (y2 - max(y1, 0), x2 - max(x1, 0), 3))
    (c,) = carry(to_gray(a), to_gray(b), [pose], 0.2)
    assert c.kept < MIN_KEPT
    kf = KeyFrames(pose_rate_hz=1.0)
    kf.last_key_s = 0.0
    assert kf.is_key(0.1, [c]) == (True, "flow lost")


def test_carried_keypoints_widen_the_interval(movenet, walk):
    cam = HfovCamera(60).for_image(640, 480)
    (pose,) = [p for p in movenet(walk[0]) if p.score > 0.3][:1]
    own = fused_distance(pose, cam)
    from dataclasses import replace

    carried = fused_distance(replace(pose, carried_sd_px=np.full(17, 20.0)), cam)
    assert own.depth_m == pytest.approx(carried.depth_m, rel=0.05)
    w = lambda e: e.interval68_m[1] - e.interval68_m[0]  # noqa: E731
    assert w(carried) > w(own) * 1.05


def test_the_schedule_the_budget_and_auto():
    kf = KeyFrames()
    assert not kf.active and kf.is_key(5.0, []) == (True, "every frame")
    kf = KeyFrames(pose_rate_hz=5.0)
    assert kf.is_key(0.0, None) == (True, "first")
    kf.last_key_s = 0.0
    assert kf.is_key(0.1, []) == (False, "carried") and kf.is_key(0.2, []) == (True, "schedule")
    # --cpu 0.5: the model's 60 ms of CPU a call, 30 fps of 4 ms carried frames: 0.5 - 0.12 s/s left
    kf = KeyFrames(cpu_fraction=0.5, model_cpu_s=0.06, carry_cpu_s=0.004, frame_interval_s=1 / 30)
    assert kf.interval_s() == pytest.approx(0.06 / (0.5 - 30 * 0.004))
    # auto: a model that keeps up runs on every frame; one that takes 50 ms of a 33 ms frame, every 100 ms
    assert KeyFrames(auto=True, model_wall_s=0.010, frame_interval_s=1 / 30).interval_s() == 0.0
    assert KeyFrames(auto=True, model_wall_s=0.050, frame_interval_s=1 / 30).interval_s() == pytest.approx(0.1)


def _run(movenet, frames, keyframes):
    from egodist.stream.track import PersonTracker

    proc = Pipeline(Estimator(HfovCamera(60), movenet), PersonTracker(frame_rate=30), keyframes=keyframes)
    return [proc.process(Frame(i, i / 30, f)) for i, f in enumerate(frames)]


def test_key_frames_on_a_schedule_keep_the_distances_of_every_frame(movenet, walk):
    ref = _run(movenet, walk, None)
    got = _run(movenet, walk, KeyFrames(pose_rate_hz=6.0))
    keys = [fr.key_frame for fr in got]
    assert keys[0] is True and 6 <= sum(keys) <= 12  # 40 frames at 30 fps, a key frame every 1/6 s
    assert all(fr.key_frame is None for fr in ref)
    diffs = []
    for a, b in zip(ref, got, strict=True):
        for p in b.result.people:
            m = max(a.result.people, key=lambda q: box_iou(q.box, p.box), default=None)
            if p.depth_m and m is not None and m.depth_m and box_iou(m.box, p.box) > 0.3:
                diffs.append(abs(p.depth_m - m.depth_m) / m.depth_m)
    assert len(diffs) >= 35 and float(np.median(diffs)) < 0.02
    rec = got[1].record()
    assert rec["key_frame"] is False and rec["key_reason"] == "carried"
    assert "key_frame" not in ref[1].record()  # every-frame records are as before
    # the person keeps one track id through the carried frames
    ids = {fr.track_ids[0] for fr in got[2:] if fr.track_ids}
    assert len(ids) == 1


def test_run_with_a_pose_rate_writes_key_frames(cli, tmp_path, walk):
    video = tmp_path / "walk.mp4"
    kit.write_video(video, walk[:15], fps=30)
    out = tmp_path / "run.jsonl"
    assert cli("run", video, "--hfov", "60", "--pose-rate", "5", "--quiet", "--out", out).rc == 0
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == 15 and recs[0]["key_frame"] is True
    assert 2 <= sum(r["key_frame"] for r in recs) <= 5
    assert all(r["people"] and r["people"][0]["depth_m"] for r in recs)
    bad = cli("run", video, "--hfov", "60", "--cpu", "0", "--out", tmp_path / "x.jsonl")
    assert bad.rc == 2 and "--cpu" in bad.err


def test_a_person_who_walks_in_is_found_at_the_next_scheduled_key_frame(movenet):
    # One person in view; a second walks in from the right edge over 12 frames (30 fps). Carried frames
    # carry only the people already found, so the newcomer waits for the next key frame: with
    # --pose-rate 5 within 0.2 s (6 frames) of the frame the model on every frame first finds them
    # (docs/stream.md; benchmarks/walk_in.py measures it over several entry phases).
    img = kit.astronaut_bgr()
    frames = []
    for i in range(26):
        people = [(img, 0.55, 10)]
        u = (i - 7) / 12
        if u >= 0:
            people.append((img, 0.5, 640 - min(u, 1.0) * 276))
        frames.append(kit.compose((640, 480), people))

    def first_on_the_right(results):
        return next(i for i, fr in enumerate(results)
                    if any(p.box is not None and (p.box[0] + p.box[2]) / 2 > 320 for p in fr.result.people))

    ref = first_on_the_right(_run(movenet, frames, None))
    got_results = _run(movenet, frames, KeyFrames(pose_rate_hz=5.0))
    got = first_on_the_right(got_results)
    assert 0 <= got - ref <= 6, (ref, got)
    assert got_results[got].key_frame is True  # found by the model, not carried
    assert all(fr.key_frame is False for fr in got_results[ref:got])  # the frames before it were carried
