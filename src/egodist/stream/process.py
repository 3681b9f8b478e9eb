"""The per-frame pipeline: pose -> distance -> tracking -> smoothing -> the scene, and its JSON Lines record.

``Pipeline`` (``StreamProcessor`` is its old name) is what ``egodist run``, ``egodist ros`` and the benchmarks
call per frame (``process``), and ``egodist estimate`` and ``scene`` and their batch workers per still image
(``process_still``: no tracking, the scene of that image alone). It resolves the frame's camera and pitch once
(the estimator's one precedence, egodist.estimator.Estimator.camera_for: the user's camera, else the source's
for this frame, else EXIF, else refusal; the pitch by egodist.camera.extrinsics.camera_pitch_deg), measures
each person once (PersonDistance: undistorted keypoints, cues, distance, the torso's ray), tracks and smooths
them, and with ``SceneSettings`` builds the frame's scene from the smoothed people. ``FrameResult`` carries
all of it (``camera``, ``scene``); its ``record()`` writes it, and the outputs only translate it.

The record is ``ImageResult.to_dict()`` (schema egodist.estimate/1, raw per-frame values untouched)
plus: ``frame``, ``timestamp_s``, ``source_time_s`` (the source's own clock: media position, capture
or file time in epoch seconds, message stamp), ``track_ids`` (per person, null when untracked), per person
``track_id``, ``smoothed`` {depth_m, depth_sd_m, interval68_m, interval95_m, rate_mps, updates,
since_update_s} and ``tracked_s`` (seconds since the track id was first given), ``sensor_depth_m``
{pixel, patch} (RGB-D sources with depth: the depth image at the torso point),
``lost_tracks`` (tracks not seen in this frame: predicted only, intervals
widening), ``events`` (skipped frames, reconnects) and ``dropped`` (frames a live source dropped
since the previous record because processing fell behind). See docs/stream.md.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from egodist.camera import CameraError, CameraModel
from egodist.camera.extrinsics import scene_pitch_deg
from egodist.estimator import Estimator
from egodist.pose.base import Pose, PoseBackend
from egodist.results import ImageResult, PersonDistance, rounded
from egodist.sources.base import Frame, Intrinsics
from egodist.sources.images import to_bgr8
from egodist.sources.rgbd.depth import depth_at
from egodist.stream.flow import carry, to_gray
from egodist.stream.keyframes import KeyFrames
from egodist.stream.smooth import DepthSmoother, Observation, Smoothed


@dataclass(frozen=True)
class SceneSettings:
    """How the pipeline places each frame's people on the floor (egodist.scene)."""

    camera_height_m: float | None = None
    pitch_deg: float | None = None  # the user's --pitch; None: the frame camera's (extrinsics.scene_pitch_deg)
    min_score: float = 0.2
    in_record: bool = True  # into the JSON Lines record (run --scene); False: for the other outputs only


