"""``egodist ros`` with a real ROS 2 camera driver: rclpy on Fast DDS (tests/rclpy_peer.py, run by the Python
of .venv-rclpy-<distro>, which ``make rclpy`` makes) publishes 640x480 rgb8 sensor_msgs/Image (one person: the
astronaut photo) with the sensor-data QoS, and CameraInfo, at each rate; egodist takes the camera from it.

Per run (a rate, egodist pinned to one core with ``taskset -c 1`` or on both; pinned, the driver runs on the
other core, ``taskset -c 0``), over a window of ``--seconds`` after ``--warmup``:

- node CPU per image: the egodist process's utime + stime (/proc/PID/stat, all its threads) over the window,
  divided by the images it processed in it; and that CPU as a share of one core;
- images processed per second (a people_json record received for the image) and dropped (published in the
  window, never processed: the node takes the newest image, older ones are dropped);
- latency from the image's header stamp (the driver's clock at publish) to its people_json's arrival at an
  rclpy consumer (the Detection3DArray goes out in the same publish loop, just before; its Python type does
  not install from PyPI): p50 and p95.

Loopback only (Fast DDS with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, Cyclone DDS with a loopback
CYCLONEDDS_URI), a random domain id. Prints a markdown table.

    PYTHONPATH=src python benchmarks/ros.py --rates 15,30 --pin 1,both --seconds 20
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "tests" / "rclpy_peer.py"
W, H = 640, 480
FX = (W / 2) / math.tan(math.radians(60.0) / 2)  # what --hfov 60 makes of it
TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float | None:
    """utime + stime of process ``pid`` in seconds (None once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK  # fields 14 and 15 of stat(5), after pid and (comm)


def image() -> np.ndarray:
    canvas = np.full((H, W, 3), 128, np.uint8)
    canvas[:, 80:560] = cv2.resize(cv2.imread(str(ROOT / "examples" / "data" / "astronaut.jpg")), (480, 480))
    return np.ascontiguousarray(canvas[:, :, ::-1])  # RGB


def run_one(py: Path, npy: Path, rate: float, pin: str, seconds: float, warmup: float,
            node_args: tuple[str, ...] = ()) -> dict:
    from egodist.ros.dds import loopback_config

    domain = random.SystemRandom().randrange(1, 230)
    env = dict(os.environ, CYCLONEDDS_URI=loopback_config(), ROS_DOMAIN_ID=str(domain),
               PYTHONPATH=os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")]))
    peer_env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "CYCLONEDDS_URI")}
    peer_env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                    RMW_IMPLEMENTATION="rmw_fastrtps_cpp")
    node_pin = ["taskset", "-c", pin] if pin != "both" else []
    peer_pin = ["taskset", "-c", "0"] if pin != "both" else []
    node = subprocess.Popen([*node_pin, sys.executable, "-m", "egodist", "ros", "--domain-id", str(domain),
                             "--image-topic", "/camera/color/image_raw", "--camera-info-timeout", "120", *node_args],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "peer.json"
        peer = subprocess.Popen([*peer_pin, str(py), str(PEER), "bench", "--image", str(npy), "--fx", repr(FX),
                                 "--cx", repr((W - 1) / 2), "--cy", repr((H - 1) / 2), "--rate", str(rate),
                                 "--seconds", str(seconds), "--warmup", str(warmup), "--timeout", "150",
                                 "--out", str(out)],
                                env=peer_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        samples: list[tuple[float, float]] = []  # (wall time, node CPU s)
        try:
            deadline = time.monotonic() + 150 + warmup + seconds
            while peer.poll() is None and time.monotonic() < deadline:
                c = cpu_s(node.pid)
                if c is not None:
                    samples.append((time.time(), c))
                time.sleep(0.1)
            peer_err = peer.communicate(timeout=30)[1]
            node.send_signal(signal.SIGINT)
            err = node.communicate(timeout=60)[1]
        finally:
            for p in (peer, node):
                if p.poll() is None:
                    p.kill()
                    p.communicate(timeout=10)
        if peer.returncode != 0 or not out.exists():
            raise RuntimeError(f"the rclpy driver failed ({peer.returncode}): {peer_err[-2000:]}\nnode: {err[-2000:]}")
        res = json.loads(out.read_text())
    t0 = res["publish_from"] + warmup
    t1 = t0 + seconds
    sent = {round(s["stamp"][0] + s["stamp"][1] * 1e-9, 4): s["t"] for s in res["sent"]}
    in_window = {k for k in sent if t0 <= k < t1}
    got = {}
    for p in res["people"]:
        st = p["source_time_s"]
        if st in in_window:
            got[st] = p["t"] - st
    ts = np.array([s[0] for s in samples])
    cs = np.array([s[1] for s in samples])
    cpu = float(np.interp(t1, ts, cs) - np.interp(t0, ts, cs))
    lat = np.array(sorted(got.values())) * 1000
    m = re.search(r"(\d+) images processed, (\d+) dropped", err)
    return {"rate": rate, "pin": pin, "published": len(in_window), "published_hz": len(in_window) / seconds,
            "processed": len(got), "processed_hz": len(got) / seconds, "dropped": len(in_window) - len(got),
            "cpu_s": cpu, "cpu_core": cpu / seconds, "cpu_ms_per_image": 1000 * cpu / max(len(got), 1),
            "p50_ms": float(np.percentile(lat, 50)) if lat.size else float("nan"),
            "p95_ms": float(np.percentile(lat, 95)) if lat.size else float("nan"),
            "node_total": (int(m.group(1)), int(m.group(2))) if m else None, "exit": node.returncode}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", default="15,30", help="camera rates, Hz (default 15,30)")
    ap.add_argument("--pin", default="1,both", help="egodist on: a core (taskset -c) or 'both' (default 1,both)")
    ap.add_argument("--seconds", type=float, default=20.0, help="measured window per run (default 20)")
    ap.add_argument("--warmup", type=float, default=5.0, help="seconds of images before the window (default 5)")
    ap.add_argument("--distro", default="jazzy", help="the driver's ROS 2 distro: .venv-rclpy-DISTRO (default jazzy)")
    ap.add_argument("--node-args", default="", metavar="ARGS",
                    help="more flags for egodist ros, e.g. '--cpu 0.5' or '--every-frame' (default: none; a live node "
                         "takes key frames when the model falls behind)")
    args = ap.parse_args()
    py = Path(os.environ.get(f"EGODIST_RCLPY_{args.distro.upper()}")
              or ROOT / f".venv-rclpy-{args.distro}" / "bin" / "python")
    if not py.exists():
        print(f"no rclpy at {py}: make rclpy", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as d:
        npy = Path(d) / "image.npy"
        np.save(npy, image())
        rows = []
        for pin in args.pin.split(","):
            for rate in (float(r) for r in args.rates.split(",")):
                load = os.getloadavg()[0]
                r = run_one(py, npy, rate, pin, args.seconds, args.warmup, tuple(args.node_args.split()))
                r["load"] = load
                rows.append(r)
                print(json.dumps(r), file=sys.stderr, flush=True)
    print(f"\nrclpy {args.distro} driver (Fast DDS) -> egodist ros {args.node_args or '(defaults)'} (Cyclone DDS), "
          f"640x480 rgb8, one person, {args.seconds:g} s window after {args.warmup:g} s\n")
    print("| egodist on | camera | published | processed/s | dropped | node CPU per image | node CPU (of one core) "
          "| latency p50 | p95 | load avg before |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        where = "both cores" if r["pin"] == "both" else f"core {r['pin']} (taskset)"
        print(f"| {where} | {r['rate']:g} Hz | {r['published']} ({r['published_hz']:.1f} Hz) | {r['processed_hz']:.1f} "
              f"| {r['dropped']} ({100 * r['dropped'] / max(r['published'], 1):.0f}%) | {r['cpu_ms_per_image']:.0f} ms "
              f"| {100 * r['cpu_core']:.0f}% | {r['p50_ms']:.0f} ms | {r['p95_ms']:.0f} ms | {r['load']:.1f} |")
    return 0 if all(r["exit"] == 130 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
