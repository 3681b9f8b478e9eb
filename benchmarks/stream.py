"""Speed of ``egodist run`` on a 640x480 video: end-to-end fps, per-frame latency, and the ratio of
end-to-end time to bare pose inference on the same frames, in one run.

The video is made from a real photo (skimage's astronaut; two people: one walking away, one
coming closer and crossing) so it needs no data. End to end = the reader thread decoding the mp4,
MoveNet, the ear-torso measurement, ByteTrack, the Kalman smoother and the JSON Lines log
(flushed per frame); bare = MoveNet alone on the already-decoded frames, with all the cores' threads
(default_threads()). End to end runs the model as ``egodist run`` does on a file: those threads as
one-thread MoveNets on successive frames at once (BackendSpec.one_thread_models); bare_split = those
one-thread models alone, on alternate frames at once (the floor of that arrangement). extra_cpu_ms: the
CPU the work around the model costs per frame, from the processing thread's CPU clock (less noisy on a
shared machine than the ratio of wall times). ratio_paired: each repeat's end to end over its own bare run
(seconds apart, so mostly at one machine speed), the median of the repeats (issue 25's figure); split_floor:
bare_split over bare, the ratio with nothing around the model.

    PYTHONPATH=src python benchmarks/stream.py [--frames 300] [--sizes 384 256] [--video-out]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from egodist.camera import HfovCamera  # noqa: E402
from egodist.estimator import Estimator  # noqa: E402
from egodist.eval import data_root  # noqa: E402
from egodist.output.video import VideoOut, draw_frame  # noqa: E402
from egodist.output.writers import JsonlLog  # noqa: E402
from egodist.pose.movenet import MoveNet  # noqa: E402
from egodist.pose.spec import BackendSpec, default_threads  # noqa: E402
from egodist.sources.video import VideoFile  # noqa: E402
from egodist.stream.process import Pipeline  # noqa: E402
from egodist.stream.runner import run_stream  # noqa: E402
from egodist.stream.track import PersonTracker  # noqa: E402


def paste(canvas, img, s, x0):
    r = cv2.resize(img, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
    h, w = canvas.shape[:2]
    rh, rw = r.shape[:2]
    x0 = int(round(x0))
    xa, xb, ya = max(0, x0), min(w, x0 + rw), max(0, h - rh)
    if xb > xa:
        canvas[ya:, xa:xb] = r[rh - (h - ya):, xa - x0:xb - x0]


def make_video(path: Path, n: int) -> list[np.ndarray]:
    import skimage.data

    a = np.ascontiguousarray(skimage.data.astronaut()[:, :, ::-1])
    t = np.linspace(0, 1, n)
    frames = []
    for u in t:
        c = np.full((480, 640, 3), 90, np.uint8)
        c[:, :, 1] = 100 + (np.arange(640) // 8 % 2 * 20).astype(np.uint8)  # some texture
        paste(c, a, 1 / (1 / 0.8 + u * (1 / 0.25 - 1 / 0.8)), 20 + 200 * u)  # 0.8 -> 0.25: walks away
        paste(c, a, 0.3 + 0.25 * u, 420 - 60 * u)  # comes closer
        frames.append(c)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, (640, 480))
    for f in frames:
        vw.write(f)
    vw.release()
    return frames


def bare(backend, frames) -> tuple[float, float]:
    """(seconds for all frames, share of frames with >= 1 person) of pose inference alone."""
    found = 0
    t = time.perf_counter()
    for f in frames:
        found += bool(backend(f))
    return time.perf_counter() - t, found / len(frames)


def bare_split(models, frames) -> float:
    """Seconds for all frames of pose inference alone, the frames dealt out among ``models`` running at
    once (one thread each), as egodist run's model threads take them."""
    n = len(models)
    threads = [threading.Thread(target=lambda m=m, i=i: [m(f) for f in frames[i::n]]) for i, m in enumerate(models)]
    t = time.perf_counter()
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    return time.perf_counter() - t


class ThreadCpu:
    """A pose backend that adds up the CPU time each calling thread spends in the model (by thread id:
    egodist run calls the model in its own threads, ahead of the rest)."""

    def __init__(self, backend):
        self.backend, self.name, self.cpu_s = backend, backend.name, {}

    def __call__(self, image):
        t = time.thread_time()
        try:
            return self.backend(image)
        finally:
            me = threading.get_ident()
            self.cpu_s[me] = self.cpu_s.get(me, 0.0) + time.thread_time() - t


