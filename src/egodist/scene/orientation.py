"""Body and head orientation on the floor from COCO-17 keypoints of one person.

The relative yaw alpha is the person's facing direction measured from the camera's viewing ray
through them (alpha = pi: facing the camera; 0: turned away; +pi/2: their left side towards the
camera). The floor yaw is bearing + alpha (REP 103, 0 along +x, counter-clockwise).

Cues, all turned into one cost over a 1-degree grid of alpha:
- shoulder (and hip) line foreshortening: in metres at the person's depth the image-lateral
  separation left - right is -W cos(alpha) for a body width W (0.38 m shoulders, 0.28 m hips;
  a 0.035 m SD for body size). This gives |cos alpha| and, through the left/right order of the
  labelled points, its sign;
- lateral offsets of nose, eyes and ears from the torso point (a small head model): they give
  sin(alpha), i.e. which way a profile points;
- which head points are reported at all: nose and eyes only from the front, each ear from its
  side (soft visibility limits with a 15 degree ramp). This settles front versus back when the
  pose estimator's left/right labels are unreliable, as they are for people seen from behind.
The body cost uses the head cues with head = body (weakened); the head cost uses head cues only.
Confidence is the posterior mass within +-30 degrees of the best angle (cost read as -2 log p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egodist.pose.base import KP, Pose

SHOULDER_WIDTH_M = 0.38
HIP_WIDTH_M = 0.28
WIDTH_SD_M = 0.035
KEYPOINT_SD_PX = 3.0
# Head model: (forward, left) offsets from the point above the shoulder midpoint, metres.
HEAD_MODEL = {"nose": (0.105, 0.0), "left_eye": (0.08, 0.032), "right_eye": (0.08, -0.032),
              "left_ear": (-0.01, 0.075), "right_ear": (-0.01, -0.075)}
HEAD_SD_M = 0.03  # head model and neck-lean slack
# Visibility: (outward normal angle in the head frame, largest angle to the camera where seen).
VISIBILITY = {"nose": (0.0, 95.0), "left_eye": (10.0, 90.0), "right_eye": (-10.0, 90.0),
              "left_ear": (90.0, 105.0), "right_ear": (-90.0, 105.0)}
VISIBILITY_RAMP_DEG = 15.0
VISIBILITY_MISS = 0.1  # chance a detector misses or invents a point against the geometry
CONFIDENCE_WINDOW_DEG = 30.0

_GRID = np.radians(np.arange(-180.0, 180.0, 1.0))


@dataclass(frozen=True)
class Orientation:
    """yaw: floor yaw (radians, REP 103); relative: alpha (radians, from the viewing ray);
    confidence in [0, 1]; view: which side of the person the camera sees."""

    yaw: float
    relative: float
    confidence: float
    view: str  # "front", "back", "left side", "right side"


def view_name(alpha: float) -> str:
    a = math.degrees(_wrap(alpha))
    if abs(a) >= 135:
        return "front"
    if abs(a) <= 45:
        return "back"
    return "left side" if a > 0 else "right side"


def _wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _lateral(pose: Pose, name: str, ref_u: float, m_per_px: float, min_score: float):
    xy, s = pose.point(name)
    if s < min_score or not np.isfinite(xy).all():
        return None
    return (float(xy[0]) - ref_u) * m_per_px


def _visibility_cost(pose: Pose, min_score: float, grid: np.ndarray) -> np.ndarray:
    psi = math.pi - grid  # direction to the camera in the head frame
    cost = np.zeros_like(grid)
    for name, (normal, limit) in VISIBILITY.items():
        d = np.abs(np.degrees(_wrap(psi - math.radians(normal))))
        p_vis = 1 / (1 + np.exp((d - limit) / (VISIBILITY_RAMP_DEG / 4)))
        p_vis = VISIBILITY_MISS + (1 - 2 * VISIBILITY_MISS) * p_vis
        _, s = pose.point(name)
        cost += -2 * np.log(p_vis if s >= min_score else 1 - p_vis)
    return cost


def _head_offset_cost(pose: Pose, ref_u: float, m_per_px: float, sd_px_m: float, min_score: float,
                      grid: np.ndarray) -> np.ndarray:
    cost = np.zeros_like(grid)
    sd = math.hypot(HEAD_SD_M, sd_px_m)
    for name, (a, b) in HEAD_MODEL.items():
        obs = _lateral(pose, name, ref_u, m_per_px, min_score)
        if obs is None:
            continue
        pred = -a * np.sin(grid) - b * np.cos(grid)
        cost += ((obs - pred) / sd) ** 2
    return cost


def _pair_cost(pose: Pose, left: str, right: str, width: float, m_per_px: float, sd_px_m: float,
               min_score: float, grid: np.ndarray) -> np.ndarray | None:
    lo = _lateral(pose, left, 0.0, m_per_px, min_score)
    ro = _lateral(pose, right, 0.0, m_per_px, min_score)
    if lo is None or ro is None:
        return None
    sd = math.hypot(WIDTH_SD_M, math.sqrt(2) * sd_px_m)
    return ((lo - ro + width * np.cos(grid)) / sd) ** 2


def _summarise(cost: np.ndarray, bearing: float) -> Orientation:
    p = np.exp(-(cost - cost.min()) / 2)
    p /= p.sum()
    i = int(np.argmin(cost))
    alpha = float(_GRID[i])
    near = np.abs(np.degrees(_wrap(_GRID - alpha))) <= CONFIDENCE_WINDOW_DEG
    return Orientation(float(_wrap(bearing + alpha)), alpha, float(p[near].sum()), view_name(alpha))


def estimate_orientation(
    pose: Pose,
    depth_m: float,
    fx: float,
    cx: float,
    bearing_rad: float,
    min_score: float = 0.2,
) -> tuple[Orientation | None, Orientation | None]:
    """(body, head) orientation of one person at optical depth ``depth_m`` (the torso point's).

    ``bearing_rad`` is the person's direction from the robot on the floor (atan2(y, x), REP 103).
    Body needs both shoulders (or both hips); head needs at least one head point."""
    ls, s_l = pose.point("left_shoulder")
    rs, s_r = pose.point("right_shoulder")
    ok_sh = min(s_l, s_r) >= min_score and np.isfinite(ls).all() and np.isfinite(rs).all()
    ref_u = float((ls[0] + rs[0]) / 2) if ok_sh else None
    # Image-lateral pixels -> metres across the viewing ray at this depth (see docs/scene.md).
    b_img = math.atan2((ref_u if ref_u is not None else cx) - cx, fx)
    m_per_px = depth_m * math.cos(b_img) / fx
    sd_px_m = KEYPOINT_SD_PX * m_per_px

    grid = _GRID
    vis = _visibility_cost(pose, min_score, grid)
    head_pts = [n for n in HEAD_MODEL if pose.point(n)[1] >= min_score]

    body_terms = [c for c in (
        _pair_cost(pose, "left_shoulder", "right_shoulder", SHOULDER_WIDTH_M, m_per_px, sd_px_m, min_score, grid),
        _pair_cost(pose, "left_hip", "right_hip", HIP_WIDTH_M, m_per_px, sd_px_m, min_score, grid),
    ) if c is not None]
    body = head = None
    if ref_u is None:
        lh, s_lh = pose.point("left_hip")
        rh, s_rh = pose.point("right_hip")
        if min(s_lh, s_rh) >= min_score:
            ref_u = float((lh[0] + rh[0]) / 2)
    if body_terms:
        cost = sum(body_terms) + 0.5 * vis
        if ref_u is not None and head_pts:
            cost = cost + 0.5 * _head_offset_cost(pose, ref_u, m_per_px, sd_px_m, min_score, grid)
        body = _summarise(cost, bearing_rad)
    if head_pts and ref_u is not None:
        cost = vis + _head_offset_cost(pose, ref_u, m_per_px, sd_px_m, min_score, grid)
        head = _summarise(cost, bearing_rad)
    return body, head
