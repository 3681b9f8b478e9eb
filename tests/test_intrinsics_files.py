"""The camera read from the files users already have (ROS camera_info YAML, OpenCV FileStorage
YAML/XML, profiles, a ROS 2 bag's CameraInfo) and from --K: each written by its real producer (or in
the exact layout camera_calibration_parsers writes), each giving the depth the same --fx gives;
malformed files named with the reason, exit 2 before any model runs."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np
import pytest

from egodist.camera import CameraError, Distortion
from egodist.camera.files import read_intrinsics
from egodist.cli.main import main
from egodist.distance.profiles import load_profile
from egodist.sources.rgbd.folder import FolderSource, tum_intrinsics
from egodist.testing import samples as synthetic
from fuzzkit import PHOTO
from rgbd_recordings import png, write_tum

FX = FY = 612.3  # for the 512x512 astronaut photo: what --fx 612.3 means there (fy = fx, the
CX = CY = 255.5  # principal point at the image centre)
W = H = 512


def camera_info_yaml(fx=FX, fy=FY, cx=CX, cy=CY, d=(0.0, 0.0, 0.0, 0.0, 0.0), model="plumb_bob",
                     width=W, height=H, name="narrow_stereo") -> str:
    """The text camera_calibration_parsers' writeCalibrationYml writes (yaml-cpp: block mapping,
    flow sequences for the data), as in the ROS calibrator's ost.yaml."""
    def seq(vals):
        return "[" + ", ".join(f"{v:g}" for v in vals) + "]"
    return (f"image_width: {width}\nimage_height: {height}\ncamera_name: {name}\n"
            f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: {seq([fx, 0, cx, 0, fy, cy, 0, 0, 1])}\n"
            f"distortion_model: {model}\n"
            f"distortion_coefficients:\n  rows: 1\n  cols: {len(d)}\n  data: {seq(d)}\n"
            f"rectification_matrix:\n  rows: 3\n  cols: 3\n  data: {seq([1, 0, 0, 0, 1, 0, 0, 0, 1])}\n"
            f"projection_matrix:\n  rows: 3\n  cols: 4\n  data: {seq([fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0])}\n")


def write_opencv(path, *, K=None, d=None, size=(W, H), keys=("camera_matrix", "distortion_coefficients",
                                                              "image_width", "image_height"), extra=None):
    """A calibration file as OpenCV's calibration sample writes it, with cv2.FileStorage (YAML or XML
    from the suffix)."""
    K = np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1]], float) if K is None else K
    d = np.zeros((5, 1)) if d is None else d
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    kk, dk, wk, hk = keys
    fs.write("calibration_time", "Mon Dec 15 10:00:00 2026")
    if size is not None:
        fs.write(wk, size[0])
        fs.write(hk, size[1])
    for name, value in (extra or {}).items():
        fs.write(name, value)
    fs.write(kk, K)
    fs.write(dk, d)
    fs.write("avg_reprojection_error", 0.21)
    fs.release()
    return path


def depths(path):
    recs = [json.loads(line) for line in path.read_text().splitlines()]
    return [p["depth_m"] for r in recs for p in r["people"]], [r["camera"] for r in recs]


@pytest.fixture(scope="module")
def by_fx(tmp_path_factory):
    """estimate PHOTO --fx FX: the reference every camera file must equal."""
    out = tmp_path_factory.mktemp("fx") / "fx.jsonl"
    assert main(["estimate", str(PHOTO), "--fx", str(FX), "--out", str(out)]) == 0
    d, _ = depths(out)
    assert d and all(v is not None for v in d)
    return d


def estimate_with(tmp_path, *flags):
    out = tmp_path / "x.jsonl"
    assert main(["estimate", str(PHOTO), *map(str, flags), "--out", str(out)]) == 0
    return depths(out)


