"""A camera that looks down (or up): the body measured in a level view, every cue for one body point.

A camera pitched down by theta sees an upright person from above: the legs are farther than the
thorax (by about 0.2 m for 10 degrees), and a vertical segment is no longer parallel to the image
plane, so each segment's z = f L / l is the depth of a different point, foreshortened by its own
angle. With the pitch known, the keypoints are first mapped into the image of a *level* camera at
the same place with the same intrinsics (the rotation homography K R K^-1; pixels in, pixels out).
In that view the world's vertical is the image's vertical and every point of an upright body is
at one horizontal distance Z, so each vertical segment (ear-torso along the torso axis,
shoulder-hip, thigh, shank, ear-ankle) gives the same Z = f L / l with no per-cue correction: the
least-squares solution of s2 r2 - s1 r1 = L g for a segment along the world vertical g, with its
two endpoints at one level depth. The reported depth is the optical depth (z along the pitched
camera's axis) of the torso point (OpenPose's Neck, else the shoulders' midpoint: what
``measure.torso_point`` gives and the benchmark's ground truth measures), z_t = Z / (cos theta -
y_t sin theta), y_t its normalised image row. Pitch 0 changes nothing.

Frames: optical x right, y down, z forward (OpenCV); pitch positive down (egodist.camera.frames, REP 103).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from egodist.camera import CameraModel
from egodist.distance.measure import DEFAULT_MIN_SCORE, torso_point
from egodist.pose.base import Pose

# A keypoint whose ray is this close to the level camera's image plane (past 85 degrees off its
# axis) has no usable level image: it is dropped (score 0).
MIN_LEVEL_Z = math.cos(math.radians(85.0))


def level_rotation(pitch_deg: float) -> np.ndarray:
    """R with level = R @ optical, for a camera pitched down by ``pitch_deg``: its optical axis is
    (0, sin theta, cos theta) in the level frame (forward and down) and the world's down, g, is
    R.T @ (0, 1, 0) = (0, cos theta, sin theta) in optical coordinates."""
    t = math.radians(pitch_deg)
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def world_down(pitch_deg: float) -> np.ndarray:
    """The world's vertical (down) in the pitched camera's optical frame."""
    t = math.radians(pitch_deg)
    return np.array([0.0, math.cos(t), math.sin(t)])


@dataclass(frozen=True)
class LevelView:
    """A pose as a level camera would see it, and how its level depth becomes the reported depth.

    ``depth_factor`` multiplies a level (horizontal) distance Z of the body into the optical depth of
    the torso point at pixel ``torso_xy`` (of the pitched image)."""

    pose: Pose
    pitch_deg: float
    depth_factor: float
    torso_xy: tuple[float, float] | None


def _intrinsics(camera: CameraModel, fx: float, fy: float) -> tuple[float, float, float, float] | None:
    cx, cy = camera.cx, camera.cy
    if (cx is None or cy is None) and camera.image_size is not None:  # a fitted profile: the image centre
        w, h = camera.image_size
        cx, cy = (w - 1) / 2 if cx is None else cx, (h - 1) / 2 if cy is None else cy
    if cx is None or cy is None:
        return None
    return fx, fy, float(cx), float(cy)


def level_points(xy: np.ndarray, pitch_deg: float, k: tuple[float, float, float, float]) -> np.ndarray:
    """(N, 2) pixels of the pitched camera -> pixels of the level one (same K); NaN where a point has
    no level image (its ray within 5 degrees of the level camera's image plane, or behind it)."""
    fx, fy, cx, cy = k
    pts = np.asarray(xy, dtype=float).reshape(-1, 2)
    rays = np.stack([(pts[:, 0] - cx) / fx, (pts[:, 1] - cy) / fy, np.ones(len(pts))], axis=1)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    lv = rays @ level_rotation(pitch_deg).T
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = lv[:, 2] > MIN_LEVEL_Z
        out = np.stack([fx * lv[:, 0] / lv[:, 2] + cx, fy * lv[:, 1] / lv[:, 2] + cy], axis=1)
    out[~ok] = np.nan
    return out


def level_view(pose: Pose, camera: CameraModel, fx: float, fy: float,
               min_score: float = DEFAULT_MIN_SCORE) -> LevelView | None:
    """The pose in the level view of a camera with a known pitch; None when the pitch is unknown,
    or there is no principal point to rotate about (a camera without intrinsics or image size).
    ``pose`` must be undistorted (a pinhole camera's pixels)."""
    if camera.pitch_deg is None:
        return None
    k = _intrinsics(camera, fx, fy)
    if k is None:
        return None
    theta = camera.pitch_deg
    kps = np.array(pose.keypoints, dtype=float)
    scores = np.array(pose.scores, dtype=float)
    use = np.isfinite(kps).all(axis=1)
    kps[use] = level_points(kps[use], theta, k)
    scores[~np.isfinite(kps).all(axis=1)] = 0.0
    extra = {}
    for name, (x, y, s) in pose.extra.items():  # OpenPose's Neck and the like
        lx, ly = level_points(np.array([[x, y]]), theta, k)[0]
        extra[name] = (float(lx), float(ly), s if np.isfinite([lx, ly]).all() else 0.0)
    box = pose.box
    if box is not None and np.isfinite(box).all():
        x1, y1, x2, y2 = box
        c = level_points(np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2]]), theta, k)
        box = (float(c[:, 0].min()), float(c[:, 1].min()), float(c[:, 0].max()), float(c[:, 1].max())) \
            if np.isfinite(c).all() else None
    level = replace(pose, keypoints=kps, scores=scores, extra=extra, box=box)
    t = torso_point(pose, min_score, fallback=True)
    if t is None:  # no shoulder, hip or box: the visible keypoints' centre stands in
        vis = pose.visible(min_score)
        mid = np.asarray(pose.keypoints, float)[vis].mean(axis=0) if vis.any() else np.array([k[2], k[3]])
        txy = None
    else:
        mid = np.asarray(t.xy, float)
        txy = t.xy
    return LevelView(level, theta, torso_depth_factor(float(mid[1]), theta, k), txy)


def torso_depth_factor(v_px: float, pitch_deg: float, k: tuple[float, float, float, float]) -> float:
    """Optical depth / level distance of a point seen at image row ``v_px`` of the pitched camera:
    a point at optical depth z on the ray (x_n, y_n, 1) lies at level distance z (cos t - y_n sin t)."""
    _, fy, _, cy = k
    t = math.radians(pitch_deg)
    denom = math.cos(t) - (v_px - cy) / fy * math.sin(t)
    return 1.0 / denom if denom > MIN_LEVEL_Z else math.nan
