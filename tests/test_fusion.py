"""The fused estimator on projected synthetic skeletons with known truth."""

import math

import numpy as np
import pytest

from egodist.camera import CameraError, CameraModel
from egodist.distance.equation1 import Equation1
from egodist.distance.fused import _combine, combine, fuse, fused_distance
from egodist.distance.methods import METHODS
from egodist.estimator import Estimator, people_from_poses
from egodist.pose.base import KP
from skeletons import MEAN_BODY, place, pose_of, random_body, seated, standing, torso_depth

CAM = CameraModel.from_intrinsics(1000.0, 1280, 720, cx=639.5, cy=359.5)
# The same camera with a frame that reaches 920 px below its centre: it sees the feet of a person 3 m away
# (CAM's frame cuts them off, and a keypoint the frame cuts off is not seen: fused.at_frame_edge).
TALL = CameraModel.from_intrinsics(1000.0, 1280, 1280, cx=639.5, cy=359.5)


def rel_err(est, truth):
    return abs(est - truth) / truth


@pytest.mark.parametrize("z", [3.0, 8.0, 15.0])
def test_standing_frontal_recovers_depth_and_interval_holds_truth(z):
    pts = place(standing(), 0.5, z)
    out = fused_distance(pose_of(pts), TALL)
    truth = torso_depth(pts)
    assert rel_err(out.depth_m, truth) < 0.03
    lo, hi = out.interval68_m
    assert lo < truth < hi
    lo95, hi95 = out.interval95_m
    assert lo95 < lo and hi95 > hi
    used = {c["cue"] for c in out.cues if c["used"]}
    assert {"ear_torso", "shoulder_hip", "hip_knee", "knee_ankle", "ear_ankle"} <= used


def test_side_on_view_ear_torso_is_view_independent():
    front = place(standing(), 0.0, 6.0, yaw_deg=0)
    side = place(standing(), 0.0, 6.0, yaw_deg=90)
    # In profile the far ear is hidden (turned 90 deg to the camera's right: the left ear is near).
    cue = lambda pose: next(c for c in fused_distance(pose, CAM).cues if c["cue"] == "ear_torso")  # noqa: E731
    # Measured along the torso axis, the ear's sideways offset in the frontal view does not count
    # (what remains is the near ear's 7 cm of extra nearness, ~1%).
    assert cue(pose_of(front))["depth_m"] == pytest.approx(cue(pose_of(side, missing=("right_ear",)))["depth_m"],
                                                           rel=0.03)
    out = fused_distance(pose_of(side, missing=("right_ear",)), CAM)
    assert rel_err(out.depth_m, torso_depth(side)) < 0.05


def test_paper_cue_alone_depends_on_view_but_fused_does_not():
    cam = CameraModel.from_intrinsics(1000.0, 1280, 720)
    front = place(standing(), 0.0, 6.0)
    paper = METHODS["paper"](pose_of(front), cam, 0.2).depth_m
    fused = fused_distance(pose_of(front), cam).depth_m
    truth = torso_depth(front)
    assert rel_err(fused, truth) < rel_err(paper, truth)


def test_seated_person_thighs_toward_camera_are_rejected():
    pts = place(seated(), 0.0, 5.0)
    out = fused_distance(pose_of(pts), CAM)
    cues = {c["cue"]: c for c in out.cues}
    # A bent body is not its standing height: refused (by the posture; the thighs' shortness alone
    # is within the hips' assumed keypoint noise at this size, so measure_cues may still offer it).
    assert "ear_ankle" not in cues or cues["ear_ankle"]["rejected"].startswith("refused: seated")
    assert "ear_ankle" not in cues or not cues["ear_ankle"]["used"]
    assert cues["hip_knee"]["depth_m"] > 2 * torso_depth(pts)  # the thigh is strongly foreshortened...
    # ...and cannot drag the result: the posture refuses it (egodist.distance.posture).
    assert out.posture == "seated"
    assert not cues["hip_knee"]["used"] and cues["hip_knee"]["rejected"].startswith("refused: seated")
    # What is left is the torso (ANSUR II's hip -> shoulder is ~6% longer than the shoulder_hip prior:
    # the same known bias as test_missing_legs_and_missing_everything) and the shank, a thigh nearer.
    assert rel_err(out.depth_m, torso_depth(pts)) < 0.08


