"""Are the intervals calibrated? Coverage, the probability integral transform, the reliability curve.

Every egodist depth comes with a median (``depth_m``) and central 68% / 95% intervals of a log-normal
(``egodist.distance.intervals``): log(depth) has an SD ``s`` and the intervals are depth * exp(+-z s).
The log-SD is recovered from the 68% interval. The fused method's posterior is not exactly
log-normal and its 68% interval can be asymmetric in log-depth, so each side keeps its own log-SD
(``s_lo = log(depth / lo)``, ``s_hi = log(hi / depth)``: a two-piece log-normal with the method's
median and 68% interval; for the paper and torso methods the two are equal and it is the
log-normal itself).

- coverage: the share of people whose true depth is inside an interval (the reported one);
- PIT: the truth's quantile under the method's distribution, Phi(log(truth / depth) / s_side);
  calibrated intervals give PITs uniform on [0, 1] (mean 0.5; below 0.5: the estimates read far);
- reliability curve: for nominal central levels p, the share of people inside the central p
  interval, which is |2 PIT - 1| <= p;
- expected count range: how many of n people a calibrated p interval holds in 95% of samples
  (binomial), so a coverage measured on a handful of people can be read against it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from statistics import NormalDist

from egodist.distance.intervals import Z68, Interval, log_interval

_N = NormalDist()
LEVELS = tuple(round(0.05 * k, 2) for k in range(2, 20))  # 10%, 15%, ..., 95%


def z_of_level(level: float) -> float:
    """The z of a central interval holding ``level`` of a normal (0.95 -> 1.96)."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"level {level} is not in (0, 1)")
    return _N.inv_cdf(0.5 + level / 2)


def level_of_z(z: float) -> float:
    """The share of a normal inside +-z (1.0 -> 0.683)."""
    return 2 * _N.cdf(z) - 1


def inside(truth: float, interval: Interval | Sequence[float]) -> bool:
    """The truth is inside the closed interval."""
    lo, hi = interval
    return lo <= truth <= hi


def coverage(truths: Iterable[float], intervals: Iterable[Interval | Sequence[float]]) -> float:
    """The share of truths inside their intervals (nan when there are none)."""
    hits = [inside(t, iv) for t, iv in zip(truths, intervals, strict=True)]
    return sum(hits) / len(hits) if hits else math.nan


def log_sds_of_interval(depth: float, interval: Interval | Sequence[float], z: float = Z68) -> tuple[float, float]:
    """(s_lo, s_hi): the log-SDs below and above the median that give this central interval at ``z``
    (the inverse of ``log_interval``; equal for a log-normal's interval)."""
    lo, hi = interval
    if not (0 < lo <= depth <= hi):
        raise ValueError(f"interval {interval} does not hold the median {depth}")
    return math.log(depth / lo) / z, math.log(hi / depth) / z


def pit(truth: float, depth: float, s_lo: float, s_hi: float | None = None) -> float:
    """The probability integral transform of ``truth`` under the log-normal with median ``depth`` and
    log-SD ``s_lo`` (below the median) / ``s_hi`` (above it; ``s_lo`` when not given)."""
    s_hi = s_lo if s_hi is None else s_hi
    r = math.log(truth / depth)
    s = s_lo if r < 0 else s_hi
    if s <= 0:
        return 0.5 if r == 0 else float(r > 0)
    return _N.cdf(r / s)


def pit_of_interval(truth: float, depth: float, interval68: Interval | Sequence[float]) -> float:
    """The PIT of ``truth`` under the (two-piece) log-normal with this median and 68% interval."""
    return pit(truth, depth, *log_sds_of_interval(depth, interval68))


def central_interval(depth: float, s_lo: float, s_hi: float, level: float) -> Interval:
    """The central ``level`` interval of the (two-piece) log-normal, with ``log_interval`` per side."""
    z = z_of_level(level)
    return log_interval(depth, s_lo, z)[0], log_interval(depth, s_hi, z)[1]


def reliability(pits: Sequence[float], levels: Sequence[float] = LEVELS) -> list[tuple[float, float]]:
    """[(nominal level, observed coverage)]: the share of PITs with |2 u - 1| <= level, i.e. of truths
    inside the central interval of that level (nan coverage when there are no PITs)."""
    out = []
    for p in levels:
        n_in = sum(abs(2 * u - 1) <= p + 1e-12 for u in pits)
        out.append((p, n_in / len(pits) if pits else math.nan))
    return out


def pit_histogram(pits: Sequence[float], bins: int = 10) -> list[int]:
    """Counts of PITs in ``bins`` equal bins of [0, 1] (1.0 in the last)."""
    counts = [0] * bins
    for u in pits:
        counts[min(int(u * bins), bins - 1)] += 1
    return counts


def count_range(n: int, level: float, mass: float = 0.95) -> tuple[int, int]:
    """(lo, hi): a calibrated ``level`` interval holds between lo and hi of ``n`` independent people
    with probability at least ``mass`` (the central binomial range; (0, 0) when n is 0)."""
    if n <= 0:
        return 0, 0
    from scipy.stats import binom

    tail = (1.0 - mass) / 2.0
    return int(binom.ppf(tail, n, level)), int(binom.ppf(1.0 - tail, n, level))
