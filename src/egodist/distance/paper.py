"""The paper's cue ("paper" method): Equation (1) inverted on the ear-torso pixel distance D_et."""

from __future__ import annotations

import math

from egodist.camera import EAR_TORSO_LENGTH_M, EAR_TORSO_LENGTH_SD_M, CameraModel
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.intervals import log_intervals, log_sd_of_cv, upper_sd_m
from egodist.distance.measure import DEFAULT_MIN_SCORE, measure_ear_torso
from egodist.distance.population import ADULTS, SEGMENTS
from egodist.pose.base import Pose

# Relative SD (a linear CV) of the paper's cue from body size alone: ANSUR II ear-torso length, 10.4%.
PAPER_RELATIVE_SD = EAR_TORSO_LENGTH_SD_M / EAR_TORSO_LENGTH_M
PAPER_LOG_SD = log_sd_of_cv(PAPER_RELATIVE_SD)  # the same spread as a log-SD
# Keypoint localisation noise (px, per point) for the error bar: MoveNet-class models are good
# to a few pixels on a person of a few hundred pixels.
KEYPOINT_SD_PX = 3.0
# The interval's person-constant part: the ear-torso length over ANSUR II men and women (log-SD
# 0.094) and where a model puts ear and shoulder on the landmarks (egodist.distance.population).
_I = SEGMENTS.index("ear_torso")
PAPER_SYSTEMATIC_LOG_SD = math.sqrt(float(ADULTS.log_cov[_I, _I] + ADULTS.convention_cov[_I, _I]))
# D_et is the 2D ear-to-neck distance: the ear's sideways offset (0 in profile, 7 cm frontal) makes
# it 0-8% longer with the person's yaw; uniform over that range, an SD of 2.3% that changes as the
# person turns (not constant along a track).
VIEW_LOG_SD = 0.023


def paper_distance(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE) -> DistanceEstimate:
    """The paper's cue: depth from Equation (1) inverted, with a body-size + keypoint-noise error bar."""
    m = measure_ear_torso(pose, min_score)
    if m.value is None:
        return DistanceEstimate(reason=m.reason)
    et = m.value
    est = DistanceEstimate.measured(et)
    depth = camera.depth(et.d_et_px, aligned=False)
    if not math.isfinite(depth) or depth <= 0:
        return est.refused(f"D_et = {et.d_et_px:.1f} px is at or below the profile's a = {camera.a:.1f} px")
    # Body size, the view and the two keypoints' noise are independent relative errors.
    keypoints = log_sd_of_cv(math.sqrt(2) * KEYPOINT_SD_PX / et.d_et_px)
    systematic = math.hypot(PAPER_SYSTEMATIC_LOG_SD, camera.focal_log_sd)
    log_sd = math.sqrt(systematic ** 2 + VIEW_LOG_SD ** 2 + keypoints ** 2)
    return est.with_depth(depth, upper_sd_m(depth, log_sd), *log_intervals(depth, log_sd),
                          systematic_log_sd=systematic)
