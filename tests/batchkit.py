"""Image sets for the batch tests, made inside the test from real photos: the ../shared/data
images (KITTI, Human3.6M, nuScenes) when present, else the shipped astronaut photo; downscaled
(and mirrored, cropped) so that a batch of hundreds runs in seconds; bad files mixed in."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest

import streamkit
from egodist.cli.main import main
from fuzzkit import PHOTO, REPO

SHARED = Path(os.environ.get("EGODIST_DATA") or REPO.parent / "shared" / "data")
FAST = ["--hfov", "60", "--input-size", "192", "--quiet"]
BAD = {"bad_empty.jpg": b"", "bad_text.png": b"this is not an image\n"}


def real_photos() -> list[Path]:
    found = sorted((SHARED / "kitti-people" / "image_2").glob("*.png"))
    found += sorted((SHARED / "h36m" / "images").glob("*.jpg")) + sorted((SHARED / "nuscenes").rglob("*.jpg"))
    return found or [PHOTO]


def make_images(folder: Path, good: int, width: int = 256) -> list[Path]:
    """``good`` images from real photos (each photo downscaled to ``width``, then mirrored and cropped
    variants), plus an empty file, a text file and a truncated JPEG, sorted by name as egodist reads them."""
    folder.mkdir(parents=True, exist_ok=True)
    photos = [cv2.imread(str(p)) for p in real_photos()]
    small = []
    for im in photos:
        h, w = im.shape[:2]
        small.append(cv2.resize(im, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_AREA))
    out = []
    for i in range(good):
        im = small[i % len(small)]
        variant = (i // len(small)) % 4
        if variant % 2:
            im = im[:, ::-1]
        if variant >= 2:  # a crop keeps the aspect ratio of a camera: cut the same fraction off both sides
            h, w = im.shape[:2]
            im = cv2.resize(im[h // 10: h - h // 10, w // 10: w - w // 10], (w, h), interpolation=cv2.INTER_AREA)
        path = folder / f"img{i:04d}.jpg"
        cv2.imwrite(str(path), im)
        out.append(path)
    for name, data in BAD.items():
        (folder / name).write_bytes(data)
    whole = out[0].read_bytes()
    (folder / "bad_truncated.jpg").write_bytes(whole[: len(whole) // 3])
    return sorted(folder.iterdir())


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), e.get("PYTHONPATH", "")])
    return e


def start(*argv) -> subprocess.Popen:
    """``egodist ...`` as a terminal's foreground job: the leader of its own process group."""
    return subprocess.Popen([sys.executable, "-m", "egodist", *map(str, argv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env(), start_new_session=True)


def wait_for_lines(path: Path, n: int, proc: subprocess.Popen, timeout: float = 90.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.read_bytes().count(b"\n") >= n:
            return
        if proc.poll() is not None:
            pytest.fail(f"ended before {n} lines: {proc.returncode} {proc.stderr.read() if proc.stderr else ''}")
        time.sleep(0.005)
    proc.kill()
    pytest.fail(f"fewer than {n} lines in {path} in time")


def whole_lines(path: Path) -> list[dict]:
    """Every line of a JSON Lines file, each a whole object (no torn line)."""
    data = path.read_bytes()
    assert data == b"" or data.endswith(b"\n"), data[-80:]
    return [json.loads(x) for x in data.decode().splitlines()]


def _children(pid: int) -> list[int]:
    kids = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return kids


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def servers_of(pid: int) -> list[int]:
    """The multiprocessing fork servers ``pid`` started (egodist.batch.pool's workers fork from one)."""
    return [k for k in _children(pid) if b"forkserver" in _cmdline(k)]


def workers_of(pid: int) -> list[int]:
    """The pool's worker processes of ``pid``: the children of its fork server (or, where workers are
    spawned, its spawned children); not the server itself, not multiprocessing's resource tracker."""
    return ([k for server in servers_of(pid) for k in _children(server)]
            + [k for k in _children(pid) if b"spawn_main" in _cmdline(k)])


def gone(pids: list[int], timeout: float = 5.0) -> bool:
    """True once none of ``pids`` runs (a zombie counts as gone)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        alive = []
        for pid in pids:
            try:
                state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except (OSError, IndexError):
                continue
            if state != "Z":
                alive.append(pid)
        if not alive:
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="session")
def forty(tmp_path_factory):
    """37 real images and 3 bad files (empty, not an image, truncated), with the serial run's outputs."""
    root = tmp_path_factory.mktemp("forty")
    make_images(root / "in", 37)
    out, table = root / "serial.jsonl", root / "serial.csv"
    assert main(["estimate", str(root / "in"), *FAST, "--out", str(out), "--csv", str(table)]) == 1
    return root / "in", out.read_bytes(), table.read_bytes()


@pytest.fixture(scope="session")
def videos(tmp_path_factory):
    root = tmp_path_factory.mktemp("videos")
    frames = streamkit.walk_frames(60, size=(160, 120))[0]
    paths = []
    for i in range(3):
        paths.append(root / f"walk{i}.mp4")
        streamkit.write_video(paths[-1], frames[i * 7: i * 7 + 30], fps=15)
    serial = root / "serial.jsonl"
    assert main(["run", *map(str, paths), *FAST, "--out", str(serial)]) == 0
    return paths, serial.read_bytes()
