"""Frame sources and the reader thread: files, folders, bad input, live streams (no pose model)."""

import time

import cv2
import numpy as np
import pytest

import streamkit as kit
from egodist.sources.base import Frame, SourceError
from egodist.sources.open import open_source
from egodist.sources.video import ImageFolder, LiveCapture, VideoFile
from egodist.stream.reader import FrameReader
from mjpeg_server import MjpegServer, SilentServer


@pytest.fixture(scope="module")
def small_frames():
    return kit.walk_frames(12, size=(320, 240))[0]


def test_video_file_every_frame_with_media_timestamps(tmp_path, small_frames):
    p = tmp_path / "walk.mp4"
    kit.write_video(p, small_frames, fps=25)
    src = open_source(p)
    assert isinstance(src, VideoFile) and not src.live and src.fps == pytest.approx(25) and src.total == 12
    frames = list(src)
    assert [f.index for f in frames] == list(range(12))
    assert frames[3].timestamp_s == pytest.approx(3 / 25)
    assert frames[0].image_bgr.shape == (240, 320, 3) and frames[0].image_bgr.dtype == np.uint8


def test_fps_sampling_of_a_file(tmp_path, small_frames):
    p = tmp_path / "walk.mp4"
    kit.write_video(p, small_frames, fps=30)
    frames = list(VideoFile(p, sample_fps=10))
    assert [f.index for f in frames] == [0, 3, 6, 9]
    assert [round(f.timestamp_s, 3) for f in frames] == [0.0, 0.1, 0.2, 0.3]


def test_corrupt_frame_in_an_mjpg_avi_is_skipped_and_reported(tmp_path, small_frames):
    p = tmp_path / "walk.avi"
    kit.write_video(p, small_frames, fourcc="MJPG")
    data = bytearray(p.read_bytes())
    soi = [i for i in range(len(data) - 2) if data[i:i + 3] == b"\xff\xd8\xff"]
    s, e = soi[5], soi[6]
    data[s:e - 8] = np.random.default_rng(0).integers(0, 256, e - 8 - s, dtype=np.uint8).tobytes()
    data[s:s + 4] = b"JUNK"  # frame 5's JPEG header is gone
    p.write_bytes(bytes(data))
    frames = list(VideoFile(p))
    assert [f.index for f in frames] == [0, 1, 2, 3, 4, 6, 7, 8, 9, 10, 11]
    assert frames[5].events and "frame 5" in frames[5].events[0] and str(p) in frames[5].events[0]


def test_a_truncated_video_gives_its_frames_then_says_where_it_ends(tmp_path):
    frames = kit.walk_frames(60, size=(160, 120))[0]
    p = tmp_path / "cut.avi"
    kit.write_video(p, frames, fourcc="MJPG")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])  # a copy cut half way; the header still says 60
    got = []
    ended_early = r"cut.avi: the video ended early, at frame \d+ of 60 .*a cut or damaged file"
    with pytest.raises(SourceError, match=ended_early):
        for f in VideoFile(p):
            got.append(f.index)
    assert 10 < len(got) < 50 and got == list(range(len(got)))


def test_image_folder_skips_a_corrupt_file_in_the_middle(tmp_path, small_frames):
    for i, f in enumerate(small_frames[:6]):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.jpg"), f)
    bad = tmp_path / "f003.jpg"
    bad.write_bytes(bad.read_bytes()[:500])  # a cut copy
    src = open_source(tmp_path, folder_fps=10)
    assert isinstance(src, ImageFolder) and src.total == 6
    frames = list(src)
    assert [f.index for f in frames] == [0, 1, 2, 4, 5]
    assert frames[3].timestamp_s == pytest.approx(0.4)
    assert "f003.jpg" in frames[3].events[0] and "truncated" in frames[3].events[0]


@pytest.mark.parametrize("make,expect", [
    (lambda d: d / "missing.mp4", "file not found"),
    (lambda d: (d / "notes.mp4").write_text("not a video") and d / "notes.mp4", "cannot open it as a video"),
    (lambda d: d / "empty_dir", "no image files"),
])
def test_files_that_do_not_open_say_why(tmp_path, make, expect):
    (tmp_path / "empty_dir").mkdir()
    path = make(tmp_path)
    with pytest.raises(SourceError, match=expect) as e:
        open_source(path)
    assert str(path.name) in str(e.value)


def test_a_camera_index_that_does_not_exist():
    with pytest.raises(SourceError, match=r"camera 57: cannot open the camera"):
        open_source("57")