# -- each format gives the depth of the same --fx -----------------------------------------------
def test_camera_info_yaml_equals_fx(tmp_path, by_fx):
    f = tmp_path / "ost.yaml"
    f.write_text(camera_info_yaml())
    cam = read_intrinsics(f)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.image_size) == (FX, FY, CX, CY, (W, H))
    assert cam.origin == f"camera_info:{f}" and cam.name == "narrow_stereo" and cam.distortion is None
    d, cams = estimate_with(tmp_path, "--intrinsics", f)
    assert d == pytest.approx(by_fx, rel=1e-9)
    assert cams[0]["source"] == f"camera_info:{f}"


@pytest.mark.parametrize("suffix", ["yaml", "xml"])
def test_opencv_filestorage_equals_fx(tmp_path, by_fx, suffix):
    f = write_opencv(tmp_path / f"calib.{suffix}", extra={"fisheye_model": 0})
    cam = read_intrinsics(f)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.image_size) == (FX, FY, CX, CY, (W, H))
    assert cam.origin == f"opencv:{f}" and cam.distortion is None
    assert cam.source["keys"] == ["camera_matrix", "image_width", "image_height", "distortion_coefficients",
                                  "fisheye_model"]
    d, cams = estimate_with(tmp_path, "--intrinsics", f)
    assert d == pytest.approx(by_fx, rel=1e-9) and cams[0]["source"] == f"opencv:{f}"


def test_opencv_other_key_names_are_read_and_named(tmp_path):
    f = write_opencv(tmp_path / "c.yml", keys=("cameraMatrix", "distCoeffs", "width", "height"),
                     d=np.array([[-0.21, 0.05, 0.001, -0.002, 0.0]]))
    cam = read_intrinsics(f)
    assert cam.fx == FX and cam.image_size == (W, H)
    assert cam.source["keys"] == ["cameraMatrix", "width", "height", "distCoeffs"]
    assert cam.distortion == Distortion("plumb_bob", (-0.21, 0.05, 0.001, -0.002, 0.0))
    g = tmp_path / "k.xml"  # K / D, an image_size [w, h], no width/height
    fs = cv2.FileStorage(str(g), cv2.FILE_STORAGE_WRITE)
    fs.write("image_size", np.array([[W, H]], float))
    fs.write("K", np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 1]]))
    fs.write("D", np.array([0.1, -0.05, 0.01, 0.002]))
    fs.write("fisheye", 1)
    fs.release()
    cam = read_intrinsics(g)
    assert cam.image_size == (W, H) and cam.source["keys"] == ["K", "image_size", "D", "fisheye"]
    assert cam.distortion == Distortion("equidistant", (0.1, -0.05, 0.01, 0.002))


def test_opencv_distortion_models_by_count_and_by_name(tmp_path):
    eight = np.array([0.1, -0.2, 0.001, 0.002, 0.03, 0.01, -0.02, 0.005])
    assert read_intrinsics(write_opencv(tmp_path / "r.yaml", d=eight)).distortion.model == "rational_polynomial"
    four = np.array([0.1, -0.2, 0.001, 0.002])
    assert read_intrinsics(write_opencv(tmp_path / "p.yaml", d=four)).distortion.model == "plumb_bob"
    fourteen = np.zeros(14)
    fourteen[:5] = [0.1, -0.2, 0.001, 0.002, 0.03]
    cam = read_intrinsics(write_opencv(tmp_path / "f.yaml", d=fourteen))
    assert cam.distortion == Distortion("plumb_bob", (0.1, -0.2, 0.001, 0.002, 0.03))
    named = write_opencv(tmp_path / "n.yaml", d=four, extra={"distortion_model": "equidistant"})
    assert read_intrinsics(named).distortion.model == "equidistant"
    tilt = fourteen.copy()
    tilt[12] = 0.01
    with pytest.raises(CameraError, match="thin-prism/tilt"):
        read_intrinsics(write_opencv(tmp_path / "t.yaml", d=tilt))


