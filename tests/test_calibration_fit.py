"""Fit of Equation (1): recovers the physics, agrees with SciPy, refuses what cannot be trusted."""


import numpy as np
import pytest
from scipy import optimize, stats

from conftest import row
from egodist.calibration.fit import FitRefused, excluded_report, fit_equation1, prepare
from egodist.calibration.samples import read_samples
from egodist.camera import EAR_TORSO_LENGTH_M, CameraModel
from egodist.distance.equation1 import Alignment, Equation1
from egodist.distance.profiles import Profile
from egodist.estimator import people_from_poses
from egodist.pose.openpose import poses_from_openpose
from egodist.testing import samples as synthetic
from test_openpose import openpose_person


def arrays(samples, depth="depth_patch_m"):
    return np.array([s.d_et_px for s in samples]), np.array([getattr(s, depth) for s in samples])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_form_recovers_k_within_three_standard_errors(seed):
    # keypoint jitter of 2 px, structured-light depth noise growing with d^2
    y, d = arrays(synthetic.corridor(2000, px_sd=2.0, seed=seed))
    r = fit_equation1(y, d)
    se = r.params["k"].stderr
    assert abs(r.k - synthetic.PAPER_K) < 3 * se
    assert 0 < se < 0.2
    assert r.a == 0 and r.b == 0 and set(r.params) == {"k"}
    assert r.dof == 1999 and r.spearman_r < -0.9


def test_full_form_recovers_a_b_and_k():
    y, d = arrays(synthetic.corridor(3000, k=95.0, a=4.0, b=0.3, px_sd=1.0, seed=7))
    r = fit_equation1(y, d, form="full")
    for name, true in (("a", 4.0), ("b", 0.3), ("k", 95.0)):
        p = r.params[name]
        assert abs(p.value - true) < 3 * p.stderr, (name, p)
    # the paper's form on the same data is clearly worse
    assert fit_equation1(y, d).rmse_px > 1.5 * r.rmse_px


def test_statistics_agree_with_scipy():
    y, d = arrays(synthetic.corridor(500, px_sd=3.0, seed=3))
    r = fit_equation1(y, d, form="full")
    rho = stats.spearmanr(d, y)
    assert r.spearman_r == pytest.approx(rho.statistic, rel=1e-12)
    assert r.spearman_p == pytest.approx(rho.pvalue, rel=1e-9, abs=1e-300)
    # parameters and covariance as curve_fit gives them
    popt, pcov = optimize.curve_fit(lambda x, a, b, k: a + k / (x - b), d, y, p0=[0, 0, 100])
    assert [r.a, r.b, r.k] == pytest.approx(popt, rel=1e-5, abs=1e-6)
    assert r.cov == pytest.approx(pcov, rel=1e-3, abs=1e-9)
    for name, i in (("a", 0), ("b", 1), ("k", 2)):
        p = r.params[name]
        assert p.stderr == pytest.approx(np.sqrt(pcov[i, i]), rel=1e-3)
        assert p.tvalue == pytest.approx(p.value / p.stderr)
        assert p.pvalue == pytest.approx(2 * stats.t.sf(abs(p.tvalue), 500 - 3), rel=1e-6, abs=1e-300)
    resid = y - (r.a + r.k / (d - r.b))
    assert r.r_squared == pytest.approx(1 - np.sum(resid**2) / np.sum((y - y.mean()) ** 2))
    d_hat = r.b + r.k / (y - r.a)
    assert r.rmse_m == pytest.approx(np.sqrt(np.mean((d_hat - d) ** 2)))
    assert r.rmse_pct == pytest.approx(100 * np.sqrt(np.mean(((d_hat - d) / d) ** 2)))


def test_paper_form_k_is_the_linear_least_squares_slope():
    y, d = arrays(synthetic.corridor(300, px_sd=2.0, seed=4))
    x = 1 / d
    lr = stats.linregress(x, y)  # cross-check only the direction: the exact no-intercept slope below
    k = np.sum(x * y) / np.sum(x * x)
    r = fit_equation1(y, d)
    assert r.k == pytest.approx(k, rel=1e-8)
    assert abs(lr.slope - k) < 5 * r.params["k"].stderr + 5 * lr.stderr


def test_robust_fit_recovers_k_when_the_wall_behind_steals_15_percent_of_depths():
    y, d = arrays(synthetic.corridor(2000, px_sd=1.0, background_fraction=0.15, seed=5))
    plain = fit_equation1(y, d)
    assert abs(plain.k / synthetic.PAPER_K - 1) > 0.02  # plain least squares is biased by > 2%
    for loss in ("soft_l1", "huber"):
        r = fit_equation1(y, d, loss=loss, f_scale=1.0)
        assert abs(r.k / synthetic.PAPER_K - 1) < 0.005, loss
        assert abs(r.k - synthetic.PAPER_K) < abs(plain.k - synthetic.PAPER_K) / 5


def test_d_et_at_or_below_a_is_left_out_and_reported(write_csv):
    rng = np.random.default_rng(0)
    d = rng.uniform(1, 6, 400)
    y = 20 + 100 / d + rng.normal(0, 0.5, 400)
    y[:6] = 12.0  # below a = 20: no distance for these
    rows = [row(d_et_px=f"{a:.4f}", depth_patch_m=f"{b:.4f}", frame=i)
            for i, (a, b) in enumerate(zip(y, d, strict=True))]
    ss = read_samples([write_csv("s.csv", rows)])
    data = prepare(ss)
    r = fit_equation1(data.d_et, data.depth, form="full")
    assert r.a == pytest.approx(20, abs=0.5)
    assert r.excluded.tolist() == [0, 1, 2, 3, 4, 5] and r.n == 394
    rep = excluded_report(ss, data, r)
    assert [x.line for x in rep.rows] == [2, 3, 4, 5, 6, 7]
    assert rep.counts == {"D_et <= a": 6}
    # the paper form (a = 0) also leaves out D_et <= 0
    y2 = y.copy()
    y2[10] = -1.0
    assert fit_equation1(y2, d).excluded.tolist() == [10]