def end_to_end(backends, video: Path, out_dir: Path, video_out: bool):
    """(RunStats, share of people with a distance, CPU ms per frame of the work around the model: the
    processing thread's CPU in Pipeline.process and the sink, less its CPU inside the model's call;
    the reader thread's decoding and the model's own threads are not in it). ``backends``: the model's
    instances, run at once on successive frames (Pipeline.models)."""
    models = [ThreadCpu(b) for b in backends]
    proc = Pipeline(Estimator("xtion-pro", models[0]), PersonTracker(frame_rate=30), models=models)
    log = JsonlLog(out_dir / "run.jsonl")
    vid = VideoOut(out_dir / "run.mp4", 30) if video_out else None
    dist = [0, 0]
    cpu = [0.0]
    process = proc.process
    processing_thread = threading.get_ident()  # run_stream's loop runs in the caller's thread

    def timed_process(frame, dropped=0, detected=None):
        t = time.thread_time()
        try:
            return process(frame, dropped, detected)
        finally:
            cpu[0] += time.thread_time() - t

    proc.process = timed_process  # type: ignore[method-assign]

    def sink(fr):
        t = time.thread_time()
        log.write(fr.record())
        n = sum(p.depth_m is not None for p in fr.result.people)
        dist[0] += n
        dist[1] += 2
        if vid is not None:
            vid.write(draw_frame(fr))
        cpu[0] += time.thread_time() - t

    try:
        stats = run_stream(VideoFile(video), proc, [sink], report=lambda m: None)
    finally:
        log.close()
        if vid:
            vid.close()
    in_model = sum(m.cpu_s.get(processing_thread, 0.0) for m in models)  # none: the model runs ahead in its own
    return stats, dist[0] / dist[1], 1000 * (cpu[0] - in_model) / max(stats.frames, 1)


class PacedCamera:
    """The decoded frames delivered in real time at ``fps``, like a camera (live: drops allowed)."""

    live = True

    def __init__(self, frames, fps):
        self.frames, self.fps, self.stopped = frames, fps, False

    def __iter__(self):
        from egodist.sources.base import Frame

        t0 = time.monotonic()
        for i, f in enumerate(self.frames):
            if self.stopped:
                return
            time.sleep(max(0.0, t0 + i / self.fps - time.monotonic()))
            yield Frame(i, time.monotonic() - t0, f)

    def stop(self):
        self.stopped = True


def live(backend, frames, fps, keyframes=None):
    """The frames as a live camera; with ``keyframes`` (egodist.stream.keyframes.KeyFrames) the pose model
    on key frames only. Returns (stats, {frame index: [depth per person, in order]}, key frames)."""
    proc = Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=fps), keyframes=keyframes)
    depths, keys = {}, [0]

    def sink(fr):
        json.dumps(fr.record())
        depths[fr.frame.index] = [(p.box, p.depth_m) for p in fr.result.people]
        keys[0] += fr.key_frame is not False

    stats = run_stream(PacedCamera(frames, fps), proc, [sink], report=lambda m: None,
                       queue_size=4 if keyframes is not None else 2)  # as egodist run does
    return stats, depths, keys[0]


def every_frame(backend, frames):
    """{frame index: [(box, depth)]} with the model on every frame (the reference for key frames)."""
    from egodist.sources.base import Frame

    proc = Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=30))
    return {i: [(p.box, p.depth_m) for p in proc.process(Frame(i, i / 30, f)).result.people]
            for i, f in enumerate(frames)}


def depth_difference(ref, got) -> tuple[float, int]:
    """Median |relative difference| of the depths of the same people (box IoU >= 0.3) in the same frames."""
    from egodist.eval import box_iou as iou

    diffs = []
    for i, people in got.items():
        for box, d in people:
            best = max(ref.get(i, []), key=lambda r: iou(r[0], box) if r[0] and box else 0.0, default=None)
            if d is None or best is None or best[1] is None or not box or not best[0] or iou(best[0], box) < 0.3:
                continue
            diffs.append(abs(d - best[1]) / best[1])
    return (float(np.median(diffs)) if diffs else float("nan")), len(diffs)


