"""The paper's measurement: keypoints -> the best ear, the torso point, and the ear-to-torso pixel
distance D_et. Every method takes its ear and torso point from here.

Torso point: OpenPose's Neck when the pose has one (the paper's own point); otherwise, for
COCO-17 keypoints, the midpoint of the two shoulders (where OpenPose places its Neck).
Ear: of the two ears, the one detected with the higher confidence (the paper takes "the ear
detected first", which for OpenPose is the more confident one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from egodist.pose.base import KP, Pose

DEFAULT_MIN_SCORE = 0.2

# Where a torso point came from: the paper's two (D_et is measured only to these), then the
# fall-backs that still place a person for range and bearing.
PAPER_TORSO_SOURCES = ("neck", "shoulder_midpoint")


@dataclass(frozen=True)
class EarTorso:
    """A successful measurement, in pixels of the original image."""

    ear_side: str  # "left" or "right" (the person's own side, as COCO names it)
    ear_xy: tuple[float, float]
    ear_score: float
    torso_xy: tuple[float, float]
    torso_score: float
    torso_source: str  # "neck" or "shoulder_midpoint"
    d_et_px: float


@dataclass(frozen=True)
class Measurement:
    """Either ``value`` (an EarTorso) or ``reason`` why the paper's cue cannot be measured."""

    value: EarTorso | None
    reason: str | None = None

    @property
    def ok(self) -> bool:
        return self.value is not None


@dataclass(frozen=True)
class TorsoPoint:
    xy: tuple[float, float]
    score: float | None  # None for the box fall-back
    source: str  # neck | shoulder_midpoint | shoulder | hip | box


def best_ear(pose: Pose, min_score: float = DEFAULT_MIN_SCORE,
             visible: np.ndarray | Sequence[bool] | None = None) -> int | None:
    """COCO-17 index of the more confident visible ear (the right one on an exact tie), or None.
    ``visible``: ``pose.visible(min_score)`` when the caller has it."""
    ok = pose.visible(min_score) if visible is None else visible
    seen = [KP[n] for n in ("left_ear", "right_ear") if ok[KP[n]]]
    return max(seen, key=lambda i: (float(pose.scores[i]), i)) if seen else None


def torso_point(pose: Pose, min_score: float = DEFAULT_MIN_SCORE, *, fallback: bool = False,
                visible: np.ndarray | None = None) -> TorsoPoint | None:
    """The torso point: OpenPose's Neck, else the midpoint of both shoulders (the paper's point).

    With ``fallback`` (a place for range and bearing when the paper's point is missing): one
    shoulder, else the hips' midpoint (or the one hip seen), else 30% down the person's box.
    ``visible``: ``pose.visible(min_score)`` when the caller has it."""
    neck, s_neck = pose.point("neck")
    if s_neck >= min_score and np.isfinite(neck).all():
        return TorsoPoint((float(neck[0]), float(neck[1])), s_neck, "neck")
    ok = pose.visible(min_score) if visible is None else visible
    xy = np.asarray(pose.keypoints, dtype=float)
    pairs = (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip")) if fallback else \
        (("left_shoulder", "right_shoulder"),)
    for left, right in pairs:
        seen = [KP[n] for n in (left, right) if ok[KP[n]]]
        if len(seen) == 2 or (seen and fallback):
            mid = xy[seen].sum(axis=0) / len(seen)  # what mean computes, without its overhead
            part = left.split("_")[1]
            source = "shoulder_midpoint" if part == "shoulder" and len(seen) == 2 else part
            return TorsoPoint((float(mid[0]), float(mid[1])), float(min(pose.scores[i] for i in seen)), source)
    if fallback and pose.box is not None:
        x1, y1, x2, y2 = pose.box
        return TorsoPoint(((x1 + x2) / 2, y1 + 0.3 * (y2 - y1)), None, "box")
    return None


def measure_ear_torso(pose: Pose, min_score: float = DEFAULT_MIN_SCORE) -> Measurement:
    """D_et for one pose; a reason instead when an ear or the torso point is missing."""
    ok = pose.visible(min_score)
    ear = best_ear(pose, min_score, ok)
    torso = torso_point(pose, min_score, visible=ok)
    if ear is None and torso is None:
        return Measurement(None, "no ear and no torso point detected")
    if ear is None:
        return Measurement(None, "no ear detected")
    if torso is None:
        return Measurement(None, "no torso point (neck or both shoulders) detected")
    exy = np.asarray(pose.keypoints, dtype=float)[ear]
    d = float(math.hypot(exy[0] - torso.xy[0], exy[1] - torso.xy[1]))
    if d < 1.0:
        return Measurement(None, f"ear and torso points coincide (D_et = {d:.2f} px)")
    side = "left" if ear == KP["left_ear"] else "right"
    assert torso.score is not None  # the paper's points always have one
    return Measurement(EarTorso(side, (float(exy[0]), float(exy[1])), float(pose.scores[ear]), torso.xy,
                                torso.score, torso.source, d))
