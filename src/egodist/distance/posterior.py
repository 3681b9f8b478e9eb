"""The exact posterior over log-depth from segment cues and a Gaussian-mixture population.

A cue measures a segment's normalised image length u = log(l / f) = ell - x + n: ell the
person's log segment length (drawn from the population), x the log-depth, n keypoint noise. Under
one component k of the population (mean m_k, covariance S_k) the vector v = m_k - u is normal with
mean x 1 and covariance C_k = S_k + S_conv + N (N the keypoint-noise covariance, S_conv the
keypoint-convention term). With a flat prior on x, each component gives a normal posterior
x ~ N(xhat_k, 1 / (1' C_k^-1 1)), xhat_k the generalised least squares mean, and the components are
reweighted by how well they explain the cues' pattern (a long torso for short legs says less
about sex than about proportions; the model takes both into account). The posterior is the
mixture of the component posteriors: its quantiles are the intervals.

Systematic vs random. Of each component's variance, a' N a (a = C^-1 1 / 1'C^-1 1, the weights of
the cues) is keypoint noise, different in every frame; a' (S_k + S_conv) a is the person's own
size and proportions and the keypoint convention, the same in every frame of that person; the
spread between the components (whether the person is a man or a woman) is systematic too.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from statistics import NormalDist
from typing import NamedTuple

import numpy as np

from egodist.distance.population import ADULTS, Population

SQRT_2PI = math.sqrt(2 * math.pi)
INV_SQRT2 = 1.0 / math.sqrt(2.0)
_STD_NORMAL = NormalDist()


@functools.lru_cache(maxsize=64)
def _normal_quantile(p: float) -> float:
    """The standard normal's quantile (the intervals ask for the same few, for every person)."""
    return _STD_NORMAL.inv_cdf(p)


def _log_ndtr(t: float) -> float:
    """log Phi(t), also far in the lower tail (where Phi underflows): the asymptotic series there."""
    if t > -20.0:
        return math.log(0.5 * math.erfc(-t * INV_SQRT2))
    q = 1.0 / (t * t)
    return -0.5 * t * t - math.log(-t) - 0.5 * math.log(2 * math.pi) + math.log1p(-q + 3 * q * q - 15 * q ** 3)


class _Terms(NamedTuple):
    """A mixture's numbers for its CDF (LogDepthPosterior._terms)."""

    fold_p: float
    lam: float  # the fold's rate
    keep: float  # 1 - fold_p
    p_lam: float  # fold_p * lam
    comps: list[tuple[float, float, float, float, float, float]]  # w, m, sd, sd sqrt(2 pi), lam sd, lam^2 v / 2


