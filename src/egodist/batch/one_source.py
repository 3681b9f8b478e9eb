"""One recorded source run into its JSON Lines log, as ``egodist run SOURCE --out FILE --quiet`` runs it:
the unit of work of a batch of sources (``SourceWorker``: this process, a pool worker or a Ray task).
The pieces that ``egodist run`` shares with it (the source opened, its camera and input files, the
Pipeline built from PipelineSettings, the stop handlers, the exit status) are here too."""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING

from egodist.batch.settings import PipelineSettings, SourceSettings
from egodist.batch.sources import SourceDone, SourceJob, count_lines
from egodist.camera import CameraError
from egodist.errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_SOME_FAILED, EXIT_USAGE, OutputError

if TYPE_CHECKING:
    from egodist.pose.base import PoseBackend


class ModelRefused(Exception):
    """A run that cannot start (no pose model, unknown method): a usage error, said on stderr."""


def _say(msg: str) -> None:
    print(msg, file=sys.stderr)


def _fail(msg: object, status: int) -> int:
    _say(f"egodist run: {msg}")
    return status


def silence_opencv() -> None:
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own lines (read when a capture opens)


def open_source(spec: str, settings: SourceSettings):
    """The source ``spec`` names, opened (SourceError when it cannot be)."""
    from egodist.sources.open import open_source as open_spec

    source = open_spec(spec, sample_fps=settings.sample_fps, folder_fps=settings.folder_fps,
                       open_timeout_s=settings.open_timeout_s, read_timeout_s=settings.read_timeout_s,
                       give_up_s=settings.give_up_s, base_frame=settings.base_frame)
    if source.live and settings.sample_fps:
        _say("egodist run: --fps samples files; a live source is processed as fast as it can be "
             "(older frames dropped)")
    return source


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


def source_inputs(source, spec) -> list[str]:
    """The files a source reads, which no output may overwrite: an image folder's images, else the
    source itself when it is a file or folder (a video, a bag)."""
    files = getattr(source, "files", None)
    if files:
        return [str(f) for f in files]
    path = getattr(source, "path", None) or spec
    return [str(path)] if isinstance(path, (str, os.PathLike)) and os.path.exists(path) else []


def close_source(source) -> None:
    close = getattr(source, "close", None)
    if close:
        close()


def keyframe_policy(settings: PipelineSettings, live: bool):
    """The key-frame policy, or None (the model on every frame: files, --every-frame, or neither
    a rate nor a CPU share on a source that waits for the model)."""
    from egodist.stream.keyframes import KeyFrames

    auto = live and not settings.every_frame
    if settings.pose_rate_hz is None and settings.cpu_fraction is None and not auto:
        return None
    return KeyFrames(pose_rate_hz=settings.pose_rate_hz, cpu_fraction=settings.cpu_fraction, auto=auto)


def pose_models(settings: PipelineSettings, live: bool) -> tuple[PoseBackend, ...]:
    """The pose model instances a run's pipeline uses (loaded now, or the process's already loaded ones;
    ModelError or ValueError when they cannot be): on a recording with the model on every frame, its
    threads as one-thread models on successive frames at once (more frames a second than one model with
    all the threads; the same poses); else the one model."""
    if not live and keyframe_policy(settings, live=False) is None:
        return settings.backend.one_thread_models()
    return (settings.backend.build(),)


def build_pipeline(settings: PipelineSettings, source, frames_origin: str | None = None, backend=None):
    """The run's Pipeline: estimator, tracker and smoother, and the scene settings. With no camera the
    source's own intrinsics (a bag's CameraInfo, a RealSense) are used where it has them
    (``frames_origin`` names them in the records), or each image's EXIF camera (an image folder).
    ``backend``: a pose model already loaded, else the settings' are loaded (``pose_models``; ModelRefused
    when they cannot be)."""
    from egodist.estimator import Estimator
    from egodist.pose.movenet import ModelError
    from egodist.stream.process import Pipeline

    tracker = None
    if settings.track:
        from egodist.stream.track import PersonTracker, TrackingUnavailable

        try:
            tracker = PersonTracker(frame_rate=getattr(source, "fps", None) or 30.0, lost_s=settings.lost_s)
        except TrackingUnavailable as exc:
            _say(f"egodist run: {exc}; going on without ids or smoothing (use --no-track to silence this)")
    live = bool(getattr(source, "live", False))
    keyframes = keyframe_policy(settings, live=live)
    try:
        models = (backend,) if backend is not None else pose_models(settings, live)
        estimator = Estimator(settings.camera, models[0], method=settings.method, min_score=settings.min_score,
                              pitch_deg=settings.pitch_deg)
    except (ModelError, ValueError) as exc:
        raise ModelRefused(str(exc)) from None
    from_frames = settings.camera is None and frames_origin != "exif"
    return Pipeline(estimator, tracker, camera_from_frames=from_frames, frames_origin=frames_origin,
                    pitch_from_frames=settings.pitch_deg is None, scene=settings.scene, keyframes=keyframes,
                    models=models)