def test_missing_legs_and_missing_everything():
    pts = place(standing(), 0.0, 7.0)
    legs = tuple(n for n in KP if n.endswith(("knee", "ankle")))
    out = fused_distance(pose_of(pts, missing=legs), CAM)
    assert {c["cue"] for c in out.cues} == {"ear_torso", "shoulder_hip"}
    # Without the legs the torso weighs most, and ANSUR II's hip -> shoulder (0.515 m) is 6% longer
    # than the shoulder_hip prior (Winter's 0.288 H = 0.487 m): a real bias (~7% near) within the
    # body-size term's ~10% (docs/accuracy.md), not an error of the test body.
    assert rel_err(out.depth_m, torso_depth(pts)) < 0.10
    # fewer cues -> a wider interval
    full = fused_distance(pose_of(pts), CAM)
    w = lambda o: o.interval68_m[1] / o.interval68_m[0]  # noqa: E731
    assert w(out) > w(full)
    none = fused_distance(pose_of(pts, missing=tuple(KP)), CAM)
    assert none.depth_m is None and "no body segment" in none.reason


def test_only_ear_and_hips_uses_ear_hip():
    pts = place(standing(), 0.0, 7.0)
    keep = {"left_ear", "left_hip", "right_hip"}  # shoulders hidden (e.g. behind a table edge)
    out = fused_distance(pose_of(pts, missing=tuple(n for n in KP if n not in keep)), CAM)
    names = {c["cue"] for c in out.cues}
    assert names == {"ear_hip"}
    # The same torso bias as above (ear -> hip holds the longer ANSUR II torso): ~7% near, bounded
    # by the body-size term's ~10% (docs/accuracy.md).
    assert rel_err(out.depth_m, torso_depth(pts)) < 0.10


def test_wrong_keypoint_does_not_drag_the_estimate():
    pts = place(standing(), 0.0, 8.0)
    pose = pose_of(pts)
    good = fused_distance(pose, CAM).depth_m
    # The right knee found on something 60 px lower: that thigh looks twice as long -> far too near.
    pose.keypoints[KP["right_knee"], 1] += 60
    out = fused_distance(pose, CAM)
    cues = {c["cue"]: c for c in out.cues}
    thigh = cues["hip_knee"]
    # Set aside, or at least in doubt: its noise is judged at the length expected at the others'
    # depth (~55 px), against which 110 px is ~2.5 SD of the hips' and knee's assumed noise.
    assert not thigh["used"] or thigh["p_clean"] < min(cues[n]["p_clean"] for n in ("shoulder_hip", "ear_ankle"))
    assert "rejected" not in thigh or "too near" in thigh["rejected"]
    assert rel_err(out.depth_m, good) < 0.05


def test_combine_is_one_sided():
    sd = np.full(4, 0.1)
    m, i68, i95, p = combine(np.log([5.0, 5.0, 5.0, 5.0]), sd)
    assert math.exp(m) == pytest.approx(5.0, rel=0.015)  # the far-side tail leans it ~1% nearer
    assert i95[0] < i68[0] < m < i68[1] < i95[1]
    # A cue twice as far is explained as foreshortened; one half as near pulls harder (wrong keypoints are rare).
    far, *_ = combine(np.log([5.0, 5.0, 5.0, 10.0]), sd)
    near, *_ = combine(np.log([5.0, 5.0, 5.0, 2.5]), sd)
    assert abs(far - math.log(5.0)) < 0.03
    assert abs(far - math.log(5.0)) <= abs(near - math.log(5.0)) + 1e-9


