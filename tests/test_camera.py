import math

import numpy as np
import pytest

from egodist.camera import EAR_TORSO_LENGTH_M, CameraError, CameraModel, HfovCamera
from egodist.camera.profiles import XTION_PRO, load_profile, resolve_camera, save_profile


def test_equation_one_round_trip():
    cam = CameraModel(k=102.9426, a=3.0, b=0.2)
    d = np.array([0.8, 1.5, 3.0, 5.9])
    assert np.allclose(cam.depth(cam.d_et(d)), d)


def test_paper_xtion_profile():
    assert XTION_PRO.k == pytest.approx(102.9426)
    assert XTION_PRO.depth(102.9426 / 2.0) == pytest.approx(2.0)


def test_k_from_xtion_intrinsics_matches_the_paper():
    # The Xtion Pro's colour camera has fx ~ 570 px at 640x480.
    cam = CameraModel.from_intrinsics(570.0, 640, 480)
    assert cam.k == pytest.approx(570.0 * EAR_TORSO_LENGTH_M)
    assert abs(cam.k / 102.94 - 1) < 0.03


def test_k_scales_with_resolution():
    big = XTION_PRO.for_image(1280, 960)
    assert big.k == pytest.approx(2 * XTION_PRO.k)
    assert big.fx == pytest.approx(2 * XTION_PRO.fx)
    # The same person seen at twice the resolution has twice the D_et: same depth.
    assert big.depth(2 * 51.47) == pytest.approx(XTION_PRO.depth(51.47))


def test_other_aspect_ratio_is_refused():
    with pytest.raises(CameraError, match="aspect ratio"):
        XTION_PRO.for_image(1280, 720)


def test_hfov_gives_fx():
    cam = HfovCamera(90.0)(640, 480)
    assert cam.fx == pytest.approx(320.0)
    assert cam.bearing_deg(cam.cx) == pytest.approx(0.0)
    assert cam.bearing_deg(cam.cx + 320) == pytest.approx(-45.0)  # right of centre = negative (REP 103)


def test_range_is_euclidean():
    cam = CameraModel.from_intrinsics(500.0, 640, 480)
    z = 3.0
    u, v = cam.cx + 250.0, cam.cy
    assert cam.range_m(z, u, v) == pytest.approx(math.hypot(z, z * 0.5))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: CameraModel(k=0), "k must be a positive"),
        (lambda: CameraModel(k=-3), "k must be a positive"),
        (lambda: CameraModel.from_intrinsics(0, 640, 480), "fx must be a positive"),
        (lambda: CameraModel.from_intrinsics(-5, 640, 480), "fx must be a positive"),
        (lambda: CameraModel.from_hfov(0, 640, 480), r"hfov must be in \(0, 180\)"),
        (lambda: CameraModel.from_hfov(180, 640, 480), r"hfov must be in \(0, 180\)"),
        (lambda: HfovCamera(200), r"hfov must be in \(0, 180\)"),
        (lambda: resolve_camera("no-such-camera"), "unknown camera"),
    ],
)
def test_invalid_parameters_are_named(make, match):
    with pytest.raises(CameraError, match=match):
        make()


def test_profile_round_trip(tmp_path):
    cam = CameraModel(k=250.0, a=1.5, b=0.1, image_size=(1280, 720), fx=900, fy=900, cx=640, cy=360,
                      name="robot", source={"samples": 120})
    path = tmp_path / "robot.json"
    save_profile(cam, path)
    back = load_profile(path)
    assert back == cam
    assert resolve_camera(str(path)) == cam


@pytest.mark.parametrize(
    "text, match",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        ('{"a": 1}', "no 'k'"),
        ('{"k": "big"}', "invalid camera profile field"),
        ('{"k": -1}', "k must be a positive"),
    ],
)
def test_bad_profile_files(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(CameraError, match=match) as err:
        load_profile(path)
    assert str(path) in str(err.value)


def test_missing_profile(tmp_path):
    with pytest.raises(CameraError, match="not found"):
        load_profile(tmp_path / "nope.json")


def test_written_files_get_normal_permissions(tmp_path):
    import os
    import stat

    path = tmp_path / "p.json"
    save_profile(CameraModel(k=100.0), path)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"k": 102.9, "image_sise": [640, 480]}', r"unknown field 'image_sise' \(did you mean 'image_size'\?\)"),
        ('{"k": 102.9, "alignement": {"scale": 0.96}}', r"did you mean 'alignment'"),
        ('{"k": 102.9, "alignment": {"scael": 0.96}}', r"alignment: unknown field 'scael'"),
    ],
)
def test_misspelt_profile_fields_are_refused(tmp_path, text, match):
    path = tmp_path / "typo.json"
    path.write_text(text)
    with pytest.raises(CameraError, match=match):
        load_profile(path)
