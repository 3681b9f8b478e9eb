"""The paper's cue ("paper" method): Equation (1) inverted on the ear-torso pixel distance D_et."""

from __future__ import annotations

import math

import numpy as np

from egodist.camera import EAR_TORSO_LENGTH_M, EAR_TORSO_LENGTH_SD_M, CameraModel
from egodist.distance.cues import focal_lengths, pose_noise_px
from egodist.distance.equation1 import Equation1, equation1_of
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.intervals import log_intervals, log_sd_of_cv, upper_sd_m
from egodist.distance.measure import DEFAULT_MIN_SCORE, measure_ear_torso
from egodist.distance.population import ADULTS, SEGMENTS
from egodist.distance.priors import EAR_LATERAL_OFFSET_M, EAR_TORSO_M
from egodist.pose.base import KP, Pose

# Relative SD (a linear CV) of the paper's cue from body size alone: ANSUR II ear-torso length, 10.4%.
PAPER_RELATIVE_SD = EAR_TORSO_LENGTH_SD_M / EAR_TORSO_LENGTH_M
PAPER_LOG_SD = log_sd_of_cv(PAPER_RELATIVE_SD)  # the same spread as a log-SD
# Keypoint localisation noise (px, per point): the least the error bar assumes. The noise itself is
# the fused method's model (egodist.distance.cues.keypoint_sd_px: COCO's per-keypoint sigmas at the
# person's scale), so both methods' intervals rest on one noise assumption.
KEYPOINT_SD_PX = 3.0
# Factor on that noise for D_et, chosen by leave-one-dataset-out in benchmarks/accuracy.py: each
# held-out set's choice on the others was 0.5-0.75, the choice on all sets 0.5 (docs/accuracy.md).
PAPER_NOISE_SCALE = 0.5
# The interval's person-constant part: the ear-torso length over ANSUR II men and women (log-SD
# 0.094) and where a model puts ear and shoulder on the landmarks (egodist.distance.population).
_I = SEGMENTS.index("ear_torso")
PAPER_SYSTEMATIC_LOG_SD = math.sqrt(float(ADULTS.log_cov[_I, _I] + ADULTS.convention_cov[_I, _I]))
# D_et is the 2D ear-to-neck distance: the ear's sideways offset (0 in profile, 7 cm frontal) makes
# it 0-8% longer with the person's yaw; uniform over that range, an SD of 2.3% that changes as the
# person turns (not constant along a track).
VIEW_LOG_SD = 0.023
# ... and on average 3.9% longer (the mean over yaws of log(hypot(L, offset cos yaw) / L)): with k
# derived from the focal length (k = fx L, L the vertical ANSUR length) Equation 1 then reads that
# much near, so the interval for the true depth sits that much farther (the estimate stays Equation
# 1's). A fitted k (the paper's own, `egodist fit`) has the people's mean view in it: no shift.
_YAW = np.linspace(-math.pi / 2, math.pi / 2, 2001)
VIEW_LOG_MEAN = float(np.mean(np.log(np.hypot(1.0, EAR_LATERAL_OFFSET_M / EAR_TORSO_M * np.cos(_YAW)))))


def _d_et_noise_px(et, depth: float, camera: CameraModel, pose: Pose, equation1: Equation1) -> float:
    """SD (pixels) of D_et from the ear's and the torso point's noise along the ear-torso line."""
    fx, fy = focal_lengths(camera, equation1)
    sd = pose_noise_px(pose, depth, math.sqrt(fx * fy), camera.image_size)
    ear = sd[KP[f"{et.ear_side}_ear"]]
    shoulders = sd[[KP["left_shoulder"], KP["right_shoulder"]]]
    # The shoulder midpoint averages two points; OpenPose's Neck is one point of about a shoulder's noise.
    torso = math.sqrt(float(shoulders @ shoulders)) / 2 if et.torso_source == "shoulder_midpoint" else \
        float(shoulders.mean())
    return math.hypot(ear, torso)


def paper_distance(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE, *,
                   noise_scale: float | None = None, equation1: Equation1 | None = None) -> DistanceEstimate:
    """The paper's cue: depth from Equation (1) inverted, with a body-size + keypoint-noise error bar.
    ``equation1``: its parameters at the camera's image size (a profile's fit); None: k = fx * L from
    the camera (CameraError when it has no fx). ``noise_scale``: factor on the keypoint noise
    (default ``PAPER_NOISE_SCALE``)."""
    m = measure_ear_torso(pose, min_score)
    if m.value is None:
        return DistanceEstimate(reason=m.reason)
    et = m.value
    est = DistanceEstimate.measured(et)
    eq = equation1_of(camera, equation1)
    depth = eq.depth(et.d_et_px, aligned=False)
    if not math.isfinite(depth) or depth <= 0:
        return est.refused(f"D_et = {et.d_et_px:.1f} px is at or below the profile's a = {eq.a:.1f} px")
    # Body size, the view and the two keypoints' noise are independent relative errors.
    scale = PAPER_NOISE_SCALE if noise_scale is None else noise_scale
    noise_px = max(scale * _d_et_noise_px(et, depth, camera, pose, eq), math.sqrt(2) * KEYPOINT_SD_PX)
    keypoints = log_sd_of_cv(noise_px / et.d_et_px)
    systematic = math.hypot(PAPER_SYSTEMATIC_LOG_SD, camera.focal_log_sd)
    log_sd = math.sqrt(systematic ** 2 + VIEW_LOG_SD ** 2 + keypoints ** 2)
    centre = depth * math.exp(VIEW_LOG_MEAN) if eq.from_focal_length_of(camera) else depth
    return est.with_depth(depth, upper_sd_m(depth, log_sd), *log_intervals(centre, log_sd),
                          systematic_log_sd=systematic)

