"""Memory over one hour of a 30 fps stream (108000 frames) through everything after the model.

Recorded detections are replayed: one real MoveNet pose of the astronaut photo, moved and scaled
for people who come and go (a new visitor every 2.5 s, each staying 5 s), through the ear-torso
measurement, ByteTrack, the Kalman smoother and the JSON Lines record (written to a file). The
pose model itself holds no per-frame state; running it for an hour is the speed benchmark's job.
Prints tracemalloc-traced Python memory and process RSS every 10 minutes of stream time, and the
sizes of the only state that could grow (tracklets held by the tracker, filters in the smoother).

    PYTHONPATH=src python benchmarks/stream_memory.py [--minutes 60]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from egodist.estimator import Estimator  # noqa: E402
from egodist.output.writers import JsonlLog  # noqa: E402
from egodist.pose.base import Pose  # noqa: E402
from egodist.pose.movenet import MoveNet  # noqa: E402
from egodist.sources.base import Frame  # noqa: E402
from egodist.stream.process import Pipeline  # noqa: E402
from egodist.stream.runner import RunStats  # noqa: E402
from egodist.stream.track import PersonTracker  # noqa: E402
from egodist.testing.people import visitors  # noqa: E402


def rss_mb() -> float:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def recorded_pose() -> Pose:
    import skimage.data

    a = np.ascontiguousarray(skimage.data.astronaut()[:, :, ::-1])
    c = np.full((480, 640, 3), 90, np.uint8)
    r = cv2.resize(a, None, fx=0.7, fy=0.7, interpolation=cv2.INTER_AREA)
    c[480 - r.shape[0]:, 64:64 + r.shape[1]] = r[: min(480, r.shape[0])]
    return MoveNet()(c)[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=60.0)
    args = ap.parse_args()
    n = int(args.minutes * 60 * 30)
    pose = recorded_pose()
    proc = Pipeline(Estimator("xtion-pro"), PersonTracker(frame_rate=30, lost_s=1.0))
    stats = RunStats()
    dummy = np.zeros((1, 1, 3), np.uint8)
    ids: set[int] = set()
    max_tracklets = max_filters = 0
    every = 10 * 60 * 30
    with tempfile.TemporaryDirectory() as tmp:
        log = JsonlLog(Path(tmp) / "hour.jsonl")
        tracemalloc.start()
        base_py, base_rss = None, None
        t0 = time.perf_counter()
        print("stream_min  frames  ids_so_far  tracklets  filters  traced_py_MB  rss_MB")
        for i, poses in enumerate(visitors(pose, n)):
            result = proc.estimator.estimate_poses(poses, 640, 480)
            fr = proc.track(Frame(i, i / 30, dummy), result)
            log.write(fr.record())
            stats.frames += 1
            stats.latency_s.append(0.0)
            ids.update(t for t in fr.track_ids if t is not None)
            size = proc.state_size
            max_tracklets, max_filters = max(max_tracklets, size["tracklets"]), max(max_filters, size["filters"])
            if i == 300 or (i + 1) % every == 0:
                cur, _ = tracemalloc.get_traced_memory()
                if base_py is None:
                    base_py, base_rss = cur, rss_mb()
                print(f"{(i + 1) / 1800:>10.1f}  {i + 1:>6}  {len(ids):>10}  "
                      f"{size['tracklets']:>9}  {size['filters']:>7}  "
                      f"{cur / 2**20:>12.2f}  {rss_mb():>6.1f}")
        cur, peak = tracemalloc.get_traced_memory()
        log.close()
        size_mb = (Path(tmp) / "hour.jsonl").stat().st_size / 2**20
    print(f"# {n} frames in {time.perf_counter() - t0:.0f} s; {len(ids)} track ids issued; "
          f"max tracklets {max_tracklets}, max filters {max_filters}")
    print(f"# traced Python memory after 10 s of stream {base_py / 2**20:.2f} MB, at the end {cur / 2**20:.2f} MB "
          f"(peak {peak / 2**20:.2f} MB); RSS {base_rss:.0f} -> {rss_mb():.0f} MB; log {size_mb:.0f} MB")


if __name__ == "__main__":
    main()
