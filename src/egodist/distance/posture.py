"""Posture from 2D keypoints: standing, seated, crouching, bending or unknown, with the evidence.

A height or leg cue assumes an upright body: a seated person's thighs point at the camera or lie
level, a crouching one's legs fold, and every such segment then reads too far (by +50..110% on
real people). The classifier looks at the pose in a level view (egodist.distance.pitch, when the
camera's pitch is known; else the image as it is) where the world's vertical is the image's, and
measures, in units of the length each segment would have at the torso's scale (the priors' ratios
of the segment to shoulder-hip):

* ``thigh_drop``, ``shank_drop``: the vertical image extent of thigh and shank (the more upright
  side). Standing, both are about 1 (a walking stride still leaves one leg near 1); a seated
  person's thigh lies level or points at the camera (near 0) over a vertical shank; a crouching or
  kneeling one folds the shank as well.
* ``leg_drop``: hip to ankle, vertically, in torso lengths (standing ~1.7, on a chair ~0.8, a
  squat's hips sit near the heels).
* ``torso_tilt_deg``: the hips -> shoulders axis against the vertical. Bending forward (or
  sideways) tilts it; a torso can lean toward the camera by as much as it is seen to lean across,
  and then every torso segment is shortened by an unknown amount.
* ``torso_leg_ratio``: the torso's scale against straight legs' (1 when upright; a torso bent
  toward the camera keeps its direction but loses length).
* ``knee_angle_deg``, ``hip_angle_deg``: the angles in the image, of the side with the more upright
  shank and thigh (a knee folded hard with its thigh seen at length is a squat; on a chair ~90).
* ``face_seen``: 1 when the nose and an eye are seen (the person faces the camera, so a seated
  person's knees are nearer than the hips), else 0.

Decision (first that holds): no shoulder or no hip: unknown; legs seen and the thigh not upright
(thigh_drop < 0.6): crouching when the legs fold too (a knee angle < 60 degrees with its thigh seen
at >= 0.6 of its length, on either side, or 0 <= leg_drop < 0.55), else seated; a vertical thigh
over a level shank (kneeling): crouching; torso tilted >= 30 degrees, or shortened against straight
legs (ratio < 0.85): bending; legs upright: standing; no legs seen: unknown (or bending, by the
torso alone). Thresholds are geometric (a segment 53 degrees off the vertical has a drop of 0.6; a
ratio of 0.85 is a torso bent 32 degrees out of the image), not fitted to the benchmark.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from egodist.distance import priors as P
from egodist.distance.measure import DEFAULT_MIN_SCORE
from egodist.pose.base import KP, Pose

Posture = Literal["standing", "seated", "crouching", "bending", "unknown"]
POSTURES: tuple[Posture, ...] = ("standing", "seated", "crouching", "bending", "unknown")

UPRIGHT_DROP = 0.6  # a segment within ~53 degrees of the vertical
FOLDED_SHANK_DROP = 0.5
FOLDED_KNEE_DEG = 60.0  # a chair bends the knee to ~90 degrees, a squat to ~30-50
SQUAT_LEG_DROP = 0.55  # hips within ~0.27 m of the ankles, vertically, for a 0.49 m torso
BEND_TILT_DEG = 30.0
BEND_RATIO = 0.7  # a torso bent 46 degrees out of the image; real proportions (ANSUR II) reach 0.76 upright
# The cues an upright body is needed for: refused for seated and crouching people.
LEG_CUES = ("hip_knee", "knee_ankle", "ear_ankle")
TORSO_CUES = ("ear_torso", "shoulder_hip", "ear_hip")
# A bent torso's extra log-SD: as much out of the image plane as across it, -log cos(tilt), at most this.
MAX_BEND_LOG_SD = 0.5
# A feature counts against standing only when past its threshold by this many of its own noise SDs
# (from the keypoint noise the estimator assumes, egodist.distance.cues.keypoint_sd_px): more for a
# bend, whose consequences for a standing person misread are larger (its legs moved, its torso
# widened), less for the legs, a trade-off: measured on 2000 everyday-standing ANSUR II people at the
# assumed noise and 300 seated ones (benchmarks/posture.py), 0.5 reads 1.5% of the standing seated
# (their shanks then moved ~0.4 m nearer) and finds 97% of the seated; 1.0: 0.3% and 79%.
EVIDENCE_SIGMAS = 1.5
LEG_EVIDENCE_SIGMAS = 0.5


@dataclass(frozen=True)
class PostureResult:
    """The posture, the numbers it was read from (JSON-ready), and what it does to the cues."""

    posture: Posture
    evidence: dict[str, float | None] = field(default_factory=dict)
    bend_log_sd: float = 0.0  # extra log-SD for the torso cues (a bent torso's unknown foreshortening)

    @property
    def facing_camera(self) -> bool:
        """The face is seen (nose and an eye): the person's front half faces the camera."""
        return bool(self.evidence.get("face_seen"))

    @property
    def folded(self) -> bool:
        """Seated, crouching or bending: not a standing body (no standing height; its cues shortened)."""
        return self.posture in ("seated", "crouching", "bending")

    @property
    def upright_legs(self) -> bool:
        """False where the leg and height cues must not be used."""
        return self.posture not in ("seated", "crouching")

    def to_dict(self) -> dict[str, object]:
        return {"posture": self.posture, **{k: (None if v is None else round(v, 3)) for k, v in self.evidence.items()}}


