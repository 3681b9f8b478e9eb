"""Images of odd sizes: 1 pixel thin, 1 x 1, and headers claiming hundreds of megapixels. Each is
processed or refused with its name and a reason, quickly, and the good photo beside it is processed."""

from __future__ import annotations

import json
import shutil
import struct
import time
import zlib

import cv2
import numpy as np
import pytest

from fuzzkit import leftovers


def png_header_only(path, width, height) -> None:
    """A small PNG whose header claims width x height (1-bit grey); its pixel data is a stub, so only
    a reader that trusts the header before decoding stays cheap."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
                     + chunk(b"IEND", b""))


@pytest.fixture
def folder(tmp_path, astronaut_path):
    d = tmp_path / "in"
    d.mkdir()
    shutil.copy(astronaut_path, d / "b_photo.jpg")
    return d


def records(path):
    return {json.loads(line)["image"].rsplit("/", 1)[-1]: json.loads(line) for line in path.read_text().splitlines()}


@pytest.mark.parametrize("shape", [(1, 20000), (20000, 1), (1, 1), (3, 7000)], ids=str)
def test_a_thin_image_is_processed_and_the_photo_beside_it_too(cli, folder, tmp_path, shape):
    cv2.imwrite(str(folder / "a_thin.png"), np.full((*shape, 3), 128, np.uint8))
    out = tmp_path / "out.jsonl"
    r = cli("estimate", folder, "--hfov", "60", "--input-size", "192", "--out", out, "--quiet").check(0)
    recs = records(out)
    assert recs["a_thin.png"]["error"] is None, r.err
    assert (recs["a_thin.png"]["width"], recs["a_thin.png"]["height"]) == (shape[1], shape[0])
    assert recs["a_thin.png"]["people"] == []
    assert recs["b_photo.jpg"]["error"] is None and len(recs["b_photo.jpg"]["people"]) == 1
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("tiles", ["auto", "on"])
def test_a_thin_image_through_the_tiles(cli, folder, tmp_path, tiles):
    cv2.imwrite(str(folder / "a_thin.png"), np.full((1, 20000, 3), 128, np.uint8))
    out = tmp_path / "out.jsonl"
    cli("estimate", folder, "--hfov", "60", "--input-size", "192", "--tiles", tiles, "--out", out, "--quiet").check(0)
    recs = records(out)
    assert recs["a_thin.png"]["error"] is None and len(recs["b_photo.jpg"]["people"]) == 1


def test_yolo_letterbox_of_a_thin_image():
    """The YOLO backend's letterbox (the step that crashed in cv2.resize) on 1-pixel-thin images."""
    from egodist.pose.yolo import letterbox

    for h, w in ((1, 20000), (20000, 1), (1, 1)):
        canvas, scale, _pad = letterbox(np.zeros((h, w, 3), np.uint8), 640)
        assert canvas.shape[0] % 32 == 0 and canvas.shape[1] % 32 == 0 and max(canvas.shape[:2]) == 640
        assert scale == 640 / max(h, w)


def test_a_huge_image_is_refused_from_its_header_at_once(cli, folder, tmp_path):
    png_header_only(folder / "a_huge.png", 20000, 20000)
    out = tmp_path / "out.jsonl"
    t0 = time.perf_counter()
    r = cli("estimate", folder, "--hfov", "60", "--input-size", "192", "--out", out, "--quiet").check(1)
    assert time.perf_counter() - t0 < 30
    assert "a_huge.png" in r.err and "20000x20000" in r.err and "100 megapixels" in r.err, r.err
    recs = records(out)
    assert recs["a_huge.png"]["error"] and "megapixels" in recs["a_huge.png"]["error"]
    assert recs["a_huge.png"]["width"] is None
    assert recs["b_photo.jpg"]["error"] is None and len(recs["b_photo.jpg"]["people"]) == 1


def test_a_real_png_of_400_megapixels_is_refused_too(folder, tmp_path):
    """A genuine (all black, 1-bit) 20000 x 20000 PNG, as Pillow writes it: refused before decoding."""
    pil = pytest.importorskip("PIL.Image")
    from egodist.sources.images import ImageError, read_image

    big = tmp_path / "big.png"
    pil.new("1", (20000, 20000)).save(big)
    t0 = time.perf_counter()
    with pytest.raises(ImageError, match=r"big\.png: 20000x20000 pixels \(400 megapixels\)"):
        read_image(big)
    assert time.perf_counter() - t0 < 5