DATA = data_root()


def real_recall(sizes, data: Path = DATA) -> None:
    """People found (and given a distance) in the real images of ../shared/data, each image scaled to a
    640-pixel long side as a 640x480 stream camera would see it. KITTI: match by 2D IoU >= 0.3 with
    the hand-drawn box; Human3.6M: one person per image."""
    from egodist.eval import box_iou as iou
    from egodist.eval.h36m import read_h36m
    from egodist.eval.kitti import read_kitti
    from egodist.sources.images import read_image

    if not data.is_dir():
        print("# real-image recall: ../shared/data not present, skipped")
        return
    cases = []  # (image, [gt boxes, or None for the one person of a single-person frame])
    for frame in read_kitti(data / "kitti-people") + read_h36m(data / "h36m"):
        cases.append((frame.image_path, [None] if frame.single_person else [p.box for p in frame.people]))
    print(f"# real-image recall at 640-px long side: {sum(len(b) for _, b in cases)} people in {len(cases)} "
          "images (kitti-people, h36m)")
    for size in sizes:
        est = Estimator(HfovCamera(60), MoveNet(input_size=size))  # any aspect ratio
        found = with_d = total = 0
        for path, boxes in cases:
            img = read_image(path)
            f = 640 / max(img.shape[:2])
            img = cv2.resize(img, None, fx=f, fy=f, interpolation=cv2.INTER_AREA)
            people = est.estimate(img).people
            for gt in boxes:
                total += 1
                if gt is None:
                    match = max(people, key=lambda p: p.score, default=None)
                else:
                    gt = tuple(v * f for v in gt)
                    match = max(people, key=lambda p: iou(p.box, gt), default=None)
                    match = match if match is not None and iou(match.box, gt) >= 0.3 else None
                found += match is not None
                with_d += match is not None and match.depth_m is not None
        print(f"#   input {size}: found {found}/{total}, with a distance {with_d}/{total}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--sizes", type=int, nargs="+", default=[384, 256])
    ap.add_argument("--video-out", action="store_true", help="also time with the annotated mp4 written")
    ap.add_argument("--data", type=Path, default=DATA,
                    help="the real sets (default $EGODIST_DATA, else ../shared/data)")
    ap.add_argument("--live-fps", type=float, default=30.0,
                    help="also feed the frames as a live camera at this rate (0 = skip)")
    ap.add_argument("--no-recall", action="store_true", help="skip the real-image recall check")
    ap.add_argument("--cores", type=int, nargs="+", default=None, metavar="N",
                    help="pin the benchmark to these CPU cores (e.g. --cores 1: one core, as on a busy robot)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="alternate bare and end-to-end runs this often and keep the fastest of each "
                         "(the machine is shared: the minimum is the least disturbed figure)")
    args = ap.parse_args()
    if args.cores:
        os.sched_setaffinity(0, set(args.cores))
    print(f"# {platform.machine()} {platform.processor() or ''}, nproc {os.cpu_count()}, "
          f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}, OpenCV {cv2.__version__}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        video = tmp / "bench.mp4"
        frames = make_video(video, args.frames)
        print(f"# video: {args.frames} frames 640x480 mp4v, two people "
              f"(astronaut photo scaled 0.8->0.25 and 0.3->0.55)")
        threads = default_threads()
        print(f"# the model: bare with {threads} thread(s); end to end and bare_split as {threads} one-thread "
              "instance(s), as egodist run on a file")
        print("input  bare_ms/frame  e2e_fps  ratio  ratio_paired  split_floor  ratio_split  ratio_in_run  p50_ms  "
              "p95_ms  frames_with_person  people_with_distance  extra_cpu_ms  extra")
        for size in args.sizes:
            backend = MoveNet(input_size=size, num_threads=threads)
            split = BackendSpec(input_size=size, tiles="off", threads=threads).one_thread_models()
            for m in (backend, *split):
                for f in frames[:10]:
                    m(f)  # warm up
            variants = [False, True] if args.video_out else [False]
            for vo in variants:
                runs_b, runs_s, runs_e = [], [], []
                for _ in range(args.repeat):
                    runs_b.append(bare(backend, frames))
                    runs_s.append(bare_split(split, frames))
                    runs_e.append(end_to_end(split, video, tmp, vo))
                    assert runs_e[-1][0].frames == len(frames), runs_e[-1][0].error
                b_s, found = min(runs_b)
                s_s = min(runs_s)
                stats, with_d, _ = min(runs_e, key=lambda r: r[0].wall_s)
                extra_cpu = min(r[2] for r in runs_e)
                # The same repeat's runs follow one another within seconds, so they share the machine's
                # phase more often than the fastest of each does (which can pair a fast moment's bare
                # with a slow moment's end to end): the median of those pairs, and its range.
                paired = sorted(e[0].wall_s / b[0] for b, e in zip(runs_b, runs_e, strict=True))
                floor = float(np.median([s / b[0] for b, s in zip(runs_b, runs_s, strict=True)]))
                print(f"{size:>5}  {1000 * b_s / len(frames):>13.1f}  {stats.fps:>7.1f}  {stats.wall_s / b_s:>5.3f}  "
                      f"{float(np.median(paired)):>12.3f}  {floor:>11.3f}  "
                      f"{stats.wall_s / s_s:>11.3f}  {stats.wall_s / (stats.pose_s / len(split)):>12.3f}  "
                      f"{stats.percentile_ms(50, 'service'):>6.1f}  {stats.percentile_ms(95, 'service'):>6.1f}  "
                      f"{found:>18.2f}  {with_d:>20.2f}  {extra_cpu:>12.2f}  {'+ annotated mp4' if vo else ''}")
                print(f"#   input {size}: ratio of each repeat's pair, sorted: {' '.join(f'{r:.3f}' for r in paired)}")
        if args.live_fps:
            from egodist.stream.keyframes import KeyFrames

            cores = sorted(os.sched_getaffinity(0))
            print(f"# live: the same frames delivered as a {args.live_fps:g} fps camera (drop-oldest queue of 2), "
                  f"on {len(cores)} core(s) {cores}; latency from the frame's arrival to its JSON line; 'every "
                  "frame': the model on each (--every-frame), 'key frames': egodist run's live default (the model "
                  "as often as it keeps up, optical flow between); depth diff: median |relative difference| from "
                  "the model on every frame, same people and frames")
            print("input  mode         processed_fps  dropped  key_frames  latency_p50_ms  latency_p95_ms  "
                  "depth_diff  n")
            for size in args.sizes:
                mn = MoveNet(input_size=size)
                ref = every_frame(mn, frames)
                for mode, kf in (("every frame", None), ("key frames", KeyFrames(auto=True))):
                    st, got, keys = live(mn, frames, args.live_fps, kf)
                    diff, n = depth_difference(ref, got)
                    print(f"{size:>5}  {mode:<11}  {st.fps:>13.1f}  {st.dropped / (st.frames + st.dropped):>7.1%}  "
                          f"{keys:>10}  {st.percentile_ms(50):>14.1f}  {st.percentile_ms(95):>14.1f}  "
                          f"{diff:>10.2%}  {n}")
    if not args.no_recall:
        real_recall(args.sizes, args.data)
    print(f"# load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print(f"# fastest of {args.repeat} alternating runs each")
    print("# ratio = end-to-end wall time / bare pose inference time on the same frames, the model with all its "
          "threads, the fastest run of each (on a machine whose speed swings, they can come from different moments)")
    print("# ratio_paired = the median over the repeats of end to end / bare in the same repeat (per-repeat figures "
          "above; issue 25: <= 1.05)")
    print("# split_floor = the one-thread instances alone / bare, median over the repeats: the ratio with no work at "
          "all around the model")
    print("# ratio_split = end-to-end wall time / the one-thread instances alone on alternate frames at once")
    print("# ratio_in_run = end-to-end wall time / the pose model's own time inside that run, per instance (same load)")
    print("# p50/p95 = per-frame latency from the model taking the frame to its JSON line being flushed")
    print("# extra_cpu_ms = CPU ms per frame of the work around the model (distance, tracking, smoothing, the "
          "record and its JSON line): the processing thread's CPU outside the model's call, least of the runs")


if __name__ == "__main__":
    main()
