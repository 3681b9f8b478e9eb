"""3D COCO-17 skeletons of measured human proportions, projected through a pinhole camera (test helper).

The bodies are NOT built from the fused estimator's priors (Winter's ratios of stature, in
egodist.distance.priors), so that recovering a depth is not circular. Their vertical segments
come from ANSUR II (Gordon et al. 2014, the 2012 US Army anthropometric survey; statistics computed
from the public data), landmark heights from the floor up: ankle (lateral malleolus) height, ankle
-> knee (mid patella), knee -> hip (trochanterion), hip -> shoulder (acromion), shoulder -> ear
(tragion). ``random_body`` draws a sex (even mix), then the five segments from that sex's
multivariate normal (means, SDs and correlations below); ``MEAN_BODY`` is the even-mix mean.

ANSUR II's acromion - trochanterion (0.515 m mixed) is longer than Winter's 0.288 H (0.487 m) that
the shoulder_hip prior uses, and its knee -> ankle shorter: on these bodies the fused estimator
is biased by a few percent, as it would be on real people. Tests bound that by docs/accuracy.md.

The ear sits 7.25 cm beside the midline (half the bitragion breadth), shoulders 18 cm and hips
9 cm either side; widths, the head and the arms scale with the body's ear height.
Body frame: x to the person's left, y up, z forward (the way the person faces).
Camera frame (OpenCV): x right, y down, z forward; the camera is level at ``camera_height``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from egodist.pose.base import KP, Pose

# ANSUR II, mm: [ankle height, ankle->knee, knee->hip, hip->shoulder, shoulder->ear].
ANSUR_II = {
    "men": (
        [72.9, 415.5, 412.5, 539.8, 184.3],
        [5.7, 26.2, 26.9, 33.4, 17.2],
        [[1, .25, .24, .35, .07], [.25, 1, .59, .23, .16], [.24, .59, 1, -.03, .21],
         [.35, .23, -.03, 1, -.07], [.07, .16, .21, -.07, 1]],
    ),
    "women": (
        [62.7, 386.3, 396.3, 489.7, 166.9],
        [5.1, 24.5, 23.3, 29.3, 15.5],
        [[1, .19, .26, .3, .17], [.19, 1, .63, .26, .19], [.26, .63, 1, .04, .22],
         [.3, .26, .04, 1, .04], [.17, .19, .22, .04, 1]],
    ),
}


@dataclass(frozen=True)
class Body:
    """Vertical segments of one person, metres, from the floor up."""

    ankle: float  # floor -> ankle
    shank: float  # ankle -> knee
    thigh: float  # knee -> hip
    torso: float  # hip -> shoulder
    ear_torso: float  # shoulder -> ear
    sex: str = "mixed"

    @property
    def knee_h(self) -> float:
        return self.ankle + self.shank

    @property
    def hip_h(self) -> float:
        return self.knee_h + self.thigh

    @property
    def shoulder_h(self) -> float:
        return self.hip_h + self.torso

    @property
    def ear_h(self) -> float:
        return self.shoulder_h + self.ear_torso


def _body(mm, sex: str) -> Body:
    """A Body from ANSUR II landmark heights (mm), its ankle keypoint where a pose model puts it: above
    the lateral malleolus by the placement measured against motion capture (KEYPOINT_PLACEMENT_M)."""
    from egodist.distance.population import KEYPOINT_PLACEMENT_M

    ankle, shank, *upper = (float(v) / 1000 for v in mm)
    up = KEYPOINT_PLACEMENT_M["ankle"]
    return Body(ankle + up, shank - up, *upper, sex=sex)


MEAN_BODY = _body((np.array(ANSUR_II["men"][0]) + np.array(ANSUR_II["women"][0])) / 2, "mixed")


def random_body(rng: np.random.Generator) -> Body:
    """One adult: a sex at random (even mix), then the five segments from that sex's ANSUR II normal."""
    sex = "men" if rng.random() < 0.5 else "women"
    mean, sd, corr = (np.asarray(v, float) for v in ANSUR_II[sex])
    cov = np.outer(sd, sd) * corr
    return _body(rng.multivariate_normal(mean, cov), sex)


