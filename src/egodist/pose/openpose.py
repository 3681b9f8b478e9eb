"""OpenPose JSON output (``--write_json``) as poses: BODY_25 and COCO-18 layouts.

OpenPose writes one ``<image stem>_keypoints.json`` per image with ``people[i].pose_keypoints_2d``
= [x0, y0, c0, x1, y1, c1, ...]; a point it did not find is (0, 0, 0). Its Neck is the paper's
torso point and is kept in ``Pose.extra['neck']``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from egodist.pose.base import KP, Pose, box_from_keypoints

# OpenPose index -> COCO-17 name, for the parts both layouts share.
_BODY25 = {0: "nose", 2: "right_shoulder", 3: "right_elbow", 4: "right_wrist", 5: "left_shoulder",
           6: "left_elbow", 7: "left_wrist", 9: "right_hip", 10: "right_knee", 11: "right_ankle",
           12: "left_hip", 13: "left_knee", 14: "left_ankle", 15: "right_eye", 16: "left_eye",
           17: "right_ear", 18: "left_ear"}
_COCO18 = {0: "nose", 2: "right_shoulder", 3: "right_elbow", 4: "right_wrist", 5: "left_shoulder",
           6: "left_elbow", 7: "left_wrist", 8: "right_hip", 9: "right_knee", 10: "right_ankle",
           11: "left_hip", 12: "left_knee", 13: "left_ankle", 14: "right_eye", 15: "left_eye",
           16: "right_ear", 17: "left_ear"}
LAYOUTS = {25: ("openpose-body25", _BODY25, {1: "neck", 8: "mid_hip"}), 18: ("openpose-coco18", _COCO18, {1: "neck"})}


class OpenPoseError(ValueError):
    pass


def poses_from_openpose(data: dict, origin: str = "<json>") -> list[Pose]:
    """Poses from one parsed OpenPose JSON document."""
    people = data.get("people") if isinstance(data, dict) else None
    if not isinstance(people, list):
        raise OpenPoseError(f"{origin}: not OpenPose output (no 'people' list)")
    poses = []
    for i, person in enumerate(people):
        if not isinstance(person, dict):
            raise OpenPoseError(f"{origin}: person {i} is not a JSON object")
        try:
            flat = np.asarray(person.get("pose_keypoints_2d", []), dtype=float).ravel()
        except (TypeError, ValueError) as exc:
            raise OpenPoseError(f"{origin}: person {i}: pose_keypoints_2d is not a list of numbers ({exc})") from None
        n = flat.size // 3
        if flat.size % 3 or n not in LAYOUTS:
            raise OpenPoseError(f"{origin}: person {i} has {flat.size} values; expected 75 (BODY_25) or 54 (COCO-18)")
        layout, mapping, extras = LAYOUTS[n]
        pts = flat.reshape(n, 3)
        kps = np.full((17, 2), np.nan)
        scores = np.zeros(17)
        for j, name in mapping.items():
            if pts[j, 2] > 0:
                kps[KP[name]] = pts[j, :2]
                scores[KP[name]] = pts[j, 2]
        extra = {name: (float(pts[j, 0]), float(pts[j, 1]), float(pts[j, 2])) for j, name in extras.items()
                 if pts[j, 2] > 0}
        found = pts[:, 2] > 0
        score = float(pts[found, 2].mean()) if found.any() else 0.0
        poses.append(Pose(kps, scores, box_from_keypoints(kps, scores, 0.01), score, extra, layout))
    return poses


def read_openpose_json(path: str | os.PathLike) -> list[Pose]:
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise OpenPoseError(f"{p}: keypoint file not found") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OpenPoseError(f"{p}: cannot read OpenPose JSON ({exc})") from None
    return poses_from_openpose(data, str(p))


def keypoint_file_for(image: str | os.PathLike, folder: str | os.PathLike) -> Path:
    """OpenPose's name for an image's keypoints: ``<stem>_keypoints.json`` in ``folder``."""
    return Path(folder) / f"{Path(image).stem}_keypoints.json"


class OpenPoseFolder:
    """A 'backend' that reads precomputed OpenPose keypoints instead of running a model."""

    name = "openpose-json"

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise OpenPoseError(f"{self.folder}: keypoint folder not found")

    def for_image(self, image_path: str | os.PathLike) -> list[Pose]:
        return read_openpose_json(keypoint_file_for(image_path, self.folder))
