"""Long runs keep flat state: tracks and filters of people who left are forgotten.

Replays recorded detections (one real MoveNet pose of the astronaut, moved and scaled for people
who come and go) through measurement -> tracking -> smoothing -> JSON record. The full hour
(108000 frames) with tracemalloc/RSS figures is benchmarks/stream_memory.py."""

import json

import numpy as np
import pytest

import streamkit as kit
from egodist.estimator import Estimator
from egodist.sources.base import Frame
from egodist.stream.process import Pipeline
from egodist.testing.people import visitors

pytest.importorskip("trackers", reason="tracking needs the 'track' extra")
from egodist.stream.track import PersonTracker  # noqa: E402


def test_state_stays_bounded_while_people_come_and_go(movenet):
    pose = movenet(kit.compose((640, 480), [(kit.astronaut_bgr(), 0.7, 64)]))[0]
    proc = Pipeline(Estimator("xtion-pro", backend=None), PersonTracker(frame_rate=30, lost_s=1.0))
    dummy = np.zeros((1, 1, 3), np.uint8)
    sizes, ids = [], set()
    n = 1500  # 50 s at 30 fps: 20 visitors come and go, the state bounded from the first 500 frames to the last
    for i, poses in enumerate(visitors(pose, n, stay=150)):
        result = proc.estimator.estimate_poses(poses, 640, 480)
        fr = proc.track(Frame(i, i / 30, dummy), result)
        json.dumps(fr.record())
        ids.update(t for t in fr.track_ids if t is not None)
        sizes.append((proc.state_size["tracklets"], proc.state_size["filters"], proc.state_size["first_seen"]))
    tracklets, filters, first_seen = np.array(sizes).T
    assert len(ids) >= 0.5 * n / 75  # visitors come every 75 frames and get new ids: real churn
    assert tracklets.max() <= 8 and filters.max() <= 8  # ~2-3 people in view at once, plus recently lost
    assert first_seen.max() <= 8  # the tracked_s clocks of forgotten tracks go with them
    assert tracklets[-500:].max() <= tracklets[:500].max() + 2


def test_tracked_s_counts_from_a_tracks_first_frame_and_a_new_id_starts_again(movenet):
    pose = movenet(kit.compose((640, 480), [(kit.astronaut_bgr(), 0.7, 64)]))[0]
    proc = Pipeline(Estimator("xtion-pro", backend=None), PersonTracker(frame_rate=10, lost_s=0.5))
    dummy = np.zeros((1, 1, 3), np.uint8)
    recs = []
    for i in range(40):
        poses = [] if 15 <= i < 30 else [pose]  # she leaves for 1.5 s (longer than lost_s) and comes back
        recs.append(proc.track(Frame(i, i / 10, dummy), proc.estimator.estimate_poses(poses, 640, 480)).record())
    first = [(r["timestamp_s"], r["people"][0]) for r in recs[:15] if r["people"][0]["track_id"] is not None]
    t0 = first[0][0]
    assert [p["tracked_s"] for _, p in first] == pytest.approx([t - t0 for t, _ in first])
    back = [r["people"][0] for r in recs[30:] if r["people"][0]["track_id"] is not None]
    assert back and back[0]["track_id"] != first[0][1]["track_id"]
    assert back[0]["tracked_s"] == 0.0 and back[-1]["tracked_s"] > 0.5
    assert all(p["tracked_s"] is None for r in recs for p in r["people"] if p["track_id"] is None)
