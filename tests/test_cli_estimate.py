"""``egodist estimate`` end to end on real and broken files: in this process through ``main()``
(the ``cli`` fixture, tests/fuzzkit.py), and in a subprocess where the point is a real process
(a closed stdout pipe)."""

import csv
import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from documented import astronaut_depth_m
from egodist.cli.main import main
from test_openpose import body25, openpose_person

# 5%: the photo re-encoded (this JPEG vs the lossless PNGs) moves the model's keypoints by a pixel or
# two: 0.75-0.77 m against the documented 0.74 m at this field of view.
ASTRONAUT_DEPTH_HFOV50_M = astronaut_depth_m(50.0)


@pytest.fixture
def egodist(cli):
    """``egodist("estimate", ...)`` in this process; an Outcome with rc, out and err."""
    return cli


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, astronaut_bgr):
    d = tmp_path_factory.mktemp("inputs")
    good = d / "astronaut.jpg"
    cv2.imwrite(str(good), astronaut_bgr)
    cv2.imwrite(str(d / "grey.png"), cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2GRAY))
    cv2.imwrite(str(d / "rgba.png"), cv2.cvtColor(astronaut_bgr, cv2.COLOR_BGR2BGRA))
    cv2.imwrite(str(d / "deep16.png"), astronaut_bgr.astype(np.uint16) * 257)
    (d / "empty.jpg").write_bytes(b"")
    data = good.read_bytes()
    (d / "cut.jpg").write_bytes(data[: len(data) // 2])
    (d / "notes.png").write_text("this is not an image\n")
    return d


def test_good_and_bad_files(inputs, tmp_path, egodist):
    out, table, ann = tmp_path / "o.jsonl", tmp_path / "o.csv", tmp_path / "ann"
    files = ["astronaut.jpg", "grey.png", "rgba.png", "deep16.png", "empty.jpg", "cut.jpg", "notes.png",
             "missing.jpg"]
    r = egodist("estimate", *[inputs / f for f in files], "--hfov", 50, "--out", out, "--csv", table,
                "--annotate", ann)
    assert r.rc == 1, r.err
    err = r.err
    assert "empty.jpg: empty file" in err
    assert "cut.jpg: truncated JPEG" in err
    assert "notes.png: not an image" in err
    assert "missing.jpg: file not found" in err
    assert "4 of 8 inputs could not be processed" in err

    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["image"].split("/")[-1] for r in records] == files
    by_name = {r["image"].split("/")[-1]: r for r in records}
    for name in ("astronaut.jpg", "grey.png", "rgba.png", "deep16.png"):
        rec = by_name[name]
        assert rec["schema"] == "egodist.estimate/1" and rec["error"] is None
        assert (rec["width"], rec["height"]) == (512, 512)
        assert (ann / name).with_suffix(".png").exists()
        if name == "grey.png":
            continue  # converted and processed; MoveNet does not find her in grey at this size
        people = [p for p in rec["people"] if p["depth_m"] is not None]
        assert people, name
        assert people[0]["depth_m"] == pytest.approx(ASTRONAUT_DEPTH_HFOV50_M, rel=0.05), name
        assert people[0]["range_m"] >= people[0]["depth_m"]
    for name in ("empty.jpg", "cut.jpg", "notes.png", "missing.jpg"):
        assert by_name[name]["error"] and by_name[name]["people"] == []

    rows = list(csv.DictReader(table.open()))
    assert {"astronaut.jpg", "rgba.png", "deep16.png"} <= {row["image"].split("/")[-1] for row in rows}
    assert all(float(r["d_et_px"]) > 20 for r in rows if r["d_et_px"])
    img = cv2.imread(str(ann / "astronaut.png"))
    assert img.shape == (512, 512, 3)
    assert not np.array_equal(img, cv2.imread(str(inputs / "astronaut.jpg")))  # something was drawn


def test_folder_recursion_and_stdout(inputs, tmp_path, egodist):
    sub = tmp_path / "a" / "b"
    sub.mkdir(parents=True)
    vga = np.full((480, 640, 3), 128, np.uint8)
    vga[:, 64:576] = cv2.resize(cv2.imread(str(inputs / "astronaut.jpg")), (512, 480))
    cv2.imwrite(str(sub / "p.jpg"), vga)
    r = egodist("estimate", tmp_path / "a", "--camera", "xtion-pro", "--quiet")
    assert r.rc == 0, r.err
    (rec,) = [json.loads(line) for line in r.out.splitlines()]
    assert rec["image"].endswith("p.jpg") and rec["camera"]["name"] == "xtion-pro"
    assert rec["camera"]["k"] == pytest.approx(102.9426)
    assert any(p["depth_m"] for p in rec["people"])


def test_xtion_on_other_aspect_is_refused_by_name(inputs, egodist):
    r = egodist("estimate", inputs / "astronaut.jpg", "--camera", "xtion-pro")
    # The JSON record carries the error; stderr names the file and the reason.
    assert r.rc == 1
    assert "astronaut.jpg" in r.err and "aspect ratio" in r.err


def test_openpose_keypoints_cli(tmp_path, egodist):
    kp = tmp_path / "kp"
    kp.mkdir()
    (kp / "frame0001_keypoints.json").write_text(json.dumps({"people": [{"pose_keypoints_2d": body25()}]}))
    r = egodist("estimate", "--keypoints", kp, "--image-size", "640x480", "--camera", "xtion-pro",
                "--csv", tmp_path / "k.csv")
    assert r.rc == 0, r.err
    rec = json.loads(r.out.splitlines()[0])
    assert rec["backend"] == "openpose-json"
    assert rec["people"][0]["torso_source"] == "neck"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fx", "0"], "argument --fx: must be a number >= 1 and <= 1e+06 (pixels), got 0"),
        (["--hfov", "190"], "argument --hfov: must be a number >= 1 and <= 179 (degrees), got 190"),
        (["--camera", "kinect9"], "unknown camera"),
        (["--profile", "nope.json"], "nope.json: camera profile not found"),
    ],
)
def test_invalid_camera_arguments(inputs, args, message, egodist):
    r = egodist("estimate", inputs / "astronaut.jpg", *args)
    assert r.rc == 2 and message in r.err