def test_a_profile_is_read_by_the_same_flag(tmp_path, by_fx):
    from egodist.camera import CameraModel
    from egodist.distance.profiles import save_profile

    p = tmp_path / "cam.json"
    save_profile(CameraModel.from_intrinsics(FX, W, H, fy=FY, cx=CX, cy=CY), p)
    assert read_intrinsics(p).origin == f"profile:{p}"
    d, _ = estimate_with(tmp_path, "--intrinsics", p)
    assert d == pytest.approx(by_fx, rel=1e-9)


def test_K_equals_fx_and_carries_distortion(tmp_path, by_fx):
    d, cams = estimate_with(tmp_path, "--K", f"{FX},{FY},{CX},{CY}")
    assert d == pytest.approx(by_fx, rel=1e-9) and cams[0]["source"] == "--K"
    from egodist.cli._args import camera_from_args
    from egodist.cli.main import build_parser

    args = build_parser().parse_args(["estimate", "x.jpg", "--K", "600,601,320,240", "--dist", "0.1,-0.2,0,0,0.01",
                                      "--dist-model", "radtan"])
    cam = camera_from_args(args)
    assert (cam.fx, cam.fy, cam.cx, cam.cy, cam.image_size) == (600, 601, 320, 240, None)
    assert cam.distortion == Distortion("plumb_bob", (0.1, -0.2, 0, 0, 0.01))


@pytest.mark.parametrize("flags, words", [
    (["--K", "600,600,320"], "--K: must be fx,fy,cx,cy"),
    (["--K", "600,nan,320,240"], "finite"),
    (["--K", "0,600,320,240"], "fx must be a number >= 1"),
    (["--K", "600,600,320,240", "--dist", "0.1,0.2,0.3"], "--dist: must be 4 or 5 numbers"),
    (["--K", "600,600,320,240", "--dist", "0.1,x,0,0"], "--dist: must be comma-separated numbers"),
    (["--fx", "600", "--K", "600,600,320,240"], "not allowed with argument"),
    (["--intrinsics", "a.yaml", "--profile", "b.json"], "not allowed with argument"),
])
def test_bad_camera_flags_are_usage_errors(cli, flags, words):
    r = cli("estimate", PHOTO, *flags)
    assert r.rc == 2 and words in r.err, r.err


def test_dist_without_K_is_refused(cli, tmp_path):
    r = cli("estimate", PHOTO, "--fx", "600", "--dist", "0.1,0,0,0", "--out", tmp_path / "o.jsonl").check(2)
    assert "--dist goes with --K" in r.err and not (tmp_path / "o.jsonl").exists()


# -- malformed files: named, with the reason, exit 2 before any model -------------------------------
def _bad_files(tmp):
    files = {}
    files["bad YAML"] = (tmp / "bad.yaml", "image_width: 512\ncamera_matrix: [1, 2\n", "not valid YAML at line")
    files["no camera_matrix"] = (tmp / "nok.yaml", "image_width: 512\nimage_height: 512\ncamera_name: x\n",
                                 "no camera_matrix")
    text = camera_info_yaml().replace("rows: 3\n  cols: 3\n  data: [612.3, 0, 255.5, 0, 612.3, 255.5, 0, 0, 1]",
                                      "rows: 2\n  cols: 3\n  data: [612.3, 0, 255.5, 0, 612.3, 255.5]")
    assert text != camera_info_yaml()
    files["wrong matrix size"] = (tmp / "size.yaml", text, "camera_matrix must be 3x3, got 2x3")
    files["NaN"] = (tmp / "nan.yaml", camera_info_yaml().replace("data: [612.3,", "data: [.nan,"),
                    "camera_matrix.data[0] must be a finite number, got nan")
    files["bad distortion"] = (tmp / "d.yaml", camera_info_yaml(d=(0.1, 0.2, 0.3)),
                               "plumb_bob takes 4 or 5 coefficients, got 3")
    files["not a camera file"] = (tmp / "notes.txt", "hello: world\n", "no camera_matrix (keys: hello)")
    return files


