"""Pose backends: an image in, a list of 2D poses out, in COCO-17 keypoint order.

Every backend converts to COCO-17 (the order MoveNet, YOLO-pose and most models use); points a
layout has beyond those (OpenPose's Neck and MidHip) travel in ``Pose.extra``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

COCO17 = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)
KP = {name: i for i, name in enumerate(COCO17)}
# COCO-17 keypoint sigmas, COCO17 order: the annotators' RMS error as a fraction of the person's scale
# (Ronchi & Perona 2017; cocoapi/PythonAPI/pycocotools/cocoeval.py). The keypoint-noise model
# (egodist.distance.priors) and the object keypoint similarity (egodist.pose.tiles.oks) both use them.
COCO_SIGMAS = (0.026, 0.025, 0.025, 0.035, 0.035, 0.079, 0.079, 0.072, 0.072, 0.062, 0.062,
               0.107, 0.107, 0.087, 0.087, 0.089, 0.089)

# Limbs drawn by the annotator (index pairs in COCO17).
SKELETON = (
    (0, 1), (0, 2), (1, 3), (2, 4), (5, 6), (5, 7), (7, 9), (6, 8), (8, 10),
    (5, 11), (6, 12), (11, 12), (11, 13), (13, 15), (12, 14), (14, 16),
)


@dataclass
class Pose:
    """One person's 2D keypoints in pixels of the original image.

    Attributes:
        keypoints: (17, 2) array of (x, y) in COCO-17 order; NaN where the layout has no such point.
        scores: (17,) confidences in [0, 1] (0 where absent).
        box: (x1, y1, x2, y2) in pixels, or None.
        score: the person's detection confidence.
        extra: layout-specific points beyond COCO-17, name -> (x, y, score), e.g. OpenPose "neck".
        layout: where the points came from ("movenet", "openpose-body25", ...).
        carried_sd_px: (17,) per-axis SD (px) the keypoints gained by being carried from the last key
            frame by optical flow (egodist.stream.flow), beyond the model's own noise; None: found by
            the model in this frame.
    """

    keypoints: np.ndarray
    scores: np.ndarray
    box: tuple[float, float, float, float] | None = None
    score: float = 1.0
    extra: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    layout: str = "coco17"
    carried_sd_px: np.ndarray | None = None

    def point(self, name: str) -> tuple[np.ndarray, float]:
        """(xy, score) of a named point, COCO-17 or extra; score 0 if absent."""
        if name in KP:
            i = KP[name]
            return self.keypoints[i], float(self.scores[i])
        if name in self.extra:
            x, y, s = self.extra[name]
            return np.array([x, y], dtype=float), float(s)
        return np.array([np.nan, np.nan]), 0.0

    def visible(self, min_score: float) -> np.ndarray:
        return (self.scores >= min_score) & np.isfinite(self.keypoints).all(axis=1)

    @classmethod
    def from_dict(cls, kps: dict, box: tuple[float, float, float, float] | None = None, score: float = 1.0) -> Pose:
        """The pose a record's "keypoints" object holds (``to_dict``'s inverse: a point it left out is
        NaN with score 0; names beyond COCO-17 go to ``extra``)."""
        xy, sc = np.full((17, 2), np.nan), np.zeros(17)
        extra = {}
        for name, (x, y, s) in kps.items():
            if name in KP:
                xy[KP[name]], sc[KP[name]] = (x, y), s
            else:
                extra[name] = (float(x), float(y), float(s))
        return cls(xy, sc, box, score, extra)

    def to_dict(self) -> dict:
        kps = {}
        xy, scores = np.asarray(self.keypoints, dtype=float), np.asarray(self.scores, dtype=float)
        shown = np.isfinite(xy).all(axis=1) & (scores > 0)
        points, confidences = xy.tolist(), scores.tolist()  # Python floats: rounded one by one below
        for i in np.flatnonzero(shown).tolist():
            (x, y), s = points[i], confidences[i]
            kps[COCO17[i]] = [round(x, 2), round(y, 2), round(s, 4)]
        for name, (x, y, s) in self.extra.items():
            if np.isfinite([x, y, s]).all() and s > 0:  # as for COCO points: absent or unusable left out
                kps[name] = [round(float(x), 2), round(float(y), 2), round(float(s), 4)]
        return kps


@runtime_checkable
class PoseBackend(Protocol):
    """Anything that turns a BGR uint8 image (OpenCV's convention) into poses, with a ``name`` (an
    attribute or a property) for the records."""

    @property
    def name(self) -> str: ...

    def __call__(self, image_bgr: np.ndarray) -> list[Pose]: ...


def box_from_keypoints(keypoints: np.ndarray, scores: np.ndarray, min_score: float = 0.1):
    ok = (scores >= min_score) & np.isfinite(keypoints).all(axis=1)
    if not ok.any():
        return None
    x, y = keypoints[ok, 0], keypoints[ok, 1]
    return (float(x.min()), float(y.min()), float(x.max()), float(y.max()))


def same_person(a: Pose, b: Pose, *, min_score: float = 0.2, min_shared: int = 3, tol_frac: float = 0.01) -> bool:
    """True when two detections are one person: they share at least ``min_shared`` visible keypoints
    of the same part at (nearly) the same pixel. A multi-person model sometimes emits the same
    person twice with different boxes; two real people never share several keypoints exactly."""
    both = (a.scores >= min_score) & (b.scores >= min_score)
    both &= np.isfinite(a.keypoints).all(axis=1) & np.isfinite(b.keypoints).all(axis=1)
    if both.sum() < min_shared:
        return False
    box = a.box or box_from_keypoints(a.keypoints, a.scores) or (0, 0, 0, 0)
    tol = max(2.0, tol_frac * float(np.hypot(box[2] - box[0], box[3] - box[1])))
    d = np.linalg.norm(a.keypoints[both] - b.keypoints[both], axis=1)
    return int((d <= tol).sum()) >= min_shared


def drop_duplicates(poses: list[Pose], **kwargs) -> list[Pose]:
    """Keep the more confident of every pair of detections that are ``same_person``."""
    kept: list[Pose] = []
    for p in sorted(poses, key=lambda p: p.score, reverse=True):
        if not any(same_person(q, p, **kwargs) for q in kept):
            kept.append(p)
    return kept


def box_iou(a, b) -> float:
    """IoU of two (x1, y1, x2, y2) boxes; 0 when either is None or degenerate."""
    if a is None or b is None:
        return 0.0
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0
