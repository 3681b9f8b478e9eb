"""Keypoints carried between key frames by pyramidal Lucas-Kanade optical flow (OpenCV).

Between two runs of the pose model each person's keypoints are moved with the image: every point is
tracked forward from the previous frame to this one (``cv2.calcOpticalFlowPyrLK``) and back again,
and kept only where the round trip returns within ``FB_MAX_PX`` (Kalal et al., "Forward-Backward
Error", ICPR 2010). A kept point gains uncertainty with every carried frame: its one-way error is
taken as half its forward-backward error, never under ``FLOW_FLOOR_PX`` (LK's sub-pixel accuracy on
textured patches, Bouguet 2000), and the errors add as a random walk (in quadrature) since the key
frame. The distance model reads that as extra keypoint noise (``Pose.carried_sd_px``). The box
follows the kept points (median shift and scale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from egodist.pose.base import Pose

# LK settings: a 21 px window over 3 pyramid levels follows up to ~60 px of motion per frame.
LK_WINDOW = (21, 21)
LK_LEVELS = 3
LK_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)
FB_MAX_PX = 1.5  # a round trip further than this: the point is lost (occluded, textureless, off the body)
FLOW_FLOOR_PX = 0.5  # the least one-way error a carried point is given per frame


@dataclass(frozen=True)
class Carried:
    """One person carried to the next frame: the pose (lost points' scores 0, ``carried_sd_px`` grown),
    the share of its points that survived, and its median motion in pixels."""

    pose: Pose
    kept: float
    motion_px: float


def to_gray(image_bgr: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image_bgr, cv2.COLOR_BGR2GRAY)


def carry(prev_gray: np.ndarray, gray: np.ndarray, poses: list[Pose], min_score: float) -> list[Carried]:
    """Every pose of the previous frame moved to this one (one LK call for all points, both ways)."""
    picks = [np.flatnonzero(p.visible(min_score)) for p in poses]
    pts = np.concatenate([p.keypoints[i] for p, i in zip(poses, picks, strict=True)] or [np.empty((0, 2))])
    if not len(pts):
        return [Carried(replace(p, scores=np.zeros_like(p.scores)), 0.0, 0.0) for p in poses]
    p0 = pts.astype(np.float32).reshape(-1, 1, 2)
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(prev_gray, gray, p0, p0.copy(), winSize=LK_WINDOW, maxLevel=LK_LEVELS,
                                          criteria=LK_CRITERIA)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(gray, prev_gray, p1, p1.copy(), winSize=LK_WINDOW, maxLevel=LK_LEVELS,
                                            criteria=LK_CRITERIA)
    p1, back = np.asarray(p1), np.asarray(back)
    fb = np.linalg.norm((back - p0).reshape(-1, 2), axis=1)
    ok = (np.asarray(st1).ravel() == 1) & (np.asarray(st2).ravel() == 1) & np.isfinite(fb) & (fb <= FB_MAX_PX)
    moved = p1.reshape(-1, 2).astype(float)
    out, start = [], 0
    for pose, idx in zip(poses, picks, strict=True):
        n = len(idx)
        out.append(_carry_one(pose, idx, moved[start:start + n], ok[start:start + n], fb[start:start + n]))
        start += n
    return out


def _carry_one(pose: Pose, idx: np.ndarray, moved: np.ndarray, ok: np.ndarray, fb: np.ndarray) -> Carried:
    kps, scores = pose.keypoints.copy(), pose.scores.copy()
    sd = np.zeros(17) if pose.carried_sd_px is None else pose.carried_sd_px.copy()
    lost = np.ones(17, bool)
    lost[idx[ok]] = False
    step = np.maximum(fb[ok] / 2, FLOW_FLOOR_PX)
    old = kps[idx[ok]].copy()
    kps[idx[ok]] = moved[ok]
    sd[idx[ok]] = np.hypot(sd[idx[ok]], step)
    scores[lost] = 0.0  # a point the flow lost is absent until the next key frame
    kept = float(ok.mean()) if len(ok) else 0.0
    motion = float(np.median(np.linalg.norm(moved[ok] - old, axis=1))) if ok.any() else 0.0
    box = _follow(pose.box, old, moved[ok]) if ok.sum() >= 2 else pose.box
    return Carried(replace(pose, keypoints=kps, scores=scores, box=box, carried_sd_px=sd), kept, motion)


def _follow(box, old: np.ndarray, new: np.ndarray):
    """The box moved by the points' median shift and scaled by the median change of their spread."""
    if box is None:
        return None
    c_old, c_new = np.median(old, axis=0), np.median(new, axis=0)
    r_old = np.linalg.norm(old - c_old, axis=1)
    r_new = np.linalg.norm(new - c_new, axis=1)
    good = r_old > 1.0
    s = float(np.median(r_new[good] / r_old[good])) if good.any() else 1.0
    s = s if math.isfinite(s) and 0.5 < s < 2.0 else 1.0
    x1, y1, x2, y2 = box
    cx, cy = (x1 + x2) / 2 - c_old[0], (y1 + y2) / 2 - c_old[1]  # box centre relative to the points
    hw, hh = (x2 - x1) / 2 * s, (y2 - y1) / 2 * s
    nx, ny = c_new[0] + cx * s, c_new[1] + cy * s
    return (float(nx - hw), float(ny - hh), float(nx + hw), float(ny + hh))
