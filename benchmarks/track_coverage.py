"""Do a track's smoothed intervals hold? Real-image videos with known truth, through `egodist run`'s pipeline.

Each video is made from one real Human3.6M frame of ../shared/data (true depth from its 3D joints,
true intrinsics): the frame is shrunk from scale 0.9 to 0.45 over 60 frames (2 s at 30 fps) on a
canvas of its own size, so with the same intrinsics the person recedes and the true depth of each
frame is the frame's depth / scale (a pinhole image of a person scales as 1 / depth). Every frame
goes through MoveNet (default tiles off), the distance method, ByteTrack and the Kalman smoother
(egodist.stream.process.Pipeline, as `egodist run` does); the figure is the share of frames
(from the 10th on) whose smoothed 68% / 95% interval holds the truth, per method, for the smoother
as built (each estimate's ``systematic_log_sd`` and the correlated share of keypoint noise kept
in the floor) and, for comparison, the smoother that treats the whole spread as noise.

    PYTHONPATH=src python benchmarks/track_coverage.py [--data DIR] [--frames 60] [--pitch truth|off]
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from egodist.estimator import Estimator  # noqa: E402
from egodist.eval import data_root  # noqa: E402
from egodist.eval.h36m import read_h36m  # noqa: E402
from egodist.pose.movenet import MoveNet  # noqa: E402
from egodist.sources.base import Frame  # noqa: E402
from egodist.sources.images import read_image  # noqa: E402
from egodist.stream.process import Pipeline  # noqa: E402
from egodist.stream.smooth import DepthSmoother  # noqa: E402
from egodist.stream.track import PersonTracker  # noqa: E402


def receding(img: np.ndarray, n: int, start: float = 0.9, end: float = 0.45) -> tuple[list[np.ndarray], np.ndarray]:
    """Frames of ``img`` shrunk from ``start`` to ``end`` about the image centre, and each frame's scale."""
    h, w = img.shape[:2]
    scales = np.linspace(start, end, n)
    frames = []
    for s in scales:
        m = np.float32([[s, 0, (1 - s) * w / 2], [0, s, (1 - s) * h / 2]])
        frames.append(cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_AREA, borderValue=(90, 90, 90)))
    return frames, scales


def track_hits(frames, truth, camera, backend, method, smoother_factory, skip=10, pose_rate=0.0):
    """Per frame from ``skip`` on: (in 68%, in 95%) of the main track's smoothed interval (None if no track).
    ``pose_rate`` > 0: the pose model on key frames at that rate, optical flow between (egodist.stream.keyframes)."""
    from egodist.distance.methods import SYSTEMATIC_LOG_SD
    from egodist.stream.keyframes import KeyFrames

    proc = Pipeline(Estimator(camera, backend, method=method), PersonTracker(frame_rate=30.0),
                    smoother_factory(SYSTEMATIC_LOG_SD[method]),
                    keyframes=KeyFrames(pose_rate_hz=pose_rate) if pose_rate > 0 else None)
    hits = []
    for i, (img, z) in enumerate(zip(frames, truth)):
        fr = proc.process(Frame(i, i / 30.0, img))
        states = [fr.smoothed[t] for t in fr.track_ids if t is not None and t in fr.smoothed]
        if i < skip:
            continue
        if not states:
            hits.append(None)
            continue
        s = max(states, key=lambda s: s.updates)
        hits.append((s.interval68_m[0] <= z <= s.interval68_m[1], s.interval95_m[0] <= z <= s.interval95_m[1]))
    return hits


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=data_root())
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--pitch", choices=("truth", "off"), default="truth",
                    help="truth: the camera's pitch (Human3.6M's R) given to the estimator, as accuracy.py does by "
                         "default (shrinking the frame about its centre keeps the camera's angle to the body); "
                         "off: none")
    ap.add_argument("--pose-rates", type=float, nargs="+", default=[0.0], metavar="HZ",
                    help="key-frame rates to compare (0: the model on every frame, the default)")
    args = ap.parse_args(argv)
    if not (args.data / "h36m").is_dir():
        print(f"track_coverage: {args.data / 'h36m'} not present, nothing to measure")
        return 0
    print(f"# {platform.machine()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; data {args.data}; "
          f"pitch {args.pitch}")
    backend = MoveNet()
    smoothers = {"as built": lambda sys_sd: DepthSmoother(systematic_log_sd=sys_sd),
                 "all noise": lambda sys_sd: DepthSmoother(systematic_log_sd=0.0, correlated_noise=0.0)}
    totals: dict[tuple[str, str], list] = {}
    print("| video | true depth m | method | smoother | pose model | frames with a track | in 68% | in 95% |")
    print("|---|---|---|---|---|---|---|---|")
    for gt in read_h36m(args.data / "h36m"):
        img = read_image(gt.image_path)
        frames, scales = receding(img, args.frames)
        z0 = gt.people[0].depth_m
        truth = z0 / scales
        # The shrunk frames no longer follow the lens model; the camera's pitch to the body is unchanged.
        camera = gt.camera(distortion=False, pitch=args.pitch == "truth")
        for method in ("fused", "paper"):
            for label, factory in smoothers.items():
                for rate in args.pose_rates:
                    hits = track_hits(frames, truth, camera, backend, method, factory, pose_rate=rate)
                    seen = [h for h in hits if h is not None]
                    model = "every frame" if rate <= 0 else f"key frames {rate:g} Hz"
                    totals.setdefault((method, label, model), []).extend(seen)
                    c68 = np.mean([a for a, _ in seen]) if seen else float("nan")
                    c95 = np.mean([b for _, b in seen]) if seen else float("nan")
                    print(f"| {gt.name} | {truth[0]:.1f}-{truth[-1]:.1f} | {method} | {label} | {model} | "
                          f"{len(seen)}/{len(hits)} | {c68:.0%} | {c95:.0%} |")
    print()
    print("| method | smoother | pose model | frames | in 68% | in 95% |")
    print("|---|---|---|---|---|---|")
    for (method, label, model), seen in totals.items():
        print(f"| {method} | {label} | {model} | {len(seen)} | {np.mean([a for a, _ in seen]):.0%} | "
              f"{np.mean([b for _, b in seen]):.0%} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
