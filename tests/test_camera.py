import math

import numpy as np
import pytest

from egodist.camera import EAR_TORSO_LENGTH_M, CameraError, CameraModel, HfovCamera
from egodist.distance.equation1 import Equation1
from egodist.distance.profiles import XTION_PRO, Profile, load_profile, resolve_camera, save_profile


def test_equation_one_round_trip():
    eq = Equation1(k=102.9426, a=3.0, b=0.2)
    d = np.array([0.8, 1.5, 3.0, 5.9])
    assert np.allclose(eq.depth(eq.d_et(d)), d)


def test_paper_xtion_profile():
    assert XTION_PRO.equation1.k == pytest.approx(102.9426)
    assert XTION_PRO.equation1.depth(102.9426 / 2.0) == pytest.approx(2.0)


def test_k_from_xtion_intrinsics_matches_the_paper():
    # The Xtion Pro's colour camera has fx ~ 570 px at 640x480.
    eq = Equation1.of_camera(CameraModel.from_intrinsics(570.0, 640, 480))
    assert eq is not None and eq.image_size == (640, 480)
    assert eq.k == pytest.approx(570.0 * EAR_TORSO_LENGTH_M)
    assert abs(eq.k / 102.94 - 1) < 0.03
    assert Equation1.from_focal_length(570.0).k == eq.k


def test_k_scales_with_resolution():
    big = XTION_PRO.for_image(1280, 960)
    assert big.equation1.k == pytest.approx(2 * XTION_PRO.equation1.k)
    assert big.camera.fx == pytest.approx(2 * XTION_PRO.camera.fx)
    # The same person seen at twice the resolution has twice the D_et: same depth.
    assert big.equation1.depth(2 * 51.47) == pytest.approx(XTION_PRO.equation1.depth(51.47))
    assert Equation1(k=100.0, a=2.0, b=0.5, image_size=(640, 480)).for_image(1280, 960) == \
        Equation1(k=200.0, a=4.0, b=0.5, image_size=(1280, 960))


def test_other_aspect_ratio_is_refused():
    with pytest.raises(CameraError, match="aspect ratio"):
        XTION_PRO.for_image(1280, 720)
    with pytest.raises(CameraError, match="aspect ratio"):
        XTION_PRO.equation1.for_image(1280, 720)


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
        (lambda: Equation1(k=0), "k must be a positive"),
        (lambda: Equation1(k=-3), "k must be a positive"),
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
    cam = Profile(CameraModel(image_size=(1280, 720), fx=900, fy=900, cx=640, cy=360, name="robot",
                              source={"samples": 120}), Equation1(k=250.0, a=1.5, b=0.1, image_size=(1280, 720)))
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
    save_profile(Profile(CameraModel(), Equation1(k=100.0)), path)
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


# Profiles as written before Equation (1) left the camera (issue 24), byte for byte: the format is kept.
FULL_PROFILE = """\
{
  "schema": "egodist.camera-profile/1",
  "k": 250.0,
  "a": 1.5,
  "b": 0.1,
  "image_size": [
    1280,
    720
  ],
  "fx": 900.0,
  "fy": 901.0,
  "cx": 640.0,
  "cy": 360.0,
  "alignment": {
    "scale": 0.9,
    "offset": 0.05
  },
  "name": "robot",
  "source": {
    "samples": 120
  },
  "distortion": {
    "model": "plumb_bob",
    "coeffs": [
      0.1,
      -0.2,
      0.0,
      0.0,
      0.01
    ]
  },
  "focal_log_sd": 0.02,
  "pitch_deg": 5.0
}
"""
BARE_PROFILE = """\
{
  "schema": "egodist.camera-profile/1",
  "k": 102.9,
  "a": 0.0,
  "b": 0.0,
  "image_size": [
    640,
    480
  ],
  "fx": null,
  "fy": null,
  "cx": null,
  "cy": null,
  "alignment": {
    "scale": 1.0,
    "offset": 0.0
  },
  "name": "cam",
  "source": {}
}
"""


def test_profile_files_keep_their_format(tmp_path):
    from egodist.camera import Distortion
    from egodist.distance.equation1 import Alignment

    lens = Distortion("plumb_bob", (0.1, -0.2, 0.0, 0.0, 0.01))
    camera = CameraModel(image_size=(1280, 720), fx=900.0, fy=901.0, cx=640.0, cy=360.0, name="robot",
                         source={"samples": 120}, distortion=lens, focal_log_sd=0.02, pitch_deg=5.0)
    full = Profile(camera, Equation1(k=250.0, a=1.5, b=0.1, image_size=(1280, 720), alignment=Alignment(0.9, 0.05)))
    bare = Profile(CameraModel(image_size=(640, 480), name="cam"), Equation1(k=102.9, image_size=(640, 480)))
    for profile, text in ((full, FULL_PROFILE), (bare, BARE_PROFILE)):
        path = tmp_path / "p.json"
        save_profile(profile, path)
        assert path.read_text() == text
        assert load_profile(path) == profile  # origin is not compared: where it was read from
        path.write_text(text)
        assert load_profile(path).camera.origin == f"profile:{path}"


def test_the_estimator_holds_the_camera_and_equation1_apart():
    from egodist.estimator import Estimator

    est = Estimator("xtion-pro")
    assert est.camera is XTION_PRO.camera and est.equation1 is XTION_PRO.equation1
    assert not hasattr(est.camera, "k")
    cam = est.camera_for(1280, 960)
    eq = est.equation1_for(1280, 960, cam)
    assert eq.k == pytest.approx(2 * 102.9426) and cam.fx == pytest.approx(2 * 570.3) and eq.image_size == (1280, 960)
    fx = Estimator(CameraModel.from_intrinsics(600.0))
    assert fx.equation1 is None
    assert fx.equation1_for(640, 480, fx.camera_for(640, 480)).k == pytest.approx(600.0 * EAR_TORSO_LENGTH_M)
    assert Estimator(HfovCamera(90.0)).equation1_for(640, 480, HfovCamera(90.0)(640, 480)).k == \
        pytest.approx(320.0 * EAR_TORSO_LENGTH_M)
    with pytest.raises(CameraError, match="no focal length"):  # a camera alone without fx has no Equation (1)
        Estimator(CameraModel(image_size=(640, 480)))