def test_a_second_combine_on_the_same_cues_keeps_the_unchanged_rows_and_gives_the_fresh_numbers():
    # fuse's robust step runs twice on the same cues, the second time with some SDs widened: the rows of
    # the cues whose SD is the same are kept from the first call, and must give what a fresh call gives.
    y = np.log([4.0, 5.0, 5.2, 9.0])
    _, _, _, _, grid = _combine(y, np.full(4, 0.08), size_log_sd=0.0)
    for sd in (np.array([0.08, 0.2, 0.08, 0.08]), np.array([0.3, 0.08, 0.08, 0.5]), np.full(4, 0.08)):
        kept = _combine(y, sd, size_log_sd=0.0, before=grid)
        fresh = _combine(y, sd, size_log_sd=0.0)
        assert kept[:3] == fresh[:3] and np.array_equal(kept[3], fresh[3])
        for a, b in zip(kept[4][3:], fresh[4][3:], strict=True):
            assert np.array_equal(a, b)
    other = _combine(y + 0.01, np.full(4, 0.08), size_log_sd=0.0, before=grid)  # other cues: a grid of their own
    assert other[:3] == _combine(y + 0.01, np.full(4, 0.08), size_log_sd=0.0)[:3]


def test_intervals_are_calibrated_on_a_synthetic_population():
    """Random ANSUR II bodies, depths, yaws and keypoint noise: the 68% interval holds the truth ~68%."""
    rng = np.random.default_rng(7)
    hits68 = hits95 = n = 0
    errs = []
    for _ in range(150):
        body = random_body(rng)
        z = rng.uniform(3, 20)
        pts = place(standing(body), rng.uniform(-1, 1), z, yaw_deg=rng.uniform(-90, 90))
        sigma = 0.02 * 1000 / z * 0.77  # ~2% of the person's scale, the model-error level assumed
        out = fused_distance(pose_of(pts, noise_px=max(sigma, 1.0), rng=rng), CAM)
        t = torso_depth(pts)
        lo, hi = out.interval68_m
        lo95, hi95 = out.interval95_m
        hits68 += lo <= t <= hi
        hits95 += lo95 <= t <= hi95
        errs.append(rel_err(out.depth_m, t))
        n += 1
    assert 0.55 <= hits68 / n <= 0.9
    assert hits95 / n >= 0.85
    assert np.mean(errs) < 0.08


def test_profile_without_fx_uses_effective_fx():
    pts = place(standing(), 0.0, 6.0)
    with_fx = fused_distance(pose_of(pts), CAM).depth_m
    fitted = Equation1(k=1000.0 * 0.1786, image_size=(1280, 720))  # a fitted k, a camera without intrinsics
    no_fx = fused_distance(pose_of(pts), CameraModel(image_size=(1280, 720)), equation1=fitted).depth_m
    assert no_fx == pytest.approx(with_fx, rel=1e-6)
    with pytest.raises(CameraError, match="no focal length"):  # neither: named, never guessed
        fused_distance(pose_of(pts), CameraModel(image_size=(1280, 720)))


def test_fused_is_the_default_and_fills_person_fields():
    assert Estimator("xtion-pro").method == "fused"
    assert {"paper", "fused", "torso"} <= set(METHODS)
    pts = place(standing(), 1.0, 6.0)
    p = people_from_poses([pose_of(pts)], CAM)[0]
    assert p.method == "fused" and p.depth_sd_m > 0 and p.range_m > p.depth_m
    d = p.to_dict()
    assert d["interval68_m"][0] < d["depth_m"] < d["interval68_m"][1]
    assert all({"cue", "depth_m", "used"} <= set(c) for c in d["cues"])
    assert rel_err(p.range_m, float(np.linalg.norm(pts[[KP["left_shoulder"], KP["right_shoulder"]]].mean(0)))) < 0.03


def test_torso_baseline_uses_048_m():
    pts = place(standing(), 0.0, 6.0)
    out = METHODS["torso"](pose_of(pts), CAM, 0.2)
    # The baseline reads d = fy * 0.48 / shoulder-hip pixels: on a body whose segment is
    # MEAN_BODY.torso, the depth scales by 0.48 / that length.
    assert out.depth_m == pytest.approx(torso_depth(pts) * 0.48 / MEAN_BODY.torso, rel=0.01)


