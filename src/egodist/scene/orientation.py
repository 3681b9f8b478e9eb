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
  pose estimator's left/right labels are unreliable, as they are for people seen from behind
  (every cost is a mixture of the labels as given and, with a 15% chance, all swapped).
The body cost uses the head cues with head = body (weakened); the head cost uses head cues only.
Confidence is the posterior mass within +-30 degrees of the best angle (cost read as -2 log p);
sd is the posterior's circular SD, which the group detector uses to weight the orientation.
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
# Pose estimators sometimes swap the left/right labels of a whole body (mostly for people seen
# from behind); the shoulder/hip order is then read as a mixture with this swap probability.
LR_SWAP_PROB = 0.15

_GRID = np.radians(np.arange(-180.0, 180.0, 1.0))


@dataclass(frozen=True)
class Orientation:
    """yaw: floor yaw (radians, REP 103); relative: alpha (radians, from the viewing ray);
    confidence in [0, 1]; sd: circular SD of the posterior (radians; large when bimodal);
    view: which side of the person the camera sees."""

    yaw: float
    relative: float
    confidence: float
    sd: float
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


class _Lateral:
    """Image-lateral offsets, in metres across the viewing ray at the person, of keypoints from a
    reference pixel. Each keypoint's ray is turned into a horizontal bearing on the floor (through
    the intrinsics and the camera pitch), so points above one another on the person share a
    bearing even when the camera looks down; offset = -floor range * bearing difference
    (positive = to the camera's right, like image u)."""

    def __init__(self, pose: Pose, fx: float, fy: float, cx: float, cy: float, range_m: float,
                 pitch_deg: float, min_score: float):
        self.pose, self.range_m, self.min_score = pose, range_m, min_score
        self.fx, self.fy, self.cx, self.cy = fx, fy, cx, cy
        t = math.radians(pitch_deg)
        self.c, self.s = math.cos(t), math.sin(t)

    def bearing(self, u: float, v: float) -> float:
        # optical ray (x right, y down, z fwd) -> REP (fwd, left, up) -> pitched: fwd' = fwd c + up s
        xr, yr = (u - self.cx) / self.fx, (v - self.cy) / self.fy
        fwd, left, up = 1.0, -xr, -yr
        return math.atan2(left, fwd * self.c + up * self.s)

    def ref(self, uv) -> float:
        return self.bearing(float(uv[0]), float(uv[1]))

    def __call__(self, name: str, ref_bearing: float) -> float | None:
        xy, s = self.pose.point(name)
        if s < self.min_score or not np.isfinite(xy).all():
            return None
        d = (self.bearing(float(xy[0]), float(xy[1])) - ref_bearing + math.pi) % (2 * math.pi) - math.pi
        return -self.range_m * d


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


def _head_offset_cost(lat: _Lateral, ref_b: float, sd_px_m: float, grid: np.ndarray) -> np.ndarray:
    cost = np.zeros_like(grid)
    sd = math.hypot(HEAD_SD_M, sd_px_m)
    for name, (a, b) in HEAD_MODEL.items():
        obs = lat(name, ref_b)
        if obs is None:
            continue
        pred = -a * np.sin(grid) - b * np.cos(grid)
        cost += ((obs - pred) / sd) ** 2
    return cost


def _pair_cost(lat: _Lateral, left: str, right: str, width: float, ref_b: float, sd_px_m: float,
               grid: np.ndarray) -> np.ndarray | None:
    lo = lat(left, ref_b)
    ro = lat(right, ref_b)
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
    resultant = abs(complex((p * np.cos(_GRID)).sum(), (p * np.sin(_GRID)).sum()))
    sd = math.sqrt(-2 * math.log(min(max(resultant, 1e-12), 1.0)))
    return Orientation(float(_wrap(bearing + alpha)), alpha, float(p[near].sum()), sd, view_name(alpha))


def swap_left_right(pose: Pose) -> Pose:
    """The same pose with every left_/right_ keypoint label exchanged."""
    kps, scores = pose.keypoints.copy(), pose.scores.copy()
    for name, i in KP.items():
        if name.startswith("left_"):
            j = KP["right_" + name[5:]]
            kps[[i, j]] = kps[[j, i]]
            scores[[i, j]] = scores[[j, i]]
    return Pose(kps, scores, pose.box, pose.score, dict(pose.extra), pose.layout)


def _costs(pose: Pose, camera, range_m: float, pitch_deg: float, min_score: float):
    """(body cost, head cost) over the grid for one labelling; None where the points are missing."""
    lat = _Lateral(pose, camera.fx, camera.fy, camera.cx, camera.cy, range_m, pitch_deg, min_score)
    ref = None
    for a, b in (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip")):
        pa, sa = pose.point(a)
        pb, sb = pose.point(b)
        if min(sa, sb) >= min_score and np.isfinite(pa).all() and np.isfinite(pb).all():
            ref = (pa + pb) / 2
            break
    if ref is None:
        return None, None
    ref_b = lat.ref(ref)
    sd_px_m = KEYPOINT_SD_PX * range_m / camera.fx
    grid = _GRID
    vis = _visibility_cost(pose, min_score, grid)
    has_head = any(pose.point(n)[1] >= min_score for n in HEAD_MODEL)
    head_cost = _head_offset_cost(lat, ref_b, sd_px_m, grid) if has_head else 0.0
    body_terms = [c for c in (
        _pair_cost(lat, "left_shoulder", "right_shoulder", SHOULDER_WIDTH_M, ref_b, sd_px_m, grid),
        _pair_cost(lat, "left_hip", "right_hip", HIP_WIDTH_M, ref_b, sd_px_m, grid),
    ) if c is not None]
    body = sum(body_terms) + 0.5 * vis + 0.5 * head_cost if body_terms else None
    head = vis + head_cost if has_head else None
    return body, head


def _mixture(straight, swapped):
    """-2 log of the label-swap mixture of two costs (-2 log p each)."""
    if straight is None:
        return None
    m = np.minimum(straight, swapped)
    return m - 2 * np.log((1 - LR_SWAP_PROB) * np.exp(-(straight - m) / 2)
                          + LR_SWAP_PROB * np.exp(-(swapped - m) / 2))


def estimate_orientation(
    pose: Pose,
    camera,
    range_m: float,
    bearing_rad: float,
    *,
    pitch_deg: float = 0.0,
    min_score: float = 0.2,
) -> tuple[Orientation | None, Orientation | None]:
    """(body, head) orientation of one person.

    ``camera``: a CameraModel with intrinsics at the pose's image size; ``range_m`` and
    ``bearing_rad``: the torso point's horizontal distance and direction from the camera on the
    floor (REP 103, atan2(y, x)); ``pitch_deg``: camera pitch, positive down.
    Body needs both shoulders (or both hips); head needs a torso reference and a head point.
    Both labellings (as given, and left/right swapped) are scored and mixed (LR_SWAP_PROB)."""
    body0, head0 = _costs(pose, camera, range_m, pitch_deg, min_score)
    body1, head1 = _costs(swap_left_right(pose), camera, range_m, pitch_deg, min_score)
    body, head = _mixture(body0, body1), _mixture(head0, head1)
    return (None if body is None else _summarise(body, bearing_rad),
            None if head is None else _summarise(head, bearing_rad))
