"""Coordinate frames: the camera's optical frame (OpenCV) and the robot's floor frame (ROS REP 103).

optical: x right, y down, z forward (what ``CameraModel.back_project`` returns).
floor:   x forward, y left, z up (REP 103), origin on the floor below the camera when the camera
         height is known (else at the camera centre), x along the optical axis's floor projection.

A camera pitched down by theta looks at the floor: its optical axis points (cos theta, 0, -sin
theta) in the floor frame. Points are rotated by the pitch before they are dropped on the floor.
All functions take (..., 3) arrays and are pure.
"""

from __future__ import annotations

import math

import numpy as np


def optical_to_rep(p) -> np.ndarray:
    """Optical (x right, y down, z fwd) -> REP 103 axes at the same origin (x fwd, y left, z up)."""
    p = np.asarray(p, dtype=float)
    return np.stack([p[..., 2], -p[..., 0], -p[..., 1]], axis=-1)


def rep_to_optical(p) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return np.stack([-p[..., 1], -p[..., 2], p[..., 0]], axis=-1)


def _pitch_matrix(pitch_deg: float) -> np.ndarray:
    """Rotation about REP y that turns +x down by pitch_deg (camera-level -> floor-aligned)."""
    t = math.radians(pitch_deg)
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def camera_to_floor(p_optical, camera_height_m: float | None = None, pitch_deg: float = 0.0) -> np.ndarray:
    """Optical-frame points -> floor frame (REP 103). Without a height the origin stays at the
    camera centre (z = height relative to the camera)."""
    rep = optical_to_rep(p_optical) @ _pitch_matrix(pitch_deg).T
    if camera_height_m is not None:
        rep = rep + np.array([0.0, 0.0, camera_height_m])
    return rep


def floor_to_camera(p_floor, camera_height_m: float | None = None, pitch_deg: float = 0.0) -> np.ndarray:
    """Inverse of ``camera_to_floor``."""
    p = np.asarray(p_floor, dtype=float)
    if camera_height_m is not None:
        p = p - np.array([0.0, 0.0, camera_height_m])
    return rep_to_optical(p @ _pitch_matrix(pitch_deg))
