"""Instructions the per-frame work around the pose model costs (issue 25), counted by valgrind: a figure
that does not move with the machine's load, where benchmarks/frame_overhead.py's CPU clock does (this
2-core machine's speed changes by more than 2x within an hour).

The poses of benchmarks/stream.py's video are found once with MoveNet (384 px) and saved; then a child
Python replays them through the Pipeline (distances, tracking and smoothing, the record, its JSON line:
what frame_overhead.py times) under ``valgrind --tool=callgrind`` twice, once over ``--warm`` frames and
once over ``--warm`` + ``--frames``; the difference, over ``--frames``, is the count per frame (the
start, the imports and the first frames cancel out). ``--fuse-only``: fuse (the distance model) on each
person alone, per call. Compare two trees with ``--src``. Needs valgrind (not a dependency of egodist).

    python benchmarks/instructions.py [--frames 200] [--fuse-only] [--src DIR]
"""

from __future__ import annotations

import argparse
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(poses_file: Path, warm: int, n: int, fuse_only: bool) -> None:
    """The replay, in the process valgrind counts."""
    import egodist  # first: from ``--src`` (PYTHONPATH); frame_overhead puts this checkout's src first on the path

    sys.path.insert(0, str(HERE))
    from egodist.estimator import Estimator
    from egodist.output.writers import json_line
    from egodist.stream.process import Pipeline
    from egodist.stream.track import PersonTracker
    from frame_overhead import Replay

    assert Path(egodist.__file__).resolve().is_relative_to(Path(os.environ["PYTHONPATH"]).resolve()), egodist.__file__
    frames, poses = pickle.loads(poses_file.read_bytes())
    if fuse_only:
        from egodist.distance.fused import fuse

        camera = Estimator("xtion-pro", Replay(poses)).camera_for(640, 480)
        people = [p for found in poses for p in found]
        for p in people[: warm + n]:
            fuse(p, camera)
        return
    backend = Replay(poses)
    proc = Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=30))
    for f in frames[: warm + n]:
        found = backend(f.image_bgr)
        result = proc.estimator.estimate_poses(found, f.image_bgr.shape[1], f.image_bgr.shape[0], f.name)
        json_line(proc.track(f, result).record())


def counted(src: Path, poses_file: Path, warm: int, n: int, fuse_only: bool) -> int:
    cmd = ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable, __file__,
           "--child", str(poses_file), str(warm), str(n), *(["--fuse-only"] if fuse_only else [])]
    # One thread for BLAS (an idle pool thread's spinning would be counted) and a fixed hash seed: the
    # two counts then differ only by the frames counted.
    env = {**os.environ, "PYTHONPATH": str(src), "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
           "PYTHONHASHSEED": "0"}
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    got = re.search(r"Collected\s*:\s*(\d+)", r.stderr)
    if r.returncode != 0 or got is None:
        sys.exit(f"instructions: the counted run failed (rc {r.returncode}):\n{r.stderr[-2000:]}")
    return int(got.group(1))


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        child(Path(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), "--fuse-only" in sys.argv)
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=200, help="frames (or people, with --fuse-only) counted")
    ap.add_argument("--warm", type=int, default=30, help="frames (people) run first, in both counts")
    ap.add_argument("--fuse-only", action="store_true", help="fuse on each person alone, per call")
    ap.add_argument("--src", type=Path, default=HERE.parent / "src", help="the egodist source tree to count")
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("instructions: needs valgrind (apt install valgrind)")
    sys.path.insert(0, str(HERE.parent / "src"))
    sys.path.insert(0, str(HERE))
    from egodist.pose.movenet import MoveNet
    from egodist.sources.video import VideoFile
    from stream import make_video

    with tempfile.TemporaryDirectory() as tmp:
        video, poses_file = Path(tmp) / "bench.mp4", Path(tmp) / "poses.pkl"
        make_video(video, args.warm + args.frames)
        frames = list(VideoFile(video))
        model = MoveNet(input_size=384, num_threads=1)  # the same poses in every run
        poses = [model(f.image_bgr) for f in frames]
        poses_file.write_bytes(pickle.dumps((frames, poses)))
        people = sum(len(p) for p in poses)
        if args.fuse_only and people < args.warm + args.frames:
            sys.exit(f"instructions: the video has {people} people, fewer than --warm + --frames")
        base = counted(args.src, poses_file, args.warm, 0, args.fuse_only)
        full = counted(args.src, poses_file, args.warm, args.frames, args.fuse_only)
    what = "fuse call" if args.fuse_only else "frame"
    print(f"# {args.src}: {args.frames} {what}s after {args.warm} ({people / len(frames):.2f} people a frame), "
          "valgrind callgrind")
    print(f"{(full - base) / args.frames / 1e6:.3f} M instructions a {what}")


if __name__ == "__main__":
    main()