def test_output_is_whole_or_absent(inputs, tmp_path, egodist):
    out = tmp_path / "o.jsonl"
    out.write_text("previous run\n")
    r = egodist("estimate", inputs / "astronaut.jpg", "--fx", "-1", "--out", out)
    assert r.rc == 2
    assert out.read_text() == "previous run\n"  # an aborted run leaves the old file untouched
    assert not list(tmp_path.glob(".o.jsonl.*"))


def test_help_has_examples(egodist):
    r = egodist("estimate", "--help")
    assert r.rc == 0 and "examples:" in r.out and "--keypoints" in r.out


def test_empty_folder_and_bad_numbers_are_usage_errors(tmp_path, egodist):
    empty = tmp_path / "empty"
    empty.mkdir()
    r = egodist("estimate", empty, "--hfov", 60, "--out", tmp_path / "e.jsonl")
    assert r.rc == 2 and f"{empty}: no image files" in r.err
    assert not (tmp_path / "e.jsonl").exists()
    for args, message in ((["--input-size", "300"], "multiple of 32"), (["--min-score", "5"], ">= 0 and <= 1"),
                          (["--tile-px", "10"], ">= 96 and <= 8192"),
                          (["--model", tmp_path / "no.tflite"], "cannot read model")):
        r = egodist("estimate", "x.png", "--hfov", "60", *args)
        assert r.rc == 2 and message in r.err, (args, r.err)
        assert "Traceback" not in r.err