@pytest.mark.parametrize("n, form", [(1, "paper"), (3, "full"), (0, "paper")])
def test_refuses_fewer_samples_than_parameters_plus_one(n, form):
    y, d = arrays(synthetic.corridor(10, seed=0))
    with pytest.raises(FitRefused, match=f"{n} usable sample"):
        fit_equation1(y[:n], d[:n], form=form)


def test_refuses_samples_all_at_one_distance():
    rng = np.random.default_rng(1)
    d = 3.0 + rng.normal(0, 0.01, 100)
    with pytest.raises(FitRefused, match="every sample is at one distance"):
        fit_equation1(103 / d, d)


def test_refuses_a_laboratory_set_at_one_key_distance(tmp_path):
    table = {3.0: (3.12, 0.14, 200)}
    synthetic.write(tmp_path / "lab.csv", synthetic.laboratory(table, seed=0))
    with pytest.raises(FitRefused, match=r"every sample is at one distance \(true_distance_m = 3 m\)"):
        prepare(read_samples([tmp_path / "lab.csv"]))


def test_refuses_singular_covariance():
    # Two distinct depths cannot determine three parameters.
    rng = np.random.default_rng(2)
    d = np.repeat([2.0, 4.0], 50)
    with pytest.raises(FitRefused, match="singular covariance"):
        fit_equation1(103 / d + rng.normal(0, 1, 100), d, form="full")


def test_refuses_non_convergence():
    y, d = arrays(synthetic.corridor(200, seed=3))
    with pytest.raises(FitRefused, match="did not converge"):
        fit_equation1(y, d, form="full", max_nfev=1)


def test_refuses_negative_k():
    rng = np.random.default_rng(3)
    d = rng.uniform(1, 6, 300)
    y = 50 - 20 / (d + 1) + rng.normal(0, 0.1, 300)  # rises with distance: k < 0
    with pytest.raises(FitRefused, match=r"absurd fit: k = -\d.* <= 0"):
        fit_equation1(y, d, form="full")
    with pytest.raises(FitRefused, match="does not fall with distance"):
        fit_equation1(y, d, form="paper")


def test_mixed_image_sizes_are_rescaled_to_the_most_common(tmp_path):
    big = synthetic.corridor(300, px_sd=0.5, image_size=(640, 480), seed=1)
    small = synthetic.corridor(100, k=synthetic.PAPER_K / 2, px_sd=0.25, image_size=(320, 240), seed=2)
    synthetic.write(tmp_path / "a.csv", big)
    synthetic.write(tmp_path / "b.csv", small)
    data = prepare(read_samples([tmp_path / "a.csv", tmp_path / "b.csv"]))
    assert data.image_size == (640, 480) and data.rescaled == 100
    assert data.sizes == {"320x240": 100, "640x480": 300}
    r = fit_equation1(data.d_et, data.depth)
    assert abs(r.k - synthetic.PAPER_K) < 3 * r.params["k"].stderr


def test_different_aspect_ratios_are_refused(tmp_path):
    synthetic.write(tmp_path / "a.csv", synthetic.corridor(50, image_size=(640, 480), seed=1))
    synthetic.write(tmp_path / "b.csv", synthetic.corridor(50, image_size=(640, 360), seed=2))
    with pytest.raises(FitRefused, match="different aspect ratios"):
        prepare(read_samples([tmp_path / "a.csv", tmp_path / "b.csv"]))


def test_rows_without_the_chosen_depth_are_counted(write_csv):
    rows = [row(d_et_px=f"{103 / d:.3f}", depth_patch_m=f"{d}", depth_pixel_m=f"{d}") for d in (1.0, 2.0, 3.0, 4.0)]
    rows.append(row(depth_patch_m="", depth_pixel_m="2.5"))
    data = prepare(read_samples([write_csv("x.csv", rows)]), "patch")
    assert data.d_et.size == 4 and data.skipped.counts == {"depth_patch_m empty or NaN": 1}
    assert prepare(read_samples([write_csv("y.csv", rows)]), "pixel").d_et.size == 5


def test_refuses_files_without_rows(write_csv):
    with pytest.raises(FitRefused, match="no samples"):
        prepare(read_samples([write_csv("h.csv", [])]))
    with pytest.raises(FitRefused, match="no usable samples .no row has a valid depth_patch_m"):
        prepare(read_samples([write_csv("e.csv", [row(depth_patch_m="")])]))


@pytest.mark.parametrize("method", ["paper", "fused", "torso"])
def test_alignment_applies_to_every_method(method):
    (pose,) = poses_from_openpose(openpose_person())
    base = CameraModel.from_hfov(60, 640, 480)
    al = Profile(base, Equation1(k=base.fx * EAR_TORSO_LENGTH_M, image_size=(640, 480), alignment=Alignment(0.9, 0.05)))
    (p0,) = people_from_poses([pose], base, method=method)
    (p1,) = people_from_poses([pose], al, method=method)
    assert p1.depth_m == pytest.approx(0.9 * p0.depth_m + 0.05)
    assert p1.interval68_m[0] == pytest.approx(0.9 * p0.interval68_m[0] + 0.05)
    assert p1.interval95_m[1] == pytest.approx(0.9 * p0.interval95_m[1] + 0.05)
