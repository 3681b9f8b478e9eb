"""``egodist run`` on the RGB-D recordings of ``egodist collect``: the colour frames are streamed and
the depth sensor's reading at each torso point is logged beside the RGB estimate."""

import json

import numpy as np
import pytest

from egodist.cli.main import main
from egodist.distance.measure import measure_ear_torso
from egodist.sources.open import open_source
from egodist.sources.rgbd.open import rgbd_kind
from egodist.sources.rgbd.stream import RGBDStream
from egodist.sources.video import ImageFolder
from rgbd_recordings import (
    DEPTH,
    depth_image,
    expected_patch,
    png,
    to_u16,
    write_bag,
    write_color_depth_dirs,
    write_tum,
)


@pytest.fixture(scope="module")
def photo(astronaut_bgr, movenet):
    m = measure_ear_torso(movenet(astronaut_bgr)[0])
    return {"bgr": astronaut_bgr, "png": png(astronaut_bgr), "torso": m.value.torso_xy}


def log_of(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def check_sensor_depth(records, n):
    assert [r["frame"] for r in records] == list(range(n))
    for r in records:
        (p,) = r["people"]
        assert p["sensor_depth_m"]["pixel"] == pytest.approx(DEPTH, abs=1e-3)
        assert p["sensor_depth_m"]["patch"] == pytest.approx(expected_patch(DEPTH), abs=1e-3)
        assert p["depth_m"] is not None  # the RGB estimate stays beside it


def test_colour_depth_folder(tmp_path, photo):
    d = to_u16(depth_image(photo["bgr"].shape, photo["torso"]), 1000)
    root = write_color_depth_dirs(tmp_path / "rec", photo["png"], [d] * 3, ["000001", "000002", "000003"])
    assert rgbd_kind(str(root)) == "folder"
    assert isinstance(open_source(str(root)), RGBDStream)
    out = tmp_path / "run.jsonl"
    assert main(["run", str(root), "--fx", "500", "--out", str(out), "--quiet"]) == 0
    check_sensor_depth(log_of(out), 3)


def test_tum_layout_and_timestamps(tmp_path, photo):
    d = to_u16(depth_image(photo["bgr"].shape, photo["torso"]), 5000)
    root = write_tum(tmp_path / "tum", photo["png"], [d] * 4)
    out = tmp_path / "run.jsonl"
    assert main(["run", str(root), "--fx", "500", "--method", "paper", "--out", str(out), "--quiet"]) == 0
    recs = log_of(out)
    check_sensor_depth(recs, 4)
    assert {p["method"] for r in recs for p in r["people"]} == {"paper"}
    assert np.allclose(np.diff([r["timestamp_s"] for r in recs]), 0.5, atol=1e-3)  # source time, from its start


def test_ros1_bag_with_a_bad_message(tmp_path, photo):
    pytest.importorskip("rosbags")
    d = to_u16(depth_image(photo["bgr"].shape, photo["torso"]), 1000)
    frames = [(100 + 0.5 * i, photo["bgr"], None, d, "16UC1") for i in range(4)]
    bag = write_bag(tmp_path / "corridor.bag", True, frames, bad_depth_at=2)
    out = tmp_path / "run.jsonl"
    assert main(["run", str(bag), "--fx", "500", "--out", str(out), "--quiet"]) == 0
    recs = log_of(out)
    assert len(recs) == 3  # the frame whose depth does not decode is skipped and reported
    assert any("skipped" in e for r in recs for e in r["events"])
    for r in recs:
        assert r["people"][0]["sensor_depth_m"]["pixel"] == pytest.approx(DEPTH, abs=1e-3)


def test_plain_image_folder_is_not_rgbd(tmp_path, photo):
    (tmp_path / "a.png").write_bytes(photo["png"])
    assert rgbd_kind(str(tmp_path)) is None
    assert isinstance(open_source(str(tmp_path)), ImageFolder)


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
