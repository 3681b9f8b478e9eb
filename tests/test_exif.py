"""Never a silent guess: a photo's camera from its EXIF focal length (written here by Pillow), the
refusal when there is none, per-image cameras, and every output saying where its camera came from."""

from __future__ import annotations

import csv
import io
import json
import math

import cv2
import numpy as np
import pytest
from PIL import Image, TiffImagePlugin

from egodist.camera import CameraError
from egodist.camera.exif import DIAGONAL_35MM, camera_from_exif
from egodist.distance.profiles import XTION_PRO, resolve_camera
from egodist.estimator import Estimator
from egodist.output.annotate import annotate, camera_line

EXIF_IFD = 0x8769
FAST = ["--tiles", "off", "--quiet"]


def write_photo(path, bgr, **tags):
    """A JPEG with EXIF written by Pillow: tags by name (FocalLengthIn35mmFilm=26, FocalLength=(425, 100), ...)."""
    numbers = {"Orientation": 0x0112, "FocalLength": 0x920A, "FocalLengthIn35mmFilm": 0xA405,
               "FocalPlaneXResolution": 0xA20E, "FocalPlaneResolutionUnit": 0xA210, "PixelXDimension": 0xA002,
               "PixelYDimension": 0xA003}
    exif = Image.Exif()
    ifd = exif.get_ifd(EXIF_IFD)
    for name, value in tags.items():
        if isinstance(value, tuple):
            value = TiffImagePlugin.IFDRational(*value)
        (exif if name == "Orientation" else ifd)[numbers[name]] = value
    Image.fromarray(np.ascontiguousarray(bgr[:, :, ::-1])).save(path, "JPEG", quality=95, exif=exif)
    return path


def vga(bgr):
    """The photo at the Xtion Pro's 640x480 (the built-in camera's size)."""
    return cv2.copyMakeBorder(cv2.resize(bgr, (480, 480)), 0, 0, 80, 80, cv2.BORDER_REPLICATE)


def records(text):
    return [json.loads(line) for line in text.splitlines()]


def estimate(cli, *args):
    r = cli("estimate", *args, *FAST).check(0)
    return records(r.out)


@pytest.fixture(scope="module")
def photos(tmp_path_factory, astronaut_bgr):
    d = tmp_path_factory.mktemp("photos")
    h, w = astronaut_bgr.shape[:2]
    return {
        "f35": write_photo(d / "phone_a.jpg", astronaut_bgr, FocalLengthIn35mmFilm=26),
        # 4.25 mm on a sensor of 2000 px/cm, for a 1024 px wide original (this photo is half that size)
        "plane": write_photo(d / "camera_b.jpg", astronaut_bgr, FocalLength=(425, 100),
                             FocalPlaneXResolution=(2000, 1), FocalPlaneResolutionUnit=3,
                             PixelXDimension=2 * w, PixelYDimension=2 * h),
        "none": write_photo(d / "scan.jpg", astronaut_bgr),
        "size": (w, h),
    }


def test_the_35mm_equivalent_gives_fx_from_the_diagonal(photos):
    w, h = photos["size"]
    cam = camera_from_exif(photos["f35"])
    assert cam is not None and cam.origin == "exif" and cam.image_size == (w, h)
    assert cam.fx == pytest.approx(26 / DIAGONAL_35MM * math.hypot(w, h))
    assert cam.source["exif"] == {"FocalLengthIn35mmFilm": 26.0}
    assert cam.cx == (w - 1) / 2


def test_the_focal_plane_resolution_is_scaled_to_the_photo_s_size(photos):
    cam = camera_from_exif(photos["plane"])
    assert cam is not None
    assert cam.fx == pytest.approx(4.25 * 2000 / 10 / 2)  # f mm * px/cm / 10 mm/cm, at half the reference size
    assert cam.source["exif"]["FocalLength"] == 4.25


def test_a_rotated_photo_has_the_same_fx(tmp_path, astronaut_bgr):
    wide = astronaut_bgr[:384]  # 512 x 384
    a = camera_from_exif(write_photo(tmp_path / "a.jpg", wide, FocalLengthIn35mmFilm=28))
    b = camera_from_exif(write_photo(tmp_path / "b.jpg", np.ascontiguousarray(np.rot90(wide)),
                                     FocalLengthIn35mmFilm=28, Orientation=6))
    assert a is not None and b is not None and a.fx == pytest.approx(b.fx)
    assert a.fx == pytest.approx(28 / DIAGONAL_35MM * 640)  # hypot(512, 384) = 640


