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

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import log_ndtr, ndtr, ndtri

from egodist.distance.population import ADULTS, Population

SQRT_2PI = math.sqrt(2 * math.pi)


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

    def _cdf_dens(self, x: np.ndarray, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mixture's CDF and density at each x (n,), as arrays (n,)."""
        z = (x[:, None] - self.means) / sd
        cdf = ndtr(z)
        dens = np.exp(-0.5 * z * z) / (sd * SQRT_2PI)
        if self.fold_p > 0:
            # N - F, F ~ Exp(rate lam): CDF = Phi(z) + exp(lam (x - m) + lam^2 v / 2) Phi(-z - lam sd), and
            # its density lam exp(...) Phi(...) (the Phi(z) terms' densities cancel)
            lam = 1.0 / self.fold_scale
            tail = np.exp(lam * (x[:, None] - self.means) + 0.5 * lam * lam * sd * sd + log_ndtr(-z - lam * sd))
            cdf = cdf + self.fold_p * tail
            dens = (1.0 - self.fold_p) * dens + self.fold_p * lam * tail
        return cdf @ self.weights, dens @ self.weights

    def cdf(self, x: float) -> float:
        return float(self._cdf_dens(np.array([float(x)]), np.sqrt(self.variances))[0][0])

    def quantile(self, p: float) -> float:
        return float(self.quantiles([p])[0])

    def quantiles(self, ps) -> np.ndarray:
        """The quantiles at probabilities ``ps``, all at once: Newton's method on the mixture's CDF from
        the moment-matched normal (a few vectorised steps for every p; per-frame cost matters), to
        1e-10 in log-depth; bracketed root finding where Newton does not settle."""
        ps = np.asarray(ps, float)
        sd = np.sqrt(self.variances)
        if not (np.isfinite(self.means).all() and np.isfinite(sd).all() and np.isfinite(self.weights).all()):
            return np.full(ps.shape, math.nan)  # degenerate keypoints: the caller reports no distance
        reach = 9 * sd + (40 * self.fold_scale if self.fold_p > 0 else 0.0)
        lo, hi = float(np.min(self.means - reach)), float(np.max(self.means + 9 * sd))
        x = np.clip(self.mean + math.sqrt(self.variance) * ndtri(ps), lo, hi)
        if self.fold_p == 0:
            norm = sd * SQRT_2PI
            with np.errstate(divide="ignore", invalid="ignore"):
                for _ in range(20):
                    z = (x[:, None] - self.means) / sd
                    f = ndtr(z) @ self.weights - ps
                    dens = (np.exp(-0.5 * z * z) / norm) @ self.weights
                    step = f / dens
                    x = np.clip(x - step, lo, hi)
                    if np.all(np.abs(step) < 1e-10):
                        break
        else:  # Newton kept inside a bracket that every step narrows (the tail makes the CDF skewed)
            below, above = np.full(ps.shape, lo), np.full(ps.shape, hi)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                for _ in range(40):
                    f, dens = self._cdf_dens(x, sd)
                    f = f - ps
                    below, above = np.where(f < 0, x, below), np.where(f > 0, x, above)
                    new = x - f / dens
                    out = ~((new >= below) & (new <= above))  # NaN too
                    new[out] = 0.5 * (below[out] + above[out])
                    done = np.abs(new - x) < 1e-10
                    x = new
                    if np.all(done):
                        break
        with np.errstate(over="ignore", invalid="ignore"):
            off = ~np.isfinite(x) | (np.abs(self._cdf_dens(np.nan_to_num(x), sd)[0] - ps) > 1e-9)
        for i in np.flatnonzero(off):
            from scipy.optimize import brentq  # rarely needed; scipy.optimize costs every command's start

            x[i] = brentq(lambda v, p=ps[i]: self.cdf(v) - p, lo, hi, xtol=1e-12)
        return x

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
    idx = population.index(segments)
    ix = np.ix_(idx, idx)
    shift = population.offset_log[idx] + (0.0 if offsets is None else np.asarray(offsets, float))
    conv = population.convention_cov[ix]
    if person_extra is not None:
        conv = conv + np.diag(np.asarray(person_extra, float))
    noise = np.asarray(noise_cov, float)
    one = np.ones(len(idx))
    log_w, means, variances, sys_var = [], [], [], []
    for c in population.components:
        v = c.log_mean[idx] + shift - u
        person = c.log_cov[ix] + conv
        cov = person + noise
        ci1 = np.linalg.solve(cov, one)
        prec = float(one @ ci1)
        a = ci1 / prec
        xhat = float(a @ v)
        r = v - xhat
        _, logdet = np.linalg.slogdet(cov)
        fit = float(r @ np.linalg.solve(cov, r))
        log_w.append(math.log(c.weight) - 0.5 * fit - 0.5 * logdet - 0.5 * math.log(prec))
        means.append(xhat)
        variances.append(1.0 / prec + scale_log_sd ** 2)
        sys_var.append(float(a @ person @ a) + scale_log_sd ** 2)
    lw = np.array(log_w)
    w = np.exp(lw - lw.max())
    return LogDepthPosterior(w / w.sum(), np.array(means), np.array(variances), np.array(sys_var))
