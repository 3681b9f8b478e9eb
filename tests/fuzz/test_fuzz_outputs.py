"""Output places: links, devices, FIFOs, folders, the inputs themselves, full disks, stdout."""

from __future__ import annotations

import os
import shutil

import pytest

from fuzzkit import fingerprint, leftovers

ASTRONAUT = "astronaut.jpg"


@pytest.fixture
def photo(tmp_path, astronaut_path):
    p = tmp_path / "in" / ASTRONAUT
    p.parent.mkdir()
    shutil.copy(astronaut_path, p)
    return p


def _flags(photo):
    return ["estimate", photo, "--hfov", "60", "--quiet"]


@pytest.mark.parametrize("flag", ["--out", "--csv"])
def test_an_output_that_is_the_input_is_refused_before_any_work(cli, photo, flag):
    before = fingerprint(photo.parent)
    for spelling in (photo, photo.parent / "." / photo.name):
        r = cli(*_flags(photo), flag, spelling).check(2)
        assert "is one of the inputs" in r.err and str(photo.name) in r.err
    assert fingerprint(photo.parent) == before


def test_a_hard_link_to_the_input_is_the_input(cli, photo, tmp_path):
    link = tmp_path / "alias.jsonl"
    os.link(photo, link)
    r = cli(*_flags(photo), "--out", link).check(2)
    assert "the same file as" in r.err
    assert link.read_bytes() == photo.read_bytes()


def test_annotating_into_the_input_folder_would_overwrite_png_inputs(cli, photo, astronaut_bgr):
    import cv2

    png = photo.with_suffix(".png")
    cv2.imwrite(str(png), astronaut_bgr)
    before = fingerprint(photo.parent)
    r = cli("estimate", photo.parent, "--hfov", "60", "--quiet", "--annotate", photo.parent, "--out",
            photo.parent.parent / "o.jsonl").check(2)
    assert "is one of the inputs" in r.err and "astronaut.png" in r.err
    assert fingerprint(photo.parent) == before


def test_a_symlink_at_the_output_is_never_written_through(cli, photo, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    link = tmp_path / "out.jsonl"
    link.symlink_to(victim)
    r = cli(*_flags(photo), "--out", link).check(2)
    assert "symbolic link" in r.err
    assert victim.read_text() == "precious\n" and link.is_symlink()


def test_a_character_device_is_streamed_to_never_replaced(cli, photo, tmp_path):
    r = cli(*_flags(photo), "--out", os.devnull, "--csv", os.devnull).check(0)
    assert os.path.exists(os.devnull) and not os.path.isfile(os.devnull)
    assert r.out == ""


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_streamed_to(cli, photo, tmp_path):
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    t = threading.Thread(target=lambda: got.append(open(fifo).read()))
    t.start()
    cli(*_flags(photo), "--out", fifo).check(0)
    t.join(30)
    assert '"image"' in got[0] and fifo.exists() and not fifo.is_file()


def test_dash_is_stdout(cli, photo, tmp_path):
    r = cli(*_flags(photo), "--out", "-").check(0)
    assert r.out.startswith("{") and not (tmp_path / "-").exists() and not os.path.exists("-")
    r = cli(*_flags(photo), "--out", "-", "--csv", "-").check(2)
    assert "both go to stdout" in r.err


@pytest.mark.parametrize("flag", ["--out", "--csv"])
def test_an_output_that_is_a_folder_is_refused(cli, photo, tmp_path, flag):
    d = tmp_path / "adir"
    d.mkdir()
    r = cli(*_flags(photo), flag, d).check(2)
    assert "adir" in r.err and "is a folder" in r.err


def test_an_output_inside_a_file_or_unwritable_folder_is_refused(cli, photo, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    r = cli(*_flags(photo), "--out", blocker / "o.jsonl").check(2)
    assert "not a folder" in r.err
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        r = cli(*_flags(photo), "--out", ro / "o.jsonl").check(2)
        assert "permission denied" in r.err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_a_full_disk_is_a_message_not_a_traceback(cli, photo, tmp_path):
    # /dev/full is a character device: streamed to, and every write fails with ENOSPC
    r = cli(*_flags(photo), "--out", "/dev/full").check(1)
    assert "disk full" in r.err


def test_annotate_at_a_file_is_refused(cli, photo, tmp_path):
    f = tmp_path / "ann"
    f.write_text("mine\n")
    r = cli(*_flags(photo), "--annotate", f, "--out", tmp_path / "o.jsonl").check(2)
    assert "not a folder" in r.err and f.read_text() == "mine\n"


def test_temporary_files_of_a_dead_run_are_cleaned_and_a_live_runs_are_not(cli, photo, tmp_path):
    out = tmp_path / "o" / "a.png"
    out.parent.mkdir()
    dead = out.parent / ".a.png.999999999-abcd.tmp"  # no such process
    live = out.parent / f".a.png.{os.getppid()}-abcd.tmp"  # our parent is alive
    dead.write_text("x")
    live.write_text("y")
    from egodist.safe_output import atomic_write_bytes

    atomic_write_bytes(out, b"new")
    assert out.read_bytes() == b"new" and not dead.exists() and live.exists()


def test_a_normal_run_leaves_no_temporary_or_partial_file(cli, photo, tmp_path):
    outdir = tmp_path / "res"
    cli(*_flags(photo), "--out", outdir / "o.jsonl", "--csv", outdir / "o.csv", "--annotate", outdir / "ann").check(0)
    assert leftovers(outdir) == []
    assert sorted(p.name for p in outdir.rglob("*")) == ["ann", "astronaut.png", "o.csv", "o.jsonl"]