def test_the_header_reader_knows_jpeg_and_png_sizes(astronaut_path, tmp_path):
    from egodist.sources.images import header_size

    assert header_size(astronaut_path.read_bytes()) == (512, 512)
    cv2.imwrite(str(tmp_path / "p.png"), np.zeros((3, 7, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "p.webp"), np.zeros((3, 7, 3), np.uint8))
    assert header_size((tmp_path / "p.png").read_bytes()) == (7, 3)
    assert header_size((tmp_path / "p.webp").read_bytes()) in ((7, 3), None)  # Pillow's, where it reads webp


def test_a_run_over_a_folder_skips_the_huge_image_by_name_and_goes_on(cli, folder, tmp_path):
    png_header_only(folder / "a_huge.png", 20000, 20000)
    cv2.imwrite(str(folder / "c_thin.png"), np.full((1, 20000, 3), 128, np.uint8))
    out = tmp_path / "log.jsonl"
    r = cli("run", folder, "--hfov", "60", "--input-size", "192", "--out", out, "--quiet", "--no-track").check(0)
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [x["frame"] for x in lines] == [1, 2]
    assert any("a_huge.png" in e and "megapixels" in e for e in lines[0]["events"]), lines[0]["events"]
    assert "a_huge.png" in r.err
    assert len(lines[0]["people"]) == 1 and lines[1]["people"] == []


def test_tiling_is_bounded_on_a_large_image():
    """A 100-megapixel image costs at most MAX_TILES tile passes (plus the whole-image pass)."""
    from egodist.pose.tiles import MAX_TILES, Tiled

    calls = []

    class Counting:  # a backend that finds nobody: what is measured is the tiling itself
        name = "counting"
        input_size = 384

        def __call__(self, img):
            calls.append(img.shape[:2])
            return []

    t = Tiled(Counting(), mode="auto", tile_px=384)
    assert t(np.zeros((10000, 10000, 3), np.uint8)) == []
    assert 0 < t.last_tiles <= MAX_TILES and len(calls) == t.last_tiles + 1
    assert t.last_tile_px > 384
    # the image is still covered: the tiles reach every edge
    assert max(h for h, _ in calls[1:]) == t.last_tile_px
    small = Tiled(Counting(), mode="on", tile_px=384)
    small(np.zeros((1000, 1500, 3), np.uint8))
    assert small.last_tile_px == 384  # below the bound nothing changes


# --- degenerate keypoints: one bad person never costs the others -----------------------------------

GOOD = {0: (300, 100), 1: (300, 150), 2: (270, 150), 5: (330, 150), 8: (300, 260), 9: (285, 260), 12: (315, 260),
        10: (285, 340), 13: (315, 340), 11: (285, 420), 14: (315, 420), 17: (290, 105), 18: (310, 105),
        15: (295, 95), 16: (305, 95)}  # BODY_25 index -> (x, y): a standing person about 2 m away at fx 500


def body25(points) -> dict:
    kp = [0.0] * 75
    for i, (x, y) in points.items():
        kp[3 * i:3 * i + 3] = [x, y, 0.9]
    return {"pose_keypoints_2d": kp}


DEGENERATE = {
    "every point on one pixel": {i: (100.0, 100.0) for i in GOOD},
    "ears on the neck (D_et = 0)": {**GOOD, 17: GOOD[1], 18: GOOD[1]},
    "points 1e-200 px apart": {i: (x * 1e-200, y * 1e-200) for i, (x, y) in GOOD.items()},
}
# Geometry the OpenPose reader refuses as a damaged file (tests/fuzz/test_fuzz_openpose.py), but a
# plugged-in backend may still hand over: fed to the estimator as poses directly.
UNREADABLE = {
    "absurd coordinates": lambda xy: xy * 1e300,
    "a NaN ear": lambda xy: np.where(np.arange(17)[:, None] == 3, np.nan, xy),
    "far outside the image": lambda xy: xy * np.array([-1e10, 1.0]),
}


@pytest.mark.parametrize("method", ["fused", "paper", "torso"])
def test_degenerate_keypoints_give_no_distance_and_the_good_person_keeps_hers(cli, tmp_path, method):
    import json as _json

    kp = tmp_path / "kp"
    kp.mkdir()
    people = [body25(GOOD)] + [body25(p) for p in DEGENERATE.values()]
    (kp / "frame_keypoints.json").write_text(_json.dumps({"people": people}))  # NaN written as JSON's NaN token
    (kp / "alone_keypoints.json").write_text(_json.dumps({"people": [body25(GOOD)]}))
    out = tmp_path / "out.jsonl"
    r = cli("estimate", "--keypoints", kp, "--image-size", "640x480", "--fx", "500", "--method", method,
            "--out", out, "--quiet").check(0)
    assert "Warning" not in r.err, r.err
    strict = {"parse_constant": lambda c: pytest.fail(f"non-JSON constant {c}")}
    recs = {_json.loads(x, **strict)["image"].rsplit("/", 1)[-1]: _json.loads(x) for x in out.read_text().splitlines()}
    alone = recs["alone_keypoints.json"]["people"][0]
    frame = recs["frame_keypoints.json"]["people"]
    assert len(frame) == 1 + len(DEGENERATE)
    good = next(p for p in frame if p["box"] == alone["box"])
    assert good["depth_m"] == alone["depth_m"] and 1 < good["depth_m"] < 4
    for p in frame:
        for key in ("depth_m", "range_m", "depth_sd_m"):
            v = p[key]
            assert v is None or (0.05 <= v <= 1000 if key != "depth_sd_m" else v >= 0), (key, v, p)
        if p["depth_m"] is None:
            assert p["reason"], p
    nameless = [p for p in frame if p is not good and p["depth_m"] is None]
    assert len(nameless) >= 2, frame  # one pixel and tiny coordinates at least


@pytest.mark.parametrize("method", ["fused", "paper", "torso"])
def test_poses_the_reader_would_refuse_still_give_no_distance_and_finite_records(method):
    """A backend's absurd, NaN or far-away points: no distance, every number finite, the good kept."""
    import dataclasses

    from egodist.camera import CameraModel
    from egodist.estimator import Estimator
    from egodist.pose.openpose import poses_from_openpose
    from egodist.results import finite_tree

    est = Estimator(CameraModel.from_intrinsics(500), None, method=method)
    good = poses_from_openpose({"people": [body25(GOOD)]})[0]
    bad = [dataclasses.replace(good, keypoints=f(good.keypoints.copy())) for f in UNREADABLE.values()]
    res = est.estimate_poses([good, *bad], 640, 480)
    alone = est.estimate_poses([good], 640, 480).people[0]
    assert res.people[0].depth_m == alone.depth_m and 1 < alone.depth_m < 4
    for p in res.people[1:]:
        assert p.depth_m is None or 0.05 <= p.depth_m <= 1000, p
    # absurd coordinates lie far outside the image: every segment refused by egodist.distance.fused's
    # frame-edge rule; the other methods call them degenerate geometry
    reason = res.people[1].reason
    assert res.people[1].depth_m is None and ("degenerate geometry" in reason if method != "fused"
                                              else "beyond the image's edge" in reason), reason
    assert finite_tree(res.to_dict()) == res.to_dict()


# --- annotations --------------------------------------------------------------------------------

def _person(index, box, depth=5.5, torso=(208.0, 60.0)):
    from egodist.results import PersonDistance

    return PersonDistance(index=index, box=box, score=0.9, torso_xy=torso, depth_m=depth,
                          interval68_m=None if depth is None else (depth * 0.9, depth * 1.1))


def test_labels_name_the_person_the_depth_and_the_column():
    from egodist.output.annotate import person_label

    assert person_label(_person(0, (10, 10, 50, 90))) == ["#0  depth 5.50 m (5.0-6.1)", "col 208"]
    assert person_label(_person(3, None, depth=None, torso=None)) == ["#3  no distance"]
    assert person_label(_person(1, (0, 0, 1, 1)), "#12")[0].startswith("#12  depth")


def _white(img) -> int:
    return int((img > 160).all(axis=2).sum())


@pytest.mark.parametrize("corner", ["top-right", "bottom-right", "top-left", "bottom-left"])
def test_a_label_at_the_image_edge_is_kept_inside(corner):
    """A person whose box starts at the image's edge: the whole label is drawn, none of it cut off
    (as many text pixels as the same label drawn in the middle of the same image)."""
    from egodist.output.annotate import annotate
    from egodist.results import ImageResult

    w, h = 320, 240
    x = w - 3 if corner.endswith("right") else 0
    y = 0 if corner.startswith("top") else h - 1
    edge = annotate(np.zeros((h, w, 3), np.uint8), ImageResult("x", w, h, [_person(0, (x, y, x + 2, y + 1))]))
    mid = annotate(np.zeros((h, w, 3), np.uint8), ImageResult("x", w, h, [_person(0, (100, 150, 102, 151))]))
    assert _white(mid) > 100
    assert _white(edge) >= 0.95 * _white(mid), (_white(edge), _white(mid))


def test_scene_plot_labels_say_floor_distance_and_number_people():
    pytest.importorskip("matplotlib")
    from egodist.camera import CameraModel
    from egodist.estimator import Estimator
    from egodist.output.birdseye import plot_scene
    from egodist.pose.openpose import poses_from_openpose
    from egodist.scene import build_scene

    cam = CameraModel.from_intrinsics(500)
    res = Estimator(cam, None).estimate_poses(poses_from_openpose({"people": [body25(GOOD)]}), 640, 480)
    fig = plot_scene(build_scene(res, cam, 1.2, 0.0))
    texts = [t.get_text() for ax in fig.axes for t in ax.texts] + [t.get_text() for t in fig.texts]
    person = [t for t in texts if t.startswith("#0")]
    assert person and "floor" in person[0] and person[0].endswith(" m"), texts
    assert any("floor distance" in t for t in texts), texts
