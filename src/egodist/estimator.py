"""Image -> poses -> distance: the estimator, ``egodist.estimate`` and the image loop's per-input work
(``Estimator.estimate_many``).

The distance methods (egodist.distance) return depth on the depth sensor's scale; the camera
profile's alignment (true = scale * depth + offset, held by its Equation (1):
egodist.distance.equation1) is applied here, once, for every method.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np

from egodist.camera import Camera, CameraError, CameraModel
from egodist.camera.exif import camera_from_exif
from egodist.camera.extrinsics import camera_pitch_deg
from egodist.camera.profiles import no_camera_message
from egodist.camera.undistort import distort_points
from egodist.distance.equation1 import Alignment, Equation1, equation1_of
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.measure import DEFAULT_MIN_SCORE
from egodist.distance.methods import DEFAULT_METHOD, METHODS, Method, check_method
from egodist.distance.profiles import CameraSpec, Profile, resolve_camera
from egodist.errors import OutputError
from egodist.pose.base import Pose, PoseBackend
from egodist.pose.openpose import OpenPoseError, read_openpose_json
from egodist.pose.undistort import undistort_pose
from egodist.results import ImageResult, PersonDistance
from egodist.sources.images import ImageError, read_image, to_bgr8

# One input of ``estimate_many``: an image, an OpenPose keypoint file, or both (the image gives the size).
Job = tuple["str | os.PathLike[str] | None", "str | os.PathLike[str] | None"]

# A depth outside this range comes from degenerate keypoints (points on top of each other, or at
# absurd coordinates), not from a person: it is reported as no distance, with the reason.
MIN_DEPTH_M = 0.05
MAX_DEPTH_M = 1000.0


def aligned(est: DistanceEstimate, alignment: Alignment) -> DistanceEstimate:
    """The estimate on the true-distance scale. The map is increasing, so each interval maps end
    to end and the SD scales with it."""
    if est.depth_m is None or alignment.identity:
        return est
    iv = lambda v: None if v is None else (alignment.apply(v[0]), alignment.apply(v[1]))  # noqa: E731
    return replace(est, depth_m=alignment.apply(est.depth_m),
                   depth_sd_m=None if est.depth_sd_m is None else est.depth_sd_m * alignment.scale,
                   interval68_m=iv(est.interval68_m), interval95_m=iv(est.interval95_m))


def people_from_poses(
    poses: list[Pose],
    camera: CameraModel | Profile,
    *,
    method: Method = DEFAULT_METHOD,
    min_score: float = DEFAULT_MIN_SCORE,
    equation1: Equation1 | None = None,
) -> list[PersonDistance]:
    """Distances for poses already found in an image of the camera's size.

    ``equation1``: Equation (1) at that size (its alignment applies to every method); None: a
    Profile's own, else k = fx * L from the camera.

    With lens distortion on the camera the keypoints are undistorted first (egodist.camera.undistort):
    D_et, the cues, depth, range and bearing are measured on the undistorted points, while the record
    keeps the pose, box, ear and torso point in the captured image's pixels (for drawing)."""
    fn = METHODS[check_method(method)]
    if isinstance(camera, Profile):
        if equation1 is None:
            equation1 = camera.equation1
        camera = camera.camera
    if equation1 is None:
        equation1 = Equation1.of_camera(camera)  # None without fx: the paper's cue refuses it by name
    alignment = Alignment() if equation1 is None else equation1.alignment
    people = []
    for i, pose in enumerate(poses):
        measured = undistort_pose(pose, camera)  # the pose itself without distortion
        with np.errstate(all="ignore"):  # degenerate keypoints: checked below, not warned about
            est = aligned(fn(measured, camera, min_score, equation1=equation1), alignment)
            p = PersonDistance(
                index=i, box=pose.box, score=pose.score, pose=pose, pose_undistorted=measured, method=method,
                ear_side=est.ear_side, ear_xy=est.ear_xy, torso_xy=est.torso_xy, torso_source=est.torso_source,
                d_et_px=est.d_et_px, depth_m=est.depth_m, depth_sd_m=est.depth_sd_m,
                interval68_m=est.interval68_m, interval95_m=est.interval95_m, reason=est.reason,
                cues=list(est.cues), systematic_log_sd=est.systematic_log_sd, posture=est.posture,
                posture_evidence=est.posture_evidence,
            )
            _check_numbers(p)
            if p.depth_m is not None and p.torso_xy is not None:
                u, v = p.torso_xy  # undistorted here: the ray, range and bearing are measured on it
                p.torso_ray = camera.back_project(1.0, u, v)
                p.range_m = camera.range_m(p.depth_m, u, v)
                p.bearing_deg = camera.bearing_deg(u)
                if not (p.range_m is not None and _finite(p.range_m) and p.range_m <= MAX_DEPTH_M
                        and _finite(p.bearing_deg)):
                    p.range_m = p.bearing_deg = None  # a torso point far outside the image
            if measured is not pose:  # the ear and torso point back where the image shows them
                p.ear_xy, p.torso_xy = _captured(p.ear_xy, camera), _captured(p.torso_xy, camera)
        people.append(p)
    return people


