"""``egodist run`` under faults: live sources of unknown length, outputs that are inputs, links,
devices or folders, full disks, cut videos, and signals; plus the source's own time in each record."""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest

import streamkit as kit
from batchkit import wait_for_lines
from fuzzkit import REPO, fingerprint, leftovers

FAST = ["--hfov", "60", "--input-size", "192"]


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), e.get("PYTHONPATH", "")])
    return e


@pytest.fixture(scope="module")
def frames():
    return kit.walk_frames(60, size=(160, 120))[0]


@pytest.fixture
def video(tmp_path, frames):
    p = tmp_path / "in.mp4"
    kit.write_video(p, frames, fps=15)
    return p


def lines_of(path: Path) -> list[dict]:
    """Every line of a log, each of which must be one whole JSON object (no NaN, no torn line)."""
    data = path.read_bytes()
    assert data == b"" or data.endswith(b"\n"), data[-80:]
    strict = {"parse_constant": lambda c: pytest.fail(f"non-JSON constant {c}")}
    return [json.loads(x, **strict) for x in data.decode().splitlines()]


# --- 1. live sources of unknown length ------------------------------------------------------------

def test_a_live_stream_without_quiet_runs_and_counts(cli, tmp_path, frames):
    from mjpeg_server import MjpegServer

    out = tmp_path / "live.jsonl"
    with MjpegServer(frames[:5], fps=30) as srv:
        t0 = time.time()
        r = cli("run", srv.url, *FAST, "--out", out, "--max-frames", "3", "--open-timeout", "5").check(0)
        t1 = time.time()
    recs = lines_of(out)
    assert len(recs) == 3 and "3 frames" in r.err
    assert all(t0 <= x["source_time_s"] <= t1 for x in recs)  # capture time, epoch seconds
    assert [x["source_time_s"] for x in recs] == sorted(x["source_time_s"] for x in recs)


# --- 5. outputs ------------------------------------------------------------------------------------

def test_out_to_dev_null_is_streamed(cli, video):
    cli("run", video, *FAST, "--out", os.devnull, "--max-frames", "2", "--quiet").check(0)
    assert os.path.exists(os.devnull) and not os.path.isfile(os.devnull)


def test_video_out_at_a_folder_is_refused_before_work(cli, video, tmp_path):
    d = tmp_path / "videos"
    d.mkdir()
    r = cli("run", video, *FAST, "--video-out", d, "--out", tmp_path / "o.jsonl", "--quiet").check(2)
    assert "--video-out" in r.err and "is a folder" in r.err
    assert list(d.iterdir()) == [] and not (tmp_path / "o.jsonl").exists() and leftovers(tmp_path) == []


@pytest.mark.parametrize("flag", ["--out", "--video-out"])
def test_an_output_that_is_the_input_video_is_refused_naming_both(cli, video, tmp_path, flag):
    before = fingerprint(tmp_path)
    for spelling in (video, video.parent / "." / video.name):
        r = cli("run", video, *FAST, flag, spelling, "--quiet").check(2)
        assert f"{flag} " in r.err and "is one of the inputs" in r.err and video.name in r.err, r.err
    assert fingerprint(tmp_path) == before


def test_an_output_that_is_an_image_of_the_folder_source_is_refused(cli, tmp_path, astronaut_path):
    d = tmp_path / "frames"
    d.mkdir()
    for i in range(2):
        shutil.copy(astronaut_path, d / f"{i:03d}.jpg")
    before = fingerprint(tmp_path)
    r = cli("run", d, *FAST, "--out", d / "001.jpg", "--quiet").check(2)
    assert "is one of the inputs" in r.err and "001.jpg" in r.err
    r = cli("run", d, *FAST, "--out", tmp_path / "o.jsonl", "--video-out", tmp_path / "o.jsonl", "--quiet").check(2)
    assert "--out and --video-out name the same file" in r.err
    assert fingerprint(tmp_path) == before


@pytest.mark.parametrize("append", [False, True])
def test_a_symlink_at_out_is_never_written_through(cli, video, tmp_path, append):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    link = tmp_path / "log.jsonl"
    link.symlink_to(victim)
    r = cli("run", video, *FAST, "--out", link, *(["--append"] if append else []), "--quiet").check(2)
    assert "symbolic link" in r.err
    assert victim.read_text() == "precious\n" and link.is_symlink()


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_out_to_a_full_disk_says_so_and_exits_1(cli, video):
    r = cli("run", video, *FAST, "--out", "/dev/full", "--max-frames", "3", "--quiet").check(1)
    assert "/dev/full" in r.err and "disk full" in r.err


