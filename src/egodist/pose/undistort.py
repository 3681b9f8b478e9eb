"""A pose as a pinhole camera would have seen it: its keypoints, extra points and box undistorted with
the camera's lens model (egodist.camera.undistort). The box becomes the box around its four
undistorted corners (it only places the torso point when no keypoint can)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from egodist.camera import CameraModel
from egodist.camera.undistort import has_distortion, undistort_points
from egodist.pose.base import Pose


def undistort_pose(pose: Pose, camera: CameraModel) -> Pose:
    """The pose as a pinhole camera with the camera's K would have seen it; the pose itself when the
    camera has no (or zero) distortion. Raises CameraError for distortion without intrinsics."""
    if not has_distortion(camera):
        return pose
    kps = np.array(pose.keypoints, dtype=float)
    use = np.isfinite(kps).all(axis=1) & (np.asarray(pose.scores, dtype=float) > 0)
    kps[use] = undistort_points(kps[use], camera)
    extra = dict(pose.extra)
    names = [n for n, (x, y, s) in extra.items() if s > 0 and np.isfinite([x, y]).all()]
    if names:
        moved = undistort_points(np.array([extra[n][:2] for n in names]), camera)
        for n, (x, y) in zip(names, moved):
            extra[n] = (float(x), float(y), extra[n][2])
    box = pose.box
    if box is not None and np.isfinite(box).all():
        x1, y1, x2, y2 = box
        c = undistort_points(np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2]]), camera)
        box = (float(c[:, 0].min()), float(c[:, 1].min()), float(c[:, 0].max()), float(c[:, 1].max())) \
            if np.isfinite(c).all() else None
    return replace(pose, keypoints=kps, extra=extra, box=box)
