"""``egodist run``: tracked, smoothed per-person distances from a video, image folder, camera or stream."""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING

from egodist.batch.one_source import ModelRefused as _Refused
from egodist.batch.one_source import build_pipeline, open_source, silence_opencv, source_camera, source_inputs
from egodist.batch.one_source import close_source as _close
from egodist.batch.one_source import exit_status as _exit_status
from egodist.batch.one_source import stream_until_stopped as _stream_until_stopped
from egodist.camera import CameraError
from egodist.camera.extrinsics import scene_pitch_deg
from egodist.cli import _args
from egodist.cli._args import add_camera_arguments, add_pose_arguments, add_scene_arguments, add_tf_arguments, path_arg
from egodist.cli._run_settings import pipeline_settings_from_args, source_settings_from_args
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
    p.add_argument("source", metavar="SOURCE", nargs="+", type=path_arg,
                   help="video file, image folder, camera index (0, 1, ...), stream URL (rtsp://, http://...), or an "
                        "RGB-D source of 'egodist collect' (ROS bag, TUM RGB-D or color/+depth/ folder, realsense, "
                        "openni2): then the depth sensor's reading at each torso point is logged beside the estimate; "
                        "several recorded SOURCEs make a batch (one log, sources in order; --jobs, --ray, --resume)")
    add_camera_arguments(p)
    add_pose_arguments(p)
    o = p.add_argument_group("outputs")
    o.add_argument("--out", type=path_arg, metavar="FILE",
                   help="JSON Lines log, one object per frame, flushed per frame (default: stdout)")
    o.add_argument("--append", action="store_true", help="append to --out instead of replacing it")
    o.add_argument("--video-out", type=path_arg, metavar="FILE.mp4", help="annotated video (mp4v), finalised on exit")
    o.add_argument("--bag-out", type=path_arg, metavar="DIR",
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

            return run_batch(args)
        args.source = args.source[0]
    return run_one(args)


def run_one(args: argparse.Namespace) -> int:
    """One SOURCE, with every output the flags ask for (a batch's sources: egodist.batch.one_source)."""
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
        return _run_one(args, web_sock)
    finally:
        if web_sock is not None:
            web_sock.close()


def _run_one(args: argparse.Namespace, web_sock) -> int:
    from egodist.errors import EXIT_USAGE
    from egodist.sources.base import SourceError
    from egodist.stream.runner import RunStats

    if not args.verbose:
        silence_opencv()
    settings = source_settings_from_args(args)
    if settings.refusal is not None:
        return _fail(settings.refusal, EXIT_USAGE)
    try:
        source = open_source(args.source, settings)
    except SourceError as exc:
        return _fail(exc, EXIT_USAGE)
    inputs = source_inputs(source, args.source)
    try:  # every output is checked before the model loads: a refusal costs nothing and writes nothing
        frames_origin = None if settings.pipeline.camera is not None else source_camera(source, args.source)
        _check_outputs(args, inputs)
        processor = build_pipeline(settings.pipeline, source, frames_origin)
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
    stats, status = None, None
    try:
        stats, status = _stream_until_stopped(source, processor, [outputs.sink()], queue=args.queue,
                                              max_frames=args.max_frames, stats=live_stats,
                                              report=progress.write if progress is not None else _say,
                                              progress=progress.update if progress is not None else None)
    finally:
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


def _say(msg: str) -> None:
    print(msg, file=sys.stderr)


def _fail(msg: object, status: int) -> int:
    _say(f"egodist run: {msg}")
    return status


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


def _processor(args: argparse.Namespace, source, camera, frames_origin: str | None = None, backend=None,
               scene=None):
    """The run's Pipeline from the flags (egodist.batch.one_source.build_pipeline); ``scene``: SceneSettings or None."""
    return build_pipeline(pipeline_settings_from_args(args, camera, scene=scene), source, frames_origin, backend)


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


def _open_bag(args: argparse.Namespace, source):
    from egodist.ros.bagout import BagOut
    from egodist.ros.convert import PeopleFrame
    from egodist.sources.rgbd.bag import BagSource

    inner = getattr(source, "source", None)
    people = (PeopleFrame(args.people_frame, args.camera_height, scene_pitch_deg(args.pitch))
              if args.people_frame else None)
    return BagOut(args.bag_out, people_frame=people, camera_frame_id=args.camera_frame,
                  source_bag=inner if isinstance(inner, BagSource) else None)
