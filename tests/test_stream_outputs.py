"""Stream outputs: the flushed JSON Lines log and the finalised mp4 (no model)."""

import json
import os
import stat

import cv2
import numpy as np
import pytest

import streamkit as kit
from egodist.errors import OutputError
from egodist.output.video import VideoOut
from egodist.output.writers import JsonlLog


def test_log_is_readable_after_every_line_and_append_cuts_a_torn_line(tmp_path):
    p = tmp_path / "run.jsonl"
    log = JsonlLog(p)
    log.write({"frame": 0})
    assert json.loads(p.read_text()) == {"frame": 0}  # flushed before close
    log.close()
    with open(p, "a") as fh:
        fh.write('{"frame": 1, "peo')  # a run killed mid-line
    log = JsonlLog(p, append=True)
    log.write({"frame": 1})
    log.close()
    assert [json.loads(line)["frame"] for line in p.read_text().splitlines()] == [0, 1]


def test_video_out_is_published_whole_and_plays(tmp_path):
    frames = kit.walk_frames(5, size=(320, 240))[0]
    p = tmp_path / "sub" / "a.mp4"
    v = VideoOut(p, fps=15)
    for f in frames:
        v.write(f)
    assert not p.exists()  # not before it is finalised
    v.close()
    back = kit.read_video(p)
    assert len(back) == 5 and back[0].shape == (240, 320, 3)
    assert np.abs(back[2].astype(int) - frames[2]).mean() < 8
    assert [f.name for f in p.parent.iterdir()] == ["a.mp4"]


def test_video_out_that_cannot_be_written_says_so(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="a.mp4: cannot write"):  # refused before any frame
        VideoOut(blocker / "a.mp4", fps=30)


def test_log_that_cannot_be_opened_names_the_file(tmp_path):
    d = tmp_path / "a_dir"
    d.mkdir()
    with pytest.raises(OutputError, match="a_dir: is a folder"):
        JsonlLog(d)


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