@dataclass(frozen=True)
class LogDepthPosterior:
    """A mixture of normals over log-depth, and the systematic part of its variance.

    ``fold_p``, ``fold_scale``: with probability ``fold_p`` the whole body is shorter in the image than
    its cues' lengths say by a common factor the keypoints cannot show (a body leaning or folded out of
    the image plane as one: a rider over the bars, a person seated or crouched whose pose still looks
    upright), by an exponential amount of mean ``fold_scale`` in log: the true depth is then that much
    NEARER. Each component is then (1 - p) N(m, v) + p (N(m, v) - Exp). 0: no such tail."""

    weights: np.ndarray
    means: np.ndarray
    variances: np.ndarray
    systematic_variances: np.ndarray  # per component: size, proportions, convention
    fold_p: float = 0.0
    fold_scale: float = 0.0

    def shifted(self, dx: float) -> LogDepthPosterior:
        return LogDepthPosterior(self.weights, self.means + dx, self.variances, self.systematic_variances,
                                 self.fold_p, self.fold_scale)

    def with_fold(self, p: float, scale: float) -> LogDepthPosterior:
        return LogDepthPosterior(self.weights, self.means, self.variances, self.systematic_variances, p, scale)

    def cdf_density(self, x: float) -> tuple[float, float]:
        """The mixture's CDF and density at x."""
        return self._cdf_density(x, self._terms())

    def _terms(self) -> _Terms:
        """Each component's numbers as Python floats, with the parts of the CDF that do not depend on x: the
        mixture has a few components and the quantiles' Newton steps evaluate it per person and frame,
        where numpy's per-call cost on arrays of two would be most of the time."""
        p = self.fold_p
        lam = 1.0 / self.fold_scale if p > 0 else 0.0
        comps = []
        for w, m, v in zip(self.weights.tolist(), self.means.tolist(), self.variances.tolist(), strict=True):
            sd = math.sqrt(v)
            comps.append((w, m, sd, sd * SQRT_2PI, lam * sd, 0.5 * lam * lam * v))
        return _Terms(p, lam, 1.0 - p, p * lam, comps)

    @staticmethod
    def _cdf_density(x: float, terms: _Terms) -> tuple[float, float]:
        cdf = dens = 0.0
        p, lam, keep, p_lam, comps = terms
        for w, m, sd, norm, lam_sd, half_l2v in comps:
            z = (x - m) / sd
            c = 0.5 * math.erfc(-z * INV_SQRT2)
            d = math.exp(-0.5 * z * z) / norm
            if p > 0:
                # N - F, F ~ Exp(rate lam): CDF = Phi(z) + exp(lam (x - m) + lam^2 v / 2) Phi(-z - lam sd), and
                # its density lam exp(...) Phi(...) (the Phi(z) terms' densities cancel)
                tail = math.exp(min(lam * (x - m) + half_l2v + _log_ndtr(-z - lam_sd), 700.0))
                c += p * tail
                d = keep * d + p_lam * tail
            cdf += w * c
            dens += w * d
        return cdf, dens

    def cdf(self, x: float) -> float:
        return self.cdf_density(float(x))[0]

    def quantile(self, p: float) -> float:
        return float(self.quantiles([p])[0])

    def quantiles(self, ps) -> np.ndarray:
        """The quantiles at probabilities ``ps``: Newton's method on the mixture's CDF from the
        moment-matched normal, kept inside a bracket that every step narrows (the fold's tail makes the
        CDF skewed), to 1e-10 in log-depth; root bracketing where Newton does not settle."""
        ps = np.asarray(ps, float)
        if not all(math.isfinite(w) and math.isfinite(m) and math.isfinite(v) and v >= 0 for w, m, v in
                   zip(self.weights.tolist(), self.means.tolist(), self.variances.tolist(), strict=True)):
            return np.full(ps.shape, math.nan)  # degenerate keypoints: the caller reports no distance
        terms = self._terms()
        tail_reach = 40 * self.fold_scale if self.fold_p > 0 else 0.0
        lo = min(m - (9 * sd + tail_reach) for _, m, sd, *_ in terms.comps)
        hi = max(m + 9 * sd for _, m, sd, *_ in terms.comps)
        mean, spread = self.mean, math.sqrt(self.variance)
        out = np.empty(ps.shape)
        for i, p in enumerate(ps.ravel().tolist()):
            x = min(max(mean + spread * _normal_quantile(p), lo), hi) if 0 < p < 1 else lo if p <= 0 else hi
            below, above = lo, hi
            settled = False
            for _ in range(40):
                f, dens = self._cdf_density(x, terms)
                f -= p
                if f < 0:
                    below = x
                elif f > 0:
                    above = x
                new = x - f / dens if dens > 0 else math.nan
                if not below <= new <= above:  # NaN too
                    new = 0.5 * (below + above)
                done = abs(new - x) < 1e-10
                x = new
                if done:
                    settled = abs(f) <= 1e-9  # the CDF met p, a step of at most 1e-10 before x
                    break
            if not (settled or math.isfinite(x) and abs(self._cdf_density(x, terms)[0] - p) <= 1e-9):
                from scipy.optimize import brentq  # rarely needed; scipy.optimize costs every command's start

                x = brentq(lambda v, p=p: self.cdf(v) - p, lo, hi, xtol=1e-12)
            out.flat[i] = x
        return out

    @property
    def _fold_moments(self) -> tuple[float, float]:
        """Mean and variance of the fold's shift (-B F, B ~ Bernoulli(p), F ~ Exp(mean scale))."""
        p, s = self.fold_p, self.fold_scale
        return -p * s, 2 * p * s * s - (p * s) ** 2

    @property
    def mean(self) -> float:
        return float(self.weights @ self.means) + self._fold_moments[0]

    @property
    def variance(self) -> float:
        m = float(self.weights @ self.means)
        return float(self.weights @ (self.variances + (self.means - m) ** 2)) + self._fold_moments[1]

    @property
    def systematic_variance(self) -> float:
        """Person-constant variance: each component's systematic part plus the spread between components,
        and the fold (a posture that stays with the person)."""
        m = float(self.weights @ self.means)
        return float(self.weights @ (self.systematic_variances + (self.means - m) ** 2)) + self._fold_moments[1]

    @property
    def random_variance(self) -> float:
        return max(self.variance - self.systematic_variance, 0.0)