def test_no_exif_or_a_zero_focal_length_is_no_camera(photos, tmp_path, astronaut_bgr):
    assert camera_from_exif(photos["none"]) is None
    assert camera_from_exif(write_photo(tmp_path / "z.jpg", astronaut_bgr, FocalLengthIn35mmFilm=0)) is None
    png = tmp_path / "p.png"
    cv2.imwrite(str(png), astronaut_bgr)
    assert camera_from_exif(png) is None
    (tmp_path / "bad.jpg").write_bytes(b"not an image")
    assert camera_from_exif(tmp_path / "bad.jpg") is None
    assert camera_from_exif(tmp_path / "missing.jpg") is None


@pytest.mark.parametrize("which", ["f35", "plane"])
def test_an_exif_photo_needs_no_flag_and_gives_the_estimate_of_the_same_fx(cli, photos, which, tmp_path):
    fx = camera_from_exif(photos[which]).fx
    (got,) = estimate(cli, photos[which])
    (same,) = estimate(cli, photos[which], "--fx", repr(fx))
    assert got["camera"]["source"] == "exif" and same["camera"]["source"].startswith("--fx ")
    assert got["camera"]["fx"] == pytest.approx(fx, abs=1e-3) and got["camera"]["k"] == same["camera"]["k"]
    assert got["people"] and [p["depth_m"] for p in got["people"]] == [p["depth_m"] for p in same["people"]]
    assert got["people"][0]["depth_m"] is not None
    # a flag wins over the EXIF
    (flagged,) = estimate(cli, photos[which], "--hfov", "60")
    assert flagged["camera"]["source"] == "--hfov 60"


def test_no_exif_and_no_flag_is_refused_before_the_model_loads(cli, photos, tmp_path):
    out, csv_out, ann = tmp_path / "o.jsonl", tmp_path / "o.csv", tmp_path / "ann"
    r = cli("estimate", photos["none"], "--model", "/nonexistent/model.tflite", "--out", out, "--csv", csv_out,
            "--annotate", ann).check(2)
    assert f"egodist estimate: {photos['none']}: no camera" in r.err
    for way in ("--hfov 60", "--intrinsics", "--fx", "--camera xtion-pro"):
        assert way in r.err, r.err
    assert "model" not in r.err.split("no camera")[0]  # the model was never read
    assert not out.exists() and not csv_out.exists() and not (ann.exists() and any(ann.iterdir()))
    r = cli("scene", photos["none"], "--model", "/nonexistent/model.tflite", "--out", out).check(2)
    assert "no camera" in r.err and not out.exists()


def test_a_folder_names_every_image_without_a_camera(cli, photos, tmp_path, astronaut_bgr):
    d = tmp_path / "mixed"
    d.mkdir()
    write_photo(d / "a.jpg", astronaut_bgr, FocalLengthIn35mmFilm=26)
    write_photo(d / "b.jpg", astronaut_bgr)
    cv2.imwrite(str(d / "c.png"), astronaut_bgr)
    r = cli("estimate", d, "--model", "/nonexistent/model.tflite", "--out", tmp_path / "o.jsonl").check(2)
    assert "2 of 3 images" in r.err and "b.jpg" in r.err and "c.png" in r.err and "a.jpg" not in r.err
    assert not (tmp_path / "o.jsonl").exists()


def test_photos_from_two_phones_in_one_folder_each_get_their_own_fx(cli, tmp_path, astronaut_bgr):
    d = tmp_path / "phones"
    d.mkdir()
    write_photo(d / "phone_a.jpg", astronaut_bgr, FocalLengthIn35mmFilm=24)
    write_photo(d / "phone_b.jpg", astronaut_bgr, FocalLengthIn35mmFilm=52)
    recs = {r["image"].rsplit("/", 1)[-1]: r for r in estimate(cli, d, "--csv", tmp_path / "p.csv")}
    diag = math.hypot(*astronaut_bgr.shape[:2])
    assert recs["phone_a.jpg"]["camera"]["fx"] == pytest.approx(24 / DIAGONAL_35MM * diag, abs=1e-3)
    assert recs["phone_b.jpg"]["camera"]["fx"] == pytest.approx(52 / DIAGONAL_35MM * diag, abs=1e-3)
    da, db = recs["phone_a.jpg"]["people"][0]["depth_m"], recs["phone_b.jpg"]["people"][0]["depth_m"]
    assert db == pytest.approx(da * 52 / 24, rel=0.01)  # the same pixels: depth follows fx
    rows = list(csv.DictReader(io.StringIO((tmp_path / "p.csv").read_text())))
    assert rows and {row["camera_source"] for row in rows} == {"exif"}


