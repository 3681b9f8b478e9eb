"""``egodist run``: tracked, smoothed per-person distances from a video, image folder, camera or stream."""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from typing import TYPE_CHECKING

from egodist.camera import CameraError
from egodist.camera.extrinsics import scene_pitch_deg
from egodist.cli import _args
from egodist.cli._args import (
    add_camera_arguments,
    add_pose_arguments,
    add_scene_arguments,
    add_tf_arguments,
    camera_from_args,
    check_scene_arguments,
    make_backend,
)
from egodist.errors import EXIT_SOME_FAILED, OutputError

if TYPE_CHECKING:
    from egodist.stream.runner import RunStats
    from egodist.web.publisher import WebPublisher
    from egodist.web.server import WebServer

EXAMPLES = """examples:
  egodist run walk.mp4 --hfov 60 --out walk.jsonl --video-out walk_annotated.mp4
      every frame of a video file; JSON Lines log and annotated video
  egodist run walk.mp4 --hfov 60 --fps 5 --out walk.jsonl
      sample 5 frames per second of video time
  egodist run frames/ --folder-fps 15 --camera xtion-pro --out frames.jsonl
      an image folder (sorted) as a 15 fps stream; unreadable images are skipped and reported
  egodist run 0 --hfov 70 --show
      the first camera, live window (q or Esc to quit; Ctrl-C also ends cleanly)
  egodist run 0 --hfov 60 --web
      the first camera, watched in a browser at http://127.0.0.1:8080/ (--web 0.0.0.0:8080: from
      other machines too); docs/web.md
  egodist run rtsp://robot.local:8554/front --fx 525 --out live.jsonl --append
      a network stream, reopened with backoff when it drops; the log continues across runs
  egodist run day1/*.mp4 --hfov 60 --jobs 2 --out day1.jsonl
      a batch: one log, videos in the order given, two at a time (--resume continues a stopped one;
      --ray runs each video as a Ray task; docs/scale.md)
  egodist run 0 --hfov 60 --cpu 0.5 --out live.jsonl
      a webcam on half of one core: the pose model on key frames, optical flow between them
      (--pose-rate 5: five model runs a second; docs/stream.md "Key frames")
  egodist run corridor.bag --out corridor.jsonl
      an RGB-D recording (or realsense, openni2): each person also gets sensor_depth_m, the depth
      image's reading at the torso point (pixel and 5x5 patch), beside the RGB estimate; with no
      camera flag the recording's own intrinsics (camera_info) are used, k = fx * 0.1786 m

With no camera flag a source without a camera of its own (a video, a webcam, a stream, a recording
without camera_info) is refused (exit 2) before the model loads: egodist never guesses a camera. An
image folder uses each image's EXIF focal length. See docs/camera.md.

Each output line is one frame: the 'egodist estimate' record (raw per-frame values) plus frame,
timestamp_s, track_ids, per person track_id and smoothed {depth_m, interval68_m, ...},
lost_tracks, events and dropped. On a live source the pose model runs on key frames when it cannot
keep up with the camera (optical flow carries the keypoints between them; each record's key_frame says
which; --every-frame: the model on every frame, dropping the oldest frames instead, counted in
'dropped'); files are read whole, every frame through the model unless --pose-rate or --cpu.
Ctrl-C or SIGTERM ends the run with every output complete (exit status 130). Tracking needs the
'track' extra (pip install 'egodist[track]').
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "run",
        help="tracked, smoothed distances from a video, image folder, camera or stream",
        description="Continuous per-person distances from a stream of frames, with track ids and smoothing.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="SOURCE", nargs="+",
                   help="video file, image folder, camera index (0, 1, ...), stream URL (rtsp://, http://...), or an "
                        "RGB-D source of 'egodist collect' (ROS bag, TUM RGB-D or color/+depth/ folder, realsense, "
                        "openni2): then the depth sensor's reading at each torso point is logged beside the estimate; "
                        "several recorded SOURCEs make a batch (one log, sources in order; --jobs, --ray, --resume)")
    add_camera_arguments(p)
    add_pose_arguments(p)
    o = p.add_argument_group("outputs")
    o.add_argument("--out", metavar="FILE",
                   help="JSON Lines log, one object per frame, flushed per frame (default: stdout)")
    o.add_argument("--append", action="store_true", help="append to --out instead of replacing it")
    o.add_argument("--video-out", metavar="FILE.mp4", help="annotated video (mp4v), finalised on exit")
    o.add_argument("--bag-out", metavar="DIR",
                   help="also write the results as ROS 2 messages (ROS4HRI bodies and /tf, Detection3DArray, People, "
                        "markers, groups, join goals) into a new rosbag2 folder DIR (MCAP), with the input images "
                        "and camera_info when SOURCE is a ROS 2 bag; an existing DIR is refused (docs/ros.md)")
    o.add_argument("--people-frame", metavar="FRAME",
                   help="with --bag-out: give /people and join goals in this floor frame (REP 103, origin below "
                        "the camera at --camera-height, --pitch), not the camera frame")
    o.add_argument("--camera-frame", metavar="FRAME", default="camera_optical_frame",
                   help="with --bag-out: the camera's frame_id when the source has none (default: %(default)s)")
    o.add_argument("--show", action="store_true", help="live window (needs a display)")
    _args.add_web_argument(o)
    o.add_argument("--quiet", action="store_true", help="no progress bar or summary on stderr")
    o.add_argument("--verbose", action="store_true", help="keep OpenCV's own log messages (hidden by default: "
                   "egodist reports source problems itself)")
    s = p.add_argument_group("source")
    s.add_argument("--fps", type=_args.FPS, metavar="F",
                   help="files: sample F frames per second of media time (default: every frame)")
    s.add_argument("--folder-fps", type=_args.FPS, default=30.0, metavar="F",
                   help="frame rate of an image folder (default 30)")
    s.add_argument("--max-frames", type=_args.FRAMES, metavar="N", help="stop after N frames")
    s.add_argument("--queue", type=_args.QUEUE, default=None, metavar="N",
                   help="frames buffered between reader and model (default 2; 4 with key frames, so the frames "
                        "that arrive while the model runs on a key frame wait instead of being dropped)")
    s.add_argument("--open-timeout", type=_args.SECONDS, default=10.0, metavar="S",
                   help="streams: seconds to wait when opening (default 10)")
    s.add_argument("--read-timeout", type=_args.SECONDS, default=5.0, metavar="S",
                   help="streams: seconds without a frame before reconnecting (default 5)")
    s.add_argument("--give-up-after", type=_args.SECONDS_OR_ZERO, default=60.0, metavar="S",
                   help="live: stop when a lost stream is not back after S seconds (default 60; 0 = never)")
    p.add_argument("--scene", action="store_true",
                   help="add the social scene of every frame (floor positions, orientations, zones, F-formations, "
                        "from the smoothed distances, people by track id) under 'scene' in the log")
    add_scene_arguments(p)
    _args.add_budget_arguments(p)
    add_tf_arguments(p, "a ROS bag")
    t = p.add_argument_group("tracking and smoothing")
    t.add_argument("--no-track", action="store_true", help="no ids and no smoothing: raw per-frame values only")
    t.add_argument("--lost-s", type=_args.SECONDS, default=1.0, metavar="S",
                   help="an unseen person keeps the id this long (default 1)")
    _args.add_batch_arguments(p, "source")
    p.set_defaults(func=run)
    return p




def run(args: argparse.Namespace) -> int:
    if isinstance(args.source, list):
        if len(args.source) > 1 or args.jobs > 1 or args.ray or args.resume:
            if getattr(args, "web", None):
                from egodist.errors import EXIT_USAGE

                return _fail("--web shows one SOURCE as it runs: not with several SOURCEs, --jobs, --ray or "
                             "--resume", EXIT_USAGE)
            from egodist.cli._sources import run_batch

            return run_batch(args, SourceWorker)
        args.source = args.source[0]
    return run_one(args)


def run_one(args: argparse.Namespace, backend=None) -> int:
    """One SOURCE (``backend``: a pose model already loaded, as a batch's worker keeps one)."""
    from egodist.errors import EXIT_USAGE

    web_sock = None
    if getattr(args, "web", None):
        from egodist.web.server import WebError, bind

        try:  # first of all: a port in use is refused before the model loads or any output is opened
            web_sock = bind(*args.web)
        except WebError as exc:
            return _fail(exc, EXIT_USAGE)
        args.scene = True  # the bird's-eye view is drawn from the record's scene
    try:
        return _run_one(args, backend, web_sock)
    finally:
        if web_sock is not None:
            web_sock.close()


def _run_one(args: argparse.Namespace, backend, web_sock) -> int:
    from egodist.errors import EXIT_USAGE
    from egodist.sources.base import SourceError
    from egodist.stream.runner import RunStats, run_stream

    if not args.verbose:
        _silence_opencv()
    try:
        camera = camera_from_args(args)
        if args.scene or args.bag_out:
            check_scene_arguments(args, camera)
    except CameraError as exc:
        return _fail(exc, EXIT_USAGE)
    try:
        source = _open_source(args)
    except SourceError as exc:
        return _fail(exc, EXIT_USAGE)
    inputs = source_inputs(source, args.source)
    try:  # every output is checked before the model loads: a refusal costs nothing and writes nothing
        frames_origin = None if camera is not None else source_camera(source, args.source)
        _check_outputs(args, inputs)
        processor = _processor(args, source, camera, frames_origin, backend, scene=_scene_settings(args))
        outputs = _Outputs.open(args, source, inputs)
    except (OutputError, _Refused, CameraError) as exc:
        _close(source)
        return _fail(exc, EXIT_USAGE)

    live_stats = RunStats()  # filled by run_stream as it goes: the web view shows its latency
    if web_sock is not None:
        try:
            outputs.serve_web(web_sock, source, live_stats)
        except OutputError as exc:
            outputs.close(ok=False)
            _close(source)
            return _fail(exc, EXIT_USAGE)
        _say(f"egodist run: live view at {outputs.web_url}")
    progress = None if args.quiet else _Progress(source)
    report = progress.write if progress is not None else _say
    stop = threading.Event()
    restore = _install_stop_handlers(stop)
    stats = None
    status = None
    try:
        queue = args.queue or (4 if processor.keyframes is not None else 2)
        stats = run_stream(source, processor, [outputs.sink()], stop=stop, queue_size=queue,
                           report=report, max_frames=args.max_frames, stats=live_stats,
                           progress=progress.update if progress is not None else None)
    except OutputError as exc:
        status = _fail(exc, EXIT_SOME_FAILED)
    except CameraError as exc:  # e.g. a profile for 640x480 on a 16:9 video: known at the first frame
        status = _fail(f"{source.name}: {exc}", EXIT_USAGE)
    finally:
        restore()
        if progress is not None:
            progress.close()
        if not outputs.close(ok=status is None):
            status = status or EXIT_SOME_FAILED
    if stats is None:
        return status if status is not None else EXIT_SOME_FAILED
    if not args.quiet:
        _summary(stats, source, outputs, args.video_out if status is None else None)
    if status is not None:
        return status
    return _exit_status(stats)


class SourceWorker:
    """Runs sources one after the other with one model (a pool worker, a Ray task, or this process)."""

    def __init__(self, base: dict, backend=None):
        self.base = base
        self.backend = backend if backend is not None else make_backend(argparse.Namespace(**base))

    def process(self, job):
        from egodist.batch.sources import SourceDone, count_lines

        args = argparse.Namespace(**self.base)
        args.source, args.out, args.append, args.quiet = job.source, job.part, False, True
        try:
            status = run_one(args, self.backend)
        except KeyboardInterrupt:
            from egodist.errors import EXIT_INTERRUPTED

            status = EXIT_INTERRUPTED
        return SourceDone(job.index, status, count_lines(job.part))


class _Refused(Exception):
    """A run that cannot start (no pose model, unknown method): a usage error, said on stderr."""


def _say(msg: str) -> None:
    print(msg, file=sys.stderr)


def _fail(msg: object, status: int) -> int:
    _say(f"egodist run: {msg}")
    return status


def _silence_opencv() -> None:
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own lines (read when a capture opens)


def _open_source(args: argparse.Namespace):
    from egodist.sources.open import open_source

    source = open_source(args.source, sample_fps=args.fps, folder_fps=args.folder_fps,
                         open_timeout_s=args.open_timeout, read_timeout_s=args.read_timeout,
                         give_up_s=args.give_up_after or None, base_frame=args.base_frame)
    if source.live and args.fps:
        _say("egodist run: --fps samples files; a live source is processed as fast as it can be "
             "(older frames dropped)")
    return source


def _check_outputs(args: argparse.Namespace, inputs: list[str]) -> None:
    from egodist.safe_output import check_output

    if args.out and args.out != "-":
        check_output(args.out, "--out", inputs=inputs, stream_ok=True)
    if getattr(args, "bag_out", None):
        from egodist.ros.bagout import check_bag_out

        check_bag_out(args.bag_out)
    if args.video_out:
        check_output(args.video_out, "--video-out", inputs=inputs)
        if args.out and os.path.abspath(args.out) == os.path.abspath(args.video_out):
            raise OutputError(f"--out and --video-out name the same file ({args.out})")


def source_camera(source, spec: str) -> str:
    """With no camera flag: where this source's camera comes from ("bag:/camera/color/camera_info",
    "realsense:SERIAL", "exif"), or CameraError naming the source and the ways to give one. Known
    before the model loads, except a device's intrinsics (a RealSense), checked at its first frame."""
    from egodist.camera.exif import camera_from_exif
    from egodist.camera.profiles import NO_CAMERA_HINT

    inner = getattr(source, "source", None)  # an RGB-D stream's recording or device
    named = getattr(inner, "intrinsics_origin", None)
    intr = getattr(source, "intrinsics", None)
    if intr is not None:  # a bag's CameraInfo (read at open), a TUM sequence's published calibration
        topic = getattr(inner, "info_topic", None)
        return str(named or intr.origin or (f"bag:{topic}" if topic else getattr(source, "name", spec)))
    if inner is not None and type(inner).__name__ == "RealSenseSource":
        return str(named or getattr(inner, "name", "realsense"))  # its intrinsics come with the first frame
    files = getattr(source, "files", None)
    if files:  # an image folder: every photo's own EXIF focal length, or a refusal naming those without
        missing = [str(f) for f in files if camera_from_exif(f) is None]
        if not missing:
            return "exif"
        shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
        raise CameraError(f"{spec}: no camera: {len(missing)} of {len(files)} images have no EXIF focal length "
                          f"({shown}); {NO_CAMERA_HINT}")
    what = ("the recording carries no intrinsics (camera_info)" if inner is not None
            else "a video, camera or stream carries none")
    raise CameraError(f"{spec}: no camera: {what}, and egodist does not guess one; {NO_CAMERA_HINT}")


def _scene_settings(args: argparse.Namespace, *, messages: bool = False):
    """The pipeline's scene settings: a scene for --scene (into the record) and for ROS messages
    (--bag-out; ``messages`` for the node), which need one for positions and groups; None otherwise."""
    from egodist.stream.process import SceneSettings

    in_record = bool(getattr(args, "scene", False))
    if not (in_record or messages or getattr(args, "bag_out", None)):
        return None
    return SceneSettings(camera_height_m=args.camera_height, pitch_deg=getattr(args, "pitch", None),
                         min_score=args.min_score, in_record=in_record)


def _processor(args: argparse.Namespace, source, camera, frames_origin: str | None = None, backend=None,
               scene=None):
    """The run's Pipeline: estimator, tracker and smoother, and ``scene`` (SceneSettings or None). With
    no camera flag the source's own intrinsics (a bag's CameraInfo, a RealSense) are used where it has
    them (``frames_origin`` names them in the records), or each image's EXIF camera (an image folder)."""
    from egodist.estimator import Estimator
    from egodist.pose.movenet import ModelError
    from egodist.stream.process import Pipeline

    tracker = None
    if not args.no_track:
        from egodist.stream.track import PersonTracker, TrackingUnavailable

        try:
            tracker = PersonTracker(frame_rate=getattr(source, "fps", None) or 30.0, lost_s=args.lost_s)
        except TrackingUnavailable as exc:
            _say(f"egodist run: {exc}; going on without ids or smoothing (use --no-track to silence this)")
    try:
        estimator = Estimator(camera, backend or make_backend(args), method=args.method, min_score=args.min_score,
                              pitch_deg=getattr(args, "pitch", None))
    except (ModelError, ValueError) as exc:
        raise _Refused(str(exc)) from None
    from_frames = camera is None and frames_origin != "exif"
    return Pipeline(estimator, tracker, camera_from_frames=from_frames, frames_origin=frames_origin,
                    pitch_from_frames=getattr(args, "pitch", None) is None, scene=scene,
                    keyframes=_args.keyframe_policy(args, live=bool(getattr(source, "live", False))))


class _Outputs:
    """The run's sinks: the JSON Lines log, and the annotated video, live window, bag and web view when
    asked for."""

    def __init__(self, args: argparse.Namespace, log, video, window, bag=None):
        self.args, self.log, self.video, self.window, self.bag = args, log, video, window, bag
        self.web: WebPublisher | None = None
        self.web_server: WebServer | None = None
        self.stats: RunStats | None = None
        self.live = False

    def serve_web(self, sock, source, stats) -> None:
        """Start the web view on the socket bound at the start (OutputError when it cannot serve)."""
        from egodist.web.publisher import WebPublisher
        from egodist.web.server import WebError, serve

        web = self.web = WebPublisher("run", str(getattr(source, "name", self.args.source)))
        self.stats, self.live = stats, bool(getattr(source, "live", False))
        try:
            self.web_server = serve(web, sock)
        except WebError as exc:
            self.web = None
            raise OutputError(str(exc)) from None

    @classmethod
    def open(cls, args: argparse.Namespace, source, inputs: list[str]) -> _Outputs:
        from egodist.output.video import LiveWindow, VideoOut
        from egodist.output.writers import JsonlLog

        log = video = window = bag = None
        try:
            if args.show:  # before the log is opened (and an old one replaced)
                window = LiveWindow()
            log = JsonlLog(args.out, append=args.append, inputs=inputs)
            if args.video_out:
                rate = getattr(source, "fps", None) or 30.0  # a sampled file plays at the sampling rate
                video = VideoOut(args.video_out, min(rate, args.fps) if args.fps and not source.live else rate,
                                 inputs=inputs)
            if getattr(args, "bag_out", None):
                bag = _open_bag(args, source)
        except OutputError:
            cls(args, log, video, window).close(ok=False)
            raise
        return cls(args, log, video, window, bag)

    def sink(self):
        """Every output of one frame: each translates the pipeline's FrameResult (its record, camera and
        scene), none computes anything of its own."""
        from egodist.output.video import draw_frame

        args = self.args

        def write(fr) -> bool:
            rec = fr.record()
            self.log.write(rec)
            if self.bag is not None:
                self.bag.write(fr, fr.camera, fr.scene, rec)
            img = None
            if self.video is not None or self.window is not None:
                img = draw_frame(fr, args.min_score)
                if self.video is not None:
                    self.video.write(img)
            if self.web is not None:
                self.web.publish(rec, (lambda: img) if img is not None else (lambda: draw_frame(fr, args.min_score)),
                                 latency_s=self._last_latency())
            if self.window is not None and img is not None and not self.window.show(img):
                return False
            return True

        return write

    @property
    def web_url(self) -> str | None:
        return None if self.web_server is None else self.web_server.url

    def _last_latency(self) -> float | None:
        """The previous frame's, as the summary measures it: read -> written for a live source; for a file
        (which waits in the queue by design) its processing time."""
        if self.stats is None:
            return None
        values = self.stats.latency_s if self.live else self.stats.service_s
        return values[-1] if values else None

    def close(self, *, ok: bool) -> bool:
        """Close every output (the video is published only when ``ok``); False when one failed (said on stderr)."""
        good = True
        if self.web is not None:  # first: the browsers are told the run ended
            self.web.close()
            if self.web_server is not None:
                self.web_server.close()
        if self.bag is not None:
            try:
                self.bag.close()  # always, also on an interruption: the bag keeps every frame written
            except Exception as exc:  # noqa: BLE001 - rosbags' errors: the bag is said to be unfinished
                _say(f"egodist run: --bag-out {self.args.bag_out}: {exc}")
                good = False
        for o in (self.log, self.window):
            if o is None:
                continue
            try:
                o.close()
            except OutputError as exc:
                _say(f"egodist run: {exc}")
                good = False
        if self.video is not None:
            try:
                self.video.close(ok=ok)
            except OutputError as exc:
                _say(f"egodist run: {exc}")
                good = False
        return good


class _Progress:
    """The progress bar on stderr (only on a terminal); a counter when the length is unknown."""

    def __init__(self, source):
        from tqdm import tqdm

        # total None (a live source, a file of unknown length): a counter without a bar
        self.bar = tqdm(total=getattr(source, "total", None), unit="frame", file=sys.stderr, desc="run",
                        dynamic_ncols=True, disable=None)  # None: only on a terminal, not in a launcher's log

    def update(self, stats, fr) -> None:
        self.bar.update(1)
        if stats.frames % 10 == 1:
            self.bar.set_postfix(people=len(fr.result.people), dropped=stats.dropped, refresh=False)

    def write(self, msg: str) -> None:
        self.bar.write(msg, file=sys.stderr)

    def close(self) -> None:
        self.bar.close()


def _summary(stats, source, outputs: _Outputs, video_out: str | None) -> None:
    # Files wait in the queue by design (backpressure), so their latency is the processing time.
    which = "latency" if source.live else "service"
    p50, p95 = stats.percentile_ms(50, which), stats.percentile_ms(95, which)
    lat = f", latency p50 {p50:.0f} ms p95 {p95:.0f} ms" if p50 is not None else ""
    _say(f"egodist run: {stats.frames} frames, {stats.people} person detections ({stats.with_distance} with a "
         f"distance), {stats.dropped} dropped, {stats.events} source events, {stats.fps:.1f} fps{lat}"
         + (" (interrupted)" if stats.interrupted else ""))
    if video_out and outputs.video is not None and outputs.video.frames:
        _say(f"egodist run: annotated video: {video_out} ({outputs.video.frames} frames)")


def _exit_status(stats) -> int:
    from egodist.errors import EXIT_INTERRUPTED, EXIT_OK

    if stats.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_SOME_FAILED if stats.error else EXIT_OK


def source_inputs(source, spec) -> list[str]:
    """The files a source reads, which no output may overwrite: an image folder's images, else the
    source itself when it is a file or folder (a video, a bag)."""
    files = getattr(source, "files", None)
    if files:
        return [str(f) for f in files]
    path = getattr(source, "path", None) or spec
    return [str(path)] if isinstance(path, (str, os.PathLike)) and os.path.exists(path) else []


def _close(source) -> None:
    close = getattr(source, "close", None)
    if close:
        close()


def _install_stop_handlers(stop: threading.Event):
    """First Ctrl-C / SIGTERM: finish the current frame and close outputs. Second Ctrl-C: interrupt now."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def handler(signum, _frame):
        if stop.is_set() and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.set()

    for s in old:
        signal.signal(s, handler)

    def restore():
        for s, h in old.items():
            signal.signal(s, h)

    return restore


def _open_bag(args: argparse.Namespace, source):
    from egodist.ros.bagout import BagOut
    from egodist.ros.convert import PeopleFrame
    from egodist.sources.rgbd.bag import BagSource

    inner = getattr(source, "source", None)
    people = (PeopleFrame(args.people_frame, args.camera_height, scene_pitch_deg(args.pitch))
              if args.people_frame else None)
    return BagOut(args.bag_out, people_frame=people, camera_frame_id=args.camera_frame,
                  source_bag=inner if isinstance(inner, BagSource) else None)
