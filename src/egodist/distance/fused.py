"""The fused estimator: every body segment gives a depth, combined with an honest interval.

Each cue measures a segment's image length; with the person's real segment lengths drawn from the
ANSUR II population (egodist.distance.population: men and women, the segments' correlations),
the posterior over log-depth is exact for the population (egodist.distance.posterior). Two steps:

1. Which cues to trust. Foreshortening only ever shortens a segment (a seated person's thighs, a
   bent knee, a leaning torso), which makes its depth too LARGE, and a keypoint on something else
   can go either way. A robust mixture over log-depth, in which each cue is clean, foreshortened
   (a tail on the far side only) or wrong, gives each cue's probability of being clean; cues below
   0.5 are set aside with the reason.
2. The posterior from the clean cues and the population: its median is the depth, its 16/84% and
   2.5/97.5% quantiles the intervals, and the part of its variance that is the person's own size
   and proportions (the same in every frame: ``systematic_log_sd``) is reported apart from the
   keypoint noise, so that a track's smoother never averages it away. A fold of the whole body that
   the keypoints cannot show (a rider over the bars, a crouch that still looks upright) shortens
   every cue together, which no cue's agreement can rule out: the intervals have a near-side tail
   for it (FOLD_P, FOLD_SCALE); the depth is the median given the body the pose shows.

Cues that share keypoints are correlated through the noise covariance, so ear-hip, which repeats
ear-torso + shoulder-hip, is used only when one of them is missing.

With the camera's pitch known the cues are measured in the level view (egodist.distance.pitch) and
the depth is the torso point's; the posture read from the pose (egodist.distance.posture) refuses,
moves or widens cues before both steps.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from egodist.camera import CameraModel
from egodist.camera.undistort import distort_points, has_distortion
from egodist.distance import priors as P
from egodist.distance.cues import (
    Cue,
    PosePoints,
    apply_posture,
    cue_covariance,
    focal_along,
    focal_lengths,
    measure_cues,
    pose_noise_px,
)
from egodist.distance.equation1 import Equation1
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.intervals import Interval, linear_sd_m
from egodist.distance.measure import DEFAULT_MIN_SCORE, measure_ear_torso, torso_point
from egodist.distance.pitch import level_view
from egodist.distance.population import ADULTS, Population
from egodist.distance.posterior import LogDepthPosterior, population_posterior
from egodist.distance.posture import PostureResult, classify
from egodist.pose.base import Pose

# One global factor on the keypoint-noise SD, for model error the terms leave out. Leave-one-
# dataset-out in benchmarks/accuracy.py chose 0.25-1.0 depending on the set held out: no choice
# that the sets agree on, so the priors stay as they are (docs/accuracy.md).
NOISE_SCALE = 1.0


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
    systematic_log_sd: float = 0.0  # the person-constant part of the spread (size, proportions)
    posterior: LogDepthPosterior | None = None
    posture: PostureResult | None = None
    pitch_deg: float | None = None  # the camera pitch the cues were measured with (level view), if known


def _emg_pdf(r: np.ndarray, sd: np.ndarray, scale: float, gauss: np.ndarray | None = None) -> np.ndarray:
    """Density of r = f + e, f ~ Exponential(scale) >= 0 (foreshortening), e ~ N(0, sd^2).

    0.5 lam exp(lam^2 sd^2 / 2 - lam r) erfc(a), a = (lam sd^2 - r) / (sd sqrt 2); for a >= 0 the same
    as 0.5 lam exp(-r^2 / 2 sd^2) erfcx(a), which does not overflow when r is far on the near side.
    Each form is computed only where it is the one used. ``gauss``: exp(-r^2 / 2 sd^2), when the
    caller has it already."""
    from scipy.special import erfc, erfcx  # here: scipy.special costs 0.4 s of every command's start

    lam = 1.0 / scale
    arg = (lam * sd * sd - r) / (sd * math.sqrt(2.0))
    near = arg >= 0
    far = ~near
    if gauss is None:
        gauss = np.exp(-0.5 * (r / sd) ** 2)
    out = np.empty(arg.shape)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        out[near] = 0.5 * lam * gauss[near] * erfcx(arg[near])
        out[far] = 0.5 * lam * np.exp((0.5 * lam * lam * sd * sd - lam * r)[far]) * erfc(arg[far])
    return out


class CueGrid(NamedTuple):
    """Each cue's clean density, likelihood and log likelihood over the candidate log-depths ``x``
    (a row per cue), for the cues ``y`` with SDs ``sd``."""

    y: np.ndarray
    sd: np.ndarray
    step: float
    x: np.ndarray
    clean: np.ndarray
    like: np.ndarray
    log_like: np.ndarray


def _cue_grid(y: np.ndarray, sd: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of a CueGrid: each cue's clean density, likelihood and log likelihood over ``x``."""
    # One row per cue, one column per candidate (numpy is fastest along the long grid axis).
    r = y[:, None] - x[None, :]  # cue minus candidate: > 0 means the cue says farther
    sdc = sd[:, None]
    gauss = np.exp(-0.5 * (r / sdc) ** 2)
    clean = (1 - P_SHORT - P_WRONG) * gauss / (sdc * math.sqrt(2 * math.pi))
    short = P_SHORT * _emg_pdf(r, sdc, SHORT_SCALE, gauss)
    like = clean + short + P_WRONG / (2 * WRONG_HALF_WIDTH)
    return clean, like, np.log(like)


