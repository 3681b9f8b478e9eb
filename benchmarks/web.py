"""What ``--web`` costs the pipeline: ``egodist run VIDEO --scene`` against ``egodist run VIDEO --web``
(which builds the same scene) with one connected client, in turns, on a 640x480 video of two people
made from the astronaut photo (tests/webkit.py). fps and latency are the run's own summary line.

Clients: ``reader`` (a Python client taking /api/stream and /api/video.mjpg as fast as they come: what a
browser on another machine costs the robot) and ``chromium`` (Debian's headless Chromium showing the page
on this same machine, so its decoding and drawing compete for these cores too).

    python benchmarks/web.py [--frames 600] [--rounds 3] [--clients reader chromium]
"""

from __future__ import annotations

import argparse
import platform
import re
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlparse

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "src"))

from webkit import LAPTOP, WebRun, browser_missing, chrome, scene_video  # noqa: E402

SUMMARY = re.compile(r"(\d+) frames.*? ([\d.]+) fps, latency p50 (\d+) ms p95 (\d+) ms")


class Reader:
    """Reads the SSE stream and the MJPEG video of ``url`` on two threads, counting what arrives."""

    def __init__(self, url: str):
        u = urlparse(url)
        self.addr = (u.hostname, u.port)
        self.bytes = {"/api/stream": 0, "/api/video.mjpg": 0}
        self.jpegs = 0
        self.states = 0
        for path in self.bytes:
            threading.Thread(target=self._read, args=(path,), daemon=True).start()

    def _read(self, path: str) -> None:
        s = socket.create_connection(self.addr, timeout=60)
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {self.addr[0]}:{self.addr[1]}\r\n\r\n".encode())
        try:
            while True:
                chunk = s.recv(1 << 16)
                if not chunk:
                    return
                self.bytes[path] += len(chunk)
                if path.endswith("mjpg"):
                    self.jpegs += chunk.count(b"Content-Type: image/jpeg")
                else:
                    self.states += chunk.count(b"event: state")
        except OSError:
            return
        finally:
            s.close()


def one(video: Path, frames: int, client: str | None, tmp: Path) -> dict:
    extra = ["--max-frames", str(frames)]
    driver = None
    if client == "chromium":
        driver = chrome(LAPTOP)  # started first: its start-up is not the run's
        driver.get("about:blank")
    run = WebRun(video, tmp / "log.jsonl", *(extra if client else [*extra, "--scene"]), web=client is not None,
                 quiet=False)
    got = None
    try:
        if client == "reader":
            assert run.url is not None
            got = Reader(run.url)
        elif driver is not None:
            driver.get(run.url)
        run.wait(600)
    finally:
        if driver is not None:
            driver.quit()
        run.stop()
    m = next((SUMMARY.search(line) for line in run.stderr if SUMMARY.search(line)), None)
    if m is None:
        raise RuntimeError("no summary line: " + "".join(run.stderr))
    out = {"frames": int(m.group(1)), "fps": float(m.group(2)), "p50_ms": int(m.group(3)), "p95_ms": int(m.group(4))}
    if got is not None:
        out.update(jpegs=got.jpegs, states=got.states)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--rounds", type=int, default=3, help="turns of (without, with each client); medians reported")
    ap.add_argument("--clients", nargs="+", default=["reader", "chromium"], choices=["reader", "chromium"])
    args = ap.parse_args()
    clients = [c for c in args.clients if c != "chromium" or browser_missing() is None]
    if len(clients) < len(args.clients):
        print(f"web: without chromium: {browser_missing()}", file=sys.stderr)
    results: dict[str, list[dict]] = {"without": [], **{c: [] for c in clients}}
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        video = scene_video(tmp / "two.mp4", n=args.frames)
        for r in range(args.rounds):
            for name in results:  # in turns: the machine's other load falls on every configuration alike
                res = one(video, args.frames, None if name == "without" else name, tmp)
                results[name].append(res)
                print(f"round {r + 1} {name:9s} {res}", file=sys.stderr)
    base = statistics.median(x["fps"] for x in results["without"])
    print(f"# egodist run --web: {time.strftime('%Y-%m-%d')}, {platform.machine()}, {platform.processor() or '?'}, "
          f"{len(__import__('os').sched_getaffinity(0))} cores, {args.frames} frames 640x480, {args.rounds} rounds "
          "(medians)")
    print("| configuration | fps | latency p50 ms | p95 ms | vs without | frames the client got (video / state) |")
    print("|---|---|---|---|---|---|")
    for name, rs in results.items():
        fps = statistics.median(x["fps"] for x in rs)
        p50 = statistics.median(x["p50_ms"] for x in rs)
        p95 = statistics.median(x["p95_ms"] for x in rs)
        got = (f"{statistics.median(x['jpegs'] for x in rs):.0f} / {statistics.median(x['states'] for x in rs):.0f}"
               if "jpegs" in rs[0] else "")
        label = {"without": "--scene, no --web", "reader": "--web, one reader client",
                 "chromium": "--web, headless Chromium on this machine"}[name]
        print(f"| {label} | {fps:.1f} | {p50:.0f} | {p95:.0f} | {100 * (fps / base - 1):+.1f}% | {got} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
