#!/usr/bin/env python3
"""The fused estimator on synthetic people by posture and camera pitch (projected 3D skeletons).

    PYTHONPATH=src python benchmarks/posture.py                  # the cameras' pitch given
    PYTHONPATH=src python benchmarks/posture.py --pitch unknown  # the same people, pitch not given

Random ANSUR II bodies (tests/skeletons.py, drawn from the survey's per-sex statistics, not from the
estimator's priors) standing, seated on a chair, squatting or bent forward 40-80 degrees
(tests/postures.py), walking (a gait cycle) and riding a bicycle (read as standing: no posture of their
own), at 2.5-12 m, yaw -90..90 degrees, seen by a camera 1-1.8 m up pitched 0-20
degrees down (fx 1000 px, 1280x720), with keypoint noise of 2% of the person's scale (at least 1 px).
Prints per posture: how often the estimator reads that posture, MARE, mean signed error and the
coverage of the 68% / 95% intervals of the torso point's depth. Runs in a few seconds.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

from egodist.camera import CameraModel  # noqa: E402
from egodist.distance.fused import fused_distance  # noqa: E402
from postures import POSTURE_MAKERS, pitched, riding_at_random, walking_at_random  # noqa: E402
from skeletons import place, pose_of, random_body, torso_depth  # noqa: E402

K = dict(fx=1000.0, fy=1000.0, cx=639.5, cy=359.5)
CAM = CameraModel.from_intrinsics(1000.0, 1280, 720, cx=639.5, cy=359.5)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pitch", choices=("given", "unknown"), default="given")
    ap.add_argument("--people", type=int, default=300, help="people per posture (default 300)")
    ap.add_argument("--seed", type=int, default=5)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print(f"pitch {args.pitch}, {args.people} people per posture, seed {args.seed}\n")
    print("| posture | people | read as this posture | MARE | signed error | cov68 | cov95 |")
    print("|---|---|---|---|---|---|---|")
    # Walking and riding are read as standing (no posture of their own): "read as" is the share read standing.
    populations = {name: (make, name) for name, make in POSTURE_MAKERS.items()}
    populations.update({"walking": (walking_at_random, "standing"), "riding a bicycle": (riding_at_random, "standing")})
    for name, (make, reads_as) in populations.items():
        err, read, c68, c95 = [], [], [], []
        while len(err) < args.people:
            z, pitch = rng.uniform(2.5, 12), rng.uniform(0, 20)
            lvl = place(make(rng, random_body(rng)), rng.uniform(-1.5, 1.5), z, yaw_deg=rng.uniform(-90, 90),
                        camera_height=rng.uniform(1.0, 1.8))
            pts = pitched(lvl, pitch)
            if (pts[:, 2] <= 0.3).any():  # a foot under the camera, behind it
                continue
            cam = replace(CAM, pitch_deg=pitch) if args.pitch == "given" else CAM
            out = fused_distance(pose_of(pts, noise_px=max(0.02 * 1000 / z * 0.77, 1.0), rng=rng, **K), cam)
            if out.depth_m is None:
                continue
            t = torso_depth(pts)
            err.append((out.depth_m - t) / t)
            read.append(getattr(out, "posture", None) == reads_as)  # None before postures existed
            c68.append(out.interval68_m[0] <= t <= out.interval68_m[1])
            c95.append(out.interval95_m[0] <= t <= out.interval95_m[1])
        e = np.array(err)
        print(f"| {name} | {len(e)} | {100 * np.mean(read):.0f}% | {100 * np.mean(np.abs(e)):.1f}% | "
              f"{100 * np.mean(e):+.1f}% | {100 * np.mean(c68):.0f}% | {100 * np.mean(c95):.0f}% |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
