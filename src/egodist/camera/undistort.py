"""Lens distortion: the keypoints are undistorted before anything is measured (no image warping, so
no cost per pixel).

A pose model sees the image as captured; Equation (1), the body-segment cues, range and bearing are
pinhole relations, so they take the keypoints as a pinhole camera with the same K would have seen
them: ``cv2.undistortPoints(pts, K, D, P=K)`` for plumb_bob and rational_polynomial,
``cv2.fisheye.undistortPoints(pts, K, D, P=K)`` for equidistant. The camera must be the camera at the
image's size (``for_image``), so that K matches the pixels; the coefficients hold at every size.

Keypoints with score 0 or a NaN coordinate stay as they are; one with no pinhole image (beyond 90
degrees off-axis) becomes NaN, unused. ``distort_points`` is the inverse
(``cv2.projectPoints`` / ``cv2.fisheye.distortPoints``): it takes a measured point back to the
captured image for drawing.
"""

from __future__ import annotations

import cv2
import numpy as np

from egodist.camera import CameraError, CameraModel

# Iterations of OpenCV's fixed-point undistortion (its default is 5): enough for strong barrel
# distortion at the image corners; it stops as soon as the point reprojects to within EPS.
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
# An undistorted point must be distorted back to within this of where it was seen.
ROUND_TRIP_PX = 0.01


def has_distortion(camera: CameraModel) -> bool:
    """True when the camera has non-zero distortion coefficients (zero ones change nothing)."""
    return camera.distortion is not None and not camera.distortion.is_zero


def _k_d(camera: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    assert camera.distortion is not None
    k = camera.intrinsics()
    if k is None:
        raise CameraError(f"camera '{camera.name}' has lens distortion ({camera.distortion.model}) but no "
                          "fx, fy, cx, cy: undistorting keypoints needs the camera matrix (give the "
                          "intrinsics with the distortion)")
    fx, fy, cx, cy = k
    mat = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    return mat, np.asarray(camera.distortion.coeffs, dtype=float)


def undistort_points(xy: np.ndarray, camera: CameraModel) -> np.ndarray:
    """(N, 2) captured pixels -> the pixels of a pinhole camera with the same K. Rows with a NaN
    stay NaN; a camera without distortion returns the points unchanged (a copy). A point that
    has no pinhole image (a fisheye's beyond 90 degrees off-axis, a polynomial past its fold: it
    does not map back to within ``ROUND_TRIP_PX``) becomes NaN, so it is not used."""
    pts = np.array(xy, dtype=float).reshape(-1, 2)
    if not has_distortion(camera):
        return pts
    mat, dist = _k_d(camera)
    ok = np.isfinite(pts).all(axis=1)
    if ok.any():
        src = pts[ok].reshape(-1, 1, 2)
        assert camera.distortion is not None
        if camera.distortion.model == "equidistant":
            out = cv2.fisheye.undistortPoints(src, mat, dist, P=mat)
        else:
            out = cv2.undistortPointsIter(src, mat, dist, np.eye(3), mat, _CRITERIA)
        out = out.reshape(-1, 2)
        back = distort_points(out, camera)
        with np.errstate(invalid="ignore"):
            out[~(np.hypot(*(back - pts[ok]).T) <= ROUND_TRIP_PX)] = np.nan
        pts[ok] = out
    return pts


def distort_points(xy: np.ndarray, camera: CameraModel) -> np.ndarray:
    """The inverse of ``undistort_points``: pinhole pixels -> where the lens puts them in the image."""
    pts = np.array(xy, dtype=float).reshape(-1, 2)
    if not has_distortion(camera):
        return pts
    mat, dist = _k_d(camera)
    ok = np.isfinite(pts).all(axis=1)
    if ok.any():
        fx, fy, cx, cy = mat[0, 0], mat[1, 1], mat[0, 2], mat[1, 2]
        norm = np.stack([(pts[ok, 0] - cx) / fx, (pts[ok, 1] - cy) / fy], axis=1)
        assert camera.distortion is not None
        if camera.distortion.model == "equidistant":
            out = cv2.fisheye.distortPoints(norm.reshape(-1, 1, 2), mat, dist)
        else:
            rays = np.concatenate([norm, np.ones((len(norm), 1))], axis=1).reshape(-1, 1, 3)
            out, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), mat, dist)
        pts[ok] = out.reshape(-1, 2)
    return pts
