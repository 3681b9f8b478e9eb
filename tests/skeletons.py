"""3D COCO-17 skeletons of realistic proportions, projected through a pinhole camera (test helper).

Heights above the floor follow Winter's ratios of stature (shoulder 0.818 H, hip 0.530 H, knee
0.285 H, ankle 0.039 H); the ear sits 0.1756 m (scaled with H) above the shoulders and 7 cm beside
the midline. Body frame: x to the person's left, y up, z forward (the way the person faces).
Camera frame (OpenCV): x right, y down, z forward; the camera is level at ``camera_height``.
"""

from __future__ import annotations

import math

import numpy as np

from egodist.pose.base import KP, Pose

REF_H = 1.692


def standing(height: float = REF_H) -> np.ndarray:
    """(17, 3) body-frame points of an upright person, feet at y = 0."""
    s = height / REF_H
    H = height
    pts = {
        "nose": (0.0, 0.905 * H, 0.10 * s),
        "left_eye": (0.032 * s, 0.936 * H, 0.08 * s), "right_eye": (-0.032 * s, 0.936 * H, 0.08 * s),
        "left_ear": (0.0725 * s, 0.818 * H + 0.1756 * s, 0.0), "right_ear": (-0.0725 * s, 0.818 * H + 0.1756 * s, 0.0),
        "left_shoulder": (0.18 * s, 0.818 * H, 0.0), "right_shoulder": (-0.18 * s, 0.818 * H, 0.0),
        "left_elbow": (0.2 * s, 0.63 * H, 0.0), "right_elbow": (-0.2 * s, 0.63 * H, 0.0),
        "left_wrist": (0.21 * s, 0.485 * H, 0.02 * s), "right_wrist": (-0.21 * s, 0.485 * H, 0.02 * s),
        "left_hip": (0.09 * s, 0.530 * H, 0.0), "right_hip": (-0.09 * s, 0.530 * H, 0.0),
        "left_knee": (0.09 * s, 0.285 * H, 0.02 * s), "right_knee": (-0.09 * s, 0.285 * H, 0.02 * s),
        "left_ankle": (0.09 * s, 0.039 * H, 0.0), "right_ankle": (-0.09 * s, 0.039 * H, 0.0),
    }
    return np.array([pts[n] for n in sorted(KP, key=KP.get)], dtype=float)


def seated(height: float = REF_H, seat: float = 0.45) -> np.ndarray:
    """Sitting on a chair: thighs horizontal and pointing forward, shanks vertical, torso upright."""
    p = standing(height)
    H = height
    drop = 0.530 * H - seat  # the upper body comes down by this much
    thigh = (0.530 - 0.285) * H
    shank = (0.285 - 0.039) * H
    upper = [KP[n] for n in KP if not n.endswith(("knee", "ankle"))]
    p[upper, 1] -= drop
    for side in ("left", "right"):
        hip = p[KP[f"{side}_hip"]]
        p[KP[f"{side}_knee"]] = (hip[0], seat, thigh)
        p[KP[f"{side}_ankle"]] = (hip[0], seat - shank, thigh)
    return p


def place(body: np.ndarray, x: float, z: float, yaw_deg: float = 0.0, camera_height: float = 1.2) -> np.ndarray:
    """Camera-frame points of a body standing at floor position (x, z), facing the camera at yaw 0."""
    a = math.radians(yaw_deg)
    # Facing the camera: the body's forward (+z) is the camera's -z and its left is the camera's +x... then yaw.
    bx, by, bz = body[:, 0], body[:, 1], -body[:, 2]
    rx = bx * math.cos(a) + bz * math.sin(a)
    rz = -bx * math.sin(a) + bz * math.cos(a)
    return np.stack([x + rx, camera_height - by, z + rz], axis=1)


def project(points: np.ndarray, fx: float = 1000.0, fy: float = 1000.0, cx: float = 639.5, cy: float = 359.5):
    return np.stack([fx * points[:, 0] / points[:, 2] + cx, fy * points[:, 1] / points[:, 2] + cy], axis=1)


def pose_of(points3d: np.ndarray, *, noise_px: float = 0.0, rng: np.random.Generator | None = None,
            score: float = 0.9, missing: tuple[str, ...] = (), **cam) -> Pose:
    """A Pose from camera-frame points (optionally with Gaussian pixel noise and missing keypoints)."""
    xy = project(points3d, **cam)
    if noise_px:
        xy = xy + (rng or np.random.default_rng(0)).normal(0, noise_px, xy.shape)
    scores = np.full(17, score)
    for n in missing:
        scores[KP[n]] = 0.0
    box = (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max()))
    return Pose(xy, scores, box, 0.9)


def torso_depth(points3d: np.ndarray) -> float:
    """Depth (z) of the shoulder midpoint: what the estimators report."""
    return float((points3d[KP["left_shoulder"], 2] + points3d[KP["right_shoulder"], 2]) / 2)