def _limited(limit_bytes: int):
    """preexec_fn: files of at most ``limit_bytes`` (a full disk for this process, no privileges needed)."""

    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # write() then fails with EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))

    return pre


def test_a_log_that_fills_the_disk_mid_line_ends_on_a_whole_line(video, tmp_path):
    log = tmp_path / "log.jsonl"
    p = subprocess.run([sys.executable, "-m", "egodist", "run", video, *FAST, "--out", log, "--quiet"],
                       capture_output=True, text=True, timeout=120, env=env(), preexec_fn=_limited(3000))
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr and "file too large" in p.stderr and str(log) in p.stderr
    recs = lines_of(log)  # the failed line was cut back off
    assert 0 < len(recs) < 60 and log.stat().st_size <= 3000
    assert [x["frame"] for x in recs] == list(range(len(recs)))


def test_video_out_on_a_full_disk_publishes_nothing_and_exits_1(video, tmp_path):
    target = tmp_path / "annotated.mp4"
    p = subprocess.run([sys.executable, "-m", "egodist", "run", video, *FAST, "--out", "-", "--video-out", target,
                        "--quiet"], capture_output=True, text=True, timeout=120, env=env(),
                       preexec_fn=_limited(20000))
    assert p.returncode == 1, p.stderr
    assert "Traceback" not in p.stderr and "nothing was published" in p.stderr, p.stderr
    assert len(p.stdout.splitlines()) == 60  # the log on stdout (a pipe, no file limit) is whole
    assert not target.exists() and leftovers(tmp_path) == []


def test_a_video_out_whose_file_is_unplayable_raises_and_publishes_nothing(tmp_path, frames):
    from egodist.output.video import OutputError, VideoOut

    target = tmp_path / "v.mp4"
    v = VideoOut(target, 15)
    for f in frames[:10]:
        v.write(f)
    v._vw.release()  # finish the file, then lose its end as a full disk would have
    tmp = Path(v._tmp)
    data = tmp.read_bytes()
    tmp.write_bytes(data[: len(data) // 2])
    with pytest.raises(OutputError, match="could not be written whole.*nothing was published"):
        v.close()
    assert not target.exists() and leftovers(tmp_path) == []


# --- 6. cut videos -------------------------------------------------------------------------------

def test_an_avi_cut_at_90_percent_says_where_it_ended_and_exits_1(cli, tmp_path, frames):
    whole = tmp_path / "whole.avi"
    kit.write_video(whole, frames, fps=15, fourcc="MJPG")
    cut = tmp_path / "cut.avi"
    data = whole.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.9)])
    out = tmp_path / "log.jsonl"
    r = cli("run", cut, *FAST, "--out", out, "--quiet", "--no-track").check(1)
    n = len(lines_of(out))
    assert 0 < n < 60
    assert f"{cut}: the video ended early, at frame {n} of 60" in r.err, r.err
    assert f"of {60 / 15:.1f} s" in r.err
    # the whole file: no such message, exit 0
    r = cli("run", whole, *FAST, "--out", out, "--quiet", "--no-track").check(0)
    assert "ended early" not in r.err and len(lines_of(out)) == 60


def test_an_mp4_cut_before_its_index_is_a_clear_refusal(cli, video, tmp_path):
    cut = tmp_path / "cut.mp4"
    data = video.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.9)])
    out = tmp_path / "log.jsonl"
    r = cli("run", cut, *FAST, "--out", out, "--quiet").check(2)
    assert f"{cut}: OpenCV cannot open it as a video" in r.err and "moov" in r.err and "cut short" in r.err, r.err
    assert not out.exists()


# --- 7. the source's own time ------------------------------------------------------------------

def test_source_time_of_a_video_is_its_media_position(cli, video, tmp_path):
    out = tmp_path / "log.jsonl"
    cli("run", video, *FAST, "--out", out, "--quiet", "--fps", "5").check(0)
    recs = lines_of(out)
    assert [x["frame"] for x in recs][:3] == [0, 3, 6]
    for x in recs:
        assert x["source_time_s"] == pytest.approx(x["frame"] / 15, abs=0.01)
        assert x["timestamp_s"] == pytest.approx(x["frame"] / 15, abs=1e-3)


