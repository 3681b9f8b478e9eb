"""Per-track depth smoothing: a 2-state Kalman filter (log-depth and its rate, constant velocity).

Why log-depth: the cue's error is a scale factor (relative, log-normal; see
egodist.distance.intervals) and a person walking at constant speed changes log-depth
smoothly at any distance. The filter is a handful of pure functions on a small immutable state.

Why a floor: part of each detection's spread is systematic for a person - their size and
proportions (each estimate's ``systematic_log_sd``: egodist.distance.posterior) are the same in
every frame and do not average out. Only the rest is measurement noise to the filter, and of that
rest a pose model's keypoint errors repeat from frame to frame while the view changes slowly
(``CORRELATED_NOISE_FRACTION`` of the variance), so that part joins the floor too. The floor, the
mean over the track's frames, is added back to the reported interval: intervals narrow towards
it as frames accumulate, never below, and widen again while a track is unseen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from egodist.distance.intervals import log_intervals, log_sd_of_cv, upper_sd_m
from egodist.distance.paper import PAPER_SYSTEMATIC_LOG_SD

# White-noise acceleration of log-depth, (log units)^2 / s^3: a walker at 2 m changing speed by
# ~1 m/s within a second changes d(log depth)/dt by ~0.5 /s.
DEFAULT_ACCEL_SD = 0.5
# Prior sd of the log-depth rate of a new track (1/s): 0.5 = 1 m/s at 2 m.
DEFAULT_RATE_SD = 0.5
# Smallest relative measurement noise, so a tiny reported sd cannot lock the filter.
MIN_REL_NOISE = 0.01
# An innovation beyond this many sd means the track now follows someone else: restart it.
RESTART_SIGMA = 5.0
# Of a detection's non-systematic variance, the share that repeats in the next frames (a pose
# model misplaces a keypoint the same way while the view barely changes): kept in the floor. It is
# the least share: a track whose detections scatter less from frame to frame than their claimed
# noise (a person standing still, the same view) keeps the part that does not scatter as well.
CORRELATED_NOISE_FRACTION = 0.25
# Weight of one frame in the running means of a track's scatter (about the last 20 frames).
SCATTER_RATE = 0.05


@dataclass(frozen=True)
class Observation:
    """One detection of a track: its depth, the total log-SD of its interval, and the systematic part."""

    depth_m: float
    log_sd: float
    systematic_log_sd: float | None = None

    @classmethod
    def of(cls, depth_m: float, depth_sd_m: float | None = None, interval68_m: tuple[float, float] | None = None,
           systematic_log_sd: float | None = None) -> Observation:
        """From an estimate's fields: the 68% interval's log half-width when given, else depth_sd_m / depth."""
        if interval68_m is not None and interval68_m[0] > 0 and interval68_m[1] > interval68_m[0]:
            log_sd = 0.5 * math.log(interval68_m[1] / interval68_m[0])
        else:
            log_sd = log_sd_of_cv((depth_sd_m or 0.0) / depth_m)
        return cls(depth_m, log_sd, systematic_log_sd)


@dataclass(frozen=True)
class KF:
    """State of one filter: x = (log depth, rate /s), P = [[p00, p01], [p01, p11]], at time t (s)."""

    x0: float
    x1: float
    p00: float
    p01: float
    p11: float
    t: float
    updates: int = 1
    last_update_t: float = 0.0


def kf_init(z: float, r: float, t: float, rate_sd: float = DEFAULT_RATE_SD) -> KF:
    """A filter started from one measurement z (log depth) with variance r."""
    return KF(z, 0.0, r, 0.0, rate_sd * rate_sd, t, 1, t)


def kf_predict(s: KF, t: float, accel_sd: float = DEFAULT_ACCEL_SD) -> KF:
    """Advance to time t (constant velocity; continuous white-noise acceleration)."""
    dt = t - s.t
    if dt <= 0:
        return s
    q = accel_sd * accel_sd
    p00 = s.p00 + 2 * dt * s.p01 + dt * dt * s.p11 + q * dt ** 3 / 3
    p01 = s.p01 + dt * s.p11 + q * dt * dt / 2
    p11 = s.p11 + q * dt
    return KF(s.x0 + dt * s.x1, s.x1, p00, p01, p11, t, s.updates, s.last_update_t)


def kf_innovation(s: KF, z: float, r: float) -> float:
    """Measurement residual in sd units (for gating)."""
    return (z - s.x0) / math.sqrt(s.p00 + r)


def kf_update(s: KF, z: float, r: float) -> KF:
    """Fold in a measurement z of log depth with variance r."""
    sv = s.p00 + r
    k0, k1 = s.p00 / sv, s.p01 / sv
    y = z - s.x0
    return KF(s.x0 + k0 * y, s.x1 + k1 * y, (1 - k0) * s.p00, (1 - k0) * s.p01, s.p11 - k1 * s.p01,
              s.t, s.updates + 1, s.t)


@dataclass
class Smoothed:
    """A track's filtered depth at one instant (all metres except the rate)."""

    depth_m: float
    depth_sd_m: float
    interval68_m: tuple[float, float]
    interval95_m: tuple[float, float]
    rate_mps: float
    updates: int
    since_update_s: float
    restarted: bool = False

    def to_dict(self) -> dict[str, object]:
        r = lambda v, n=3: None if v is None else round(float(v), n)  # noqa: E731
        return {"depth_m": r(self.depth_m), "depth_sd_m": r(self.depth_sd_m),
                "interval68_m": [r(v) for v in self.interval68_m], "interval95_m": [r(v) for v in self.interval95_m],
                "rate_mps": r(self.rate_mps), "updates": self.updates, "since_update_s": r(self.since_update_s),
                **({"restarted": True} if self.restarted else {})}


