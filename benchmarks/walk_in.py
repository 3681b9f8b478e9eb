"""How long after a person walks in do key frames find them? (issue 25: "a new person entering is
found within a documented time").

With key frames (``--pose-rate HZ``, ``--cpu``, a live source's default) the pose model runs on key
frames only and the people it found are carried between them by optical flow; a person who walks in
between two key frames is not in any carried set, so they are found at the next key frame. The bound
this measures: within one key-frame interval of the frame the model would first have found them on.

The video is made from a real photo (skimage's astronaut, as benchmarks/stream.py): one person stands
in view throughout; a second walks in from the right edge, in 12 frames from outside the frame to
fully inside, then walks on. The entry starts at several frames (phases against the key-frame
schedule). Reference: the model on every frame, the first frame it has a person right of the
image's middle. Delay: the first frame the key-frame run has one there, minus the reference's, in
seconds of the source's clock (30 fps). Files go through the same Pipeline as ``egodist run``; the
live mode feeds the frames as a paced 30 fps camera (benchmarks/stream.py's ``PacedCamera``).

    PYTHONPATH=src python benchmarks/walk_in.py [--rates 5 10] [--starts 8] [--cores 1]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from egodist.camera import HfovCamera  # noqa: E402
from egodist.estimator import Estimator  # noqa: E402
from egodist.pose.movenet import MoveNet  # noqa: E402
from egodist.sources.base import Frame  # noqa: E402
from egodist.stream.keyframes import KeyFrames  # noqa: E402
from egodist.stream.process import Pipeline  # noqa: E402
from egodist.stream.runner import run_stream  # noqa: E402
from egodist.stream.track import PersonTracker  # noqa: E402

FPS = 30.0
SIZE = (640, 480)
ENTRY_FRAMES = 12  # outside the frame -> fully inside: a person at ~2 m walking in at ~1.4 m/s


def video(start: int, n: int) -> list[np.ndarray]:
    """n frames: one person standing on the left; a second walks in from the right edge from ``start``."""
    import skimage.data

    from stream import paste

    a = np.ascontiguousarray(skimage.data.astronaut()[:, :, ::-1])
    s2 = 0.5
    w2 = int(a.shape[1] * s2)
    frames = []
    for i in range(n):
        c = np.full((SIZE[1], SIZE[0], 3), 90, np.uint8)
        c[:, :, 1] = 100 + (np.arange(SIZE[0]) // 8 % 2 * 20).astype(np.uint8)  # some texture for the flow
        paste(c, a, 0.55, 10)
        u = (i - start) / ENTRY_FRAMES
        if u >= 0:  # from just outside the right edge to fully in, then on at the same pace, slower
            x = SIZE[0] - min(u, 1.0) * (w2 + 20) - max(u - 1.0, 0.0) * 40
            paste(c, a, s2, x)
        frames.append(c)
    return frames


def first_seen(results) -> int | None:
    """The first frame index with a person whose box centre is right of the image's middle."""
    for i, people in results:
        if any(b is not None and (b[0] + b[2]) / 2 > SIZE[0] / 2 for b in people):
            return i
    return None


def on_file(model, frames, keyframes: KeyFrames | None):
    proc = Pipeline(Estimator(HfovCamera(60), model), PersonTracker(frame_rate=FPS), keyframes=keyframes)
    out = []
    for i, f in enumerate(frames):
        fr = proc.process(Frame(i, i / FPS, f))
        out.append((i, [p.box for p in fr.result.people]))
    return out


def on_live(model, frames):
    from stream import PacedCamera

    proc = Pipeline(Estimator(HfovCamera(60), model), PersonTracker(frame_rate=FPS), keyframes=KeyFrames(auto=True))
    out = []
    def sink(fr):
        out.append((fr.frame.index, [p.box for p in fr.result.people]))

    run_stream(PacedCamera(frames, FPS), proc, [sink], report=lambda m: None, queue_size=4)  # as egodist run
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", type=float, nargs="+", default=[5.0, 10.0], help="--pose-rate values (Hz)")
    ap.add_argument("--starts", type=int, default=8, help="entry phases: entries start at this many frames")
    ap.add_argument("--frames", type=int, default=60, help="frames per video")
    ap.add_argument("--no-live", action="store_true", help="skip the paced 30 fps live camera")
    ap.add_argument("--cores", type=int, nargs="+", default=None, metavar="N", help="pin to these CPU cores")
    args = ap.parse_args()
    if args.cores:
        os.sched_setaffinity(0, set(args.cores))
    print(f"# {platform.machine()}, nproc {os.cpu_count()}, cores {sorted(os.sched_getaffinity(0))}, "
          f"load {os.getloadavg()[0]:.2f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    model = MoveNet()
    starts = sorted(set(10 + (k * 7) // max(args.starts - 1, 1) for k in range(args.starts)))
    modes = {f"--pose-rate {r:g}": r for r in args.rates}
    delays: dict[str, list[float]] = {m: [] for m in modes}
    if not args.no_live:
        delays["live 30 fps (auto)"] = []
    for start in starts:
        frames = video(start, args.frames)
        ref = first_seen(on_file(model, frames, None))
        if ref is None:
            print(f"# entry at frame {start}: the model never found the person walking in; skipped")
            continue
        for name, rate in modes.items():
            got = first_seen(on_file(model, frames, KeyFrames(pose_rate_hz=rate)))
            delays[name].append(float("inf") if got is None else (got - ref) / FPS)
        if not args.no_live:
            got = first_seen(on_live(model, frames))
            delays["live 30 fps (auto)"].append(float("inf") if got is None else (got - ref) / FPS)
        print(f"# entry at frame {start}: every frame finds them at frame {ref}")
    print("| mode | entries | delay mean (s) | delay max (s) | bound: one key-frame interval (s) | all within |")
    print("|---|---|---|---|---|---|")
    for name, d in delays.items():
        if not d:
            continue
        b = 1.0 / modes[name] if name in modes else None  # one key-frame interval
        within = "-" if b is None else ("yes" if max(d) <= b + 1e-9 else "no")
        bound = "-" if b is None else f"{b:.3f}"
        print(f"| {name} | {len(d)} | {np.mean(d):.3f} | {max(d):.3f} | {bound} | {within} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
