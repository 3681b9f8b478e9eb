"""What ``--web`` costs the pipeline: ``egodist run VIDEO --scene`` against ``egodist run VIDEO --web``
(which builds the same scene) with one connected client, in turns, on a 640x480 video of two people
made from the astronaut photo (tests/webkit.py). fps and latency are the run's own summary line; CPU
is the egodist process's own (user + system, every thread, model loading included), which other work
on the machine disturbs far less than fps. On a shared machine fps swings with the other load, so the
table gives each configuration's best run (the least disturbed) and the median CPU.

Clients: ``reader`` (a Python client taking /api/stream and /api/video.mjpg as fast as they come: what a
browser on another machine costs the robot) and ``chromium`` (Debian's headless Chromium showing the page
on this same machine, so its decoding and drawing compete for these cores too).

    python benchmarks/web.py [--frames 600] [--rounds 5] [--clients reader chromium]
"""

from __future__ import annotations

import argparse
import json
import os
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
        self.run: dict = {}  # the last run state: what the view's own threads cost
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
                    for m in re.finditer(rb"event: run\ndata: (\{.*?\})\n\n", chunk):
                        self.run = json.loads(m.group(1))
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
        _, cpu = run.wait_cpu()
    finally:
        if driver is not None:
            driver.quit()
        run.stop()
    m = next((SUMMARY.search(line) for line in run.stderr if SUMMARY.search(line)), None)
    if m is None:
        raise RuntimeError("no summary line: " + "".join(run.stderr))
    out = {"frames": int(m.group(1)), "fps": float(m.group(2)), "p50_ms": int(m.group(3)), "p95_ms": int(m.group(4)),
           "cpu_s": round(cpu, 2)}
    if got is not None:
        web = got.run.get("web_cpu_s") or {}
        out.update(jpegs=got.jpegs, states=got.states, web_cpu_s=round(sum(web.values()), 2), web_split=web)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--rounds", type=int, default=5, help="turns of (without, with each client)")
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
    best = {name: max(rs, key=lambda x: x["fps"]) for name, rs in results.items()}
    cpu = {name: statistics.median(x["cpu_s"] for x in rs) for name, rs in results.items()}
    print(f"# egodist run --web: {time.strftime('%Y-%m-%d')}, {platform.machine()}, "
          f"{len(os.sched_getaffinity(0))} cores, {args.frames} frames 640x480, {args.rounds} rounds")
    print("| configuration | fps (best run) | latency p50 / p95 ms (that run) | fps vs without | CPU s (median) "
          "| CPU vs without | the view's own threads, CPU s (share) | the client got (video / state, median) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, rs in results.items():
        b = best[name]
        got = (f"{statistics.median(x['jpegs'] for x in rs):.0f} / {statistics.median(x['states'] for x in rs):.0f}"
               if "jpegs" in rs[0] else "")
        own = statistics.median(x["web_cpu_s"] for x in rs) if "web_cpu_s" in rs[0] else None
        own_s = f"{own:.2f} ({100 * own / cpu[name]:.1f}%)" if own is not None else ""
        label = {"without": "`--scene`, no `--web`", "reader": "`--web`, one reader client",
                 "chromium": "`--web`, headless Chromium on this machine"}[name]
        print(f"| {label} | {b['fps']:.1f} | {b['p50_ms']} / {b['p95_ms']} | "
              f"{100 * (b['fps'] / best['without']['fps'] - 1):+.1f}% | {cpu[name]:.1f} | "
              f"{100 * (cpu[name] / cpu['without'] - 1):+.1f}% | {own_s} | {got} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
