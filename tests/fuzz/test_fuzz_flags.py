"""Numeric flags: nan, inf, zero, negative and absurd values are usage errors before any work (exit 2),
with the flag and its range in the message and the subcommand's own usage, never a traceback."""

from __future__ import annotations

import pytest

from fuzzkit import fingerprint

# (flag, bad values, the range the message must give)
SHARED = [
    ("--hfov", ["1e-300", "nan", "inf", "0", "-60", "180", "x"], ">= 1 and <= 179"),
    ("--fx", ["nan", "inf", "-1", "0", "1e308"], ">= 1 and <= 1e+06"),
    ("--input-size", ["100000", "0", "-32", "100", "nan"], ">= 64 and <= 2048, a multiple of 32"),
    ("--tile-px", ["1000000000", "10", "-1", "nan"], ">= 96 and <= 8192"),
    ("--min-score", ["nan", "inf", "-0.1", "1.5"], ">= 0 and <= 1"),
    ("--camera-height", ["nan", "inf", "0", "-1", "1e9"], "> 0 and <= 100"),
    ("--pitch", ["nan", "inf", "90", "-90", "1e9"], "> -90 and < 90"),
]
RUN_ONLY = [
    ("--fps", ["nan", "inf", "0", "-1"], "> 0 and <= 1000"),
    ("--folder-fps", ["0", "-1", "nan", "inf"], "> 0 and <= 1000"),
    ("--lost-s", ["nan", "inf", "0", "-1"], "> 0 and <= 86400"),
    ("--max-frames", ["-1", "0", "nan", "1.5"], ">= 1"),
    ("--queue", ["0", "-1", "nan", "1001"], ">= 1 and <= 1000"),
    ("--open-timeout", ["nan", "inf", "0", "-1"], "> 0 and <= 86400"),
    ("--read-timeout", ["nan", "inf", "0", "-1"], "> 0 and <= 86400"),
    ("--give-up-after", ["nan", "inf", "-1"], ">= 0 and <= 3.1536e+07"),
]
CASES = [(cmd, flag, bad, rng) for cmd in ("estimate", "scene", "run") for flag, bads, rng in SHARED
         for bad in bads] + [("run", flag, bad, rng) for flag, bads, rng in RUN_ONLY for bad in bads]


@pytest.mark.parametrize("cmd,flag,bad,rng", CASES, ids=[f"{c}{f}={b}" for c, f, b, _ in CASES])
def test_a_bad_number_is_a_usage_error_naming_the_flag_and_its_range(cli, tmp_path, astronaut_path, cmd, flag, bad,
                                                                      rng):
    out = tmp_path / "out.jsonl"
    camera = [] if flag in ("--hfov", "--fx") else ["--hfov", "60"]
    r = cli(cmd, astronaut_path, *camera, f"{flag}={bad}", "--out", out, "--quiet").check(2)
    assert f"argument {flag}:" in r.err and rng in r.err, r.err
    assert bad in r.err  # the value given is shown back
    assert f"usage: egodist {cmd} " in r.err, r.err  # the subcommand's usage, not the top level's
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("cmd", ["estimate", "scene", "run"])
def test_good_numbers_at_the_edges_of_the_ranges_are_accepted(cli, tmp_path, astronaut_path, cmd):
    """The limits are inclusive where the messages say >=, and the image is processed."""
    out = tmp_path / "out.jsonl"
    extra = ["--max-frames", "1", "--queue", "1", "--lost-s", "0.5", "--give-up-after", "0"] if cmd == "run" else []
    before = fingerprint(astronaut_path)
    cli(cmd, astronaut_path, "--hfov", "179", "--min-score", "1", "--input-size", "64", "--tile-px", "96",
            "--camera-height", "100", "--pitch", "89.9", "--out", out, "--quiet", *extra).check(0)
    assert out.read_text().count("\n") == 1
    assert fingerprint(astronaut_path) == before


def test_the_types_refuse_what_python_float_accepts():
    from egodist.cli import _args

    parse = _args.finite_float(0, 1)
    for text in ("nan", "NaN", "inf", "-inf", "Infinity", "1e400"):
        with pytest.raises(Exception, match=r">= 0 and <= 1"):
            parse(text)
    assert parse(" 0.5 ") == 0.5 and parse("1") == 1.0
    assert _args.int_range(64, 2048, multiple_of=32)("96") == 96
    with pytest.raises(Exception, match="not a whole number"):
        _args.positive_int()("3.0")


EMPTY_INPUT = [("estimate", "PATH"), ("scene", "PATH"), ("run", "SOURCE"), ("collect", "SOURCE"), ("fit", "SAMPLES"),
               ("analyze", "SAMPLES"), ("report", "SAMPLES")]


@pytest.mark.parametrize("cmd,what", EMPTY_INPUT, ids=[c for c, _ in EMPTY_INPUT])
@pytest.mark.parametrize("empty", ["", "  "])
def test_an_empty_input_is_a_usage_error_not_the_current_folder(cli, tmp_path, monkeypatch, cmd, what, empty):
    # An unset shell variable ("$VIDEO") gives an empty argument: it must not mean the current folder, whose
    # images would then be processed. Here the current folder holds a real photo that must stay unread.
    import shutil

    from fuzzkit import PHOTO

    shutil.copy(PHOTO, tmp_path / "photo.jpg")
    monkeypatch.chdir(tmp_path)
    r = cli(cmd, empty, "--hfov", "60", "--out", tmp_path / "out.jsonl").check(2)
    assert f"argument {what}: an empty path" in r.err and f"usage: egodist {cmd} " in r.err, r.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photo.jpg"]


EMPTY_FLAG = [("estimate", f) for f in ("--out", "--csv", "--annotate", "--intrinsics", "--profile", "--keypoints",
                                        "--model")] + \
             [("scene", f) for f in ("--out", "--plot", "--annotate")] + \
             [("run", f) for f in ("--out", "--video-out", "--bag-out")]


@pytest.mark.parametrize("cmd,flag", EMPTY_FLAG, ids=[f"{c}{f}" for c, f in EMPTY_FLAG])
def test_an_empty_path_for_a_flag_is_a_usage_error_not_the_default(cli, tmp_path, astronaut_path, cmd, flag):
    # "--out $OUT" with OUT unset: not stdout, not "no annotations", not the current folder: refused.
    r = cli(cmd, astronaut_path, "--hfov", "60", flag, "", "--quiet").check(2)
    assert f"argument {flag}: an empty path" in r.err and f"usage: egodist {cmd} " in r.err, r.err
    assert r.out == "" and list(tmp_path.iterdir()) == []