def standing(body: Body | None = None) -> np.ndarray:
    """(17, 3) body-frame points of an upright person, feet at y = 0."""
    b = body or MEAN_BODY
    s = b.ear_h / MEAN_BODY.ear_h  # widths, head and arms scale with the body
    ear, sh, hip, knee, ankle = b.ear_h, b.shoulder_h, b.hip_h, b.knee_h, b.ankle
    pts = {
        "nose": (0.0, ear - 0.029 * s, 0.10 * s),
        "left_eye": (0.032 * s, ear + 0.024 * s, 0.08 * s), "right_eye": (-0.032 * s, ear + 0.024 * s, 0.08 * s),
        "left_ear": (0.0725 * s, ear, 0.0), "right_ear": (-0.0725 * s, ear, 0.0),
        "left_shoulder": (0.18 * s, sh, 0.0), "right_shoulder": (-0.18 * s, sh, 0.0),
        "left_elbow": (0.2 * s, sh - 0.318 * s, 0.0), "right_elbow": (-0.2 * s, sh - 0.318 * s, 0.0),
        "left_wrist": (0.21 * s, sh - 0.563 * s, 0.02 * s), "right_wrist": (-0.21 * s, sh - 0.563 * s, 0.02 * s),
        "left_hip": (0.09 * s, hip, 0.0), "right_hip": (-0.09 * s, hip, 0.0),
        "left_knee": (0.09 * s, knee, 0.02 * s), "right_knee": (-0.09 * s, knee, 0.02 * s),
        "left_ankle": (0.09 * s, ankle, 0.0), "right_ankle": (-0.09 * s, ankle, 0.0),
    }
    return np.array([pts[n] for n in sorted(KP, key=KP.get)], dtype=float)


def seated(body: Body | None = None, seat: float = 0.45) -> np.ndarray:
    """Sitting on a chair: thighs horizontal and pointing forward, shanks vertical, torso upright."""
    b = body or MEAN_BODY
    p = standing(b)
    upper = [KP[n] for n in KP if not n.endswith(("knee", "ankle"))]
    p[upper, 1] -= b.hip_h - seat  # the upper body comes down onto the seat
    for side in ("left", "right"):
        hip = p[KP[f"{side}_hip"]]
        p[KP[f"{side}_knee"]] = (hip[0], seat, b.thigh)
        p[KP[f"{side}_ankle"]] = (hip[0], seat - b.shank, b.thigh)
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


# --- Real ANSUR II people (the public data in ../shared/data/anthropometry) ---------------------

def ansur_people(rng: np.random.Generator, n: int, keypoint_convention: bool = True) -> list[Body]:
    """``n`` real ANSUR II people, men and women in equal parts (drawn with replacement from the data).

    Each Body is the person's own landmark heights (tragion, acromion, trochanterion, lateral
    femoral epicondyle, lateral malleolus). With ``keypoint_convention`` each landmark is moved to
    where a pose model marks it, by egodist.distance.population's documented mean offset plus a draw
    of its SD for this person (how a model places a keypoint is uncertain by that much). Skips the
    calling test when the data are absent."""
    import pytest

    from egodist.distance.population import LANDMARK_OFFSET_M, LANDMARK_SD_M
    from egodist.eval import data_root

    folder = data_root() / "anthropometry"
    if not (folder / "ANSUR_II_MALE_Public.csv").exists():
        pytest.skip(f"{folder}: ANSUR II data absent")
    heights = {sex: _ansur_heights(folder, sex) for sex in ("men", "women")}
    out = []
    for _ in range(n):
        sex = "men" if rng.random() < 0.5 else "women"
        h = heights[sex]
        i = int(rng.integers(len(h["ear"])))
        mark = {k: float(v[i]) for k, v in h.items()}
        if keypoint_convention:
            mark = {k: v + LANDMARK_OFFSET_M[k] + rng.normal(0, LANDMARK_SD_M[k]) for k, v in mark.items()}
        out.append(Body(mark["ankle"], mark["knee"] - mark["ankle"], mark["hip"] - mark["knee"],
                        mark["shoulder"] - mark["hip"], mark["ear"] - mark["shoulder"], sex))
    return out


_HEIGHTS_CACHE: dict[str, dict[str, np.ndarray]] = {}


def _ansur_heights(folder, sex: str) -> dict[str, np.ndarray]:
    if sex not in _HEIGHTS_CACHE:
        import csv

        name = {"men": "ANSUR_II_MALE_Public.csv", "women": "ANSUR_II_FEMALE_Public.csv"}[sex]
        with (folder / name).open(encoding="latin-1", newline="") as fh:
            rows = list(csv.DictReader(fh))
        col = lambda k: np.array([float(r[k]) for r in rows]) / 1000.0  # noqa: E731
        _HEIGHTS_CACHE[sex] = {"ear": col("stature") - col("tragiontopofhead"), "shoulder": col("acromialheight"),
                               "hip": col("trochanterionheight"), "knee": col("lateralfemoralepicondyleheight"),
                               "ankle": col("lateralmalleolusheight")}
    return _HEIGHTS_CACHE[sex]
