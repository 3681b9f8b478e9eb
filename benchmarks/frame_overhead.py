"""CPU cost of the per-frame work around the pose model in ``egodist run`` (issue 25): the distance
(Estimator.estimate_poses: cues, posture, posterior), tracking and smoothing (Pipeline.track), the
record (FrameResult.record) and its JSON line, per frame and per person.

The model's poses are found once, then the Pipeline replays them, so the model's own time is not in
any figure and the CPU clock (least of ``--repeat`` passes) is much less noisy on a shared machine
than benchmarks/stream.py's wall-time ratio. ``--model-between`` runs the model (untimed) before each
frame, as a run does: the same work then costs more (the inference leaves the caches cold), which is
what benchmarks/stream.py's extra_cpu_ms sees. ``--profile`` adds cProfile's top functions.

    PYTHONPATH=src python benchmarks/frame_overhead.py [--video VIDEO] [--repeat 5] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from egodist.estimator import Estimator  # noqa: E402
from egodist.output.writers import json_line  # noqa: E402
from egodist.pose.movenet import MoveNet  # noqa: E402
from egodist.sources.video import VideoFile  # noqa: E402
from egodist.stream.process import Pipeline  # noqa: E402
from egodist.stream.track import PersonTracker  # noqa: E402
from stream import make_video  # noqa: E402


class Replay:
    """A pose backend that gives the poses found before, frame by frame."""

    name = "replay"

    def __init__(self, poses):
        self.poses, self.i = poses, 0

    def __call__(self, image):
        self.i += 1
        return self.poses[self.i - 1]


def one_pass(frames, poses, model=None) -> tuple[dict[str, float], int]:
    """CPU seconds of each part over the frames, and the people seen."""
    backend = Replay(poses)
    proc = Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=30))
    parts = dict.fromkeys(("distance", "track+smooth", "record", "json"), 0.0)
    people = 0
    for f in frames:
        img = f.image_bgr
        if model is not None:
            model(img)
        found = backend(img)
        c0 = time.process_time()
        result = proc.estimator.estimate_poses(found, img.shape[1], img.shape[0], f.name)
        c1 = time.process_time()
        fr = proc.track(f, result)
        c2 = time.process_time()
        rec = fr.record()
        c3 = time.process_time()
        json_line(rec)
        c4 = time.process_time()
        for k, dt in zip(parts, (c1 - c0, c2 - c1, c3 - c2, c4 - c3), strict=True):
            parts[k] += dt
        people += len(result.people)
    return parts, people


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--video", type=Path, help="a video (default: benchmarks/stream.py's, 300 frames)")
    ap.add_argument("--repeat", type=int, default=5, help="passes; the least CPU of each part is kept")
    ap.add_argument("--model-between", action="store_true", help="run the model (untimed) before each frame")
    ap.add_argument("--profile", action="store_true", help="also cProfile three passes")
    ap.add_argument("--top", type=int, default=30)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        video = args.video
        if video is None:
            video = Path(tmp) / "bench.mp4"
            make_video(video, 300)
        frames = list(VideoFile(video))
    mn = MoveNet(input_size=384)
    poses = [mn(f.image_bgr) for f in frames]
    model = mn if args.model_between else None
    best: dict[str, float] = {}
    people = 0
    for _ in range(args.repeat):
        parts, people = one_pass(frames, poses, model)
        best = {k: min(v, best.get(k, v)) for k, v in parts.items()}
    n = len(frames)
    print(f"# {video.name if args.video else 'benchmarks/stream.py video'}: {n} frames, {people} people "
          f"({people / n:.2f} per frame); CPU, least of {args.repeat} passes"
          f"{'; the model run between frames' if model else ''}")
    print("part            ms/frame  ms/person")
    for k, v in [*best.items(), ("total", sum(best.values()))]:
        print(f"{k:<14}  {1000 * v / n:>8.3f}  {1000 * v / max(people, 1):>9.3f}")
    if args.profile:
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(3):
            one_pass(frames, poses, model)
        pr.disable()
        pstats.Stats(pr).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
