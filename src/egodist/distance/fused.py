"""The fused estimator: every body segment gives a depth, combined robustly with an honest interval.

Each cue's log-depth y_i = log z + s + e_i + n_i (egodist.distance.cues): s is the person's overall
size (shared by all cues, so it never averages out), e_i the segment's own proportion, n_i keypoint
noise (propagated from per-keypoint noise through the segment's geometry; cues that share keypoints
are correlated, so ear-hip, which repeats ear-torso + shoulder-hip, is used only when one of them is
missing, and each cue enters with its own variance). The cues are combined by a posterior over
log-depth in which each cue is clean, foreshortened or wrong: foreshortening only ever shortens a
segment (a seated person's thighs, a bent knee, a leaning torso), which makes its depth too LARGE,
so the prior has a tail on the far side only; a wrong keypoint can go either way. The 68% / 95%
intervals are quantiles of that posterior with the shared body-size spread convolved in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from egodist.camera import CameraModel
from egodist.distance import priors as P
from egodist.distance.cues import Cue, cue_covariance, focal_along, focal_lengths, keypoint_sd_px, measure_cues
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.intervals import Interval, linear_sd_m
from egodist.distance.measure import DEFAULT_MIN_SCORE, measure_ear_torso, torso_point
from egodist.distance.pitch import level_view
from egodist.distance.posture import PostureResult, classify
from egodist.pose.base import Pose

# One global factor on every cue's SD for model error the terms leave out (docs/accuracy.md).
INTERVAL_SCALE = 1.0


@dataclass(frozen=True)
class Fusion:
    """The combined posterior of one pose's cues (log-depth inside, metres in the fields named _m)."""

    depth_m: float
    log_sd: float  # half-width of the 68% interval in log-depth
    interval68: tuple[float, float]
    interval95: tuple[float, float]
    used: list[int]
    rejected: dict[int, str]
    y: np.ndarray
    sd: np.ndarray
    weights: np.ndarray  # posterior probability that each cue is "clean" (neither shortened nor wrong)
    posture: PostureResult | None = None
    pitch_deg: float | None = None  # the camera pitch the cues were measured with (level view), if known


def _emg_pdf(r: np.ndarray, sd: np.ndarray, scale: float) -> np.ndarray:
    """Density of r = f + e, f ~ Exponential(scale) >= 0 (foreshortening), e ~ N(0, sd^2)."""
    lam = 1.0 / scale
    arg = (lam * sd * sd - r) / (sd * math.sqrt(2.0))
    return 0.5 * lam * np.exp(0.5 * lam * lam * sd * sd - lam * r) * special_erfc(arg)


def special_erfc(x: np.ndarray) -> np.ndarray:
    from scipy.special import erfc

    return erfc(x)


