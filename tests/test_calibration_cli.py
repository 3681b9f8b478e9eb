"""The calibration commands end to end through egodist.cli.main.main."""

import json

import pytest

from conftest import row
from egodist.cli.main import main
from egodist.distance.equation1 import Alignment
from egodist.distance.profiles import load_profile
from egodist.testing import samples as synthetic


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    synthetic.write(d / "corridor.csv", synthetic.corridor(1000, px_sd=2.0, seed=21))
    synthetic.write(d / "lab.csv", synthetic.laboratory(seed=22))
    return d


def test_fit_writes_a_profile_that_loads(data, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1767225600")  # 2026-01-01
    out = tmp_path / "cam.json"
    assert main(["fit", str(data / "corridor.csv"), "--out", str(out), "--json", str(tmp_path / "fit.json")]) == 0
    text = capsys.readouterr().out
    assert "paper form" in text and "full form" in text and "Spearman" in text
    profile = load_profile(out)
    cam, eq = profile.camera, profile.equation1
    assert cam.image_size == (640, 480) and eq.image_size == (640, 480) and eq.a == 0 and eq.b == 0
    fit = json.loads((tmp_path / "fit.json").read_text())["fits"]["paper"]
    assert eq.k == pytest.approx(fit["k"]) and abs(eq.k - synthetic.PAPER_K) < 3 * fit["params"]["k"]["stderr"]
    assert cam.source["samples"] == 1000 and cam.source["date"] == "2026-01-01"
    assert cam.source["fit"]["spearman_r"] < -0.9 and cam.source["depth"] == "patch"
    assert cam.name == "cam"
    # the profile estimates distance: D_et = k / 2 m gives 2 m
    assert eq.depth(eq.k / 2.0) == pytest.approx(2.0)


def test_fit_can_keep_a_cameras_intrinsics(data, tmp_path):
    out = tmp_path / "i.json"
    assert main(["fit", str(data / "corridor.csv"), "--intrinsics", "xtion-pro", "--out", str(out)]) == 0
    cam = load_profile(out).camera
    assert cam.has_intrinsics and cam.fx == pytest.approx(570.3) and cam.cx == pytest.approx(319.5)
    assert cam.source["intrinsics"] == "xtion-pro" and cam.bearing_deg(319.5) == pytest.approx(0.0)
    assert main(["fit", str(data / "corridor.csv"), "--intrinsics", "nope", "--out", str(out)]) == 2


def test_fit_full_form_profile(data, tmp_path):
    out = tmp_path / "full.json"
    assert main(["fit", str(data / "corridor.csv"), "--form", "full", "--robust", "huber", "--out", str(out)]) == 0
    cam, eq = load_profile(out).camera, load_profile(out).equation1
    assert cam.source["fit"]["form"] == "full" and cam.source["fit"]["loss"] == "huber"
    assert eq.k == pytest.approx(cam.source["fit"]["k"]) and eq.a == pytest.approx(cam.source["fit"]["a"])


def test_align_stores_an_alignment(data, tmp_path, capsys):
    prof = tmp_path / "cam.json"
    assert main(["fit", str(data / "corridor.csv"), "--out", str(prof)]) == 0
    before = load_profile(prof).equation1
    assert before.alignment == Alignment()
    assert main(["align", str(prof), str(data / "lab.csv")]) == 0
    assert "true =" in capsys.readouterr().out
    cam, eq = load_profile(prof).camera, load_profile(prof).equation1
    assert eq.k == before.k
    assert eq.alignment.scale == pytest.approx(3.0 / 3.14, abs=0.02)
    assert cam.source["alignment"]["method"] == "means" and cam.source["alignment"]["points"] == 3
    # estimates now come out in true distance: the mean reading at 3 m maps to about 3 m
    assert eq.alignment.apply(3.12) == pytest.approx(3.0, abs=0.03)
    assert main(["align", str(prof), str(data / "lab.csv"), "--method", "samples", "--against", "estimate",
                 "--out", str(tmp_path / "b.json")]) == 0
    assert load_profile(tmp_path / "b.json").camera.source["alignment"]["against"] == "estimate"


def test_align_counts_rows_without_true_distance(data, tmp_path, capsys):
    prof = tmp_path / "cam.json"
    assert main(["fit", str(data / "corridor.csv"), "--out", str(prof)]) == 0
    capsys.readouterr()
    assert main(["align", str(prof), str(data / "lab.csv"), str(data / "corridor.csv")]) == 0
    assert "1000  true_distance_m empty" in capsys.readouterr().err


def test_analyze_prints_table_and_writes_json(data, tmp_path, capsys):
    assert main(["analyze", str(data / "lab.csv"), "--json", str(tmp_path / "a.json")]) == 0
    out = capsys.readouterr().out
    assert "4.5 m" in out and "normality p" in out
    doc = json.loads((tmp_path / "a.json").read_text())
    assert [k["true_m"] for k in doc["key_distances"]] == [1.5, 3.0, 4.5]
    assert doc["pooled_rel_bias"] == pytest.approx(0.0356, abs=0.004)


def test_report_command(data, tmp_path, capsys):
    assert main(["report", str(data / "corridor.csv"), str(data / "lab.csv"), "--out", str(tmp_path / "r")]) == 0
    assert (tmp_path / "r" / "report.html").exists() and (tmp_path / "r" / "fig5_normality.png").exists()


def test_refusals_exit_non_zero_with_the_reason_on_stderr(data, tmp_path, write_csv, capsys):
    one = write_csv("one.csv", [row(true_distance_m="3.0", depth_patch_m=f"{3 + i / 50:.3f}") for i in range(10)])
    out = tmp_path / "never.json"
    assert main(["fit", str(one), "--out", str(out)]) == 2  # a refusal before any work
    err = capsys.readouterr().err
    assert f"egodist fit: {one}: refused: every sample is at one distance" in err
    assert not out.exists()
    two = write_csv("two.csv", [row(), row(depth_patch_m="3.0", d_et_px="34")])
    assert main(["fit", str(two), "--form", "full", "--out", str(out)]) == 2
    assert "2 usable row(s) of 2" in capsys.readouterr().err
    assert not out.exists()
    assert main(["analyze", str(data / "corridor.csv")]) == 2
    assert "no row has a true_distance_m" in capsys.readouterr().err


def test_bad_files_are_named_on_stderr(data, tmp_path, write_csv, capsys):
    bad = write_csv("bad.csv", [row(d_et_px="abc")])
    assert main(["fit", str(bad)]) == 2  # no usable row: refused before any work
    err = capsys.readouterr().err
    assert "1 row(s) skipped while reading:" in err and f"{bad}:2: d_et_px not a number: 'abc'" in err
    missing = tmp_path / "missing.csv"
    missing.write_text("timestamp,source\n1,x\n")
    assert main(["analyze", str(missing)]) == 2
    assert f"egodist analyze: {missing}: missing column 'frame'" in capsys.readouterr().err
    assert main(["align", str(tmp_path / "nope.json"), str(data / "lab.csv")]) == 2
    assert "camera profile not found" in capsys.readouterr().err


@pytest.mark.parametrize("cmd", ["fit", "analyze", "align", "report"])
def test_help_has_examples(cmd, capsys):
    assert main([cmd, "--help"]) == 0  # argparse's exit is turned into main()'s status
    out = capsys.readouterr().out
    assert "examples:" in out and f"egodist {cmd} " in out