def combine(y: np.ndarray, sd: np.ndarray, grid_step: float = 0.004,
            size_log_sd: float = P.SIZE_SD) -> tuple[float, Interval, Interval, np.ndarray]:
    """Posterior over log-depth x from cues y_i = x + e_i (+ f_i >= 0 when foreshortened).

    Each cue is clean with probability 1 - P_SHORT - P_WRONG (Gaussian, SD ``sd``), shortened
    by foreshortening with probability P_SHORT (so it reads too FAR: an exponential tail of
    scale SHORT_SCALE on the far side only), or wrong (a keypoint on something else) with
    probability P_WRONG (flat over +-WRONG_HALF_WIDTH). Flat prior on x. The overall body-size
    term (``size_log_sd``), shared by all cues, is convolved in afterwards (0: not). Returns (median, 68% interval, 95%
    interval, clean probabilities at the median), all in log-depth. A 0.004 grid is within 1e-4 of a
    0.0005 grid in log-depth (quantiles are read at the bins' right edges), at a quarter of the cost."""
    return _combine(y, sd, grid_step, size_log_sd)[:4]


def _combine(y: np.ndarray, sd: np.ndarray, grid_step: float = 0.004, size_log_sd: float = P.SIZE_SD,
             before: CueGrid | None = None) -> tuple[float, Interval, Interval, np.ndarray, CueGrid]:
    """combine, and its grid. ``before``: the grid of an earlier call on the same cues (the same y and
    grid step), whose rows are kept for the cues whose SD has not changed: the same numbers."""
    y = np.asarray(y, float)
    sd = np.asarray(sd, float)
    if before is not None and before.step == grid_step and np.array_equal(before.y, y):
        x = before.x
        clean, like, log_like = before.clean, before.like, before.log_like
        rows = np.flatnonzero(before.sd != sd)
        if rows.size:
            clean, like, log_like = clean.copy(), like.copy(), log_like.copy()
            clean[rows], like[rows], log_like[rows] = _cue_grid(y[rows], sd[rows], x)
    else:
        lo, hi = y.min() - 1.5, y.max() + 1.5
        x = np.arange(lo, hi, grid_step)
        clean, like, log_like = _cue_grid(y, sd, x)
    logpost = log_like.sum(axis=0)  # at most six cues: numpy adds them in order, either way round
    post = np.exp(logpost - logpost.max())
    # Shared body size: every cue scales together, so it widens the posterior without moving it.
    if size_log_sd > 0:
        k = np.arange(-4 * size_log_sd, 4 * size_log_sd + grid_step / 2, grid_step)
        post = np.convolve(post, np.exp(-0.5 * (k / size_log_sd) ** 2), mode="same")
    cdf = np.cumsum(post)
    cdf /= cdf[-1]
    edges = x + grid_step / 2  # cdf[i] is the mass of the bins up to x[i], i.e. to its right edge
    med, lo68, hi68, lo95, hi95 = (float(v) for v in np.interp([0.5, 0.1587, 0.8413, 0.025, 0.975], cdf, edges))
    i = int(np.argmin(np.abs(x - med)))
    p_clean = clean[:, i] / like[:, i]
    return med, (lo68, hi68), (lo95, hi95), p_clean, CueGrid(y, sd, grid_step, x, clean, like, log_like)


def _median(values: list[float]) -> float:
    """np.median of a few numbers (NaN if any is NaN), without its overhead."""
    return math.nan if any(math.isnan(v) for v in values) else float(statistics.median(values))