@dataclass
class FrameResult:
    """What one frame gave: the raw result, ids and smoothed states, the camera it was measured with,
    its scene (with SceneSettings), and timings (s)."""

    frame: Frame
    result: ImageResult
    track_ids: list[int | None]
    smoothed: dict[int, Smoothed]
    lost: list[int] = field(default_factory=list)
    dropped: int = 0
    pose_s: float = 0.0
    total_s: float = 0.0
    tracked_s: dict[int, float] = field(default_factory=dict)  # track id -> seconds since its first frame
    camera: CameraModel | None = None
    scene: Any = None  # egodist.scene.Scene
    scene_in_record: bool = False
    key_frame: bool | None = None  # with key frames (egodist.stream.keyframes): did the pose model run
    key_reason: str | None = None  # why (schedule, flow lost, ...) or "carried"

    def record(self) -> dict:
        rec = self.result.to_dict()
        if self.scene is not None and self.scene_in_record:
            rec["scene"] = self.scene.to_dict()
        rec["frame"] = self.frame.index
        rec["timestamp_s"] = round(self.frame.timestamp_s, 4)
        st = self.frame.source_time_s
        rec["source_time_s"] = round(float(st), 4) if st is not None and np.isfinite(st) else None
        rec["track_ids"] = self.track_ids
        for pd, tid in zip(rec["people"], self.track_ids, strict=True):
            pd["track_id"] = tid
            pd["smoothed"] = self.smoothed[tid].to_dict() if tid is not None and tid in self.smoothed else None
            pd["tracked_s"] = round(self.tracked_s[tid], 3) if tid is not None and tid in self.tracked_s else None
        depth = self.frame.depth_m
        if depth is not None:  # an RGB-D source: the sensor's reading at each torso point, beside the estimate
            for pd, p in zip(rec["people"], self.result.people, strict=True):
                pixel, patch = depth_at(depth, *p.torso_xy) if p.torso_xy else (None, None)
                pd["sensor_depth_m"] = {"pixel": rounded(pixel, 3), "patch": rounded(patch, 3)}
        rec["lost_tracks"] = [{"track_id": tid, "smoothed": self.smoothed[tid].to_dict()} for tid in self.lost]
        pose = self.frame.camera_pose
        if pose is not None:  # where the camera pointed (TF): the pitch the distances used, when none was given
            rec["camera_pose"] = pose.to_dict()
        rec["events"] = list(self.frame.events)
        rec["dropped"] = self.dropped
        if self.key_frame is not None:  # only with key frames: the records of every-frame runs are as before
            rec["key_frame"] = self.key_frame
            rec["key_reason"] = self.key_reason
        return rec

    def display_people(self) -> list[PersonDistance]:
        """People with the smoothed distance in place of the raw one (for drawing), coloured by track."""
        out = []
        for p, tid in zip(self.result.people, self.track_ids, strict=True):
            s = self.smoothed.get(tid) if tid is not None else None
            if tid is not None and s is not None:
                p = dataclasses.replace(p, index=tid, depth_m=s.depth_m, interval68_m=s.interval68_m,
                                        interval95_m=s.interval95_m)
            out.append(p)
        return out

    def build_scene(self, camera: CameraModel, *, camera_height_m: float | None = None, pitch_deg: float = 0.0,
                    min_score: float = 0.2, groups=None):
        """The frame's social scene from the smoothed distances, people named by track id (a person not
        yet tracked, on their first frame, gets the negative id -1 - index). ``groups``: the stream's
        ``egodist.scene.SceneGroups`` (groups held over frames with stable ids); None: this frame alone.
        With no ``camera_height_m``, the frame's TF camera pose gives it, when it has one."""
        from egodist.scene import scene_from_people

        ids = [tid if tid is not None else -1 - p.index
               for p, tid in zip(self.result.people, self.track_ids, strict=True)]
        pose = self.frame.camera_pose
        if camera_height_m is None and pose is not None and pose.height_m > 0:
            camera_height_m = pose.height_m  # the camera's height above the base frame (REP 105: the floor)
        return scene_from_people(self.display_people(), camera, camera_height_m=camera_height_m,
                                 pitch_deg=pitch_deg, ids=ids, min_score=min_score, groups=groups,
                                 timestamp_s=self.frame.timestamp_s)


@dataclass(frozen=True)
class Detected:
    """What the pose model found in a frame (Pipeline.detect), and how long it took (s)."""

    frame: Frame  # as the model saw it (8-bit BGR)
    poses: list[Pose]
    pose_s: float


def _as_bgr8(frame: Frame) -> Frame:
    img = frame.image_bgr
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        # a plugged-in source's grey, 16-bit or BGRA frames
        return dataclasses.replace(frame, image_bgr=to_bgr8(img))
    return frame


