"""The geometric baseline ("torso" method): a fixed 0.48 m mid-shoulder to mid-hip segment."""

from __future__ import annotations

import math

from egodist.camera import CameraModel
from egodist.distance.cues import cue_covariance, focal_along, focal_lengths, keypoint_sd_px, measure_cues
from egodist.distance.equation1 import Equation1
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.intervals import log_intervals, log_normal_sd_m, log_sd_of_cv
from egodist.distance.measure import DEFAULT_MIN_SCORE, torso_point
from egodist.pose.base import Pose

BASELINE_TORSO_M = 0.48  # the geometric baseline's fixed shoulder-hip length


def torso_distance(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE, *,
                   equation1: Equation1 | None = None) -> DistanceEstimate:
    """METHODS["torso"]: depth = 0.48 m * focal length / shoulder-hip length in pixels (a camera without
    intrinsics: fx = k / L of its profile's ``equation1``)."""
    est = DistanceEstimate.measured(torso=torso_point(pose, min_score, fallback=True))
    cues = [c for c in measure_cues(pose, min_score) if c.name == "shoulder_hip"]
    if not cues:
        return est.refused("no shoulder-hip segment (need a shoulder and a hip of the same side)")
    c = cues[0]
    fx, fy = focal_lengths(camera, equation1)
    depth = BASELINE_TORSO_M * focal_along(c.direction, fx, fy) / c.length_px
    sd_kp = keypoint_sd_px(depth, math.sqrt(fx * fy), camera.image_size)
    systematic = math.hypot(log_sd_of_cv(c.prior.cv), camera.focal_log_sd)
    log_sd = math.sqrt(float(cue_covariance([c], sd_kp)[0, 0]) + systematic ** 2)
    detail = {"cue": c.name, "length_px": round(c.length_px, 2), "prior_m": BASELINE_TORSO_M}
    return est.with_depth(depth, log_normal_sd_m(depth, log_sd), *log_intervals(depth, log_sd), cues=(detail,),
                          systematic_log_sd=systematic)