def _captured(xy: tuple[float, float] | None, camera: CameraModel) -> tuple[float, float] | None:
    if xy is None:
        return None
    x, y = distort_points(np.array([xy]), camera)[0]
    return (float(x), float(y)) if math.isfinite(x) and math.isfinite(y) else None


def _finite(v: object) -> bool:
    return isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(float(v))


def _check_numbers(p: PersonDistance) -> None:
    """Where the numbers are made: a non-finite or absurd depth becomes no distance with a reason,
    a non-finite error bar or pixel value becomes null, so one bad person never costs the others
    (nor a stream's smoother its state)."""
    if p.depth_m is not None and not (_finite(p.depth_m) and MIN_DEPTH_M <= p.depth_m <= MAX_DEPTH_M):
        shown = f"{p.depth_m:.3g} m" if _finite(p.depth_m) else "not a finite number"
        p.reason = (f"degenerate geometry (keypoints on top of each other or at absurd positions): the depth is "
                    f"{shown}, outside {MIN_DEPTH_M:g}-{MAX_DEPTH_M:g} m")
        p.depth_m = p.depth_sd_m = p.interval68_m = p.interval95_m = None
    if p.depth_sd_m is not None and not (_finite(p.depth_sd_m) and p.depth_sd_m >= 0):
        p.depth_sd_m = None
    if p.interval68_m is not None and not all(_finite(v) for v in p.interval68_m):
        p.interval68_m = None
    if p.interval95_m is not None and not all(_finite(v) for v in p.interval95_m):
        p.interval95_m = None
    if p.d_et_px is not None and not _finite(p.d_et_px):
        p.d_et_px = None
    if p.ear_xy is not None and not all(_finite(v) for v in p.ear_xy):
        p.ear_xy = None
    if p.torso_xy is not None and not all(_finite(v) for v in p.torso_xy):
        p.torso_xy = None
    if p.box is not None and not all(_finite(v) for v in p.box):
        p.box = None