class Pipeline:
    """Stateful per-stream pipeline. ``tracker`` None = no ids and no smoothing (raw values only).

    Args:
        estimator: an Estimator (camera, pose backend, method).
        tracker: a PersonTracker or None.
        smoother: a DepthSmoother (default one is made when a tracker is given).
        camera_from_frames: measure with each frame's ``intrinsics`` when it has them (an RGB-D
            recording's CameraInfo, a RealSense), in place of the estimator's camera: for a run
            given no camera. Frames without intrinsics keep the camera in use; a frame without them
            before any camera is known is refused (CameraError): egodist never guesses a camera.
        frames_origin: what the records say the frames' camera is ("bag:/camera/color/camera_info").
        pitch_from_frames: measure with each frame's ``camera_pose`` pitch (a bag's or the ROS node's
            TF) when it has one: for a run given no pitch. A frame without one keeps the last.
        scene: build each frame's scene (SceneSettings), its groups held over the stream; None: no scene.
        keyframes: run the pose model on key frames only and carry the keypoints between them by
            optical flow (egodist.stream.keyframes.KeyFrames); None: the model on every frame.
        models: instances of the estimator's pose model that ``detect`` may run at once, on successive
            frames (a file's run: BackendSpec.one_thread_models); default: the estimator's own alone.
    """

    def __init__(self, estimator: Estimator, tracker=None, smoother: DepthSmoother | None = None, *,
                 camera_from_frames: bool = False, frames_origin: str | None = None,
                 pitch_from_frames: bool = False, scene: SceneSettings | None = None,
                 keyframes: KeyFrames | None = None, models: Sequence[PoseBackend] | None = None):
        self.estimator = estimator
        self.models: tuple[PoseBackend, ...] = tuple(models) if models else (estimator.backend,)
        self.keyframes = keyframes if keyframes is not None and keyframes.active else None
        self._prev_gray: np.ndarray | None = None
        self._prev_poses: list[Pose] = []
        self.scene_settings = scene
        self.groups = None
        if scene is not None:
            from egodist.scene import SceneGroups

            self.groups = SceneGroups()  # the stream's groups: held over frames, stable group ids
        self.tracker = tracker
        self.camera_from_frames = camera_from_frames
        self.pitch_from_frames = pitch_from_frames
        self._source_pitch: float | None = None
        self._source_camera: CameraModel | None = None
        self.frames_origin = frames_origin
        self._intrinsics: Intrinsics | None = None
        self._first_seen: dict[int, float] = {}  # track id -> timestamp of its first frame, while the tracker keeps it
        if smoother is None and tracker is not None:
            from egodist.distance.methods import SYSTEMATIC_LOG_SD

            smoother = DepthSmoother(systematic_log_sd=SYSTEMATIC_LOG_SD[estimator.method])
        self.smoother = smoother

    def detect(self, frame: Frame, model: PoseBackend | None = None) -> Detected:
        """The pose model on one frame: the first stage of ``process``, for a runner that runs it ahead in
        its own thread (egodist.stream.runner). Only with the model on every frame (no key frames): its
        poses then depend on the frame alone, not on the frames before. ``model``: one of ``models``
        (default the estimator's)."""
        if self.keyframes is not None:
            raise ValueError("with key frames the pose model's input depends on the frames before: use process()")
        t0 = time.perf_counter()
        frame = _as_bgr8(frame)
        poses = (model if model is not None else self.estimator.backend)(frame.image_bgr)
        return Detected(frame, poses, time.perf_counter() - t0)

    def process(self, frame: Frame, dropped: int = 0, detected: Detected | None = None) -> FrameResult:
        """The frame's FrameResult; ``detected``: its poses from ``detect`` (the model run already)."""
        t0 = time.perf_counter()
        frame = detected.frame if detected is not None else _as_bgr8(frame)
        img = frame.image_bgr
        if self.camera_from_frames and frame.intrinsics is not None and frame.intrinsics != self._intrinsics:
            # The source's camera (a bag's or the node's camera_info): the latest holds until the next.
            self._source_camera = frame.intrinsics.to_camera(self.frames_origin)
            self._intrinsics = frame.intrinsics
        elif self.camera_from_frames and self._source_camera is None and self.estimator.camera is None:
            from egodist.camera.profiles import NO_CAMERA_HINT

            raise CameraError(f"{frame.name}: no camera: the source gave no intrinsics with this frame, and egodist "
                              f"does not guess one; {NO_CAMERA_HINT}")
        if self.pitch_from_frames and frame.camera_pose is not None:
            self._source_pitch = frame.camera_pose.pitch_deg  # the latest the source gave holds until the next
        h, w = img.shape[:2]
        kf, c0 = self.keyframes, time.process_time()
        if detected is not None:
            poses, key, why, pose_s = detected.poses, None, None, detected.pose_s
        else:
            poses, key, why = self._poses(frame, img)
            pose_s = time.perf_counter() - t0
        result = self.estimator.estimate_poses(poses, w, h, frame.name, source_camera=self._source_camera,
                                               source_pitch_deg=self._source_pitch)
        result.backend = self.estimator.backend.name
        fr = self.track(frame, result)
        fr.key_frame, fr.key_reason = key, why
        fr.camera = result.camera  # resolved once, by estimate_poses
        settings = self.scene_settings
        if settings is not None and fr.camera is not None:
            fr.scene = fr.build_scene(fr.camera, camera_height_m=settings.camera_height_m,
                                      pitch_deg=scene_pitch_deg(settings.pitch_deg, fr.camera),
                                      min_score=settings.min_score, groups=self.groups)
            fr.scene_in_record = settings.in_record
        total_s = time.perf_counter() - t0 + (detected.pose_s if detected is not None else 0.0)
        fr.dropped, fr.pose_s, fr.total_s = dropped, pose_s, total_s
        if kf is not None and not key:
            kf.timed_carry(time.process_time() - c0)
        return fr

    def process_still(self, image_path: str | None, keypoints_path: str | None = None, *,
                      image_size: tuple[int, int] | None = None) -> tuple[ImageResult, np.ndarray | None, Any]:
        """One still image (or its OpenPose keypoint file), as ``egodist estimate`` and ``scene`` and their
        batch workers take it: (result, the BGR image or None, the image's scene or None). The estimator
        resolves the camera and measures each person once (Estimator.estimate_many); with SceneSettings the
        scene is built here, people named by their index, this image alone (no tracks, no groups held
        over time), and put in ``result.extra["scene"]``. A bad input never raises: its result carries
        the error, named after the input."""
        from egodist.errors import OutputError
        from egodist.scene import scene_from_people

        result, image = next(self.estimator.estimate_many([(image_path, keypoints_path)], image_size=image_size))
        settings = self.scene_settings
        if settings is None or result.error:
            return result, image, None
        try:
            if result.camera is None:
                raise ValueError(f"{result.path}: the result has no camera")
            scene = scene_from_people(result.people, result.camera, camera_height_m=settings.camera_height_m,
                                      pitch_deg=scene_pitch_deg(settings.pitch_deg, result.camera),
                                      min_score=settings.min_score)
        except (CameraError, ValueError) as exc:
            result.error = f"{result.path}: {exc}"
            return result, image, None
        except (KeyboardInterrupt, OutputError, MemoryError):
            raise
        except Exception as exc:  # a bug met on this input: named, and the batch goes on
            name = str(result.path)
            return ImageResult(name, None, None, error=f"{name}: internal error: {type(exc).__name__}: {exc}"), \
                image, None
        result.extra["scene"] = scene.to_dict()
        return result, image, scene

    def _poses(self, frame: Frame, img: np.ndarray) -> tuple[list[Pose], bool | None, str | None]:
        """(poses, key frame?, why): the model's, or with key frames between them the last ones carried
        by optical flow (no flow while the schedule takes every frame)."""
        kf = self.keyframes
        if kf is None:
            return self.estimator.backend(img), None, None
        kf.observe_frame(frame.timestamp_s)
        gray = to_gray(img)
        carried = None
        if kf.interval_s() > 0 and self._prev_gray is not None and self._prev_gray.shape == gray.shape:
            carried = carry(self._prev_gray, gray, self._prev_poses, self.estimator.min_score)
        self._prev_gray = gray
        key, why = kf.is_key(frame.timestamp_s, carried)
        if not key and carried is not None:
            poses = [c.pose for c in carried if c.kept > 0]
        else:
            m0, c1 = time.perf_counter(), time.process_time()
            poses = self.estimator.backend(img)
            kf.timed_model(time.perf_counter() - m0, time.process_time() - c1)
            kf.last_key_s = frame.timestamp_s
        self._prev_poses = poses
        return poses, key, why

    def track(self, frame: Frame, result: ImageResult) -> FrameResult:
        """Ids and smoothing for a result already computed (also used to replay recorded detections)."""
        people = result.people
        if self.tracker is None or self.smoother is None:
            return FrameResult(frame, result, [None] * len(people), {})
        ids = self.tracker.update([p.box for p in people], [p.score for p in people], frame.timestamp_s)
        observed: dict[int, Observation | tuple[float, float | None] | None] = {}
        for p, tid in zip(people, ids, strict=True):
            if tid is None:
                continue
            observed[tid] = None if p.depth_m is None else \
                Observation.of(p.depth_m, p.depth_sd_m, p.interval68_m, p.systematic_log_sd)
        alive = self.tracker.alive()
        smoothed = self.smoother.step(frame.timestamp_s, observed, alive)
        lost = sorted(t for t in smoothed if t not in observed)
        t = frame.timestamp_s
        for tid in ids:
            if tid is not None:
                self._first_seen.setdefault(tid, t)
        for tid in [k for k in self._first_seen if k not in alive and k not in observed]:
            del self._first_seen[tid]  # the tracker forgot it: memory stays flat on endless streams
        tracked = {tid: t - self._first_seen[tid] for tid in ids if tid is not None}
        return FrameResult(frame, result, ids, smoothed, lost, tracked_s=tracked)

    @property
    def state_size(self) -> dict[str, int]:
        """Sizes of everything that grows with the stream (for memory checks)."""
        return {"tracklets": self.tracker.size if self.tracker else 0,
                "filters": len(self.smoother.filters) if self.smoother else 0, "first_seen": len(self._first_seen)}


StreamProcessor = Pipeline  # the name before issue 24