# Priors of the mixture (physical guesses, not fitted to the benchmark): one cue in five is
# shortened, by 25% on average when it is; one in twenty is wrong.
P_SHORT = 0.2
SHORT_SCALE = 0.25
P_WRONG = 0.05
WRONG_HALF_WIDTH = 2.0
# A fold of the whole body that the keypoints cannot show: a rider leaning over the bars seen from behind,
# a person seated or crouched whose 2D pose still looks upright, a torso leaning toward or away from the
# camera. Every segment is then shortened together, so the cues agree and the robust step cannot see it;
# the true depth is nearer than they say. The posterior gets a near-side tail: with probability FOLD_P the
# whole body is shortened by an exponential amount of mean FOLD_SCALE in log (the same scale as one
# segment's foreshortening, SHORT_SCALE). FOLD_P is the smallest of 0, 0.05, 0.1, 0.15, 0.2 with which the
# synthetic riders' 95% interval holds 95% of them (78.7% at 0, 95.7% at 0.1), provided the synthetic
# standing (as people do) and walking populations stay within 3 points of 68% and 95% (the leg allowance's
# bound, on coverage; 0.15 takes the walkers' 68% to 71.8%): benchmarks/accuracy.py "Fold prior". Derived
# from the synthetic populations, not chosen on a real set; held out on every one (docs/accuracy.md).
FOLD_P = 0.1
FOLD_SCALE = SHORT_SCALE

# A pose model cannot place a joint outside the frame: one the frame cuts off (the feet of a person
# near the camera) is marked at the image's edge or a little inside, and the segments it ends read
# short. A keypoint nearer the edge than this many of its own noise SDs is consistent with a joint at
# or beyond the edge (a two-sided 95% test), so it is taken as not seen: its cues are not measured
# (statistics and the model's geometry, not fitted; a joint really there costs only precision).
EDGE_SIGMAS = 2.0
EDGE_REFUSAL = "refused: a keypoint at or beyond the image's edge (the frame may cut the body there)"


def at_frame_edge(xy: np.ndarray, image_size: tuple[int, int], margin_px: np.ndarray) -> np.ndarray:
    """(n,) True where a point (x, y: pixels of the captured image) lies within its margin of the
    image's border (pixel centres 0 .. width - 1, 0 .. height - 1); False for NaN points."""
    w, h = image_size
    with np.errstate(invalid="ignore"):
        inside = np.minimum(np.minimum(xy[:, 0], (w - 1) - xy[:, 0]), np.minimum(xy[:, 1], (h - 1) - xy[:, 1]))
        return inside < margin_px


def _rough_depth(cues: list[Cue], fx: float, fy: float) -> float:
    """The cues' median depth at their standing lengths: it only sets the keypoint noise expected."""
    return _median([c.length_m * focal_along(c.direction, fx, fy) / c.length_px for c in cues])


