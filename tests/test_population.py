"""The ANSUR II population prior, and whether the fused intervals hold on real ANSUR II people.

The people here are real rows of the public ANSUR II data (tests/skeletons.ansur_people), not
draws from the summary statistics the estimator uses; the tests skip when the data are absent.
Figures: docs/accuracy.md "Population draws".
"""

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from egodist.camera import CameraModel
from egodist.distance.cues import keypoint_sd_px
from egodist.distance.fused import NOISE_SCALE, fuse
from egodist.distance.paper import PAPER_NOISE_SCALE
from egodist.distance.population import ADULTS, ENDS, SEGMENTS
from egodist.eval import data_root
from egodist.pose.base import Pose
from egodist.stream.smooth import DepthSmoother, Observation
from skeletons import _ansur_heights, ansur_people, place, project, standing, torso_depth

ANSUR = data_root() / "anthropometry"
needs_ansur = pytest.mark.skipif(not (ANSUR / "ANSUR_II_MALE_Public.csv").exists(), reason="ANSUR II data absent")
# A 1280 px square frame, the principal point at its centre: it holds the whole body of the people drawn
# (a keypoint the frame cuts off is not seen: egodist.distance.fused.at_frame_edge), with the pixel floor
# of the keypoint noise of a 1280 px image.
CAM = CameraModel(fx=1000.0, fy=1000.0, cx=639.5, cy=639.5, image_size=(1280, 1280))


@needs_ansur
def test_the_shipped_statistics_are_what_the_data_give():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import ansur_priors

    assert ansur_priors.main(["--data", str(ANSUR), "--check"]) == 0


def test_a_segment_lists_blocks_are_the_populations_numbers_in_that_order_and_cannot_be_changed():
    names = ("knee_ankle", "ear_torso", "shoulder_hip")
    idx = [SEGMENTS.index(n) for n in names]
    b = ADULTS.blocks(names)
    assert np.array_equal(b.offset_log, ADULTS.offset_log[idx])
    assert np.array_equal(b.convention_cov, ADULTS.convention_cov[np.ix_(idx, idx)])
    for k, c in enumerate(ADULTS.components):
        assert np.array_equal(b.log_means[k], c.log_mean[idx])
        assert np.array_equal(b.log_covs[k], c.log_cov[np.ix_(idx, idx)])
    assert ADULTS.blocks(names) is b  # kept for the next person
    assert ADULTS.blocks(names[::-1]).log_means[0][0] == b.log_means[0][-1]  # another order, its own block
    with pytest.raises(ValueError):
        b.log_covs[0][0, 0] = 1.0  # shared by every caller: read-only


@needs_ansur
def test_the_mixture_is_the_real_population_with_both_sexes_weighed_equally():
    # Pool the real people with weights that make men and women count equally: the mixture's mean
    # and covariance of the log lengths must be those of that pooled population.
    logs, weights = [], []
    for sex in ("men", "women"):
        h = _ansur_heights(ANSUR, sex)
        x = np.stack([np.log(h[ENDS[s][0]] - h[ENDS[s][1]]) for s in SEGMENTS], axis=1)
        logs.append(x)
        weights.append(np.full(len(x), 0.5 / len(x)))
    x, w = np.concatenate(logs), np.concatenate(weights)
    mean = w @ x
    cov = (x - mean).T @ ((x - mean) * w[:, None])
    np.testing.assert_allclose(ADULTS._moments[0], mean, atol=2e-6)
    np.testing.assert_allclose(ADULTS.log_cov, cov, rtol=2e-3, atol=2e-6)
    # Overall size over both sexes is wider than one sex's stature CV (3.9%), as the issue measured.
    assert 0.053 < ADULTS.size_log_sd < 0.062


def _pose(points, rng, noise, unit=None):
    xy = project(points, cy=CAM.cy)
    if noise:
        unit = rng.normal(0, 1, (17, 2)) if unit is None else unit
        xy = xy + noise * unit * keypoint_sd_px(float(points[:, 2].mean()), 1000.0, CAM.image_size)[:, None]
    return Pose(xy, np.full(17, 0.9), None, 0.9)


def _coverage(noise, n, seed):
    rng = np.random.default_rng(seed)
    hits = []
    for body in ansur_people(rng, n):
        z = rng.uniform(2, 10)
        pts = place(standing(body), rng.uniform(-0.3, 0.3) * z, z, rng.uniform(-60, 60))
        f, _ = fuse(_pose(pts, rng, noise), CAM)
        zt = torso_depth(pts)
        hits.append((f.interval68[0] <= zt <= f.interval68[1], f.interval95[0] <= zt <= f.interval95[1]))
    return np.mean(hits, axis=0)


