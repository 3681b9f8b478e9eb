"""egodist run end to end with the real MoveNet model on videos made from a real photo.

The astronaut photo is scaled by s per frame, so the true depth is proportional to 1/s."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import streamkit as kit
from egodist.cli.main import main
from egodist.estimator import Estimator
from egodist.sources.base import Frame
from egodist.sources.open import open_source
from egodist.stream.process import Pipeline
from egodist.stream.runner import run_stream
from mjpeg_server import MjpegServer

pytest.importorskip("trackers", reason="tracking needs the 'track' extra")
from egodist.stream.track import PersonTracker  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.fixture(scope="module")
def backend(movenet):
    return movenet  # the session's model (conftest.py), loaded once for the suite


def _by_x(fr):
    """(person, track id) pairs of a frame, left to right."""
    return sorted(zip(fr.result.people, fr.track_ids, strict=True), key=lambda t: t[0].box[0])


def test_two_people_keep_their_ids_and_smoothed_depth_follows_the_truth_with_less_jitter(backend):
    n = 30
    a = kit.astronaut_bgr()
    s_left, s_right = kit.scales(n, 0.6, 0.4), kit.scales(n, 0.3, 0.5)  # one walks away, one comes closer
    x_left, x_right = np.linspace(10, 60, n), np.linspace(420, 380, n)
    # The paper's single cue is the noisiest per-frame estimate: where smoothing has to show its worth.
    proc = Pipeline(Estimator("xtion-pro", backend, method="paper"), PersonTracker())
    def scene(i):
        return kit.compose((640, 480), [(a, s_left[i], x_left[i]), (a, s_right[i], x_right[i])])

    results = [proc.process(Frame(i, i / 30, scene(i))) for i in range(n)]
    assert all(len(fr.result.people) == 2 for fr in results)
    for side, ss in ((0, s_left), (1, s_right)):
        ids = [_by_x(fr)[side][1] for fr in results[1:]]  # ByteTrack confirms a track on its 2nd frame
        assert len(set(ids)) == 1 and ids[0] is not None
        tid = ids[0]
        raw = np.array([_by_x(fr)[side][0].depth_m for fr in results])
        smooth = np.array([fr.smoothed[tid].depth_m for fr in results[1:]])
        truth = 1 / ss
        k = slice(5, None)  # after the filter has settled
        raw_k, sm_k, tr_k = np.log(raw[1:][k]), np.log(smooth[k]), np.log(truth[1:][k])
        assert np.corrcoef(sm_k, tr_k)[0, 1] > 0.97
        # As close to the true trend (up to scale) as the raw values, within 5%: these people change
        # depth by 40% a second, and the filter, told each detection's noise, needs a few frames to
        # learn the rate; then it stays on the trend with half the jitter.
        assert np.std(sm_k - tr_k) <= 1.05 * np.std(raw_k - tr_k)
        assert np.std(np.diff(sm_k, 2)) < 0.5 * np.std(np.diff(raw_k, 2))  # less frame-to-frame jitter
        # Intervals narrow as evidence accumulates (never below the body-size floor).
        rel = [fr.smoothed[tid].depth_sd_m / fr.smoothed[tid].depth_m for fr in results[1:]]
        assert rel[-1] < rel[0]
    assert _by_x(results[-1])[0][1] != _by_x(results[-1])[1][1]


def test_cli_writes_a_jsonl_log_and_a_readable_mp4(tmp_path, backend, capsys):
    frames, ss = kit.walk_frames(20)
    video = tmp_path / "walk.mp4"
    kit.write_video(video, frames, fps=30)
    out, mp4 = tmp_path / "walk.jsonl", tmp_path / "annotated.mp4"
    assert main(["run", str(video), "--out", str(out), "--video-out", str(mp4), "--hfov", "60"]) == 0
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["frame"] for r in recs] == list(range(20))
    assert recs[7]["timestamp_s"] == pytest.approx(7 / 30, abs=1e-3)
    assert all(r["schema"] == "egodist.estimate/1" and len(r["people"]) == 1 for r in recs)
    ids = {r["track_ids"][0] for r in recs[1:]}
    assert len(ids) == 1 and None not in ids
    last = recs[-1]["people"][0]
    assert last["track_id"] == recs[-1]["track_ids"][0]
    assert last["depth_m"] > 0 and last["smoothed"]["depth_m"] > 0  # raw and smoothed side by side
    lo, hi = last["smoothed"]["interval95_m"]
    assert lo < last["smoothed"]["depth_m"] < hi
    # the raw depth follows 1/s
    raw = np.array([r["people"][0]["depth_m"] for r in recs])
    assert np.corrcoef(raw, 1 / ss)[0, 1] > 0.95
    back = kit.read_video(mp4)
    assert len(back) == 20 and back[0].shape == (480, 640, 3)
    assert not list(tmp_path.glob(".*.mp4"))  # no temporary file left
    err = capsys.readouterr().err
    assert "20 frames" in err and "annotated video" in err


def test_cli_image_folder_with_a_corrupt_file_goes_on(tmp_path, backend, capsys):
    frames, _ = kit.walk_frames(6)
    d = tmp_path / "frames"
    d.mkdir()
    for i, f in enumerate(frames):
        cv2.imwrite(str(d / f"frame_{i:02d}.png"), f)
    (d / "frame_03.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    out = tmp_path / "f.jsonl"
    assert main(["run", str(d), "--camera", "xtion-pro", "--out", str(out), "--quiet"]) == 0
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["frame"] for r in recs] == [0, 1, 2, 4, 5]
    assert recs[3]["image"].endswith("frame_04.png") and "frame_03.png" in recs[3]["events"][0]
    assert "frame_03.png" in capsys.readouterr().err


def test_cli_bad_sources_give_a_clear_message(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.mp4"), "--quiet"]) == 2
    assert "nope.mp4: file not found" in capsys.readouterr().err
    assert main(["run", "63", "--quiet"]) == 2
    assert "camera 63" in capsys.readouterr().err


@pytest.fixture(scope="module")
def long_walk(tmp_path_factory):
    frames, _ = kit.walk_frames(40, size=(320, 240))
    video = tmp_path_factory.mktemp("walk") / "long.mp4"
    kit.write_video(video, frames * 4, fps=30)  # 160 frames: far more than we let it process
    return video


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sigint_leaves_a_complete_log_and_a_playable_mp4(long_walk, tmp_path, sig):
    video = long_walk
    out, mp4 = tmp_path / "log.jsonl", tmp_path / "ann.mp4"
    env = {**os.environ, "PYTHONPATH": SRC}
    proc = subprocess.Popen([sys.executable, "-m", "egodist.cli.main", "run", str(video), "--camera", "xtion-pro",
                             "--out", str(out), "--video-out", str(mp4), "--input-size", "192",
                             "--quiet"],  # the signal is the point
                            env=env, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not out.exists() or out.read_text().count("\n") < 8):
            assert proc.poll() is None, proc.stderr.read()
            time.sleep(0.05)
        proc.send_signal(sig)
        rc = proc.wait(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert rc == 130
    lines = out.read_text().splitlines()
    assert 8 <= len(lines) < 160
    recs = [json.loads(line) for line in lines]  # every line complete
    assert [r["frame"] for r in recs] == list(range(len(recs)))
    back = kit.read_video(mp4)
    assert len(back) == len(recs) and back[0].shape == (240, 320, 3)


def test_live_mjpeg_stream_is_tracked_through_a_reconnect(backend):
    frames, _ = kit.walk_frames(8, start=0.5, end=0.45, x_from=150, x_to=170)
    with MjpegServer(frames, fps=20, cut_after=6) as srv:
        src = open_source(srv.url, open_timeout_s=3, read_timeout_s=1, give_up_s=5)
        proc = Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=20))
        got = []
        stats = run_stream(src, proc, [got.append], max_frames=14, report=lambda m: None)
    assert stats.frames == 14 and stats.error is None and srv.connections == 2
    recs = [fr.record() for fr in got]
    assert any("connection lost" in e for r in recs for e in r["events"])
    assert all(len(r["people"]) == 1 for r in recs)
    ids = {r["track_ids"][0] for r in recs[1:]}
    assert len(ids) == 1 and None not in ids
    assert stats.percentile_ms(95) is not None and stats.frames + stats.dropped >= 14


def test_without_the_tracking_extra_the_run_goes_on_with_raw_values(tmp_path, backend, monkeypatch, capsys):
    frames, _ = kit.walk_frames(3)
    video = tmp_path / "w.mp4"
    kit.write_video(video, frames)
    monkeypatch.setitem(sys.modules, "trackers", None)  # as if not installed: import fails
    out = tmp_path / "w.jsonl"
    assert main(["run", str(video), "--camera", "xtion-pro", "--out", str(out), "--quiet"]) == 0
    assert "pip install 'egodist[track]'" in capsys.readouterr().err
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == 3 and recs[2]["track_ids"] == [None] and recs[2]["people"][0]["depth_m"] > 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY decides only on Linux")
def test_show_without_a_display_says_so(tmp_path, monkeypatch, capsys):
    frames, _ = kit.walk_frames(2)
    video = tmp_path / "w.mp4"
    kit.write_video(video, frames)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["run", str(video), "--camera", "xtion-pro", "--show", "--quiet", "--no-track"]) == 2
    assert "--show: no display" in capsys.readouterr().err


def test_a_plugged_in_source_of_grey_frames_works(backend, tmp_path):
    frames, _ = kit.walk_frames(4)
    grey = [Frame(i, i / 10, cv2.cvtColor(f, cv2.COLOR_BGR2GRAY), extra={"depth": None}) for i, f in enumerate(frames)]
    proc = Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=10))
    got = []
    from egodist.output.video import draw_frame

    stats = run_stream(grey, proc, [got.append, lambda fr: draw_frame(fr) is not None], report=lambda m: None)
    assert stats.frames == 4 and all(len(fr.result.people) == 1 for fr in got)
    assert got[0].frame.extra == {"depth": None} and got[0].frame.image_bgr.shape == (480, 640, 3)