def fuse(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE, *,
         noise_scale: float = NOISE_SCALE, population: Population = ADULTS,
         leg_allowance: float = P.LEG_ALLOWANCE_LOG, fold_p: float | None = None,
         equation1: Equation1 | None = None) -> tuple[Fusion | None, list[Cue]]:
    """(Fusion, cues) for one pose, or (None, cues) when no cue can be measured (or the posture
    refuses every one).

    With the camera's pitch known the cues are measured in the level view (egodist.distance.pitch) and
    every depth is the torso point's; the posture (egodist.distance.posture) gates the cues.
    ``leg_allowance``: the leg cues' allowance for legs as real scenes show them (priors.LEG_ALLOWANCE_LOG).
    ``fold_p``: the prior probability of a fold of the whole body the keypoints cannot show (FOLD_P).
    ``equation1``: a fitted profile's, for the focal length of a camera without intrinsics (fx = k / L)."""
    fold_p = FOLD_P if fold_p is None else fold_p
    fx, fy = focal_lengths(camera, equation1)
    level = level_view(pose, camera, fx, fy, min_score)
    seen = pose if level is None else level.pose
    # The rough depth only sets the noise the posture is read against: the standing lengths, as before
    # the leg allowance, so the posture's reading does not move with it.
    points = PosePoints(seen, min_score)  # the keypoints as floats, for each measure on this pose
    cues = measure_cues(seen, min_score, leg_allowance=0.0, points=points)
    if not cues:
        return None, cues
    f = math.sqrt(fx * fy)
    rough = _rough_depth(cues, fx, fy)
    rough_noise = pose_noise_px(seen, rough, f, camera.image_size)
    uncut, uncut_points = None, points  # the pose before the keypoints at the frame's edge were set aside
    if camera.image_size is not None:
        captured = distort_points(pose.keypoints, camera) if has_distortion(camera) else pose.keypoints
        edge = at_frame_edge(np.asarray(captured, float), camera.image_size, EDGE_SIGMAS * rough_noise)
        edge &= seen.visible(min_score)
        if edge.any():
            uncut, seen = seen, replace(seen, scores=np.where(edge, 0.0, seen.scores))
            uncut_points, points = points, PosePoints(seen, min_score)
            inside = measure_cues(seen, min_score, leg_allowance=0.0, points=points)
            if inside:
                rough = _rough_depth(inside, fx, fy)
                rough_noise = pose_noise_px(seen, rough, f, camera.image_size)
    # The posture, read against the keypoint noise expected at the cues' depth.
    posture = classify(seen, min_score, rough_noise)
    # The legs' choice of sides and the standing height's check need the noise: measure again.
    cues = measure_cues(seen, min_score, noise_px=rough_noise * noise_scale, leg_allowance=leg_allowance,
                        points=points)
    cues = apply_posture(cues, posture)
    if uncut is not None:  # the cues the frame's edge took away: reported with the reason, not combined
        have = {c.name for c in cues}
        for c in measure_cues(uncut, min_score, noise_px=rough_noise * noise_scale, leg_allowance=leg_allowance,
                              points=uncut_points):
            if c.name not in have:
                c.refused = EDGE_REFUSAL
                cues.append(c)
    keep = [i for i, c in enumerate(cues) if not c.refused]
    if not keep:
        return None, cues
    # u: log normalised image length; y: the depth each cue gives with its segment's median length.
    u = np.array([math.log(c.length_px / focal_along(c.direction, fx, fy)) for c in cues])
    y = np.log([c.length_m for c in cues]) - u
    # A segment the posture puts off the torso's depth (a seated person's shank): moved there, as the
    # normalised length it would have at that depth; then, in the level view, the level distance
    # becomes the torso point's optical depth. Both shift log-depth only, so u moves with y.
    moved = np.log(np.maximum(np.exp(y) + np.array([c.depth_shift_m for c in cues]), 1e-3)) - y
    moved += 0.0 if level is None else math.log(level.depth_factor)
    if not np.isfinite(moved).all():
        return None, cues
    u, y = u - moved, y + moved
    view = np.log([c.length_m / P.PRIORS[c.name].length_m for c in cues])  # 2D ear-torso: lateral offset
    y_kept = y[keep]
    z0 = math.exp(_median(y_kept.tolist()))
    # Per-cue spread beyond keypoint noise: a view's or a bent torso's (extra_log_sd, changes as the
    # person moves), and a segment that may lie off the torso point's depth (depth_offset_m relative
    # to the depth: a seated person's legs stay where they are, so it counts as systematic).
    extra = np.array([c.extra_log_sd for c in cues])
    offset = np.array([c.depth_offset_m for c in cues]) / z0
    sd_kp = pose_noise_px(seen, z0, f, camera.image_size)
    own = np.array([population.own_log_sd(c.name) for c in cues])
    raw = cue_covariance(cues, sd_kp) * noise_scale ** 2

    extra_var, own_var, offset_var = np.diag(extra ** 2), own ** 2, offset ** 2  # the same in both spreads

    def spread(long_by: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        noise = raw * np.outer(long_by, long_by) + extra_var
        return noise, np.sqrt(np.diag(noise) + own_var + offset_var)

    # 1. The robust check: each cue against the others, with its own proportion's spread. Keypoint
    # noise is relative to a segment's image length, and a length that noise made long would also
    # weigh more (a near bias of ~2.5% at the assumed noise): so, once the robust depth is known,
    # again with each length no longer than the one expected there. A shorter one keeps its own
    # length: foreshortened, it really is that short in the image.
    noise, sd = spread(np.ones(len(cues)))
    med0, _, _, p_kept, grid = _combine(y_kept, sd[keep], size_log_sd=0.0)
    noise, sd = spread(np.maximum(np.exp(med0 - y), 1.0))  # measured / expected length, at least 1
    # The same cues, so the same grid: a cue not nearer than med0 keeps its SD and its row.
    med0, _, _, p_kept, _ = _combine(y_kept, sd[keep], size_log_sd=0.0, before=grid)
    p_clean = np.zeros(len(cues))
    p_clean[keep] = p_kept
    used = [i for i in keep if p_clean[i] >= 0.5] or [keep[int(np.argmax(p_kept))]]
    # 2. The population posterior from the clean cues.
    # A cue in doubt (P(clean) below 1) weighs less: its variance grows by 1 / P(clean).
    doubt = np.diag((1.0 / np.maximum(p_clean[used], 0.05) - 1.0) * sd[used] ** 2)
    post = population_posterior(u[used], [cues[i].name for i in used], noise[used][:, used] + doubt,
                                population, offsets=view[used], scale_log_sd=camera.focal_log_sd,
                                person_extra=offset[used] ** 2)
    # Foreshortening only makes cues read far. When the cues disagree beyond what their noise and
    # proportions explain (their chi-square above its mean + 2 SD), or the posture says the body is
    # folded, some are shortened: the robust median's lean towards near (against the cues' weighted
    # mean) then moves the posterior too. A person standing straight, whose cues agree, gets no
    # lean: it would bias them near.
    w = 1.0 / sd[used] ** 2
    mean_y = float(w @ y[used]) / float(w.sum())
    chi2 = float(w @ (y[used] - mean_y) ** 2)
    dof = len(used) - 1
    if dof > 0 and (chi2 > dof + 2.0 * math.sqrt(2.0 * dof) or posture.folded) and med0 < mean_y:
        post = post.shifted(med0 - mean_y)
    # The depth is the median given the body the pose shows; the intervals add the near tail of a fold of
    # the whole body the keypoints cannot show (FOLD_P; the tail's low, wide density would move the median
    # of a person standing straight ~0.8% nearer, and the mode hardly at all).
    med = float(post.quantiles([0.5])[0])
    post = post.with_fold(fold_p, FOLD_SCALE)
    lo68, hi68, lo95, hi95 = (float(q) for q in post.quantiles([0.1587, 0.8413, 0.025, 0.975]))
    i68, i95 = (lo68, hi68), (lo95, hi95)
    rejected: dict[int, str] = {i: cues[i].refused for i in range(len(cues)) if cues[i].refused}
    for i in keep:
        if i not in used:
            side = "too far (segment foreshortened?)" if y[i] > med0 else "too near (wrong keypoint?)"
            rejected[i] = f"{side}: {(y[i] - med0) / sd[i]:+.1f} sigma, P(clean) = {p_clean[i]:.2f}"
    return Fusion(math.exp(med), 0.5 * (i68[1] - i68[0]), (math.exp(i68[0]), math.exp(i68[1])),
                  (math.exp(i95[0]), math.exp(i95[1])), used, rejected, y, sd, p_clean,
                  math.sqrt(post.systematic_variance), post, posture,
                  None if level is None else level.pitch_deg), cues


def fused_distance(pose: Pose, camera: CameraModel, min_score: float = DEFAULT_MIN_SCORE, *,
                   equation1: Equation1 | None = None) -> DistanceEstimate:
    """METHODS["fused"]: the depth from all segment cues, with per-cue details in ``cues``."""
    m = measure_ear_torso(pose, min_score)
    # The paper's measurement and torso point (OpenPose's Neck when given) are reported as they are.
    est = DistanceEstimate.measured(m.value, None if m.ok else torso_point(pose, min_score, fallback=True))
    fusion, cues = fuse(pose, camera, min_score, equation1=equation1)
    if fusion is None:
        if any(c.refused for c in cues):
            return est.refused("every measurable body segment refused: " + "; ".join(
                f"{c.name} {c.refused}" for c in cues if c.refused))
        return est.refused("no body segment measurable (need an ear and both shoulders, or shoulders and hips, "
                           "or a leg)")
    y, sd, p_clean = fusion.y.tolist(), fusion.sd.tolist(), fusion.weights.tolist()
    details = tuple({
        "cue": c.name, "length_px": round(c.length_px, 2), "prior_m": round(c.length_m, 4),
        "depth_m": round(math.exp(y[i]), 3), "log_sd": round(sd[i], 4),
        "p_clean": round(p_clean[i], 3), "used": i in fusion.used,
        **({"rejected": fusion.rejected[i]} if i in fusion.rejected else {}),
        **({"note": c.note} if c.note else {}),
    } for i, c in enumerate(cues))
    out = est.with_depth(fusion.depth_m, linear_sd_m(fusion.depth_m, fusion.log_sd), fusion.interval68,
                         fusion.interval95, details, systematic_log_sd=fusion.systematic_log_sd)
    if fusion.posture is not None:
        out = replace(out, posture=fusion.posture.posture, posture_evidence=fusion.posture.to_dict())
    return out