@needs_ansur
def test_population_alone_the_intervals_cover_at_least_nominal():
    # Exact keypoints: only the people's own lengths (and where a model marks the landmarks) vary,
    # while the estimator still assumes noisy keypoints: wider than nominal (measured 78% / 99%).
    c68, c95 = _coverage(0.0, 1000, 3)
    assert 0.68 <= c68 <= 0.85 and 0.95 <= c95 <= 1.0


@needs_ansur
def test_with_the_assumed_keypoint_noise_both_methods_cover_near_nominal():
    # 2000 real people standing as people do (knees and hips flexed up to 15-20 degrees), 2-10 m,
    # yaw +-60, below a camera pitched 0-20 degrees (given), keypoint noise at the level each
    # method assumes. Measured (docs/accuracy.md "Population draws"): fused 68.0% / 95.1% with the fold's
    # near tail (fused.FOLD_P; 66.9% / 94.2% without it, 67.2% / 94.6% before the ankle's placement,
    # population.KEYPOINT_PLACEMENT_M; 67.3% / 94.4% before the leg allowance, priors.LEG_ALLOWANCE_LOG),
    # paper 66.9% / 95.8%: the goal, +-3 points of nominal, for both.
    from egodist.distance.methods import METHODS
    from postures import POSTURE_MAKERS, pitched

    rng = np.random.default_rng(5)
    hits = {"fused": [], "paper": []}
    for body in ansur_people(rng, 2000):
        z, pitch = rng.uniform(2, 10), rng.uniform(0, 20)
        level = place(POSTURE_MAKERS["standing"](rng, body), rng.uniform(-0.3, 0.3) * z, z, rng.uniform(-60, 60))
        pts = pitched(level, pitch)
        cam = dataclasses.replace(CAM, pitch_deg=pitch)
        zt = torso_depth(pts)
        noise = rng.normal(0, 1, (17, 2))
        for m, out in hits.items():
            # Each method's keypoints as noisy as it assumes (its noise scale on the common model).
            pose = _pose(pts, rng, NOISE_SCALE if m == "fused" else PAPER_NOISE_SCALE, noise)
            e = METHODS[m](pose, cam, 0.2)
            if e.depth_m is not None:
                out.append((e.interval68_m[0] <= zt <= e.interval68_m[1], e.interval95_m[0] <= zt <= e.interval95_m[1]))
    f68, f95 = np.mean(hits["fused"], axis=0)
    p68, p95 = np.mean(hits["paper"], axis=0)
    assert len(hits["fused"]) == 2000 and len(hits["paper"]) > 1950
    assert 0.65 <= f68 <= 0.71 and 0.92 <= f95 <= 0.98
    assert 0.65 <= p68 <= 0.71 and 0.92 <= p95 <= 0.98


def test_the_walking_skeleton_keeps_its_segments_and_stands_on_its_lower_foot():
    from egodist.pose.base import KP
    from postures import GAIT_CYCLE, walking
    from skeletons import MEAN_BODY

    b = MEAN_BODY
    for phase in np.linspace(0, 1, 21):
        p = walking(b, phase)
        for side in ("left", "right"):
            hip, knee, ankle = (p[KP[f"{side}_{j}"]] for j in ("hip", "knee", "ankle"))
            assert np.linalg.norm(hip - knee) == pytest.approx(b.thigh)
            assert np.linalg.norm(knee - ankle) == pytest.approx(b.shank)
        assert min(p[KP["left_ankle"], 1], p[KP["right_ankle"], 1]) == pytest.approx(b.ankle)
        # the upper body is the standing one, come down with the pelvis (never up: the legs only fold)
        drop = standing(b)[KP["left_ear"], 1] - p[KP["left_ear"], 1]
        assert 0.0 <= drop < 0.12
    # at heel strike the leading (left) thigh is forward and the trailing knee flexed: feet apart
    p = walking(b, 0.0)
    assert p[KP["left_ankle"], 2] > 0.15 and p[KP["right_ankle"], 2] < -0.15  # a step of about half a metre
    assert GAIT_CYCLE[0, 1:].tolist() == GAIT_CYCLE[-1, 1:].tolist()  # one whole cycle


