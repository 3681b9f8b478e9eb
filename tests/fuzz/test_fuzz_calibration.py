"""The calibration commands (fit, analyze, align, report) on bad inputs, bad output places and faults.

Each bad input is built inside its test; every run goes through ``egodist``'s main() in-process.
"""

from __future__ import annotations

import json
import os
import re

import pytest

from conftest import row
from egodist.calibration import report as report_mod
from egodist.camera import CameraModel
from egodist.distance.equation1 import Equation1
from egodist.distance.profiles import Profile, load_profile, save_profile
from egodist.testing import samples as synthetic
from fuzzkit import fingerprint, leftovers

LAB_TABLE = {1.5: (1.53, 0.12, 12), 3.0: (3.12, 0.14, 12), 4.5: (4.67, 0.13, 12)}


def _strict_json(text: str):
    """json.loads that refuses NaN / Infinity (not JSON; other parsers reject them)."""
    def bad(tok):
        raise AssertionError(f"non-JSON number {tok} in output")
    return json.loads(text, parse_constant=bad)


@pytest.fixture
def lab(tmp_path):
    d = tmp_path / "in"
    d.mkdir()
    p = d / "lab.csv"
    synthetic.write(p, synthetic.laboratory(LAB_TABLE, seed=3))
    return p


@pytest.fixture
def profile(tmp_path):
    p = tmp_path / "in" / "cam.json"
    p.parent.mkdir(exist_ok=True)
    save_profile(Profile(CameraModel(image_size=(640, 480), name="cam"), Equation1(k=102.9, image_size=(640, 480))), p)
    return p


# --- 1. an output that is an input -----------------------------------------------------------------
@pytest.mark.parametrize("argv", [
    ("fit", "{lab}", "--out", "{target}"),
    ("fit", "{lab}", "--json", "{target}"),
    ("analyze", "{lab}", "--json", "{target}"),
    ("align", "{profile}", "{lab}", "--out", "{target}"),
])
def test_an_output_that_is_an_input_is_refused_before_any_work(cli, lab, profile, tmp_path, argv):
    os.link(lab, tmp_path / "hard.csv")
    before = fingerprint(lab.parent, tmp_path / "hard.csv")
    for target in (lab, lab.parent / "." / lab.name, tmp_path / "hard.csv"):
        r = cli(*[a.format(lab=lab, profile=profile, target=target) for a in argv]).check(2)
        assert "is one of the inputs" in r.err and str(target) in r.err, r.err
        if target != lab:
            assert f"the same file as {lab}" in r.err
        assert r.out == ""  # no work done
    assert fingerprint(lab.parent, tmp_path / "hard.csv") == before


def test_align_refuses_a_profile_that_is_also_a_samples_file(cli, lab):
    before = fingerprint(lab)
    r = cli("align", lab, lab).check(2)
    assert "is one of the inputs" in r.err and str(lab) in r.err
    assert fingerprint(lab) == before


def test_align_rewrites_its_profile_in_place_however_spelt(cli, lab, profile):
    cli("align", profile, lab, "--out", profile.parent / "." / profile.name).check(0)
    assert load_profile(profile).equation1.alignment.scale != 1.0


def test_two_outputs_may_not_be_one_file(cli, lab, tmp_path):
    r = cli("fit", lab, "--out", tmp_path / "x.json", "--json", tmp_path / "." / "x.json").check(2)
    assert "the same file as --out" in r.err and not (tmp_path / "x.json").exists()


# --- 2. output places ----------------------------------------------------------------------------------
def test_fit_out_at_a_folder_is_refused(cli, lab, tmp_path):
    d = tmp_path / "adir"
    d.mkdir()
    r = cli("fit", lab, "--out", d).check(2)
    assert f"--out {d}: is a folder" in r.err and list(d.iterdir()) == []


def test_report_out_at_a_regular_file_is_refused(cli, lab, tmp_path):
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    r = cli("report", lab, "--out", f).check(2)
    assert f"egodist report: --out {f}: is a file, not a folder" in r.err and f.read_text() == "mine\n"
    r = cli("report", lab, "--out", f / "sub").check(2)  # a folder that cannot exist
    assert "not a folder" in r.err and str(f) in r.err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into any folder")