def test_a_closed_pipe_ends_quietly(inputs):
    cmd = (f"'{sys.executable}' -m egodist estimate '{inputs / 'astronaut.jpg'}' '{inputs / 'rgba.png'}' "
           "--hfov 50 --quiet | head -c 10")
    r = subprocess.run(cmd, shell=True, capture_output=True, text=True, timeout=300)
    assert r.stdout == '{"schema":' and "Traceback" not in r.stderr


def test_a_fitted_profile_drives_estimate(tmp_path, inputs, egodist):
    # egodist fit on samples drawn from the physics -> profile -> egodist estimate --profile: the
    # paper's method then gives exactly d = k / D_et with the fitted k, on an image of the profile's size.
    from egodist.testing import samples as synthetic

    samples = tmp_path / "corridor.csv"
    synthetic.write(samples, synthetic.corridor(n=400, k=120.0, seed=5))
    profile = tmp_path / "cam.json"
    r = egodist("fit", samples, "--out", profile)
    assert r.rc == 0, r.err
    k = json.loads(profile.read_text())["k"]
    assert k == pytest.approx(120.0, rel=0.01)
    vga = np.full((480, 640, 3), 128, np.uint8)
    vga[:, 64:576] = cv2.resize(cv2.imread(str(inputs / "astronaut.jpg")), (512, 480))
    cv2.imwrite(str(tmp_path / "vga.png"), vga)
    r = egodist("estimate", tmp_path / "vga.png", "--profile", profile, "--method", "paper", "--quiet")
    assert r.rc == 0, r.err
    (p,) = [p for p in json.loads(r.out)["people"] if p["depth_m"]]
    assert p["depth_m"] == pytest.approx(k / p["d_et_px"], rel=2e-3)


def test_an_interrupted_run_leaves_the_previous_output_and_keeps_finished_records(tmp_path, monkeypatch, capsys):
    from egodist.estimator import Estimator as est

    kp = tmp_path / "kp"
    kp.mkdir()
    for n in "abc":
        (kp / f"{n}_keypoints.json").write_text(json.dumps(openpose_person()))
    out = tmp_path / "o.jsonl"
    out.write_text("OLD\n")
    real_one, calls = est._estimate_job, []

    def interrupted(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_one(*a, **k)

    monkeypatch.setattr(est, "_estimate_job", interrupted)
    assert main(["estimate", "--keypoints", str(kp), "--image-size", "640x480", "--hfov", "60", "--out", str(out),
                 "--quiet"]) == 130
    assert out.read_text() == "OLD\n"
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".o.jsonl")] == []
    kept = [json.loads(line) for line in (tmp_path / "o.jsonl.partial").read_text().splitlines()]
    assert [r["image"] for r in kept] == [str(kp / "a_keypoints.json")]  # the one finished before Ctrl-C
    assert "o.jsonl.partial" in capsys.readouterr().err


def test_same_names_in_subfolders_get_their_own_annotated_images(tmp_path, astronaut_bgr):
    for sub, grey in (("s1", 50), ("s2", 200)):
        (tmp_path / "frames" / sub).mkdir(parents=True)
        img = astronaut_bgr.copy()
        img[:20, :20] = grey
        cv2.imwrite(str(tmp_path / "frames" / sub / "000.png"), img)
    cv2.imwrite(str(tmp_path / "frames" / "000.jpg"), astronaut_bgr)
    ann = tmp_path / "ann"
    assert main(["estimate", str(tmp_path / "frames"), "--hfov", "50", "--annotate", str(ann), "--quiet",
                 "--out", str(tmp_path / "o.jsonl")]) == 0
    assert sorted(p.relative_to(ann).as_posix() for p in ann.rglob("*.png")) == ["000.png", "s1/000.png", "s2/000.png"]
    assert cv2.imread(str(ann / "s1" / "000.png"))[5, 5, 0] == 50
    assert cv2.imread(str(ann / "s2" / "000.png"))[5, 5, 0] == 200