@needs_ansur
def test_walking_people_are_covered_near_nominal_with_the_leg_allowance():
    # 600 real ANSUR II people walking (tests/postures.py's gait cycle at a random phase) in any direction,
    # 2-10 m, camera pitched 0-20 degrees (given), the assumed keypoint noise: the leg allowance
    # (priors.LEG_ALLOWANCE_LOG) is bounded by this population and the standing one together
    # (benchmarks/accuracy.py "Leg allowance"; measured 68.3% / 95.3%, bias -0.6%; without the allowance
    # 65.2% / 90.5%, +1.8%: the gait's geometry alone reads walkers about 2% far). With the fold's near tail
    # (fused.FOLD_P): 70.7% / 97.0%, the depth unchanged ("Fold prior": 0.15 would take the 68% to 71.8%).
    from postures import pitched, walking_at_random

    rng = np.random.default_rng(5)
    hits, errs = [], []
    for body in ansur_people(rng, 600):
        z, pitch = rng.uniform(2, 10), rng.uniform(0, 20)
        pts = pitched(place(walking_at_random(rng, body), rng.uniform(-0.3, 0.3) * z, z, rng.uniform(-180, 180)),
                      pitch)
        f, _ = fuse(_pose(pts, rng, 1.0), dataclasses.replace(CAM, pitch_deg=pitch))
        zt = torso_depth(pts)
        hits.append((f.interval68[0] <= zt <= f.interval68[1], f.interval95[0] <= zt <= f.interval95[1]))
        errs.append(math.log(f.depth_m / zt))
    c68, c95 = np.mean(hits, axis=0)
    assert 0.653 <= c68 <= 0.713 and 0.92 <= c95 <= 0.98
    assert abs(np.expm1(np.mean(errs))) < 0.02


@needs_ansur
def test_a_smoothed_track_keeps_the_person_constant_part_of_its_interval():
    # Real people walking from 6 m to 2 m over 3 s at 30 fps, noisy keypoints in every frame: the
    # smoothed 68% interval must hold the truth in most frames (the goal: 60%), which it
    # cannot if it narrows below the person's own size and proportions.
    rng = np.random.default_rng(11)
    inside, narrow_inside = [], []
    for body in ansur_people(rng, 60):
        sm, naive = DepthSmoother(), DepthSmoother(systematic_log_sd=0.0, correlated_noise=0.0, adapt=False)
        yaw = rng.uniform(-40, 40)
        for i in range(90):
            z = 6.0 - 4.0 * i / 89
            pts = place(standing(body), 0.3, z, yaw)
            f, _ = fuse(_pose(pts, rng, 1.0), CAM)
            zt = torso_depth(pts)
            obs = Observation(f.depth_m, f.log_sd, f.systematic_log_sd)
            s = sm.step(i / 30, {1: obs})[1]
            s0 = naive.step(i / 30, {1: Observation(f.depth_m, f.log_sd, None)})[1]
            if i >= 15:
                inside.append(s.interval68_m[0] <= zt <= s.interval68_m[1])
                narrow_inside.append(s0.interval68_m[0] <= zt <= s0.interval68_m[1])
    assert np.mean(inside) >= 0.60
    assert np.mean(narrow_inside) < np.mean(inside) - 0.15  # all-noise smoothing is overconfident
    assert math.isfinite(np.mean(inside))


@needs_ansur
def test_riders_read_as_standing_are_covered_by_the_folds_near_tail():
    # 300 real ANSUR II people riding a bicycle (tests/postures.py: seated 0.9 m up, thighs forward, leaning
    # over the bars) in any direction, 2-10 m, pitch 0-20 given, the assumed keypoint noise: a posture the
    # estimator reads as standing, mostly, whose every segment is foreshortened together. The fold's tail
    # (fused.FOLD_P) is what holds them: measured 600 riders, 95% interval 95.7% with it, 78.7% without
    # (benchmarks/accuracy.py "Fold prior"); this draw of 300: 93.3% and 73.3%. The depth does not change.
    from postures import pitched, riding_at_random

    rng = np.random.default_rng(5)
    held = {0.0: [], None: []}
    for body in ansur_people(rng, 300):
        z, pitch = rng.uniform(2, 10), rng.uniform(0, 20)
        pts = pitched(place(riding_at_random(rng, body), rng.uniform(-0.3, 0.3) * z, z, rng.uniform(-180, 180)),
                      pitch)
        pose, cam, zt = _pose(pts, rng, 1.0), dataclasses.replace(CAM, pitch_deg=pitch), torso_depth(pts)
        got = {p: fuse(pose, cam, fold_p=p)[0] for p in held}
        if got[None] is None:
            continue
        assert got[None].depth_m == got[0.0].depth_m
        for p, f in got.items():
            held[p].append(f.interval95[0] <= zt <= f.interval95[1])
    assert len(held[None]) > 280
    assert np.mean(held[None]) >= 0.92 and np.mean(held[0.0]) < 0.86