class Estimator:
    """Distance to every person in an image (scikit-learn-like: explicit parameters, then use).

    Args:
        camera: built-in name (``"xtion-pro"``), profile path, profile dict, Profile (a camera with
            its fitted Equation (1), scaled to each image's resolution), CameraModel (Equation (1)
            takes k = fx * L) or HfovCamera (a field of view: fx follows each image's width).
            ``camera_for(w, h)`` gives the CameraModel of one image size, ``equation1_for`` its
            Equation (1).
            None (the default): each image's own camera, from its EXIF focal length
            (egodist.camera.exif); an image without one (an array, a photo with no EXIF) raises
            CameraError. egodist never guesses a camera.
        backend: a PoseBackend; None = MoveNet with the bundled model, also run on tiles when
            the image is large (egodist.pose.tiles).
        method: ``"fused"`` (default: every body segment combined, see egodist.distance.fused), ``"paper"``
            (the ear-torso cue alone, Equation 1), ``"torso"`` (a 0.48 m shoulder-hip segment).
        min_score: keypoint confidence needed to use a point.
        pitch_deg: the camera's pitch, degrees below the horizon (egodist.camera.frames's sign), given to
            every image's camera (over a profile's own); None (default): the camera's own, if any.
            The fused method then measures the body in a level view (egodist.distance.pitch).
    """

    camera: Camera | None
    equation1: Equation1 | None  # the profile's fitted Equation (1); None: k = fx * L from each camera
    method: Method

    def __init__(
        self,
        camera: CameraSpec = None,
        backend: PoseBackend | None = None,
        *,
        method: Method = DEFAULT_METHOD,
        min_score: float = DEFAULT_MIN_SCORE,
        pitch_deg: float | None = None,
    ):
        self.method = check_method(method)
        if pitch_deg is not None:
            CameraModel(pitch_deg=pitch_deg)  # validates: CameraError naming the problem
        self.pitch_deg = pitch_deg
        resolved = None if camera is None else resolve_camera(camera)
        if isinstance(resolved, Profile):
            self.camera, self.equation1 = resolved.camera, resolved.equation1
        else:
            self.camera, self.equation1 = resolved, None
            if isinstance(resolved, CameraModel):
                equation1_of(resolved, None)  # a camera without fx has no Equation (1): CameraError now
        self._backend = backend
        self.min_score = min_score

    @property
    def backend(self) -> PoseBackend:
        if self._backend is None:
            from egodist.pose.spec import shared_model
            from egodist.pose.tiles import Tiled

            # Tiles only for large images (long side >= 3 model inputs): small far people. The bundled
            # MoveNet is loaded once per process (shared by every Estimator); the tiles are this one's.
            self._backend = Tiled(shared_model(), mode="auto")
        return self._backend

    def camera_for(self, width: int, height: int, path: str | os.PathLike[str] | None = None, *,
                   source_camera: CameraModel | None = None, source_pitch_deg: float | None = None) -> CameraModel:
        """The camera at this image size (CameraError when a profile cannot be scaled to it), by one
        precedence: the estimator's camera (the user's), else ``source_camera`` (the frame's own, a bag's
        or a ROS camera_info), else the EXIF camera of the image at ``path``, else CameraError. Its pitch:
        egodist.camera.extrinsics.camera_pitch_deg (the estimator's ``pitch_deg``, else ``source_pitch_deg``,
        the frame's from TF or a bag, else the camera's own)."""
        base = self.camera if self.camera is not None else source_camera
        if base is not None:
            return self._pitched(base.for_image(width, height), source_pitch_deg)
        cam = camera_from_exif(path, (width, height)) if path is not None else None
        if cam is None:
            raise CameraError(no_camera_message(path))
        return self._pitched(cam, source_pitch_deg)

    def equation1_for(self, width: int, height: int, camera: CameraModel, *,
                      source_camera: CameraModel | None = None) -> Equation1:
        """Equation (1) at this image size for ``camera`` (``camera_for``'s): the profile's fit, else
        k = fx * L from the camera it was scaled from (the estimator's, the source's, or the image's own)."""
        if self.equation1 is not None:
            return self.equation1.for_image(width, height)
        base = self.camera if self.camera is not None else source_camera
        if isinstance(base, CameraModel):
            return equation1_of(base, None).for_image(width, height)
        return equation1_of(camera, None)

    def camera_of(self, result: ImageResult) -> CameraModel:
        """The camera ``result`` was measured with (``result.camera``), else this estimator's camera at its
        size (a stream's frames carry theirs: stream.process.FrameResult.camera)."""
        if result.camera is not None:
            return result.camera
        if result.width is None or result.height is None:
            raise CameraError(f"{result.path}: no image size, so no camera")
        return self.camera_for(result.width, result.height, result.path)

    def _pitched(self, cam: CameraModel, source_pitch_deg: float | None = None) -> CameraModel:
        """The camera with its pitch by the one precedence (egodist.camera.extrinsics.camera_pitch_deg)."""
        pitch = camera_pitch_deg(self.pitch_deg, source_pitch_deg, cam.pitch_deg)
        return cam if cam.pitch_deg == pitch else replace(cam, pitch_deg=pitch)

    def estimate_poses(self, poses: list[Pose], width: int, height: int, path: str | None = None, *,
                       source_camera: CameraModel | None = None,
                       source_pitch_deg: float | None = None) -> ImageResult:
        """The distances of ``poses`` found in an image of this size; ``source_camera`` and
        ``source_pitch_deg``: the camera and its pitch the source gave for this frame (camera_info, TF,
        a bag), used where the estimator was given none (``camera_for``)."""
        cam = self.camera_for(width, height, path, source_camera=source_camera, source_pitch_deg=source_pitch_deg)
        eq = self.equation1_for(width, height, cam, source_camera=source_camera)
        people = people_from_poses(poses, cam, method=self.method, min_score=self.min_score, equation1=eq)
        return ImageResult(path, width, height, people, camera=cam,
                           backend=getattr(self._backend, "name", None) if self._backend else None, equation1=eq)

    def estimate(self, image: str | os.PathLike[str] | np.ndarray) -> ImageResult:
        """One image (path, or BGR uint8 array as OpenCV gives) -> ImageResult.

        Raises ImageError for an unreadable file, and CameraError when the camera cannot be scaled
        or, with no camera given, the image has none (an array has no EXIF)."""
        path = None
        if not isinstance(image, np.ndarray):
            path = str(image)
            image = read_image(image)
        if self.camera is None and (path is None or camera_from_exif(path) is None):  # before the model runs
            raise CameraError(no_camera_message(path))
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            image = to_bgr8(image)  # grey, BGRA, 16-bit or float arrays, as read_image converts files
        h, w = image.shape[:2]
        backend = self.backend
        result = self.estimate_poses(backend(image), w, h, path)
        result.backend = backend.name
        return result

    def estimate_many(
        self, jobs: Iterable[Job], *, image_size: tuple[int, int] | None = None,
    ) -> Iterator[tuple[ImageResult, np.ndarray | None]]:
        """(ImageResult, BGR image or None) for each job, in order, as each finishes.

        A job is (image path, OpenPose keypoint file); either may be None. With a keypoint file the
        poses are read from it (the image, when given, gives the size; else ``image_size``), with
        none the pose backend runs on the image. A bad input never raises: its result carries the
        error (named after the input), and the others go on. Interrupts, output errors and
        MemoryError still propagate."""
        for image_path, kp_path in jobs:
            name = str(image_path or kp_path)
            try:
                yield self._estimate_job(name, image_path, kp_path, image_size)
            except (KeyboardInterrupt, OutputError, MemoryError):
                raise
            except Exception as exc:  # a bug met on this input: named, and the batch goes on
                yield ImageResult(name, None, None, error=f"{name}: internal error: {type(exc).__name__}: {exc}"), None

    def _estimate_job(self, name: str, image_path: str | os.PathLike[str] | None,
                      kp_path: str | os.PathLike[str] | None,
                      image_size: tuple[int, int] | None) -> tuple[ImageResult, np.ndarray | None]:
        image = None
        size = image_size
        try:
            if image_path is not None:
                image = read_image(image_path)
                size = (image.shape[1], image.shape[0])
            if kp_path is not None:
                if size is None:
                    raise ImageError(kp_path, "OpenPose keypoints without an image need the image size")
                w, h = size
                poses = read_openpose_json(Path(kp_path), image_size=(w, h))
                result = self.estimate_poses(poses, w, h, name)
                result.backend = "openpose-json"
            else:
                if image is None:
                    raise ImageError(name, "a job needs an image or a keypoint file")
                if self.camera is None:  # the image's own camera (EXIF), by its path
                    h, w = image.shape[:2]
                    self.camera_for(w, h, name)  # CameraError before the model runs
                    backend = self.backend
                    result = self.estimate_poses(backend(image), w, h, name)
                    result.backend = backend.name
                else:
                    result = self.estimate(image)
                result.path = name
            return result, image
        except (ImageError, OpenPoseError, CameraError) as exc:
            msg = str(exc) if name in str(exc) else f"{name}: {exc}"
            # width and height stay null only for an image that could not be read
            shown = size if image is not None else None
            return ImageResult(name, shown and shown[0], shown and shown[1], error=msg), None


def estimate(
    image: str | os.PathLike[str] | np.ndarray,
    camera: CameraSpec = None,
    *,
    backend: PoseBackend | None = None,
    method: Method = DEFAULT_METHOD,
    min_score: float = DEFAULT_MIN_SCORE,
    pitch_deg: float | None = None,
) -> ImageResult:
    """Distance to every person in one image. See ``Estimator`` for the arguments.

    For many images, make one ``Estimator`` and call ``.estimate`` on each (or ``.estimate_many``):
    the model loads once."""
    return Estimator(camera, backend, method=method, min_score=min_score, pitch_deg=pitch_deg).estimate(image)
