"""Synthetic people for tests: 3D COCO-17 skeletons of realistic proportions, placed on the floor
and projected through a pinhole camera into ``Pose`` objects.

    from egodist.testing.people import skeleton_pose
    pose = skeleton_pose(camera, x=3.0, y=0.5, yaw=math.pi, camera_height_m=1.2)

Frames: the floor frame is ROS REP 103 (x forward from the robot, y left, z up, origin on the
floor below the camera); yaw is the facing direction on the floor, 0 along +x, counter-clockwise
(so yaw = pi faces a robot standing at the origin looking along +x). See egodist.camera.frames.

Proportions (for height 1.75 m, all scaled by height / 1.75): shoulders at 0.818 H and 0.38 m
apart, ears 0.18 m above the shoulders and 0.15 m apart, eyes 0.03 m above the ears and 0.08 m
in front, nose 0.105 m in front at ear height, elbows 0.63 H, wrists 0.485 H, hips 0.53 H and
0.28 m apart, knees 0.285 H, ankles 0.039 H (Drillis & Contini style segment ratios).
"""

from __future__ import annotations

import math

import numpy as np

from egodist.camera import CameraModel
from egodist.camera.frames import floor_to_camera
from egodist.pose.base import COCO17, KP, Pose, box_from_keypoints

REFERENCE_HEIGHT_M = 1.75

# Body-frame template for a 1.75 m person: x forward, y left, z up, origin on the floor between the feet.
_TEMPLATE = {
    "nose": (0.105, 0.0, 1.6115),
    "left_eye": (0.08, 0.032, 1.6415),
    "right_eye": (0.08, -0.032, 1.6415),
    "left_ear": (-0.01, 0.075, 1.6115),
    "right_ear": (-0.01, -0.075, 1.6115),
    "left_shoulder": (0.0, 0.19, 1.4315),
    "right_shoulder": (0.0, -0.19, 1.4315),
    "left_elbow": (0.0, 0.21, 1.1025),
    "right_elbow": (0.0, -0.21, 1.1025),
    "left_wrist": (0.03, 0.21, 0.849),
    "right_wrist": (0.03, -0.21, 0.849),
    "left_hip": (0.0, 0.14, 0.9275),
    "right_hip": (0.0, -0.14, 0.9275),
    "left_knee": (0.0, 0.11, 0.499),
    "right_knee": (0.0, -0.11, 0.499),
    "left_ankle": (0.0, 0.10, 0.068),
    "right_ankle": (0.0, -0.10, 0.068),
}
TEMPLATE = np.array([_TEMPLATE[n] for n in COCO17])
HEAD = [KP[n] for n in ("nose", "left_eye", "right_eye", "left_ear", "right_ear")]

# Outward direction of head keypoints in the head frame (angle on the floor, 0 = forward) and the
# largest angle to the camera at which a pose estimator still reports them.
_NORMALS = {"nose": (0.0, 95.0), "left_eye": (10.0, 90.0), "right_eye": (-10.0, 90.0),
            "left_ear": (90.0, 105.0), "right_ear": (-90.0, 105.0)}


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_skeleton(height_m: float = REFERENCE_HEIGHT_M, yaw: float = 0.0, *,
                  head_yaw: float | None = None) -> np.ndarray:
    """(17, 3) COCO-17 points of a standing person facing ``yaw`` (radians), feet at the origin.

    ``head_yaw`` (radians, on the floor, absolute) turns the head alone; default = body yaw."""
    pts = TEMPLATE * (height_m / REFERENCE_HEIGHT_M)
    out = pts @ _rot(yaw).T
    if head_yaw is not None and head_yaw != yaw:
        neck = (pts[KP["left_shoulder"]] + pts[KP["right_shoulder"]]) / 2
        head = (pts[HEAD] - neck) @ _rot(head_yaw).T + neck @ _rot(yaw).T
        out[HEAD] = head
    return out


