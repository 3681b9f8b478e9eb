"""Where a pose model puts its keypoints on a body: its keypoints against motion-capture joint centres.

egodist's priors (egodist.distance.population) are lengths between ANSUR II landmarks, moved to where
the pose model's keypoints sit. How far a model's hip or ankle keypoint is from the joint centre is a
property of the model (and of the COCO annotations it learned from), not of a scene, so it is
measured once on people whose joint centres are known: Human3.6M's motion-capture joints
(egodist.eval.h36m, the npz's ``S``). Per person and landmark, the keypoint (undistorted) is
back-projected to the joint's own depth and its offset from the joint centre taken along the world's
up axis (the camera's pitch from Human3.6M's R): positive when the keypoint sits above the joint.
Both sides are averaged per person, so the spread over people is what the mean's SE is judged by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# COCO-17 keypoint (left, right) and Human3.6M joint (left, right) for each landmark the cues use.
LANDMARKS = {"shoulder": ((5, 6), (11, 14)), "hip": ((11, 12), (4, 1)), "knee": ((13, 14), (5, 2)),
             "ankle": ((15, 16), (6, 3))}


@dataclass(frozen=True)
class Placement:
    """Per landmark: each person's offset (m, keypoint above joint centre, both sides averaged)."""

    people: tuple[str, ...]
    offsets_m: dict[str, np.ndarray]

    def mean_m(self, landmark: str) -> float:
        return float(np.mean(self.offsets_m[landmark]))

    def se_m(self, landmark: str) -> float:
        """Standard error of the mean over people (nan for one person)."""
        v = self.offsets_m[landmark]
        return float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else float("nan")


def up_axis(pitch_deg: float | None) -> np.ndarray:
    """The world's up in camera coordinates (x right, y down, z forward) for a camera pitched down."""
    t = math.radians(pitch_deg or 0.0)
    return np.array([0.0, -math.cos(t), -math.sin(t)])


def keypoint_offsets(xy: np.ndarray, joints: np.ndarray, fx: float, fy: float, cx: float, cy: float,
                     pitch_deg: float | None) -> dict[str, float]:
    """One person: per landmark, the keypoints' mean offset above the joint centres (m).

    ``xy``: COCO-17 keypoints (undistorted pixels); ``joints``: Human3.6M's 17 joints (camera frame, m)."""
    up = up_axis(pitch_deg)
    out = {}
    for name, (coco, h36m) in LANDMARKS.items():
        offs = []
        for c, j in zip(coco, h36m):
            z = float(joints[j, 2])
            seen = np.array([(xy[c, 0] - cx) / fx * z, (xy[c, 1] - cy) / fy * z, z])
            offs.append(float((seen - joints[j]) @ up))
        out[name] = float(np.mean(offs))
    return out


def measure_placement(frames, backend, read_image) -> Placement:
    """A pose backend's placement on the Human3.6M frames (egodist.eval.read_h36m) that carry joints:
    the highest-scoring pose of each frame, its keypoints undistorted with the frame's lens."""
    from egodist.camera.undistort import undistort_points

    names, rows = [], []
    for frame in frames:
        joints = frame.people[0].extra.get("joints")
        poses = backend(read_image(frame.image_path)) if joints is not None else []
        if not poses:
            continue
        pose = max(poses, key=lambda p: p.score)
        xy = undistort_points(np.asarray(pose.keypoints, float)[:, :2], frame.camera())
        names.append(frame.name)
        rows.append(keypoint_offsets(xy, joints, frame.fx, frame.fy, frame.cx, frame.cy, frame.pitch_deg))
    return Placement(tuple(names), {m: np.array([r[m] for r in rows]) for m in LANDMARKS})