def test_a_stream_that_never_answers_times_out():
    with SilentServer() as srv:
        t = time.monotonic()
        with pytest.raises(SourceError, match=r"cannot open the stream within 1 s") as e:
            LiveCapture(srv.url, open_timeout_s=1.0, read_timeout_s=1.0)
        assert time.monotonic() - t < 5
        assert "127.0.0.1" in str(e.value)


def test_mjpeg_over_http_reconnects_and_reports_the_gap(small_frames):
    with MjpegServer(small_frames, fps=30, cut_after=5) as srv:
        src = open_source(srv.url, open_timeout_s=3, read_timeout_s=1, give_up_s=5)
        assert isinstance(src, LiveCapture) and src.live
        got = []
        for f in src:
            got.append(f)
            if len(got) == 10:
                break
        src.close()
    assert srv.connections == 2 and src.reconnects == 1
    assert [f.index for f in got] == list(range(10))
    assert any("connection lost" in e for f in got for e in f.events)
    assert all(b.timestamp_s > a.timestamp_s for a, b in zip(got, got[1:], strict=False))
    assert got[0].image_bgr.shape == (240, 320, 3)


def test_a_stream_that_does_not_come_back_ends_with_a_message_after_the_frames_it_gave(small_frames):
    srv = MjpegServer(small_frames, fps=30).__enter__()
    src = LiveCapture(srv.url, open_timeout_s=0.5, read_timeout_s=0.5, give_up_s=1.0)
    got = []
    with pytest.raises(SourceError, match=r"connection lost and not back after 1 s"):
        for f in src:
            got.append(f)
            if len(got) == 3:
                srv.__exit__()  # the camera is unplugged for good
    src.close()
    assert len(got) >= 3


class FakeCamera:
    """A live source driven by the test: frames at a fixed rate, numbered."""

    live = True
    name = "fake camera"

    def __init__(self, n, fps):
        self.n, self.fps, self.stopped = n, fps, False

    def __iter__(self):
        t0 = time.monotonic()
        for i in range(self.n):
            if self.stopped:
                return
            time.sleep(max(0.0, t0 + i / self.fps - time.monotonic()))
            yield Frame(i, time.monotonic() - t0, np.zeros((4, 4, 3), np.uint8))

    def stop(self):
        self.stopped = True


def test_a_slow_consumer_of_a_live_source_drops_oldest_frames_with_bounded_latency():
    reader = FrameReader(FakeCamera(60, fps=200), maxsize=2)
    got, waits = [], []
    for f in reader:
        waits.append(time.perf_counter() - reader.last_read_t)
        got.append(f.index)
        time.sleep(0.02)  # the "model": 4x slower than the camera
    reader.close()
    assert reader.dropped > 20 and len(got) + reader.dropped == 60
    assert got == sorted(got) and got[-1] == 59  # newest frames kept, order kept
    assert max(waits) < 0.1  # at most ~2 frames of waiting, not a growing backlog


def test_the_events_of_a_dropped_frame_arrive_with_a_later_one():
    # A reconnect is said with the first frame after it: when that frame is dropped (the model is
    # behind), the event must still reach the consumer, in order.
    class Reconnecting(FakeCamera):
        def __iter__(self):
            for f in super().__iter__():
                if f.index % 10 == 5:
                    f.events = (f"reconnect {f.index}",)
                yield f

    reader = FrameReader(Reconnecting(60, fps=200), maxsize=2)
    events = []
    for f in reader:
        events += f.events
        time.sleep(0.02)  # 4x slower than the camera: most frames are dropped
    reader.close()
    assert reader.dropped > 20
    assert events == [f"reconnect {i}" for i in range(5, 60, 10)]


def test_a_file_source_is_never_dropped_and_source_errors_arrive_after_the_frames():
    class Failing:
        live = False

        def __iter__(self):
            for i in range(5):
                yield Frame(i, i / 30, np.zeros((2, 2, 3), np.uint8))
            raise SourceError("fake: broke after 5 frames")

    reader = FrameReader(Failing(), maxsize=1)
    got = []
    with pytest.raises(SourceError, match="broke after 5"):
        while True:
            f = reader.get(timeout=1)
            if f is None and reader.done:
                break
            got.append(f.index)
    reader.close()
    assert got == [0, 1, 2, 3, 4] and reader.dropped == 0


def test_closing_the_reader_stops_a_blocked_source_promptly():
    reader = FrameReader(FakeCamera(10_000, fps=1000), maxsize=2, drop=False)
    assert reader.get(timeout=1) is not None
    t = time.monotonic()
    reader.close()
    assert time.monotonic() - t < 1 and not reader._thread.is_alive()