def _angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Angle at b between b->a and b->c, degrees."""
    u, v = a - b, c - b
    n = float(np.hypot(*u) * np.hypot(*v))
    if n <= 0:
        return math.nan
    return math.degrees(math.acos(max(-1.0, min(1.0, float(u @ v) / n))))


def classify(pose: Pose, min_score: float = DEFAULT_MIN_SCORE, noise_px: np.ndarray | None = None) -> PostureResult:
    """The posture of one pose (pixels of a pinhole camera, best in the level view).

    ``noise_px``: per-keypoint SD of each coordinate in pixels (egodist.distance.cues.keypoint_sd_px);
    with it, each feature must pass its threshold by EVIDENCE_SIGMAS of its own noise before it
    counts against standing (a noisy hip must not make a standing person seated). None: no margin."""
    xy = np.asarray(pose.keypoints, dtype=float)
    ok = pose.visible(min_score)
    sdk = np.zeros(17) if noise_px is None else np.asarray(noise_px, dtype=float)
    k_sig = 0.0 if noise_px is None else EVIDENCE_SIGMAS
    k_leg = 0.0 if noise_px is None else LEG_EVIDENCE_SIGMAS

    def mid(*names: str) -> tuple[np.ndarray, float] | None:
        seen = [KP[n] for n in names if ok[KP[n]]]
        if not seen:
            return None
        # sum / n: what mean computes, without its overhead
        return xy[seen].sum(axis=0) / len(seen), float(np.sqrt(np.sum(sdk[seen] ** 2)) / len(seen))

    shm, hipm = mid("left_shoulder", "right_shoulder"), mid("left_hip", "right_hip")
    if shm is None or hipm is None:
        return PostureResult("unknown", {"torso_tilt_deg": None})
    (sh, s_sh), (hip, s_hip) = shm, hipm
    v = sh - hip
    torso_px = float(np.hypot(*v))
    if torso_px < 1.0:
        return PostureResult("unknown", {"torso_tilt_deg": None})
    s_torso = math.hypot(s_sh, s_hip)  # noise of the torso's length (and of its end across it)
    # d(torso length)/d(keypoint): the features below divide by it, and share its hips with the legs,
    # so their noise is propagated through every keypoint together (a hip read low lengthens the torso
    # and shortens the thigh at once: treated apart, that read 0.9% of standing people as bent and 1.7%
    # as seated).
    u_t = v / torso_px
    sh_seen = [KP[n] for n in ("left_shoulder", "right_shoulder") if ok[KP[n]]]
    hip_seen = [KP[n] for n in ("left_hip", "right_hip") if ok[KP[n]]]
    grad_t = np.zeros((17, 2))
    grad_t[sh_seen] += u_t / len(sh_seen)
    grad_t[hip_seen] -= u_t / len(hip_seen)

    def sd_of(grad: np.ndarray) -> float:
        """SD of a feature from its gradient over the keypoints (per-axis noise sdk, independent)."""
        return float(np.sqrt(np.sum(sdk[:, None] ** 2 * grad ** 2)))
    tilt = math.degrees(math.atan2(abs(float(v[0])), -float(v[1])))  # 0 upright, 90 level, 180 upside down
    s_tilt = math.degrees(s_torso / torso_px)
    torso_m = P.PRIORS["shoulder_hip"].length_m
    thigh_px = torso_px * P.PRIORS["hip_knee"].length_m / torso_m  # each segment at the torso's scale
    shank_px = torso_px * P.PRIORS["knee_ankle"].length_m / torso_m
    thigh_drop = shank_drop = leg_drop = knee_angle = hip_angle = None
    s_td = s_sd = 0.0
    legs: list[tuple[float, np.ndarray]] = []  # (scale, gradient of the leg's length) of each straight leg
    side_on_fold = False  # a knee bent hard with its thigh seen at length (not turned toward the camera)
    for side in ("left", "right"):
        h, k, a, s = (KP[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "shoulder"))
        if not (ok[h] and ok[k]):
            continue
        td = float(xy[k, 1] - xy[h, 1]) / thigh_px
        if thigh_drop is None or td > thigh_drop:
            g = -td / torso_px * grad_t  # thigh_px is the torso's length at the thigh's scale
            g[k, 1] += 1.0 / thigh_px
            g[h, 1] -= 1.0 / thigh_px
            thigh_drop, s_td = td, sd_of(g)
            hip_angle = _angle(xy[s], xy[h], xy[k]) if ok[s] else None
        if ok[a]:
            sd = float(xy[a, 1] - xy[k, 1]) / shank_px
            ld = float(xy[a, 1] - xy[h, 1]) / torso_px
            angle = _angle(xy[h], xy[k], xy[a])
            if shank_drop is None or sd > shank_drop:
                g = -sd / torso_px * grad_t
                g[a, 1] += 1.0 / shank_px
                g[k, 1] -= 1.0 / shank_px
                shank_drop, knee_angle, s_sd = sd, angle, sd_of(g)
            thigh_len = float(np.hypot(*(xy[k] - xy[h]))) / thigh_px
            side_on_fold |= bool(angle < FOLDED_KNEE_DEG and thigh_len >= UPRIGHT_DROP)
            leg_drop = ld if leg_drop is None else max(leg_drop, ld)
            # Scale of a straight leg (pixels per metre of thigh + shank), against the torso's.
            if td >= UPRIGHT_DROP and sd >= UPRIGHT_DROP:
                leg_m = P.PRIORS["hip_knee"].length_m + P.PRIORS["knee_ankle"].length_m
                thigh_v, shank_v = xy[k] - xy[h], xy[a] - xy[k]
                n1, n2 = float(np.hypot(*thigh_v)), float(np.hypot(*shank_v))
                g = np.zeros((17, 2))
                if n1 > 0 and n2 > 0:
                    g[h] -= thigh_v / n1
                    g[k] += thigh_v / n1 - shank_v / n2
                    g[a] += shank_v / n2
                legs.append(((n1 + n2) / leg_m, g / leg_m))
    # Both straight legs' mean scale (the longer one alone would be biased long by the noise).
    leg_scale = float(np.mean([g[0] for g in legs])) if legs else None
    ratio = None if leg_scale is None else (torso_px / torso_m) / leg_scale
    s_ratio = 0.0
    if ratio is not None and leg_scale is not None:
        g_log = grad_t / torso_px - sum(g[1] for g in legs) / len(legs) / leg_scale  # d log(ratio)
        s_ratio = ratio * sd_of(g_log)
    evidence: dict[str, float | None] = {
        "torso_tilt_deg": tilt, "thigh_drop": thigh_drop, "shank_drop": shank_drop, "leg_drop": leg_drop,
        "torso_leg_ratio": ratio, "knee_angle_deg": knee_angle, "hip_angle_deg": hip_angle,
        "face_seen": float(bool(ok[KP["nose"]] and (ok[KP["left_eye"]] or ok[KP["right_eye"]]))),
        "noise_thigh_drop": s_td if noise_px is not None else None,
        "noise_torso_leg_ratio": s_ratio if noise_px is not None and ratio is not None else None}
    # A torso leaning across the image may lean as far toward the camera; one shortened against
    # straight legs has lost that much length.
    bend = 0.0
    if tilt - k_sig * s_tilt >= BEND_TILT_DEG:
        bend = -math.log(max(math.cos(math.radians(min(tilt, 89.0))), 1e-3))
    # In log space: the ratio's noise is relative, and a torso noise made short has a small s_ratio too.
    if ratio is not None and ratio > 0 and \
            math.log(ratio) + k_sig * s_ratio / ratio < math.log(BEND_RATIO):
        bend = max(bend, -math.log(ratio))
    bend = min(bend, MAX_BEND_LOG_SD)
    bent = bend > 0
    if thigh_drop is not None and thigh_drop + k_leg * s_td < UPRIGHT_DROP:
        # Folded: the knee bent hard, or the hips down near the feet (legs raised above the hips, as
        # on a person sitting on the floor, are seated, not folded).
        folded = side_on_fold or (leg_drop is not None and 0 <= leg_drop < SQUAT_LEG_DROP)
        return PostureResult("crouching" if folded else "seated", evidence, bend)
    if shank_drop is not None and shank_drop + k_leg * s_sd < FOLDED_SHANK_DROP:  # upright thigh, level shank
        return PostureResult("crouching", evidence, bend)
    if bent:
        return PostureResult("bending", evidence, bend)
    if thigh_drop is not None:
        return PostureResult("standing", evidence, 0.0)
    return PostureResult("unknown", evidence, 0.0)