def population_posterior(u: np.ndarray, segments: list[str], noise_cov: np.ndarray,
                         population: Population = ADULTS, offsets: np.ndarray | None = None,
                         scale_log_sd: float = 0.0, person_extra: np.ndarray | None = None) -> LogDepthPosterior:
    """The posterior over log-depth from cues ``u`` (log normalised lengths) of ``segments``.

    noise_cov: covariance of u from keypoint noise (and any per-frame extra spread, on its diagonal).
    offsets: per cue, a shift of the segment's mean log length (a view correction), default 0.
    scale_log_sd: an error shared by every cue and every person (the camera's focal length): it
        widens each component's posterior and counts as systematic.
    person_extra: per cue, a variance that stays with the person from frame to frame (a posture's
        depth offset): added to the population's, systematic too."""
    u = np.asarray(u, float)
    blocks = population.blocks(tuple(segments))
    shift = blocks.offset_log + (0.0 if offsets is None else np.asarray(offsets, float))
    conv = blocks.convention_cov
    if person_extra is not None:
        conv = conv + np.diag(np.asarray(person_extra, float))
    noise = np.asarray(noise_cov, float)
    one = np.ones(len(segments))
    # Every component at once (numpy's solve and slogdet take a stack of matrices: one call each).
    persons = blocks.log_covs + conv
    covs = persons + noise
    ci1s = np.linalg.solve(covs, one[None, :, None])[..., 0]
    _, logdets = np.linalg.slogdet(covs)
    means, precs, weights, residuals = [], [], [], []  # weights: the cues' weights in component k's depth
    for k in range(len(population.components)):
        v = blocks.log_means[k] + shift - u
        prec = float(one @ ci1s[k])
        a = ci1s[k] / prec
        xhat = float(a @ v)
        means.append(xhat)
        precs.append(prec)
        weights.append(a)
        residuals.append(v - xhat)
    fits = np.linalg.solve(covs, np.array(residuals)[..., None])[..., 0]
    log_w, variances, sys_var = [], [], []
    for k, c in enumerate(population.components):
        a, prec, r = weights[k], precs[k], residuals[k]
        fit = float(r @ fits[k])  # how well component k explains the cues' pattern
        log_w.append(math.log(c.weight) - 0.5 * fit - 0.5 * float(logdets[k]) - 0.5 * math.log(prec))
        variances.append(1.0 / prec + scale_log_sd ** 2)
        sys_var.append(float(a @ persons[k] @ a) + scale_log_sd ** 2)
    lw = np.array(log_w)
    w = np.exp(lw - lw.max())
    return LogDepthPosterior(w / w.sum(), np.array(means), np.array(variances), np.array(sys_var))