def visible_head_points(yaw_head: float, person_xy, camera_xy=(0.0, 0.0)) -> np.ndarray:
    """(17,) bool: which keypoints a pose estimator would report for this view (body points always)."""
    to_cam = math.atan2(camera_xy[1] - person_xy[1], camera_xy[0] - person_xy[0]) - yaw_head
    vis = np.ones(17, dtype=bool)
    for name, (normal, limit) in _NORMALS.items():
        d = (to_cam - math.radians(normal) + math.pi) % (2 * math.pi) - math.pi
        vis[KP[name]] = abs(d) <= math.radians(limit)
    return vis


def project(points_camera: np.ndarray, camera: CameraModel) -> np.ndarray:
    """(N, 3) optical-frame points -> (N, 2) pixels through the camera's pinhole intrinsics."""
    if not camera.has_intrinsics:
        raise ValueError("camera has no intrinsics (fx, fy, cx, cy): use CameraModel.from_intrinsics(fx, w, h)")
    p = np.asarray(points_camera, dtype=float)
    if (p[:, 2] <= 0).any():
        raise ValueError("a point is behind the camera")
    return np.stack([camera.fx * p[:, 0] / p[:, 2] + camera.cx, camera.fy * p[:, 1] / p[:, 2] + camera.cy], axis=1)


def skeleton_pose(
    camera: CameraModel,
    x: float,
    y: float,
    yaw: float,
    *,
    height_m: float = REFERENCE_HEIGHT_M,
    head_yaw: float | None = None,
    camera_height_m: float = 1.2,
    pitch_deg: float = 0.0,
    score: float = 0.9,
    hidden_score: float = 0.05,
    noise_px: float = 0.0,
    rng: np.random.Generator | None = None,
) -> Pose:
    """A Pose of a person standing at floor point (x, y) facing ``yaw``, seen by ``camera``
    mounted ``camera_height_m`` above the floor at the origin, pitched down by ``pitch_deg``.

    Head keypoints turned away from the camera get ``hidden_score`` (below the usual 0.2 cut);
    ``noise_px`` adds Gaussian pixel noise (seed it with ``rng``)."""
    world = make_skeleton(height_m, yaw, head_yaw=head_yaw) + np.array([x, y, 0.0])
    uv = project(floor_to_camera(world, camera_height_m, pitch_deg), camera)
    if noise_px > 0:
        rng = rng or np.random.default_rng(0)
        uv = uv + rng.normal(0.0, noise_px, uv.shape)
    vis = visible_head_points(yaw if head_yaw is None else head_yaw, (x, y))
    scores = np.where(vis, score, hidden_score)
    return Pose(keypoints=uv, scores=scores, box=box_from_keypoints(uv, scores, 0.0), score=score, layout="synthetic")


def visitors(pose, n_frames, stay=150, size=(640, 480), seed=0):
    """Poses per frame of people coming and going: a new visitor every stay/2 frames, each staying
    ``stay`` frames while drifting and changing distance. ``pose`` (a real MoveNet Pose) is moved
    and scaled for each. Yields lists of Pose."""
    rng = np.random.default_rng(seed)
    w, h = size
    half = stay // 2
    starts = {}
    for t in range(n_frames):
        if t % half == 0:
            starts[t] = (rng.uniform(0.3, 0.7), rng.uniform(-1, 1), rng.uniform(0, w * 0.6))
        starts = {t0: v for t0, v in starts.items() if t - t0 < stay}
        poses = []
        for t0, (s0, ds, x0) in starts.items():
            f = (t - t0) / stay
            s = s0 * (1 + 0.3 * ds * f)
            kp = pose.keypoints * s + np.array([x0 + 40 * f, h * (1 - s)])
            kp = kp + rng.normal(0, 1.0, kp.shape)
            box = (float(kp[:, 0].min()), float(kp[:, 1].min()), float(kp[:, 0].max()), float(kp[:, 1].max()))
            poses.append(Pose(kp, pose.scores.copy(), box, pose.score, layout=pose.layout))
        yield poses