def test_fuse_reports_nothing_without_cues():
    pts = place(standing(), 0.0, 6.0)
    f, cues = fuse(pose_of(pts, missing=tuple(KP)), CAM)
    assert f is None and cues == []


def test_profile_with_one_side_visible_uses_that_side():
    pts = place(standing(), 0.0, 6.0, yaw_deg=90)
    hidden = ("right_ear", "right_eye", "right_shoulder", "right_elbow", "right_wrist", "right_hip",
              "right_knee", "right_ankle")
    out = fused_distance(pose_of(pts, missing=hidden), CAM)
    cues = {c["cue"]: c for c in out.cues}
    assert cues["shoulder_hip"]["note"] == "left side"
    assert cues["ear_torso"]["note"] == "along torso axis, one shoulder" and "ear_hip" not in cues
    assert rel_err(out.depth_m, torso_depth(pts)) < 0.06


def test_paper_interval_follows_the_ears_mean_view_offset_only_for_k_from_the_focal_length():
    from egodist.distance.measure import measure_ear_torso
    from egodist.distance.paper import VIEW_LOG_MEAN, paper_distance
    from egodist.distance.profiles import XTION_PRO

    pose = pose_of(place(standing(), 0.0, 5.0, 30.0))
    est = paper_distance(pose, CAM)  # k = fx * L: Equation 1 reads near by the ear's sideways offset
    centre = math.sqrt(est.interval68_m[0] * est.interval68_m[1])
    assert centre == pytest.approx(est.depth_m * math.exp(VIEW_LOG_MEAN), rel=1e-9)
    xtion = XTION_PRO.for_image(1280, 960)  # the paper's fitted k: its people's view in it
    fitted = paper_distance(pose, xtion.camera, equation1=xtion.equation1)
    assert math.sqrt(fitted.interval68_m[0] * fitted.interval68_m[1]) == pytest.approx(fitted.depth_m, rel=1e-9)
    # On the test bodies D_et is never shorter than in profile and over yaws at least the offset's mean
    # longer: the shift goes the right way and does not overcorrect.
    d = np.array([measure_ear_torso(pose_of(place(standing(), 0.0, 5.0, yaw)), 0.2).value.d_et_px
                  for yaw in np.linspace(-89, 89, 179)])
    profile = min(d[0], d[-1])
    assert d.min() >= profile * 0.999 and np.log(d / profile).mean() >= VIEW_LOG_MEAN


def test_the_leg_allowance_shortens_only_the_leg_cues_prior_and_widens_it():
    # priors.LEG_ALLOWANCE_LOG: each leg cue's prior length is taken shorter by its legs' share of the
    # allowance, with as much log-SD of its own; the torso's cues are untouched.
    from egodist.distance import priors as P
    from egodist.distance.cues import measure_cues

    pose = pose_of(place(standing(), 0.0, 5.0))
    a = 0.1
    base = {c.name: c for c in measure_cues(pose, leg_allowance=0.0)}
    legs = {c.name: c for c in measure_cues(pose, leg_allowance=a)}
    assert set(base) == set(legs) >= {"hip_knee", "knee_ankle", "ear_ankle", "shoulder_hip"}
    for name, c in legs.items():
        share = P.LEG_SHARE.get(name, 0.0)
        assert c.length_px == base[name].length_px
        assert c.length_m == pytest.approx(base[name].length_m * math.exp(-share * a))
        assert c.extra_log_sd == pytest.approx(math.hypot(base[name].extra_log_sd, share * a))
    # A straight-legged person then reads nearer, by less than the allowance (the torso holds it).
    far = fused_distance(pose, CAM).depth_m
    fz, _ = fuse(pose, CAM, leg_allowance=0.0)
    assert fz is not None and far < fz.depth_m and far > fz.depth_m * math.exp(-P.LEG_ALLOWANCE_LOG)
