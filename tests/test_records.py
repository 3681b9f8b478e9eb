"""JSON Lines records read back into typed results (egodist.output.records, ImageResult.from_dict):
each record of estimate and run, scene and tracks included, comes back whole."""

import json

import numpy as np
import pytest

import streamkit as kit
from egodist.output.records import RecordError, read_results
from egodist.results import ImageResult, PersonDistance
from fuzzkit import PHOTO


def _records(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_estimate_records_round_trip_to_the_same_json(cli, tmp_path):
    out = tmp_path / "est.jsonl"
    assert cli("estimate", PHOTO, "--hfov", "60", "--scene", "--pitch", "5", "--quiet",
               "--out", out).rc == 0
    recs = _records(out)
    results = read_results(out)
    assert [r.to_dict() for r in results] == recs
    r = results[0]
    assert isinstance(r.people[0], PersonDistance) and r.people[0].pose is not None
    assert r.depth_m[0] == pytest.approx(recs[0]["people"][0]["depth_m"])
    assert r.keypoints.shape == (len(r.people), 17, 3) and np.isfinite(r.keypoints[0, :, 2]).all()
    assert r.extra["scene"] == recs[0]["scene"]


def test_run_records_with_tracks_and_scene_round_trip(cli, tmp_path):
    frames = kit.walk_frames(6, size=(640, 480))[0]
    video = tmp_path / "walk.mp4"
    kit.write_video(video, frames, fps=10)
    out = tmp_path / "run.jsonl"
    assert cli("run", video, "--hfov", "60", "--scene", "--camera-height", "1.2", "--quiet", "--out", out).rc == 0
    recs = _records(out)
    results = read_results(out)
    assert len(results) == len(recs) == 6
    assert [r.to_dict() for r in results] == recs
    tracked = [p for r in results for p in r.people if p.extra.get("track_id") is not None]
    assert tracked and all("smoothed" in p.extra for p in tracked)
    assert all("frame" in r.extra and "scene" in r.extra for r in results)


def test_a_torn_last_line_is_skipped_and_a_bad_line_is_named(tmp_path, cli):
    out = tmp_path / "est.jsonl"
    assert cli("estimate", PHOTO, "--hfov", "60", "--quiet", "--out", out).rc == 0
    whole = out.read_text()
    torn = tmp_path / "torn.jsonl"
    torn.write_text(whole + whole[:40])  # killed mid-line
    assert len(read_results(torn)) == 1
    bad = tmp_path / "bad.jsonl"
    bad.write_text(whole + "not json\n")
    with pytest.raises(RecordError, match=r"bad.jsonl:2: not JSON"):
        read_results(bad)
    other = tmp_path / "other.jsonl"
    other.write_text(json.dumps({"schema": "something/1"}) + "\n")
    with pytest.raises(RecordError, match=r"other.jsonl:1: not an egodist record"):
        read_results(other)


def test_person_from_dict_keeps_every_field_to_the_records_rounding():
    p = PersonDistance(index=3, box=(1.0, 2.0, 30.0, 80.0), score=0.8765, torso_xy=(10.494999, 20.0),
                       depth_m=4.2, interval68_m=(4.0, 4.5), reason=None, posture="standing",
                       extra={"track_id": 7})
    d = p.to_dict()
    back = PersonDistance.from_dict(d)
    assert back.to_dict() == d
    assert back.torso_column == p.torso_column == 10 and back.extra == {"track_id": 7}
    assert ImageResult.from_dict({"schema": "egodist.estimate/1", "image": "a.jpg", "width": 4, "height": 3,
                                  "people": [d]}).people[0].depth_m == 4.2