def combine(y: np.ndarray, sd: np.ndarray, grid_step: float = 0.004) -> tuple[float, Interval, Interval, np.ndarray]:
    """Posterior over log-depth x from cues y_i = x + e_i (+ f_i >= 0 when foreshortened).

    Each cue is clean with probability 1 - P_SHORT - P_WRONG (Gaussian, SD ``sd``), shortened
    by foreshortening with probability P_SHORT (so it reads too FAR: an exponential tail of
    scale SHORT_SCALE on the far side only), or wrong (a keypoint on something else) with
    probability P_WRONG (flat over +-WRONG_HALF_WIDTH). Flat prior on x. The overall body-size
    term, shared by all cues, is convolved in afterwards. Returns (median, 68% interval, 95%
    interval, clean probabilities at the median), all in log-depth. A 0.004 grid is within 1e-4 of a
    0.0005 grid in log-depth (quantiles are read at the bins' right edges), at a quarter of the cost."""
    y = np.asarray(y, float)
    sd = np.asarray(sd, float)
    lo, hi = y.min() - 1.5, y.max() + 1.5
    x = np.arange(lo, hi, grid_step)
    r = y[None, :] - x[:, None]  # cue minus candidate: > 0 means the cue says farther
    clean = (1 - P_SHORT - P_WRONG) * np.exp(-0.5 * (r / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
    short = P_SHORT * _emg_pdf(r, sd[None, :], SHORT_SCALE)
    wrong = P_WRONG / (2 * WRONG_HALF_WIDTH)
    like = clean + short + wrong
    logpost = np.log(like).sum(axis=1)
    post = np.exp(logpost - logpost.max())
    # Shared body size: every cue scales together, so it widens the posterior without moving it.
    k = np.arange(-4 * P.SIZE_SD, 4 * P.SIZE_SD + grid_step / 2, grid_step)
    post = np.convolve(post, np.exp(-0.5 * (k / P.SIZE_SD) ** 2), mode="same")
    cdf = np.cumsum(post)
    cdf /= cdf[-1]
    edges = x + grid_step / 2  # cdf[i] is the mass of the bins up to x[i], i.e. to its right edge
    q = lambda p: float(np.interp(p, cdf, edges))  # noqa: E731
    med = q(0.5)
    i = int(np.argmin(np.abs(x - med)))
    p_clean = clean[i] / like[i]
    return med, (q(0.1587), q(0.8413)), (q(0.025), q(0.975)), p_clean


# Priors of the mixture (physical guesses, not fitted to the benchmark): one cue in five is
# shortened, by 25% on average when it is; one in twenty is wrong.
P_SHORT = 0.2
SHORT_SCALE = 0.25
P_WRONG = 0.05
WRONG_HALF_WIDTH = 2.0


def fuse(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE) -> tuple[Fusion | None, list[Cue]]:
    """(Fusion, cues) for one pose, or (None, cues) when no cue can be measured (or every one is refused).

    With the camera's pitch known the cues are measured in the level view (egodist.distance.pitch) and
    every depth is the torso point's; the posture (egodist.distance.posture) gates the cues."""
    fx, fy = focal_lengths(camera)
    level = level_view(pose, camera, fx, fy, min_score)
    seen = pose if level is None else level.pose
    posture = classify(seen, min_score)
    cues = measure_cues(seen, min_score, posture)
    if not cues:
        return None, cues
    f = math.sqrt(fx * fy)
    to_torso = 0.0 if level is None else math.log(level.depth_factor)  # level distance -> torso point's depth
    # Each cue's depth, moved to the torso's (a seated person's shank is nearer), then to the torso point's.
    y = np.array([math.log(max(c.length_m * focal_along(c.direction, fx, fy) / c.length_px + c.depth_shift_m, 1e-3))
                  for c in cues]) + to_torso
    own = np.array([math.hypot(c.prior.own_log_sd, c.extra_log_sd) for c in cues])
    keep = [i for i, c in enumerate(cues) if not c.refused]
    if not keep or not np.isfinite(y).all():
        return None, cues
    z0 = math.exp(float(np.median(y[keep])))
    # A segment away from the torso point in depth (a seated person's legs): that offset, relative to the depth.
    own = np.hypot(own, np.array([c.depth_offset_m for c in cues]) / z0)
    sd_kp = keypoint_sd_px(z0, f, camera.image_size)
    sd = np.sqrt(np.diag(cue_covariance(cues, sd_kp)) + own ** 2) * INTERVAL_SCALE
    med, i68, i95, p_kept = combine(y[keep], sd[keep])
    p_clean = np.zeros(len(cues))
    p_clean[keep] = p_kept
    used = [i for i in keep if p_clean[i] >= 0.5]
    rejected: dict[int, str] = {i: cues[i].refused for i in range(len(cues)) if cues[i].refused}
    for i in keep:
        if i not in used:
            side = "too far (segment foreshortened?)" if y[i] > med else "too near (wrong keypoint?)"
            rejected[i] = f"{side}: {(y[i] - med) / sd[i]:+.1f} sigma, P(clean) = {p_clean[i]:.2f}"
    return Fusion(math.exp(med), 0.5 * (i68[1] - i68[0]), (math.exp(i68[0]), math.exp(i68[1])),
                  (math.exp(i95[0]), math.exp(i95[1])), used, rejected, y, sd, p_clean, posture,
                  None if level is None else level.pitch_deg), cues


def fused_distance(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE) -> DistanceEstimate:
    """METHODS["fused"]: the depth from all segment cues, with per-cue details in ``cues``."""
    m = measure_ear_torso(pose, min_score)
    # The paper's measurement and torso point (OpenPose's Neck when given) are reported as they are.
    est = DistanceEstimate.measured(m.value, None if m.ok else torso_point(pose, min_score, fallback=True))
    fusion, cues = fuse(pose, camera, min_score)
    if fusion is None:
        if any(c.refused for c in cues):
            return est.refused("every measurable body segment refused: " + "; ".join(
                f"{c.name} {c.refused}" for c in cues if c.refused))
        return est.refused("no body segment measurable (need an ear and both shoulders, or shoulders and hips, "
                           "or a leg)")
    details = tuple({
        "cue": c.name, "length_px": round(c.length_px, 2), "prior_m": round(c.length_m, 4),
        "depth_m": round(math.exp(fusion.y[i]), 3), "log_sd": round(float(fusion.sd[i]), 4),
        "p_clean": round(float(fusion.weights[i]), 3), "used": i in fusion.used,
        **({"rejected": fusion.rejected[i]} if i in fusion.rejected else {}),
        **({"note": c.note} if c.note else {}),
    } for i, c in enumerate(cues))
    out = est.with_depth(fusion.depth_m, linear_sd_m(fusion.depth_m, fusion.log_sd), fusion.interval68,
                         fusion.interval95, details)
    if fusion.posture is not None:
        out = replace(out, posture=fusion.posture.posture, posture_evidence=fusion.posture.to_dict())
    return out