def test_the_csv_says_where_the_camera_came_from(cli, tmp_path, astronaut_bgr):
    out, img = tmp_path / "x.csv", tmp_path / "vga.jpg"
    cv2.imwrite(str(img), vga(astronaut_bgr))
    estimate(cli, img, "--camera", "xtion-pro", "--csv", out)
    rows = list(csv.DictReader(io.StringIO(out.read_text())))
    assert rows and rows[0]["camera_source"] == "builtin:xtion-pro"


def test_the_python_api_takes_the_camera_from_the_image_or_refuses(photos, movenet, astronaut_bgr):
    est = Estimator(backend=movenet)  # camera=None: no default camera
    assert est.camera is None
    res = est.estimate(photos["f35"])
    assert res.camera.origin == "exif" and res.camera.fx == pytest.approx(camera_from_exif(photos["f35"]).fx)
    assert res.people and res.people[0].depth_m is not None
    with pytest.raises(CameraError, match="array has no EXIF"):
        est.estimate(astronaut_bgr)
    with pytest.raises(CameraError, match="scan.jpg: no camera"):
        est.estimate(photos["none"])
    (bad, _), (good, _) = est.estimate_many([(photos["none"], None), (photos["plane"], None)])
    assert "no camera" in bad.error and good.camera.origin == "exif"
    with pytest.raises(CameraError, match="no camera given"):
        resolve_camera(None)
    assert resolve_camera("xtion-pro") is XTION_PRO  # still there, by name, never a default
    assert Estimator("xtion-pro", movenet).estimate(vga(astronaut_bgr)).camera.origin == "builtin:xtion-pro"


def test_the_annotated_image_says_where_the_camera_came_from(photos, movenet, astronaut_bgr):
    res = Estimator(backend=movenet).estimate(photos["f35"])
    assert camera_line(res.camera) == f"camera: exif fx {res.camera.fx:.0f} px"
    img = cv2.imread(str(photos["f35"]))
    drawn = annotate(img, res)
    res.camera = None
    plain = annotate(img, res)
    h = img.shape[0]
    diff = np.any(drawn != plain, axis=2)
    ys, xs = np.nonzero(diff)
    assert len(ys) and ys.min() > h - 30 and xs.min() < 10  # a small line in the bottom-left corner only
    assert not diff[: h - 30].any()


def test_run_on_a_video_without_a_camera_is_refused(cli, tmp_path, astronaut_bgr):
    from streamkit import write_video

    video = tmp_path / "w.mp4"
    write_video(video, [astronaut_bgr] * 3)
    out = tmp_path / "w.jsonl"
    r = cli("run", video, "--model", "/nonexistent/model.tflite", "--out", out, "--quiet").check(2)
    assert f"egodist run: {video}: no camera" in r.err and "--hfov 60" in r.err
    assert not out.exists()


def test_run_on_a_folder_of_photos_uses_each_one_s_exif(cli, tmp_path, astronaut_bgr):
    d = tmp_path / "frames"
    d.mkdir()
    write_photo(d / "000.jpg", astronaut_bgr, FocalLengthIn35mmFilm=24)
    write_photo(d / "001.jpg", astronaut_bgr, FocalLengthIn35mmFilm=52)
    out = tmp_path / "r.jsonl"
    cli("run", d, "--out", out, "--no-track", *FAST).check(0)
    recs = records(out.read_text())
    assert [r["camera"]["source"] for r in recs] == ["exif", "exif"]
    assert recs[1]["camera"]["fx"] == pytest.approx(recs[0]["camera"]["fx"] * 52 / 24, abs=1e-2)
    write_photo(d / "002.jpg", astronaut_bgr)
    r = cli("run", d, "--out", tmp_path / "s.jsonl", "--quiet").check(2)
    assert "1 of 3 images have no EXIF focal length (" in r.err and "002.jpg" in r.err