def test_an_unwritable_folder_is_refused(cli, lab, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert "permission denied" in cli("fit", lab, "--out", ro / "c.json").check(2).err
        assert "permission denied" in cli("report", lab, "--out", ro).check(2).err
    finally:
        ro.chmod(0o700)


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("argv", [("fit", "{lab}", "--out", "/dev/full"), ("fit", "{lab}", "--json", "/dev/full"),
                                  ("analyze", "{lab}", "--json", "/dev/full"),
                                  ("align", "{profile}", "{lab}", "--out", "/dev/full")])
def test_a_device_is_refused_by_name(cli, lab, profile, argv):
    r = cli(*[a.format(lab=lab, profile=profile) for a in argv]).check(2)
    assert "/dev/full: is a character device" in r.err and r.out == ""


@pytest.mark.parametrize("cmd", ["fit-out", "fit-json", "analyze", "align", "align-profile", "report"])
def test_a_symlink_at_an_output_is_never_written_through(cli, lab, profile, tmp_path, cmd):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    link = tmp_path / "link.json"
    link.symlink_to(victim)
    argv = {"fit-out": ("fit", lab, "--out", link), "fit-json": ("fit", lab, "--json", link),
            "analyze": ("analyze", lab, "--json", link), "align": ("align", profile, lab, "--out", link)}
    if cmd == "align-profile":  # the profile rewritten in place is a link to the real file
        os.unlink(link)
        link.symlink_to(profile)
        victim = profile
        argv[cmd] = ("align", link, lab)
    if cmd == "report":
        out = tmp_path / "rep"
        out.mkdir()
        os.unlink(link)
        (out / "report.md").symlink_to(victim)
        link = out / "report.md"
        argv[cmd] = ("report", lab, "--out", out)
    before = victim.read_bytes()
    r = cli(*argv[cmd]).check(2)
    assert "symbolic link" in r.err and str(link) in r.err
    assert victim.read_bytes() == before and link.is_symlink()


# --- 3. report never deletes or overwrites what egodist did not write -----------------------------------
def test_report_keeps_a_users_file_with_a_figures_name(cli, lab, tmp_path):
    corridor = tmp_path / "in" / "corridor.csv"
    synthetic.write(corridor, synthetic.corridor(60, px_sd=2.0, seed=4))
    out = tmp_path / "rep"
    out.mkdir()
    mine = out / "fig5_normality.png"  # not written by a corridor-only report: a stale name
    mine.write_bytes(b"\x89PNG\r\n\x1a\nmy own picture")
    cli("report", corridor, "--out", out).check(0)
    assert mine.read_bytes() == b"\x89PNG\r\n\x1a\nmy own picture"
    # a report that would write that figure refuses before writing anything
    before = fingerprint(out)
    r = cli("report", lab, "--out", out).check(2)
    assert f"{mine} exists and was not written by egodist report" in r.err
    assert fingerprint(out) == before
    # egodist's own stale figure is removed: after a laboratory report into a fresh folder, a corridor one
    fresh = tmp_path / "fresh"
    cli("report", lab, "--out", fresh).check(0)
    assert report_mod.is_own(fresh / "fig5_normality.png")
    cli("report", corridor, "--out", fresh).check(0)
    assert not (fresh / "fig5_normality.png").exists() and (fresh / "fig7_depth_vs_det.png").exists()


def test_report_refuses_to_overwrite_a_users_report_md(cli, lab, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "report.md").write_text("# my notes\n")
    r = cli("report", lab, "--out", out).check(2)
    assert "report.md exists and was not written by egodist report" in r.err
    assert sorted(p.name for p in out.iterdir()) == ["report.md"] and (out / "report.md").read_text() == "# my notes\n"
    os.unlink(out / "report.md")
    cli("report", lab, "--out", out).check(0)
    cli("report", lab, "--out", out).check(0)  # its own files are replaced on a second run
    assert leftovers(out) == []


# --- 4. Markdown escaping ------------------------------------------------------------------------------
def test_report_markdown_escapes_title_file_names_and_column_names(cli, tmp_path, write_csv):
    rows = [row(depth_patch_m=f"{d:.2f}", d_et_px=f"{102.9 / d:.2f}", true_distance_m=t)
            for t, d in [(1.5, 1.5), (1.5, 1.52), (3.0, 3.0), (3.0, 3.1), (4.5, 4.5), (4.5, 4.6)]]
    header = ("timestamp", "source", "frame", "person", "ear_side", "d_et_px", "image_width", "image_height",
              "depth_pixel_m", "depth_patch_m", "true_distance_m")
    p = write_csv("*star*_lab_[x](y).csv", [[r[c] for c in header] + ["1"] for r in rows],
                  header=(*header, "<b>col|x</b>"))
    title = "My *report* <script>alert(1)</script>\n# injected | [link](http://e.x)"
    out = tmp_path / "rep"
    cli("report", p, "--out", out, "--title", title).check(0)
    md = (out / "report.md").read_text()
    assert "<script>" not in md and "<b>" not in md and "\n# injected" not in md
    assert "\n# My \\*report\\* &lt;script&gt;alert(1)&lt;/script&gt; \\# injected \\| \\[link\\](http://e.x)\n" in md
    assert r"\*star\*\_lab\_\[x\](y).csv" in md and r"&lt;b&gt;col\|x&lt;/b&gt;" in md
    html = (out / "report.html").read_text()
    assert "<script>alert" not in html and "&lt;script&gt;" in html


# --- 5. report applies fit's refusals and warnings ------------------------------------------------------
def test_report_refuses_and_warns_exactly_as_fit(cli, tmp_path, write_csv):
    # 3 samples: the paper form fits (with a warning-free k), the full form needs 4 rows
    three = write_csv("three.csv", [row(depth_patch_m=d, d_et_px=f"{102.9 / d + e:.3f}")
                                    for d, e in [(1.5, 0.4), (3.0, -0.3), (4.5, 0.2)]])
    fit = cli("fit", three).check(0)
    reason = re.search(r"full form.*\n  refused: (.*)", fit.out).group(1)
    assert "the full form needs at least 4 rows" in reason
    rep = cli("report", three, "--out", tmp_path / "r3").check(0)
    assert f"full form refused: {reason}" in rep.err
    assert report_mod.md_escape(f"Refused: {reason}") in (tmp_path / "r3" / "report.md").read_text()
    # 7 noisy samples: the full form fits, with a and b not significant: both commands warn alike
    seven = write_csv("seven.csv", [row(depth_patch_m=f"{d:.2f}", d_et_px=f"{102.9 / d + e:.3f}")
                                    for d, e in zip([1.5, 2, 2.5, 3, 3.5, 4, 4.5], [2, -2, 1, 3, -1, -3, 2])])
    fit = cli("fit", seven).check(0)
    warn = [ln for ln in fit.err.splitlines() if "warning (full form)" in ln]
    assert warn and "not significantly different from 0" in warn[0]
    rep = cli("report", seven, "--out", tmp_path / "r7").check(0)
    assert warn[0].replace("egodist fit:", "egodist report:") in rep.err.splitlines()
    assert "Warning: " in (tmp_path / "r7" / "report.md").read_text()


# --- 6. too little data says how little, and what is needed ---------------------------------------------
@pytest.mark.parametrize("cmd", ["fit", "analyze", "align"])
@pytest.mark.parametrize("case", ["header_only", "one_row", "one_distance", "all_malformed"])
def test_too_little_data_names_the_file_the_counts_and_the_need(cli, profile, write_csv, cmd, case):
    rows = {"header_only": [],
            "one_row": [row(true_distance_m="2.0")],
            "one_distance": [row(true_distance_m="3.0", depth_patch_m=f"{3 + i / 100:.2f}") for i in range(5)],
            "all_malformed": [row(d_et_px="abc"), row(image_width="-4"), row(true_distance_m="nan", d_et_px="inf")]}
    p = write_csv(f"{case}.csv", rows[case])
    if (cmd, case) == ("analyze", "one_distance"):  # Table 1 at one key distance is an analysis
        assert "3 m" in cli(cmd, p).check(0).out
        return
    r = cli(*((cmd, profile, p) if cmd == "align" else (cmd, p))).check(2)
    line = next(ln for ln in r.err.splitlines() if "refused" in ln)
    assert line.startswith(f"egodist {cmd}: {p}: refused"), line
    assert "usable row(s)" in line and "skipped as malformed" in line and "needs at least" in line, line
    if case == "all_malformed":
        assert "3 skipped as malformed" in line
    assert r.out == ""


# --- 7. non-finite numbers never reach JSON; bad profiles are named --------------------------------------
def test_non_finite_statistics_are_null_in_strict_json(cli, tmp_path, write_csv):
    # identical readings: the normality test's p is NaN; inf depth cells are counted, not crashed on
    rows = [row(true_distance_m=t, depth_patch_m=t, depth_pixel_m=t, d_et_px=f"{102.9 / t:.2f}")
            for t in (1.5, 3.0) for _ in range(9)]
    rows += [row(true_distance_m="3.0", depth_patch_m="inf", depth_pixel_m="-inf"), row(timestamp="nan")]
    p = write_csv("flat.csv", rows)
    cli("analyze", p, "--json", tmp_path / "a.json").check(0)
    doc = _strict_json((tmp_path / "a.json").read_text())
    assert doc["key_distances"][0]["normal_p"] is None
    cli("fit", p, "--json", tmp_path / "f.json", "--out", tmp_path / "c.json").check(0, 1)
    _strict_json((tmp_path / "f.json").read_text())
    _strict_json((tmp_path / "c.json").read_text())


@pytest.mark.parametrize("content", [
    b"[" * 100_000 + b"]" * 100_000,
    b'{"k": 102.9, "name": "caf\xe9"}',
    b'{"k": NaN}',
    b'{"k": 102.9, "alignment": {"scale": Infinity, "offset": 0}}',
    b'{"k": "abc"}',
    b'{"k": [1, 2]}',
    b'{"k": 102.9, "image_size": "ab"}',
    b'{"k": 102.9, "source": [1, 2]}',
    b'{"k": -3}',
    b"[]",
    b"",
    b"\x00\xff\xfe garbage",
])
def test_align_names_a_bad_profile(cli, lab, tmp_path, content):
    p = tmp_path / "bad profile.json"
    p.write_bytes(content)
    r = cli("align", p, lab).check(2)
    assert f"egodist align: {p}" in r.err, r.err
    assert p.read_bytes() == content


# --- 8. Ctrl-C ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("cmd", ["fit", "analyze", "align", "report"])
def test_ctrl_c_while_writing_publishes_nothing_half_written(cli, lab, profile, tmp_path, monkeypatch, cmd):
    out = tmp_path / "out"
    out.mkdir()
    old = out / "old.json"
    old.write_text('{"k": 1}\n')
    argv = {"fit": ("fit", lab, "--out", old), "analyze": ("analyze", lab, "--json", old),
            "align": ("align", profile, lab, "--out", old), "report": ("report", lab, "--out", out)}[cmd]

    def interrupted(fd):
        raise KeyboardInterrupt  # as if Ctrl-C came while the output was being written

    monkeypatch.setattr(os, "fsync", interrupted)
    before = fingerprint(out, profile)
    r = cli(*argv).check(130)
    assert "interrupted" in r.err
    assert fingerprint(out, profile) == before and leftovers(out) == []


# --- bad inputs of every kind to every command ---------------------------------------------------------
BAD_INPUTS = ["missing", "folder", "empty", "binary", "wrong_header", "bad_numbers", "unicode_path"]


def _bad_input(kind, tmp_path, write_csv):
    if kind == "missing":
        return tmp_path / "nope.csv"
    if kind == "folder":
        (tmp_path / "adir.csv").mkdir()
        return tmp_path / "adir.csv"
    if kind == "empty":
        (tmp_path / "empty.csv").write_bytes(b"")
        return tmp_path / "empty.csv"
    if kind == "binary":
        (tmp_path / "bin.csv").write_bytes(bytes(range(256)) * 8)
        return tmp_path / "bin.csv"
    if kind == "wrong_header":
        (tmp_path / "hdr.csv").write_text("a,b,c\n1,2,3\n")
        return tmp_path / "hdr.csv"
    if kind == "bad_numbers":
        return write_csv("nums.csv", [
            row(d_et_px="nan"), row(d_et_px="inf"), row(d_et_px="-inf"), row(d_et_px="1e308"),
            row(depth_patch_m="1e308", true_distance_m="1e308"), row(depth_patch_m="-2", true_distance_m="-3"),
            row(image_width="9" * 30), row(image_height="1" * 5000), row(person="-1", true_distance_m="inf"),
            row(depth_pixel_m="nan", depth_patch_m="inf", true_distance_m="0"),
            row(d_et_px="-40", true_distance_m="2")])
    return write_csv("é 距离 ☃.csv", [row(true_distance_m="2.0")])  # one row, at a path of any script


def test_a_unicode_path_is_read_and_named(cli, tmp_path):
    p = tmp_path / "é 距离 ☃" / "lab ünï.csv"
    p.parent.mkdir()
    synthetic.write(p, synthetic.laboratory(LAB_TABLE, seed=5))
    out = tmp_path / "é 距离 ☃" / "cam ☃.json"
    cli("fit", p, "--out", out).check(0)
    assert str(p) in load_profile(out).camera.source["files"]


@pytest.mark.parametrize("cmd", ["fit", "analyze", "align", "report"])
@pytest.mark.parametrize("kind", BAD_INPUTS)
def test_every_bad_input_is_a_named_refusal(cli, profile, tmp_path, write_csv, cmd, kind):
    bad = _bad_input(kind, tmp_path, write_csv)
    argv = {"fit": ("fit", bad, "--json", tmp_path / "o.json"),
            "analyze": ("analyze", bad, "--json", tmp_path / "o.json"),
            "align": ("align", profile, bad, "--out", tmp_path / "o.json"),
            "report": ("report", bad, "--out", tmp_path / "rep")}[cmd]
    before = fingerprint(profile)
    r = cli(*argv).check(2)
    assert str(bad) in r.err, r.err
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "rep").exists()
    assert fingerprint(profile) == before
