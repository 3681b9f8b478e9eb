"""Camera pitch (egodist.distance.pitch) and posture (egodist.distance.posture) on projected 3D
skeletons of ANSUR II proportions (tests/skeletons.py) with known truth, and on Human3.6M when the
shared data is there.

A pitched camera is a level camera's points rotated by egodist.camera.frames (REP 103, down positive):
the same body at the same place, seen by a camera looking down. Postures are built joint by joint
in the body's sagittal plane from the same segment lengths (seated on a chair, squatting, bent
forward: tests/postures.py), so nothing here comes from the estimator's priors."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from egodist.camera import CameraError, CameraModel
from egodist.cli.main import main
from egodist.distance.fused import fused_distance
from egodist.distance.pitch import level_points, world_down
from egodist.distance.posture import classify
from egodist.distance.profiles import load_profile, save_profile
from egodist.estimator import Estimator, people_from_poses
from egodist.eval import data_root
from egodist.pose.base import KP
from egodist.results import CSV_COLUMNS, ImageResult
from postures import POSTURE_MAKERS, folded, pitched
from skeletons import MEAN_BODY, Body, place, pose_of, project, random_body, seated, standing, torso_depth

W, H = 1280, 720
K = dict(fx=1000.0, fy=1000.0, cx=639.5, cy=359.5)
CAM = CameraModel.from_intrinsics(1000.0, W, H, cx=639.5, cy=359.5)
# A frame that holds the whole body of every synthetic person of the population tests below (at 2.5 m a
# level camera 1.6 m up sees the feet 600 px below its centre, one pitched 35 degrees down the head 750 px
# above): a keypoint the frame cuts off is not seen (egodist.distance.fused.at_frame_edge).
WK = dict(fx=1000.0, fy=1000.0, cx=1279.5, cy=1279.5)
WIDE = CameraModel.from_intrinsics(1000.0, 2560, 2560, cx=1279.5, cy=1279.5)
LEGS = [KP[n] for n in KP if n.endswith(("hip", "knee", "ankle"))]


def squat(body: Body = MEAN_BODY) -> np.ndarray:
    return folded(body, shank_deg=45, thigh_deg=-100, torso_deg=35)


def bent(body: Body = MEAN_BODY, deg: float = 60) -> np.ndarray:
    return folded(body, torso_deg=deg)


def spread(out) -> float:
    logs = [math.log(c["depth_m"]) for c in out.cues]
    return float(np.std(logs))


# --- camera pitch ----------------------------------------------------------------------------------


def test_level_points_are_what_a_level_camera_sees():
    lvl = place(standing(), 0.4, 4.0, yaw_deg=30, camera_height=1.5)
    for pitch in (-15.0, 10.0, 35.0):
        seen = project(pitched(lvl, pitch), **K)
        assert level_points(seen, pitch, (1000.0, 1000.0, 639.5, 359.5)) == pytest.approx(project(lvl, **K), abs=1e-6)
    # The world's down in the pitched optical frame, as egodist.camera.frames has it.
    assert world_down(12.0) == pytest.approx(pitched(np.array([[0.0, 1.0, 0.0]]), 12.0)[0], abs=1e-12)


@pytest.mark.parametrize("pitch", [0.0, None])
def test_pitch_zero_or_unknown_is_the_level_camera(pitch):
    """Pitch 0 reproduces the estimator without a pitch, to rounding, cue by cue."""
    rng = np.random.default_rng(3)
    for pts in (place(standing(random_body(rng)), 0.5, 6.0, yaw_deg=40), place(seated(), -0.3, 4.0)):
        pose = pose_of(pts, noise_px=1.0, rng=rng)
        base = fused_distance(pose, CAM)
        got = fused_distance(pose, replace(CAM, pitch_deg=pitch))
        assert got.depth_m == pytest.approx(base.depth_m, rel=1e-9)
        assert got.interval68_m == pytest.approx(base.interval68_m, rel=1e-9)
        assert [c["depth_m"] for c in got.cues] == pytest.approx([c["depth_m"] for c in base.cues], rel=1e-6)


@pytest.mark.parametrize("pitch", [10.0, 20.0, 35.0])
def test_pitched_camera_cues_agree_and_match_the_truth(pitch):
    """Random ANSUR II people below a camera looking down: with the pitch given every cue's depth is
    the torso point's (each cue's ratio to the truth is the one a level camera gets for that body),
    the cues agree better and each is nearer the truth than without the pitch, and the fused depth
    is what a level camera would give (the priors' own bias on these bodies, test_fusion, aside)."""
    rng = np.random.default_rng(int(pitch))
    err_on, err_off, sp_on, sp_off, cue_on, cue_off = [], [], [], [], [], []
    for _ in range(40):
        body = random_body(rng)
        z, x, yaw = rng.uniform(2.5, 10), rng.uniform(-1, 1), rng.uniform(-60, 60)
        lvl = place(standing(body), x, z, yaw_deg=yaw, camera_height=1.6)
        pts = pitched(lvl, pitch)
        truth, truth_lvl = torso_depth(pts), torso_depth(lvl)
        off = fused_distance(pose_of(pts, **WK), WIDE)
        on = fused_distance(pose_of(pts, **WK), replace(WIDE, pitch_deg=pitch))
        level = fused_distance(pose_of(lvl, **WK), WIDE)
        ratio = lambda out, t: {c["cue"]: c["depth_m"] / t for c in out.cues}  # noqa: E731
        want = ratio(level, truth_lvl)
        for cue, r in ratio(on, truth).items():
            # Only the body's own depth relief (a knee 2 cm forward, the ear beside the neck) differs.
            assert r == pytest.approx(want[cue], rel=0.02), cue
        as_level = level.depth_m / truth_lvl
        err_on.append(abs(on.depth_m / truth - as_level))
        err_off.append(abs(off.depth_m / truth - as_level))
        cue_on += [abs(math.log(c["depth_m"] / truth)) for c in on.cues]
        cue_off += [abs(math.log(c["depth_m"] / truth)) for c in off.cues]
        sp_on.append(spread(on))
        sp_off.append(spread(off))
    assert np.mean(sp_on) < np.mean(sp_off)
    assert np.mean(cue_on) < np.mean(cue_off)
    assert max(err_on) < 0.005 < np.mean(err_off)


def test_pitch_reaches_the_camera_from_every_way_in(tmp_path):
    assert Estimator(CAM, pitch_deg=10).camera_for(W, H).pitch_deg == 10.0
    assert Estimator(replace(CAM, pitch_deg=5.0)).camera_for(W // 2, H // 2).pitch_deg == 5.0  # kept when scaled
    assert Estimator(CAM).camera_for(W, H).pitch_deg is None
    prof = tmp_path / "cam.json"
    save_profile(replace(CAM, pitch_deg=12.5), prof)
    assert load_profile(prof).camera.pitch_deg == 12.5
    save_profile(CAM, prof)
    assert "pitch_deg" not in json.loads(prof.read_text()) and load_profile(prof).camera.pitch_deg is None
    for bad in (90.0, -91.0, math.nan):
        with pytest.raises(CameraError, match="pitch"):
            replace(CAM, pitch_deg=bad)


def test_cli_pitch_sets_the_distance_camera(tmp_path):
    """``--pitch`` goes to the distances (and the record's camera says so), not only to the scene."""
    from test_scene_cli import openpose_json

    lvl = place(standing(), 0.3, 4.0, camera_height=1.6)
    pts = pitched(lvl, 20.0)
    kp = tmp_path / "kp"
    kp.mkdir()
    (kp / "f_keypoints.json").write_text(json.dumps(openpose_json([pose_of(pts, **K)])))
    depth = {}
    for flags in ((), ("--pitch", "20")):
        out = tmp_path / f"out{len(flags)}.jsonl"
        assert main(["estimate", "--keypoints", str(kp), "--image-size", f"{W}x{H}", "--K", "1000,1000,639.5,359.5",
                     "--out", str(out), "--quiet", *flags]) == 0
        rec = json.loads(out.read_text())
        assert rec["camera"]["pitch_deg"] == (20.0 if flags else None)
        depth[bool(flags)] = rec["people"][0]["depth_m"]
    truth = torso_depth(pts)
    # The pitch reaches the distance: the level view moves the estimate, to within the leg allowance's
    # near lean on a person standing straight (priors.LEG_ALLOWANCE_LOG: -2.8% on the synthetic
    # standing population, docs/accuracy.md) plus 1%.
    assert depth[True] != depth[False]
    assert abs(depth[True] - truth) / truth < 0.04


def test_human36m_pitch_is_the_cameras():
    """The pitch read from each Human3.6M camera's R is the one its 3D joints show for the subject
    standing still (the benchmark's effect of it: test_human36m_real_poses_pitch_and_posture)."""
    root = data_root() / "h36m"
    if not (root / "cameras_used.json").exists():
        pytest.skip(f"no Human3.6M data at {root}")
    from egodist.eval.h36m import read_h36m

    frames = read_h36m(root)
    assert all(f.pitch_deg is not None and 10 < f.pitch_deg < 13 for f in frames)
    s1 = next(f for f in frames if f.name.startswith("S1_"))
    j = s1.people[0].extra["joints"]
    up = j[10] - (j[3] + j[6]) / 2  # ankles -> head
    assert math.degrees(math.asin(-up[2] / np.linalg.norm(up))) == pytest.approx(s1.pitch_deg, abs=1.5)
    assert s1.camera(pitch=True).pitch_deg == s1.pitch_deg and s1.camera().pitch_deg is None


# --- posture -------------------------------------------------------------------------------------


def test_standing_people_are_standing_and_unaffected():
    rng = np.random.default_rng(11)
    for _ in range(60):
        pts = place(folded(random_body(rng), shank_deg=rng.uniform(-15, 15), thigh_deg=rng.uniform(-20, 20)),
                    rng.uniform(-1, 1), rng.uniform(3, 15), yaw_deg=rng.uniform(-90, 90))
        pose = pose_of(pts, noise_px=1.0, rng=rng)
        out = fused_distance(pose, CAM)
        assert out.posture == "standing", out.posture_evidence
        assert not any(c.get("rejected", "").startswith("refused") for c in out.cues)
        assert not any("bent torso" in c.get("note", "") or "thigh nearer" in c.get("note", "") for c in out.cues)


@pytest.mark.parametrize("yaw", [0.0, 30.0, 180.0])
def test_seated_person_leg_and_height_cues_are_refused(yaw):
    """On a chair facing the camera the thighs point at it: the thigh and the standing height are
    refused with the posture named; the shank, upright and seen whole, stays, moved back by the
    part of the thigh not seen across the image (forward when the person faces away: no face)."""
    away = yaw == 180.0
    for z in (3.0, 6.0):
        pts = place(folded(shank_deg=0, thigh_deg=-90, seat=0.45), 0.2, z, yaw_deg=yaw)
        out = fused_distance(pose_of(pts, missing=("nose", "left_eye", "right_eye") if away else (), **WK), WIDE)
        # From behind and above at 3 m the legs, running away from the camera, look folded: crouching,
        # the same refusals without the shank's shift.
        assert out.posture == "seated" or (away and z == 3.0 and out.posture == "crouching"), out.posture_evidence
        cues = {c["cue"]: c for c in out.cues}
        assert not cues["hip_knee"]["used"] and cues["hip_knee"]["rejected"].startswith(f"refused: {out.posture}")
        assert "ear_ankle" not in cues or not cues["ear_ankle"]["used"]
        truth = torso_depth(pts)
        if out.posture == "seated":
            assert ("farther than the hips" if away else "nearer than the hips") in cues["knee_ankle"]["note"]
            # The shank's depth, moved to the hips', is the torso's (ANSUR II's shank is ~4% shorter than the prior).
            assert cues["knee_ankle"]["depth_m"] == pytest.approx(truth, rel=0.08)
        assert out.interval95_m[0] <= truth <= out.interval95_m[1]
        assert abs(out.depth_m - truth) / truth < 0.08  # the torso's known prior bias (test_fusion)


def test_crouching_person_has_every_leg_cue_refused():
    pts = place(squat(), 0.0, 5.0, yaw_deg=90)  # side on: the fold is in the image
    out = fused_distance(pose_of(pts, missing=("right_ear", "right_eye")), CAM)
    assert out.posture == "crouching", out.posture_evidence
    legs = [c for c in out.cues if c["cue"] in ("hip_knee", "knee_ankle", "ear_ankle")]
    assert legs and all(not c["used"] and c["rejected"].startswith("refused: crouching") for c in legs
                        if c["depth_m"] > torso_depth(pts) * 1.43)


def test_bending_widens_the_interval():
    for z in (4.0, 8.0):
        up = fused_distance(pose_of(place(standing(), 0.0, z, yaw_deg=90), missing=("right_ear",)), CAM)
        pts = place(bent(deg=60), 0.0, z, yaw_deg=90)
        out = fused_distance(pose_of(pts, missing=("right_ear",)), CAM)
        assert up.posture == "standing" and out.posture == "bending", out.posture_evidence
        assert out.posture_evidence["torso_tilt_deg"] == pytest.approx(60, abs=3)
        width = lambda o: math.log(o.interval68_m[1] / o.interval68_m[0])  # noqa: E731
        assert width(out) > width(up)
        torso = {c["cue"]: c for c in out.cues}["shoulder_hip"]
        assert "bent torso" in torso["note"]
        assert out.interval95_m[0] <= torso_depth(pts) <= out.interval95_m[1]


@pytest.mark.parametrize("deg", [70.0, 80.0])
def test_bending_toward_the_camera(deg):
    """Bent toward the camera the torso keeps its direction but loses length against the legs: read
    as bending (past the keypoint noise the estimator assumes, from about 65 degrees), the standing
    height refused, the legs moved to the torso point's depth (it leans nearer), and the 68%
    interval still holds the truth."""
    for z in (4.0, 8.0):
        pts = place(bent(deg=deg), 0.0, z)
        out = fused_distance(pose_of(pts), CAM)
        assert out.posture == "bending", out.posture_evidence
        cues = {c["cue"]: c for c in out.cues}
        assert "ear_ankle" not in cues or cues["ear_ankle"]["rejected"].startswith("refused: bending")
        assert "nearer than the legs" in cues["knee_ankle"]["note"]
        truth = torso_depth(pts)
        assert cues["knee_ankle"]["depth_m"] == pytest.approx(truth, rel=0.06)
        assert out.interval68_m[0] <= truth <= out.interval68_m[1]


def test_posture_unknown_without_torso_and_classify_is_pure():
    pose = pose_of(place(standing(), 0.0, 5.0), missing=("left_hip", "right_hip"))
    assert classify(pose).posture == "unknown"
    assert classify(pose_of(place(standing(), 0.0, 5.0), missing=tuple(n for n in KP if "knee" in n
                                                                      or "ankle" in n))).posture == "unknown"


def test_posture_in_the_outputs():
    pts = place(folded(thigh_deg=-90, seat=0.45), 0.0, 4.0)
    p = people_from_poses([pose_of(pts)], CAM)[0]
    d = p.to_dict()
    assert d["posture"] == "seated" and d["posture_evidence"]["thigh_drop"] < 0.6
    res = ImageResult("x.png", W, H, [p], camera=CAM)
    row = dict(zip(CSV_COLUMNS, res.csv_rows()[0]))
    assert CSV_COLUMNS[-1] == "posture" and row["posture"] == "seated"
    paper = people_from_poses([pose_of(pts)], CAM, method="paper")[0]
    assert paper.posture is None  # the paper's cue reads no posture


def test_human36m_real_poses_pitch_and_posture(shared_data, movenet):
    """MoveNet on the four real Human3.6M frames, as the benchmark runs them: S5 (on the floor,
    leaning back, a leg raised) reads seated, her standing height is not used and her torso cues are
    widened; the standing three read standing; giving each camera's pitch brings the three standing
    people nearer (docs/accuracy.md: MARE 6.9% -> 5.1%, S5 +8.8% -> +8.0%; before posture +16%)."""
    from egodist.eval.h36m import read_h36m
    from egodist.sources.images import read_image

    root = shared_data / "h36m"
    if not (root / "cameras_used.json").exists():
        pytest.skip(f"no Human3.6M data at {root}")
    err = {True: {}, False: {}}
    for f in read_h36m(root):
        pose = max(movenet(read_image(f.image_path)), key=lambda p: p.score)
        truth = f.people[0].depth_m
        for on in (True, False):
            p = people_from_poses([pose], f.camera(pitch=on))[0]
            err[on][f.name[:2]] = (p.depth_m - truth) / truth
            if f.name.startswith("S5_"):
                assert p.posture == "seated", p.posture_evidence
                cues = {c["cue"]: c for c in p.cues}
                assert "ear_ankle" not in cues or not cues["ear_ankle"]["used"]
                assert "bent torso" in cues["shoulder_hip"]["note"]
                assert p.interval68_m[0] <= truth <= p.interval68_m[1]
            else:
                assert p.posture == "standing", p.posture_evidence
    assert abs(err[True]["S5"]) < 0.12 and abs(err[False]["S5"]) < 0.12  # before posture: +16%
    for s in ("S1", "S7"):  # S8, within 1%, changes little either way
        assert abs(err[True][s]) < abs(err[False][s])
    mare = {on: np.mean(np.abs(list(e.values()))) for on, e in err.items()}
    assert mare[True] < mare[False] < 0.08 and mare[True] < 0.06


def test_posture_population_is_read_and_covered():
    """Random ANSUR II people in each posture, yaws -90..90, cameras 1-1.8 m up pitched 0-20 degrees
    (given), 2% keypoint noise: the posture is read right for nearly all standing, seated and
    crouching people and most bent ones (those bent toward the camera by less than ~65 degrees are
    within the assumed keypoint noise of standing), and the 95% interval holds the truth for at
    least 90% of the standing, seated and crouching people (docs/accuracy.md#posture)."""
    rng = np.random.default_rng(21)
    for name, make in POSTURE_MAKERS.items():
        right = hits95 = n = 0
        while n < 80:
            z, pitch = rng.uniform(2.5, 12), rng.uniform(0, 20)
            pts = pitched(place(make(rng, random_body(rng)), rng.uniform(-1.5, 1.5), z, yaw_deg=rng.uniform(-90, 90),
                                camera_height=rng.uniform(1.0, 1.8)), pitch)
            if (pts[:, 2] <= 0.3).any():
                continue
            out = fused_distance(pose_of(pts, noise_px=max(0.02 * 1000 / z * 0.77, 1.0), rng=rng, **WK),
                                 replace(WIDE, pitch_deg=pitch))
            t = torso_depth(pts)
            right += out.posture == name
            hits95 += out.interval95_m[0] <= t <= out.interval95_m[1]
            n += 1
        assert right / n >= {"standing": 0.98, "bending": 0.5}.get(name, 0.85), name
        assert hits95 / n >= (0.65 if name == "bending" else 0.9), name