def test_source_time_of_an_image_folder_is_the_file_time(cli, tmp_path, astronaut_path):
    d = tmp_path / "frames"
    d.mkdir()
    stamps = [1_600_000_000.25, 1_600_000_100.5]
    for i, t in enumerate(stamps):
        shutil.copy(astronaut_path, d / f"{i:03d}.jpg")
        os.utime(d / f"{i:03d}.jpg", (t, t))
    out = tmp_path / "log.jsonl"
    cli("run", d, *FAST, "--out", out, "--quiet").check(0)
    recs = lines_of(out)
    assert [x["source_time_s"] for x in recs] == stamps
    assert [x["timestamp_s"] for x in recs] == [0.0, round(1 / 30, 4)]


# --- 9. signals ----------------------------------------------------------------------------------

def _start(*argv, cwd=None):
    return subprocess.Popen([sys.executable, "-m", "egodist", *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env(), cwd=cwd)


@pytest.fixture(scope="module")
def long_video(tmp_path_factory, frames):
    p = tmp_path_factory.mktemp("long") / "long.mp4"
    kit.write_video(p, frames * 5, fps=15)  # 300 frames: a few seconds at 192 px
    return p


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_a_run_killed_then_appended_keeps_a_valid_log_and_no_dead_temp(cli, long_video, tmp_path, sig):
    log, vid = tmp_path / "log.jsonl", tmp_path / "annotated.mp4"
    p = _start("run", long_video, *FAST, "--out", log, "--video-out", vid, "--quiet")
    wait_for_lines(log, 3, p, timeout=60.0)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert "Traceback" not in err
    first = lines_of(log)
    assert 3 <= len(first) < 300
    if sig == signal.SIGKILL:
        assert p.returncode == -signal.SIGKILL
        assert [x.name for x in tmp_path.iterdir() if x.name.startswith(".annotated.mp4.")]  # its temp
        assert not vid.exists()
    else:
        assert p.returncode == 130, err
        assert cv2.VideoCapture(str(vid)).get(cv2.CAP_PROP_FRAME_COUNT) == len(first)  # finished, playable
    # The next run needs no real process (the signal was the point): in this process, as fast.
    cli("run", long_video, *FAST, "--out", log, "--append", "--video-out", vid, "--max-frames", "3",
        "--quiet").check(0)
    after = lines_of(log)
    assert after[: len(first)] == first and len(after) == len(first) + 3
    assert cv2.VideoCapture(str(vid)).get(cv2.CAP_PROP_FRAME_COUNT) == 3
    assert leftovers(tmp_path) == []  # the dead run's hidden temp is gone


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_an_estimate_interrupted_keeps_its_finished_records_in_the_partial_file(cli, tmp_path, astronaut_path,
                                                                               sig):
    d = tmp_path / "photos"
    d.mkdir()
    for i in range(20):
        shutil.copy(astronaut_path, d / f"{i:02d}.jpg")
    target = tmp_path / "people.jsonl"
    target.write_text("the previous run's result\n")
    partial = tmp_path / "people.jsonl.partial"
    p = _start("estimate", d, *FAST, "--out", target, "--quiet")
    wait_for_lines(partial, 1, p, timeout=60.0)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert "Traceback" not in err
    assert target.read_text() == "the previous run's result\n"
    recs = lines_of(partial)
    names = [x["image"] for x in recs]
    assert recs and len(names) == len(set(names)) and len(recs) < 20
    assert all(x["error"] is None and len(x["people"]) == 1 for x in recs)
    if sig == signal.SIGKILL:
        assert p.returncode == -signal.SIGKILL
    else:
        assert p.returncode == 130, err
        assert f"finished records are kept in {partial}" in err, err
    # The same command again: the whole batch, each image exactly once, in order; the partial file gone.
    # (In this process: the signal was the point of a real one.)
    cli("estimate", d, *FAST, "--out", target, "--quiet").check(0)
    again = lines_of(target)
    assert [x["image"] for x in again] == sorted(str(f) for f in d.iterdir())
    assert not partial.exists() and leftovers(tmp_path) == []