def summarize(s: KF, floor_log_var: float, now: float, restarted: bool = False) -> Smoothed:
    sd = math.sqrt(s.p00 + floor_log_var)
    d = math.exp(s.x0)
    return Smoothed(d, upper_sd_m(d, sd), *log_intervals(d, sd), d * s.x1, s.updates, now - s.last_update_t,
                    restarted)


class DepthSmoother:
    """One filter per track id.

    Args:
        systematic_log_sd: the systematic log-SD of detections that do not carry their own
            (egodist.distance.methods.SYSTEMATIC_LOG_SD); 0 treats all of their spread as noise.
        correlated_noise: the least share of the non-systematic variance kept in the floor.
        adapt: raise that share for a track whose detections scatter less than their noise says
            (False: keep ``correlated_noise`` always).
        accel_sd, rate_sd: the motion model (see module constants).
        max_unseen_s: a track not updated for this long is forgotten (also when the tracker drops it).
    """

    def __init__(self, systematic_log_sd: float = PAPER_SYSTEMATIC_LOG_SD, accel_sd: float = DEFAULT_ACCEL_SD,
                 rate_sd: float = DEFAULT_RATE_SD, max_unseen_s: float = 2.0,
                 correlated_noise: float = CORRELATED_NOISE_FRACTION, adapt: bool = True):
        self.floor_log_sd = systematic_log_sd
        self.correlated_noise = correlated_noise
        self.adapt = adapt
        self.accel_sd, self.rate_sd, self.max_unseen_s = accel_sd, rate_sd, max_unseen_s
        self.filters: dict[int, KF] = {}
        self._floor: dict[int, tuple[float, int]] = {}  # track -> (sum of systematic variances, count)
        self._correlated: dict[int, float] = {}  # track -> the latest detection's correlated variance
        self._scatter: dict[int, tuple[float, float]] = {}  # track -> running (excess innovation^2, claimed rest)
        self.restarts = 0

    def split(self, obs: Observation, correlated: float | None = None) -> tuple[float, float, float]:
        """(z, r, floor): log depth, the variance that averages out, the variance that does not
        (systematic + the ``correlated`` share of the rest; default the least share)."""
        share = self.correlated_noise if correlated is None else correlated
        sys2, rest = self._parts(obs)
        return math.log(obs.depth_m), max((1 - share) * rest, MIN_REL_NOISE ** 2), sys2 + share * rest

    def _parts(self, obs: Observation) -> tuple[float, float]:
        """(systematic variance, the rest) of a detection's log-depth variance."""
        total = obs.log_sd ** 2
        sys = self.floor_log_sd if obs.systematic_log_sd is None else obs.systematic_log_sd
        return min(sys * sys, total), max(total - sys * sys, 0.0)

    def _share(self, tid: int, s: KF, z: float, rest: float) -> float:
        """The correlated share for this track: what its detections' frame-to-frame scatter does not show."""
        if not self.adapt:
            return self.correlated_noise
        excess, claimed = self._scatter.get(tid, (rest, rest))
        e2 = max((z - s.x0) ** 2 - s.p00, 0.0)  # the innovation beyond the state's own uncertainty
        excess = (1 - SCATTER_RATE) * excess + SCATTER_RATE * e2
        claimed = (1 - SCATTER_RATE) * claimed + SCATTER_RATE * rest
        self._scatter[tid] = (excess, claimed)
        # Only a scatter well below the claimed noise counts (a running mean of squares fluctuates by
        # ~25% over 20 frames): at half of it or less the share grows, to all of it at none.
        seen = min(2.0 * excess / claimed, 1.0) if claimed > 0 else 1.0
        return max(self.correlated_noise, 1.0 - seen)

    def measurement(self, depth_m: float, depth_sd_m: float | None) -> tuple[float, float]:
        """(z, r) of a detection given as depth and depth_sd_m (no systematic part of its own)."""
        z, r, _ = self.split(Observation.of(depth_m, depth_sd_m))
        return z, r

    def floor_log_var(self, tid: int) -> float:
        """The track's floor: the mean systematic variance of its detections plus the latest correlated part."""
        total, n = self._floor.get(tid, (self.floor_log_sd ** 2, 1))
        return total / max(n, 1) + self._correlated.get(tid, 0.0)

    def _forget(self, tid: int) -> None:
        for d in (self._floor, self._correlated, self._scatter):
            d.pop(tid, None)

    def step(self, t: float, observed: dict[int, Observation | tuple[float, float | None] | None],
             alive: set[int] | None = None) -> dict[int, Smoothed]:
        """Advance every filter to time t and fold in this frame's measurements.

        observed: track id -> an Observation (or (depth_m, depth_sd_m)) for tracks seen with a
            distance, or None for tracks seen without one (predicted only). Tracks absent here are
            predicted only.
        alive: ids the tracker still keeps; others are forgotten (None = keep by max_unseen_s).
        Returns the state of every live filter at t."""
        out: dict[int, Smoothed] = {}
        for tid in list(self.filters):
            if (alive is not None and tid not in alive and tid not in observed) or \
                    t - self.filters[tid].last_update_t > self.max_unseen_s:
                del self.filters[tid]
                self._forget(tid)
        for tid, raw in observed.items():
            obs = raw if isinstance(raw, Observation) or raw is None else \
                (Observation.of(raw[0], raw[1]) if raw[0] is not None and raw[0] > 0 else None)
            s = self.filters.get(tid)
            restarted = False
            if obs is not None and obs.depth_m > 0 and math.isfinite(obs.depth_m) and math.isfinite(obs.log_sd):
                sys2, rest = self._parts(obs)
                z = math.log(obs.depth_m)
                if s is None:
                    self._forget(tid)
                    share = self.correlated_noise
                    s = kf_init(z, max((1 - share) * rest, MIN_REL_NOISE ** 2), t, self.rate_sd)
                else:
                    s = kf_predict(s, t, self.accel_sd)
                    if abs(kf_innovation(s, z, max(rest, MIN_REL_NOISE ** 2))) > RESTART_SIGMA:
                        self._forget(tid)
                        share = self.correlated_noise
                        s, restarted = kf_init(z, max((1 - share) * rest, MIN_REL_NOISE ** 2), t, self.rate_sd), True
                        self.restarts += 1
                    else:
                        # The filter weighs each detection by the least correlated share (how it
                        # smooths does not depend on the scatter seen); only the floor uses the track's own.
                        share = self._share(tid, s, z, rest)
                        s = kf_update(s, z, max((1 - self.correlated_noise) * rest, MIN_REL_NOISE ** 2))
                total, n = self._floor.get(tid, (0.0, 0))
                self._floor[tid] = (total + sys2, n + 1)
                self._correlated[tid] = share * rest
            elif s is not None:
                s = kf_predict(s, t, self.accel_sd)
            if s is not None:
                self.filters[tid] = s
                out[tid] = summarize(s, self.floor_log_var(tid), t, restarted)
        for tid, s in self.filters.items():
            if tid not in out:
                s = kf_predict(s, t, self.accel_sd)
                self.filters[tid] = s
                out[tid] = summarize(s, self.floor_log_var(tid), t)
        return out
