"""The posterior's near-side tail for a fold of the whole body the keypoints cannot show
(egodist.distance.posterior.LogDepthPosterior.with_fold, fused.FOLD_P): its CDF, density and quantiles
against draws from the model it states, and what it does to the fused estimate. Figures:
docs/accuracy.md "A fold the keypoints cannot show"."""

import math

import numpy as np
import pytest

from egodist.camera import CameraModel
from egodist.distance.fused import FOLD_P, FOLD_SCALE, fuse
from egodist.distance.posterior import LogDepthPosterior
from skeletons import place, pose_of, standing

# A two-component posterior as the population gives one (weights, log-depth means, variances).
POST = LogDepthPosterior(np.array([0.6, 0.4]), np.array([1.6, 1.7]), np.array([0.08, 0.1]) ** 2,
                         np.array([0.05, 0.06]) ** 2)


def _draws(post: LogDepthPosterior, n: int, rng) -> np.ndarray:
    """Draws of the stated model: a component, its normal, and with probability p minus an exponential."""
    k = rng.choice(len(post.weights), n, p=post.weights)
    x = rng.normal(post.means[k], np.sqrt(post.variances[k]))
    folded = rng.random(n) < post.fold_p
    return x - np.where(folded, rng.exponential(post.fold_scale, n), 0.0)


def test_the_folds_quantiles_and_moments_are_those_of_its_draws():
    folded = POST.with_fold(0.1, 0.25)
    x = _draws(folded, 400_000, np.random.default_rng(3))
    ps = [0.01, 0.025, 0.1587, 0.5, 0.8413, 0.975]
    # a quantile's sampling SD is sqrt(p (1 - p) / n) / density: well under 0.004 in log-depth here
    np.testing.assert_allclose(folded.quantiles(ps), np.quantile(x, ps), atol=0.006)
    assert folded.mean == pytest.approx(x.mean(), abs=0.002)
    assert folded.variance == pytest.approx(x.var(), rel=0.02)
    # the tail is on the near side only: the upper quantiles barely move, the lower ones a lot
    plain = POST.quantiles(ps)
    shift = folded.quantiles(ps) - plain
    assert shift[0] < shift[1] < shift[2] < shift[3] < 0 and abs(shift[5]) < abs(shift[1]) / 5


def test_the_folds_density_is_its_cdfs_derivative_and_the_cdf_is_monotone():
    folded = POST.with_fold(0.1, 0.25)
    x = np.linspace(-1.0, 3.0, 801)
    cdf, dens = np.array([folded.cdf_density(v) for v in x.tolist()]).T
    rising = cdf[1:] < 1 - 1e-12  # where it has not reached 1 in floating point
    assert np.all(np.diff(cdf) >= 0) and np.all(np.diff(cdf)[rising] > 0) and cdf[0] < 1e-3 and cdf[-1] > 1 - 1e-9
    np.testing.assert_allclose(np.gradient(cdf, x), dens, rtol=2e-3, atol=1e-4)
    # far into the near tail the exponential's own decay holds (no overflow, no NaN)
    far_near = np.array([folded.cdf(-20.0), folded.cdf(-5.0)])
    assert np.all(np.isfinite(far_near)) and far_near[0] < far_near[1] < 1e-6


def test_no_fold_is_the_posterior_as_before_and_the_fold_counts_as_systematic():
    same = POST.with_fold(0.0, 0.25)
    ps = [0.025, 0.5, 0.975]
    assert same.quantiles(ps).tolist() == POST.quantiles(ps).tolist()
    folded = POST.with_fold(0.1, 0.25)
    # a fold stays with the person from frame to frame: its variance is in the systematic part
    extra = 2 * 0.1 * 0.25 ** 2 - (0.1 * 0.25) ** 2
    assert folded.systematic_variance == pytest.approx(POST.systematic_variance + extra)
    assert folded.random_variance == pytest.approx(POST.random_variance)
    assert folded.shifted(0.2).fold_p == 0.1  # the near lean keeps the tail


def test_the_fused_depth_stays_and_only_the_intervals_near_side_reaches_nearer():
    cam = CameraModel.from_intrinsics(1000.0, 1280, 1280, cx=639.5, cy=359.5)
    pose = pose_of(place(standing(), 0.2, 6.0, yaw_deg=20), noise_px=1.0, rng=np.random.default_rng(1))
    plain, _ = fuse(pose, cam, fold_p=0.0)
    folded, _ = fuse(pose, cam)
    assert FOLD_P > 0 and FOLD_SCALE > 0
    assert folded.depth_m == plain.depth_m
    assert folded.interval95[0] < plain.interval95[0] * math.exp(-0.05)  # the near side: ~10% nearer
    assert plain.interval95[1] * 0.98 < folded.interval95[1] <= plain.interval95[1]
    assert folded.interval68[0] < plain.interval68[0] and folded.systematic_log_sd > plain.systematic_log_sd