def install_stop_handlers(stop: threading.Event) -> Callable[[], None]:
    """First Ctrl-C / SIGTERM: finish the current frame and close outputs. Second Ctrl-C: interrupt now.
    Returns the function that puts the previous handlers back."""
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


def stream_until_stopped(source, processor, sinks, *, queue: int | None, max_frames: int | None, report,
                         stats, progress=None):
    """``run_stream`` with Ctrl-C and SIGTERM setting its stop (the handlers restored after), the queue
    sized for key frames when ``queue`` is None, and the errors a run ends on turned into exit statuses
    said on stderr: (RunStats, None), or (None, status) when an output failed (1) or the camera does not
    fit the source's frames (2, e.g. a profile for 640x480 on a 16:9 video: known at the first frame)."""
    from egodist.stream.runner import run_stream

    stop = threading.Event()
    restore = install_stop_handlers(stop)
    try:
        size = queue or (4 if processor.keyframes is not None else 2)
        return run_stream(source, processor, sinks, stop=stop, queue_size=size, report=report,
                          max_frames=max_frames, stats=stats, progress=progress), None
    except OutputError as exc:
        return None, _fail(exc, EXIT_SOME_FAILED)
    except CameraError as exc:
        return None, _fail(f"{source.name}: {exc}", EXIT_USAGE)
    finally:
        restore()


def exit_status(stats) -> int:
    """A run's exit status from its RunStats: 130 interrupted, 1 ended by a source error, else 0."""
    if stats.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_SOME_FAILED if stats.error else EXIT_OK


def run_source(spec: str, out: str, settings: SourceSettings, backend=None) -> int:
    """Source ``spec`` into the JSON Lines log ``out`` (replaced), with the pose model ``backend`` (else
    the settings' is loaded); returns the exit status one ``egodist run SOURCE --out OUT --quiet`` gives,
    having said on stderr what it says."""
    from egodist.output.writers import JsonlLog
    from egodist.safe_output import check_output
    from egodist.sources.base import SourceError
    from egodist.stream.runner import RunStats

    if not settings.verbose:
        silence_opencv()
    if settings.refusal is not None:
        return _fail(settings.refusal, EXIT_USAGE)
    try:
        source = open_source(spec, settings)
    except SourceError as exc:
        return _fail(exc, EXIT_USAGE)
    inputs = source_inputs(source, spec)
    log = None
    try:  # every output is checked before the model loads: a refusal costs nothing and writes nothing
        frames_origin = None if settings.pipeline.camera is not None else source_camera(source, spec)
        if out and out != "-":
            check_output(out, "--out", inputs=inputs, stream_ok=True)
        processor = build_pipeline(settings.pipeline, source, frames_origin, backend)
        log = JsonlLog(out, append=False, inputs=inputs)
    except (OutputError, ModelRefused, CameraError) as exc:
        close_source(source)
        return _fail(exc, EXIT_USAGE)

    def write(fr) -> bool:
        log.write(fr.record())
        return True

    stats, status = None, None
    try:
        stats, status = stream_until_stopped(source, processor, [write], queue=settings.queue,
                                             max_frames=settings.max_frames, report=_say, stats=RunStats())
    finally:
        try:
            log.close()
        except OutputError as exc:
            _say(f"egodist run: {exc}")
            status = status or EXIT_SOME_FAILED
    if stats is None:
        return status if status is not None else EXIT_SOME_FAILED
    if status is not None:
        return status
    return exit_status(stats)


class SourceWorker:
    """Runs sources one after the other with one model (a pool worker, a Ray task, or this process)."""

    def __init__(self, settings: SourceSettings, backend=None):
        """``backend``: a pose model already loaded; None: each source's pipeline loads the settings'
        (once in a process: egodist.pose.spec.shared_model), as one-thread models on a file's frames."""
        self.settings = settings
        self.backend = backend

    def process(self, job: SourceJob) -> SourceDone:
        try:
            status = run_source(job.source, job.part, self.settings, self.backend)
        except KeyboardInterrupt:
            status = EXIT_INTERRUPTED
        return SourceDone(job.index, status, count_lines(job.part))
