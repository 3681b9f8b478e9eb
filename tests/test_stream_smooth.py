"""The per-track Kalman smoother (pure math, no model)."""


import math

import numpy as np
import pytest

from egodist.camera import HfovCamera
from egodist.estimator import Estimator
from egodist.stream.smooth import DepthSmoother, Observation, kf_init, kf_predict, kf_update

SYS = 0.10  # the detections' systematic log-SD in these tests


def test_predict_grows_and_update_shrinks_variance():
    s = kf_init(math.log(2.0), 0.01, t=0.0)
    p = kf_predict(s, 0.5)
    assert p.p00 > s.p00 and p.p11 > s.p11
    u = kf_update(p, math.log(2.0), 0.01)
    assert u.p00 < p.p00 and u.updates == 2 and u.last_update_t == 0.5


def test_constant_velocity_is_followed_without_lag():
    # log-depth rising at 0.2 /s, measured exactly: the filter learns the rate.
    s = kf_init(0.0, 1e-4, 0.0)
    for i in range(1, 60):
        t = i / 30
        s = kf_update(kf_predict(s, t), 0.2 * t, 1e-4)
    assert s.x1 == pytest.approx(0.2, abs=0.01)
    assert s.x0 == pytest.approx(0.2 * 59 / 30, abs=0.005)


def test_noisy_constant_depth_narrows_to_the_systematic_floor_and_reduces_jitter():
    rng = np.random.default_rng(1)
    sm = DepthSmoother(correlated_noise=0.0)
    rel_noise = 0.06  # keypoint noise, on top of the body-size sd
    total_sd = math.hypot(SYS, rel_noise)
    raw, out = [], []
    for i in range(90):
        d = 3.0 * math.exp(rng.normal(0, rel_noise))
        raw.append(d)
        out.append(sm.step(i / 30, {7: Observation(d, total_sd, SYS)})[7])
    raw, est = np.array(raw), np.array([o.depth_m for o in out])
    assert np.std(np.log(est[30:])) < 0.4 * np.std(np.log(raw[30:]))
    assert abs(np.log(est[-1] / 3.0)) < 0.04
    log_sd = [0.5 * math.log(o.interval68_m[1] / o.interval68_m[0]) for o in out]
    assert log_sd[0] > log_sd[10] > log_sd[-1]  # narrows with evidence...
    assert log_sd[-1] >= SYS  # ...but never below what frames cannot average out
    assert log_sd[-1] < SYS * 1.05
    lo, hi = out[-1].interval95_m
    assert lo < est[-1] < hi


def test_unseen_track_is_predicted_with_widening_interval_then_forgotten():
    sm = DepthSmoother(max_unseen_s=1.0)
    for i in range(30):
        sm.step(i / 30, {1: (2.0, 0.25)})
    widths = []
    for i in range(30, 55):
        s = sm.step(i / 30, {}, alive={1})[1]
        widths.append(s.interval68_m[1] - s.interval68_m[0])
        assert s.since_update_s == pytest.approx((i - 29) / 30)
    assert all(b > a for a, b in zip(widths, widths[1:], strict=False))
    assert 1 not in sm.step(61 / 30, {}, alive={1})  # unseen longer than max_unseen_s
    assert not sm.filters


def test_tracks_the_tracker_dropped_are_forgotten_and_seen_without_distance_are_predicted():
    sm = DepthSmoother()
    sm.step(0.0, {1: (2.0, 0.25), 2: (4.0, 0.5)})
    out = sm.step(0.1, {2: None}, alive={2})
    assert set(out) == {2} and out[2].updates == 1 and out[2].since_update_s == pytest.approx(0.1)


def test_a_jump_far_outside_the_interval_restarts_the_filter():
    sm = DepthSmoother()
    for i in range(20):
        sm.step(i / 30, {3: (2.0, 0.22)})
    s = sm.step(20 / 30, {3: (5.0, 0.55)})[3]
    assert s.restarted and s.depth_m == pytest.approx(5.0) and sm.restarts == 1


def test_measurement_noise_is_the_part_above_the_floor():
    sm = DepthSmoother(correlated_noise=0.0)
    z, r, floor = sm.split(Observation(2.0, math.hypot(SYS, 0.05), SYS))
    assert z == pytest.approx(math.log(2.0))
    assert math.sqrt(r) == pytest.approx(0.05, rel=1e-6) and floor == pytest.approx(SYS ** 2)
    plain = DepthSmoother(systematic_log_sd=0.0, correlated_noise=0.0)
    assert plain.measurement(2.0, 0.2)[1] == pytest.approx(math.log1p(0.1) ** 2)
    # A share of the rest repeats from frame to frame: it moves from the noise into the floor.
    _, r2, floor2 = DepthSmoother(correlated_noise=0.25).split(Observation(2.0, math.hypot(SYS, 0.05), SYS))
    assert r2 == pytest.approx(0.75 * 0.05 ** 2) and floor2 == pytest.approx(SYS ** 2 + 0.25 * 0.05 ** 2)


def test_a_track_floor_follows_its_own_detections_systematic_part():
    sm = DepthSmoother(correlated_noise=0.0, adapt=False)
    for i in range(60):
        out = sm.step(i / 30, {1: Observation(3.0, math.hypot(0.05, 0.08), 0.05),
                               2: Observation(3.0, math.hypot(0.12, 0.08), 0.12)})
    half = {t: 0.5 * math.log(s.interval68_m[1] / s.interval68_m[0]) for t, s in out.items()}
    # Each narrows to its own floor (plus what the motion model keeps), not to a common one.
    assert 0.05 <= half[1] < 0.07 and 0.12 <= half[2] < 0.13


def test_detections_that_do_not_scatter_keep_their_interval_and_noisy_ones_narrow():
    # The same detection frame after frame (a still view: the pose model repeats its keypoint errors)
    # says nothing new: its interval must not shrink to the systematic floor. Detections that
    # scatter as much as their noise says are averaged down towards it.
    rng = np.random.default_rng(3)
    sm = DepthSmoother(correlated_noise=0.0)
    for i in range(90):
        out = sm.step(i / 30, {1: Observation(3.0, math.hypot(SYS, 0.08), SYS),
                               2: Observation(3.0 * math.exp(rng.normal(0, 0.08)), math.hypot(SYS, 0.08), SYS)})
    half = {t: 0.5 * math.log(s.interval68_m[1] / s.interval68_m[0]) for t, s in out.items()}
    assert half[1] > 0.97 * math.hypot(SYS, 0.08)
    assert SYS <= half[2] < 0.5 * (SYS + math.hypot(SYS, 0.08))


def test_the_smoother_keeps_each_methods_own_floor():
    from egodist.distance.methods import SYSTEMATIC_LOG_SD
    from egodist.stream.process import Pipeline

    for method in ("paper", "fused"):
        proc = Pipeline(Estimator(HfovCamera(60), object(), method=method), tracker=object())
        assert proc.smoother.floor_log_sd == SYSTEMATIC_LOG_SD[method]
    assert SYSTEMATIC_LOG_SD["fused"] < SYSTEMATIC_LOG_SD["paper"]