@pytest.mark.parametrize("what", ["bad YAML", "no camera_matrix", "wrong matrix size", "NaN", "bad distortion",
                                  "not a camera file"])
def test_malformed_camera_info_is_named_with_the_reason(cli, tmp_path, what, monkeypatch):
    path, text, words = _bad_files(tmp_path)[what]
    path.write_text(text)
    _refused_before_any_model(cli, tmp_path, monkeypatch, path, words)


def _refused_before_any_model(cli, tmp_path, monkeypatch, path, words):
    from egodist.pose.spec import BackendSpec

    def no_model(*a, **k):
        raise AssertionError("the model was loaded")

    monkeypatch.setattr(BackendSpec, "build", no_model)  # every way a model loads goes through it
    out = tmp_path / "o.jsonl"
    r = cli("estimate", PHOTO, "--intrinsics", path, "--out", out).check(2)
    assert f"egodist estimate: {path}: " in r.err and words in r.err, r.err
    assert not out.exists()


def test_malformed_opencv_files_are_named_with_the_reason(cli, tmp_path, monkeypatch):
    wrong = write_opencv(tmp_path / "wrong.xml", K=np.eye(2))
    _refused_before_any_model(cli, tmp_path, monkeypatch, wrong, "camera_matrix must be 3x3, got 2x2")
    nan = write_opencv(tmp_path / "nan.yaml", K=np.array([[np.nan, 0, CX], [0, FY, CY], [0, 0, 1]]))
    _refused_before_any_model(cli, tmp_path, monkeypatch, nan, "camera_matrix must be a finite number, got nan")
    nok = tmp_path / "nok.yaml"
    fs = cv2.FileStorage(str(nok), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", W)
    fs.write("distortion_coefficients", np.zeros(5))
    fs.release()
    _refused_before_any_model(cli, tmp_path, monkeypatch, nok, "has no camera matrix (looked for camera_matrix")
    broken = tmp_path / "broken.xml"
    broken.write_text(write_opencv(tmp_path / "ok.xml").read_text()[:150])
    _refused_before_any_model(cli, tmp_path, monkeypatch, broken, "not a valid OpenCV FileStorage file")
    nonpinhole = write_opencv(tmp_path / "np.yaml", K=np.array([[FX, 0, CX], [0, FY, CY], [0, 0, 2.0]]))
    _refused_before_any_model(cli, tmp_path, monkeypatch, nonpinhole, "not a pinhole K")


def test_an_image_or_a_missing_file_given_as_intrinsics(cli, tmp_path, monkeypatch):
    pic = tmp_path / "photo.png"
    pic.write_bytes(png(np.zeros((4, 4, 3), np.uint8)))
    _refused_before_any_model(cli, tmp_path, monkeypatch, pic, "not a camera file: a PNG image (egodist reads: "
                                                               "ROS camera_info YAML")
    _refused_before_any_model(cli, tmp_path, monkeypatch, tmp_path / "nope.yaml", "camera file not found")
    bad_json = tmp_path / "p.json"
    bad_json.write_text('{"k": "x"}')
    _refused_before_any_model(cli, tmp_path, monkeypatch, bad_json, "k must be a number")


def test_a_camera_for_another_aspect_ratio_is_refused_by_name(cli, tmp_path):
    f = tmp_path / "vga.yaml"
    f.write_text(camera_info_yaml(width=640, height=480))
    r = cli("estimate", PHOTO, "--intrinsics", f)
    assert r.rc in (1, 2) and "640x480" in r.err


def test_without_a_size_the_numbers_are_used_as_given(tmp_path):
    f = tmp_path / "nosize.yaml"
    f.write_text("\n".join(line for line in camera_info_yaml().splitlines()
                           if not line.startswith(("image_width", "image_height"))) + "\n")
    cam = read_intrinsics(f)
    assert cam.image_size is None and cam.for_image(1024, 1024).fx == FX


# -- a ROS 2 bag's CameraInfo --------------------------------------------------------------------
def test_a_ros2_bag_written_by_rosbags_equals_fx(tmp_path, by_fx, astronaut_bgr):
    from test_run_source_camera import CX as BCX
    from test_run_source_camera import CY as BCY
    from test_run_source_camera import FX as BFX
    from test_run_source_camera import FY as BFY
    from test_run_source_camera import write_ros2_bag

    bag = write_ros2_bag(tmp_path / "rec", astronaut_bgr, 1)  # its CameraInfo: K of the numbers above, D = 0
    d, cams = estimate_with(tmp_path, "--intrinsics", bag)
    assert cams[0]["source"] == "bag:/camera/color/camera_info"
    by_k, _ = estimate_with(tmp_path, "--K", f"{BFX},{BFY},{BCX},{BCY}")  # and --K equals --fx (above)
    assert d == pytest.approx(by_k, rel=1e-9)


def test_bag_camera_info_passes_D_and_the_model_on():
    from types import SimpleNamespace

    from egodist.sources.rgbd.bag import intrinsics_from_camera_info

    msg = SimpleNamespace(k=[FX, 0, CX, 0, FY, CY, 0, 0, 1], d=[0.1, -0.2, 0.001, 0.0, 0.0, 0.01, 0.0, 0.0],
                          distortion_model="rational_polynomial", width=W, height=H)
    intr = intrinsics_from_camera_info(msg, "/cam/camera_info")
    assert intr.distortion.model == "rational_polynomial" and intr.origin == "bag:/cam/camera_info"
    cam = intr.to_camera()
    assert cam.distortion == intr.distortion and cam.origin == "bag:/cam/camera_info"


# -- fit --intrinsics / --K ----------------------------------------------------------------------
def test_fit_keeps_a_camera_file_in_the_profile(tmp_path, capsys):
    samples = tmp_path / "corridor.csv"
    synthetic.write(samples, synthetic.corridor(300, px_sd=2.0, seed=5))  # 640x480 rows
    f = tmp_path / "ost.yaml"
    f.write_text(camera_info_yaml(fx=570.0, fy=571.0, cx=320.5, cy=240.5, d=(-0.21, 0.05, 0.001, -0.002, 0.0),
                                  width=1280, height=960))
    out = tmp_path / "cam.json"
    assert main(["fit", str(samples), "--intrinsics", str(f), "--out", str(out)]) == 0, capsys.readouterr().err
    cam = load_profile(out).camera
    assert cam.image_size == (640, 480) and cam.fx == pytest.approx(285.0) and cam.fy == pytest.approx(285.5)
    assert cam.cx == pytest.approx((320.5 + 0.5) / 2 - 0.5)
    assert cam.distortion == Distortion("plumb_bob", (-0.21, 0.05, 0.001, -0.002, 0.0))
    assert cam.source["intrinsics"] == f"camera_info:{f}"
    out2 = tmp_path / "k.json"
    assert main(["fit", str(samples), "--K", "570,571,319.5,239.5", "--dist=-0.2,0.04,0,0", "--out",
                 str(out2)]) == 0
    cam2 = load_profile(out2).camera
    assert (cam2.fx, cam2.cx) == (570, 319.5) and cam2.distortion.coeffs == (-0.2, 0.04, 0, 0)
    # the fit itself does not depend on the intrinsics
    assert load_profile(out2).equation1 == load_profile(out).equation1
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n")
    capsys.readouterr()
    assert main(["fit", str(samples), "--intrinsics", str(bad), "--out", str(tmp_path / "n.json")]) == 2
    err = capsys.readouterr().err
    assert f"egodist fit: --intrinsics {bad}: {bad}: camera_info camera_matrix says 3x3" in err
    assert not (tmp_path / "n.json").exists()


# -- TUM RGB-D -----------------------------------------------------------------------------------
@pytest.mark.parametrize("name, fx, cx, d0", [
    ("rgbd_dataset_freiburg1_xyz", 517.3, 318.6, 0.2624),
    ("rgbd_dataset_freiburg2_desk", 520.9, 325.1, 0.2312),
    ("rgbd_dataset_freiburg3_long_office_household", 535.4, 320.1, None),
    ("my_sequence", 525.0, 319.5, None),
])
def test_tum_intrinsics_from_the_sequence_name(name, fx, cx, d0):
    i = tum_intrinsics(name)
    assert (i.fx, i.cx, i.width, i.height) == (fx, cx, 640, 480)
    assert (i.distortion.coeffs[0] if i.distortion else None) == d0
    assert i.origin.startswith("tum:")


def test_a_tum_folder_carries_them_on_its_640x480_frames(tmp_path):
    img = np.full((480, 640, 3), 90, np.uint8)
    root = write_tum(tmp_path / "rgbd_dataset_freiburg1_desk", png(img), [np.full((480, 640), 10000, np.uint16)])
    src = FolderSource(root)
    assert src.intrinsics.origin == "tum:freiburg1"
    frame = next(iter(src)).load()
    assert frame.intrinsics == src.intrinsics
    cam = frame.intrinsics.to_camera()
    assert cam.origin == "tum:freiburg1" and cam.distortion.model == "plumb_bob"
    assert math.isclose(cam.fy, 516.5)
    small = write_tum(tmp_path / "rgbd_dataset_freiburg2_x", png(img[:100, :100]),
                      [np.full((100, 100), 10000, np.uint16)])
    assert next(iter(FolderSource(small))).load().intrinsics is None  # not the dataset's camera


# -- collect: the camera and the fit command it prints -----------------------------------------------
def test_collect_prints_the_fit_command_that_keeps_the_camera(tmp_path, astronaut_bgr, movenet, capsys):
    import shlex

    from rgbd_recordings import depth_image, to_u16, torso_of
    from test_run_source_camera import write_ros2_bag

    depth = to_u16(depth_image(astronaut_bgr.shape, torso_of(movenet, astronaut_bgr)), 1000)
    bag = write_ros2_bag(tmp_path / "rec", astronaut_bgr, 2, depth=depth)
    out = tmp_path / "samples.csv"
    capsys.readouterr()
    assert main(["collect", str(bag), "--out", str(out), "--quiet", "--interval", "0"]) == 0
    err = capsys.readouterr().err
    assert "colour intrinsics from the source (bag:/camera/color/camera_info): fx=612.30 fy=611.80" in err
    line = next(x for x in err.splitlines() if "keep them in the profile: " in x)
    command = line.split("keep them in the profile: ", 1)[1]
    assert command == f"egodist fit {out} --K=612.3,611.8,255,256.5 --out PROFILE.json"
    # the printed command runs (on a file with enough distances to fit: the synthetic corridor)
    corridor = tmp_path / "corridor.csv"
    synthetic.write(corridor, synthetic.corridor(200, px_sd=2.0, seed=3))
    argv = shlex.split(command)[1:]
    argv[1], argv[-1] = str(corridor), str(tmp_path / "cam.json")
    assert main(argv) == 0, capsys.readouterr().err
    cam = load_profile(tmp_path / "cam.json").camera
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (612.3, 611.8, 255, 256.5)
    # --intrinsics FILE: checked before any work, and named in the printed command
    f = tmp_path / "ost.yaml"
    f.write_text(camera_info_yaml())
    out2 = tmp_path / "s2.csv"
    assert main(["collect", str(bag), "--out", str(out2), "--quiet", "--intrinsics", str(f)]) == 0
    err = capsys.readouterr().err
    assert f"keep them in the profile: egodist fit {out2} --intrinsics {f} --out PROFILE.json" in err
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera_matrix: 3\n")
    assert main(["collect", str(bag), "--out", str(tmp_path / "s3.csv"), "--intrinsics", str(bad)]) == 2
    assert f"egodist collect: {bad}: camera_info camera_matrix must be a mapping" in capsys.readouterr().err
    assert not (tmp_path / "s3.csv").exists()
