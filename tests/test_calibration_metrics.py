"""egodist.eval.calibration_metrics on constructed inputs whose answers are known analytically."""

from __future__ import annotations

import math
import random

import pytest

from egodist.distance.intervals import Z68, Z95, log_interval, log_intervals
from egodist.eval.calibration_metrics import (
    LEVELS,
    central_interval,
    count_range,
    coverage,
    level_of_z,
    log_sds_of_interval,
    pit,
    pit_histogram,
    pit_of_interval,
    reliability,
    z_of_level,
)


def test_z_and_level_are_inverse_and_match_the_interval_constants():
    assert z_of_level(0.95) == pytest.approx(Z95, abs=1e-3)
    assert level_of_z(Z68) == pytest.approx(0.6827, abs=1e-4)
    for p in LEVELS:
        assert level_of_z(z_of_level(p)) == pytest.approx(p, abs=1e-12)
    with pytest.raises(ValueError):
        z_of_level(1.0)


def test_coverage_counts_closed_intervals():
    truths = [1.0, 2.0, 3.0, 4.0]
    ivs = [(0.5, 1.5), (2.0, 2.5), (3.1, 4.0), (1.0, 3.9)]  # in, on the edge, out, out
    assert coverage(truths, ivs) == 0.5
    assert math.isnan(coverage([], []))
    with pytest.raises(ValueError):
        coverage([1.0], [])


def test_log_sds_recover_the_log_sd_of_log_intervals():
    i68, i95 = log_intervals(10.0, 0.12)
    assert log_sds_of_interval(10.0, i68) == pytest.approx((0.12, 0.12))
    assert log_sds_of_interval(10.0, i95, Z95) == pytest.approx((0.12, 0.12))
    with pytest.raises(ValueError):
        log_sds_of_interval(10.0, (11.0, 12.0))


def test_pit_of_a_log_normal_at_known_points():
    d, s = 8.0, 0.1
    assert pit(d, d, s) == 0.5
    assert pit(d * math.exp(s), d, s) == pytest.approx(0.841345, abs=1e-6)  # Phi(1)
    assert pit(d * math.exp(-1.96 * s), d, s) == pytest.approx(0.025, abs=1e-4)
    # the ends of the 68% interval are its 15.87% and 84.13% quantiles
    lo, hi = log_interval(d, s, Z68)
    assert pit_of_interval(lo, d, (lo, hi)) == pytest.approx(0.158655, abs=1e-6)
    assert pit_of_interval(hi, d, (lo, hi)) == pytest.approx(0.841345, abs=1e-6)


def test_two_piece_pit_uses_each_sides_spread():
    d = 5.0
    iv = (d * math.exp(-0.1), d * math.exp(0.3))
    assert pit_of_interval(d * math.exp(-0.1), d, iv) == pytest.approx(0.158655, abs=1e-6)
    assert pit_of_interval(d * math.exp(0.3), d, iv) == pytest.approx(0.841345, abs=1e-6)
    assert pit_of_interval(d * math.exp(0.15), d, iv) == pytest.approx(NormalCdf(0.5), abs=1e-9)
    assert central_interval(d, 0.1, 0.3, level_of_z(1.0)) == pytest.approx(iv)


def NormalCdf(x):  # noqa: N802 - the textbook name
    return 0.5 * (1 + math.erf(x / math.sqrt(2)))


def test_reliability_of_exact_quantiles_is_the_diagonal():
    n = 2000
    pits = [(i + 0.5) / n for i in range(n)]  # exactly uniform
    for p, obs in reliability(pits):
        assert obs == pytest.approx(p, abs=1 / n)


def test_reliability_of_too_narrow_intervals_lies_below_the_diagonal():
    # truths drawn with log-SD 0.2, intervals that claim 0.1: coverage at p is 2 Phi(z_p / 2) - 1
    rng = random.Random(3)
    pits = [pit(10.0 * math.exp(rng.gauss(0, 0.2)), 10.0, 0.1) for _ in range(20000)]
    for p, obs in reliability(pits, [0.5, 0.68, 0.95]):
        assert obs == pytest.approx(level_of_z(z_of_level(p) / 2), abs=0.015)
    assert sum(pits) / len(pits) == pytest.approx(0.5, abs=0.01)


def test_reliability_agrees_with_coverage_of_central_intervals():
    rng = random.Random(5)
    people = [(rng.uniform(2, 30), rng.uniform(0.05, 0.2)) for _ in range(500)]
    truths = [d * math.exp(rng.gauss(0.05, 0.15)) for d, _ in people]
    pits = [pit(t, d, s) for t, (d, s) in zip(truths, people)]
    for p, obs in reliability(pits, [0.3, 0.68, 0.9]):
        assert obs == coverage(truths, [central_interval(d, s, s, p) for d, s in people])


def test_pit_histogram_bins():
    assert pit_histogram([0.0, 0.05, 0.1, 0.55, 0.999, 1.0], bins=10) == [2, 1, 0, 0, 0, 1, 0, 0, 0, 2]


def test_count_range_is_the_central_binomial_range():
    # Binomial(8, 0.68): P(X <= 2) = 0.016 < 0.025 <= P(X <= 3) = 0.075, and P(X <= 7) = 0.954 < 0.975.
    assert count_range(8, 0.68) == (3, 8)
    assert count_range(4, 0.95) == (3, 4)  # P(X <= 2) = 0.014, P(X <= 3) = 0.185 < 0.975
    assert count_range(0, 0.68) == (0, 0)
    lo, hi = count_range(2000, 0.68)
    assert lo < 0.68 * 2000 < hi and hi - lo < 0.05 * 2000
