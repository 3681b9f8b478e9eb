"""Lens distortion: 3D skeletons projected through a distorted camera by OpenCV itself
(cv2.projectPoints, cv2.fisheye.projectPoints) are measured as the same skeleton through a pinhole
camera once the keypoints are undistorted, and measurably wrong when they are not."""

import csv
import os
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from egodist.camera import CameraError, CameraModel, Distortion
from egodist.camera.undistort import distort_points, undistort_points
from egodist.distance.equation1 import Equation1
from egodist.distance.profiles import Profile
from egodist.estimator import Estimator, people_from_poses
from egodist.pose.base import KP, Pose
from egodist.pose.undistort import undistort_pose
from egodist.scene import build_scene
from skeletons import place, random_body, standing, torso_depth

W, H, FX, CX, CY = 1280, 720, 1000.0, 639.5, 359.5
PINHOLE = CameraModel.from_intrinsics(FX, W, H, cx=CX, cy=CY)
# Human3.6M's camera 54138969 (k1 k2 p1 p2 k3 in OpenCV's order): barrel, k1 = -0.21.
H36M_D = (-0.207098910824901, 0.247775183068982, -0.00142447157470321, -0.000975698859470499, -0.00307515035078854)
PLUMB = replace(PINHOLE, distortion=Distortion("plumb_bob", H36M_D))
# A wide lens: fx 400 on 1280 px (HFOV ~ 117 degrees as a pinhole), Kannala-Brandt coefficients.
FISH_FX, FISH_D = 400.0, (0.08, -0.02, 0.004, -0.001)
FISH_PINHOLE = CameraModel.from_intrinsics(FISH_FX, W, H, cx=CX, cy=CY)
FISHEYE = replace(FISH_PINHOLE, distortion=Distortion("fisheye", FISH_D))


def K(cam):
    fx, fy, cx, cy = cam.intrinsics()
    return np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])


def pose_from(xy, missing=()):
    scores = np.full(17, 0.9)
    for n in missing:
        scores[KP[n]] = 0.0
    box = (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max()))
    return Pose(np.asarray(xy, float), scores, box, 0.9)


def shot(points, cam):
    """The pose OpenCV's own projection of ``points`` gives through ``cam`` (its distortion or none)."""
    pts = np.ascontiguousarray(points, dtype=np.float64)
    if cam.distortion is not None and cam.distortion.model == "equidistant":
        xy, _ = cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K(cam),
                                          np.array(cam.distortion.coeffs))
    else:
        d = None if cam.distortion is None else np.array(cam.distortion.coeffs)
        xy, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K(cam), d)
    return pose_from(xy.reshape(-1, 2))


def depths(pose, cam):
    return {m: people_from_poses([pose], cam, method=m)[0].depth_m for m in ("paper", "fused")}


def bodies(n, x_over_z, seed=0):
    """n random adults standing off-centre (horizontal tangent x/z), 4-6 m away (nearer, a level camera 1.2 m up
    that sees 360 px below its centre cuts the feet off)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        z = rng.uniform(4, 6)
        out.append(place(standing(random_body(rng)), x_over_z * z, z, yaw_deg=rng.uniform(-20, 20)))
    return out


@pytest.mark.parametrize("cam,pinhole,x_over_z", [(PLUMB, PINHOLE, 0.5), (FISHEYE, FISH_PINHOLE, 1.0)],
                         ids=["plumb_bob-h36m", "fisheye"])
def test_distorted_skeletons_recovered_with_undistortion_and_wrong_without(cam, pinhole, x_over_z):
    """Near the image edge: with the camera's distortion, paper and fused depths are those of the same
    skeleton seen through a pinhole camera (the undistorted baseline, its error to the truth the
    estimator's own); without it every depth is pushed away (barrel distortion shrinks segments)."""
    for pts in bodies(8, x_over_z):
        seen = shot(pts, cam)
        assert 0 < seen.keypoints[:, 0].min() and seen.keypoints[:, 0].max() < W  # in the image, off-centre
        base, fixed, raw = depths(shot(pts, pinhole), pinhole), depths(seen, cam), depths(seen, pinhole)
        truth = torso_depth(pts)
        for m in base:
            assert fixed[m] == pytest.approx(base[m], rel=1e-6)
            assert abs(fixed[m] / truth - 1) == pytest.approx(abs(base[m] / truth - 1), abs=1e-6)
            assert raw[m] / base[m] - 1 > 0.03  # measurably wrong without: 3% or more too far


def test_rational_polynomial_recovered():
    d = Distortion("rational_polynomial", (-0.3, 0.1, 0.001, -0.001, 0.0, 0.05, 0.02, 0.01))
    cam = replace(PINHOLE, distortion=d)
    for pts in bodies(3, 0.5, seed=3):
        base = depths(shot(pts, PINHOLE), PINHOLE)
        got = depths(shot(pts, cam), cam)
        assert got == pytest.approx(base, rel=1e-6)
        assert depths(shot(pts, cam), PINHOLE)["fused"] != pytest.approx(base["fused"], rel=0.02)


@pytest.mark.parametrize("model,n", [("plumb_bob", 5), ("plumb_bob", 4), ("rational_polynomial", 8),
                                     ("equidistant", 4)])
def test_zero_coefficients_are_exactly_no_distortion(model, n):
    pts = bodies(1, 0.5)[0]
    pose = shot(pts, PINHOLE)
    zero = replace(PINHOLE, distortion=Distortion(model, (0.0,) * n))
    assert undistort_pose(pose, zero) is pose
    for m in ("paper", "torso", "fused"):
        a = people_from_poses([pose], PINHOLE, method=m)[0].to_dict()
        b = people_from_poses([pose], zero, method=m)[0].to_dict()
        assert a == b


@pytest.mark.parametrize("cam", [PLUMB, FISHEYE], ids=["plumb_bob", "fisheye"])
def test_round_trip(cam):
    """distort(undistort(x)) = x over the image (the fisheye: within 80 degrees of its axis), and
    undistort(distort(y)) = y."""
    u, v = np.meshgrid(np.linspace(0, W - 1, 9), np.linspace(0, H - 1, 7))
    grid = np.stack([u.ravel(), v.ravel()], axis=1)
    r = np.hypot(grid[:, 0] - CX, grid[:, 1] - CY)
    if cam is FISHEYE:
        grid = grid[r < 500]  # theta_d < 1.25 rad: theta ~ 1.2 rad
    assert distort_points(undistort_points(grid, cam), cam) == pytest.approx(grid, abs=1e-6)
    flat = grid[np.hypot(grid[:, 0] - CX, grid[:, 1] - CY) < 500]
    assert undistort_points(distort_points(flat, cam), cam) == pytest.approx(flat, abs=1e-6)


def test_no_pinhole_image_is_nan():
    """A fisheye's image corner lies beyond 90 degrees off-axis: no pinhole pixel, so NaN (unused)."""
    corner = np.array([[0.0, 0.0], [CX + 100, CY]])
    out = undistort_points(corner, FISHEYE)
    assert np.isnan(out[0]).all() and np.isfinite(out[1]).all()


def test_fisheye_round_trip_against_opencv_projection():
    """cv2.fisheye.projectPoints of 3D rays, undistorted by egodist, land on their pinhole pixels."""
    rays = np.array([[x, y, 1.0] for x in (-1.2, -0.6, 0.0, 0.7, 1.3) for y in (-0.6, 0.0, 0.5)])
    seen, _ = cv2.fisheye.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K(FISHEYE),
                                        np.array(FISH_D))
    pinhole = rays[:, :2] * FISH_FX + [CX, CY]
    assert undistort_points(seen.reshape(-1, 2), FISHEYE) == pytest.approx(pinhole, abs=1e-5)
    assert distort_points(pinhole, FISHEYE) == pytest.approx(seen.reshape(-1, 2), abs=1e-6)


def test_record_stays_in_captured_pixels_and_measures_undistorted():
    """Pose, box, ear and torso point of the record are where the captured image shows them; D_et,
    range and bearing are the pinhole camera's."""
    pts = bodies(1, 0.5)[0]
    seen, flat = shot(pts, PLUMB), shot(pts, PINHOLE)
    p = people_from_poses([seen], PLUMB, method="paper")[0]
    ref = people_from_poses([flat], PINHOLE, method="paper")[0]
    assert p.pose is seen and p.box == seen.box
    assert p.to_dict()["keypoints"] == seen.to_dict()
    ear = KP[f"{p.ear_side}_ear"]
    assert p.ear_xy == pytest.approx(tuple(seen.keypoints[ear]), abs=1e-6)
    mid = seen.keypoints[[KP["left_shoulder"], KP["right_shoulder"]]].mean(axis=0)
    assert p.torso_xy == pytest.approx(tuple(mid), abs=0.5)  # the undistorted midpoint, back in the image
    assert p.torso_xy != pytest.approx(ref.torso_xy, abs=1.0)  # not the pinhole pixel
    assert p.d_et_px == pytest.approx(ref.d_et_px, rel=1e-6)  # Equation 1's D_et: undistorted
    assert p.range_m == pytest.approx(ref.range_m, rel=1e-6)
    assert p.bearing_deg == pytest.approx(ref.bearing_deg, abs=1e-6)


def test_the_camera_at_the_image_size():
    """A camera calibrated at 1280x720 used on 2560x1440 images: K is scaled (for_image), the
    coefficients are the same."""
    pts = bodies(1, 0.5)[0]
    big = PLUMB.for_image(2 * W, 2 * H)
    assert big.fx == 2 * FX and big.distortion == PLUMB.distortion
    seen = shot(pts, big)
    got = Estimator(PLUMB, method="fused").estimate_poses([seen], 2 * W, 2 * H).people[0].depth_m
    flat = replace(big, distortion=None)
    assert got == pytest.approx(depths(shot(pts, flat), flat)["fused"], rel=1e-6)


def test_missing_keypoints_stay_as_they_are():
    pts = bodies(1, 0.5)[0]
    pose = shot(pts, PLUMB)
    pose.keypoints[KP["nose"]] = np.nan
    pose.keypoints[KP["left_wrist"]] = (3.0, 4.0)
    pose.scores[KP["left_wrist"]] = 0.0
    pose.extra["neck"] = (900.0, 300.0, 0.0)
    pose.extra["mid_hip"] = (float("nan"), 1.0, 0.8)
    out = undistort_pose(pose, PLUMB)
    assert np.isnan(out.keypoints[KP["nose"]]).all()
    assert tuple(out.keypoints[KP["left_wrist"]]) == (3.0, 4.0)
    assert out.extra["neck"] == (900.0, 300.0, 0.0)
    assert np.isnan(out.extra["mid_hip"][0]) and out.extra["mid_hip"][1:] == (1.0, 0.8)
    moved = KP["left_shoulder"]
    assert not np.allclose(out.keypoints[moved], pose.keypoints[moved])
    assert np.isfinite(pose.keypoints[moved]).all()  # the input pose is not changed
    # the box is the box around its undistorted corners: barrel distortion undone, it grows outwards
    assert out.box[2] > pose.box[2]


def test_openpose_neck_is_undistorted():
    pts = bodies(1, 0.5)[0]
    seen, flat = shot(pts, PLUMB), shot(pts, PINHOLE)
    neck3d = pts[[KP["left_shoulder"], KP["right_shoulder"]]].mean(axis=0)[None]
    seen.extra["neck"] = (*shot(np.repeat(neck3d, 17, 0), PLUMB).keypoints[0], 0.9)
    flat.extra["neck"] = (*shot(np.repeat(neck3d, 17, 0), PINHOLE).keypoints[0], 0.9)
    p = people_from_poses([seen], PLUMB, method="paper")[0]
    assert p.torso_source == "neck"
    assert p.d_et_px == pytest.approx(people_from_poses([flat], PINHOLE, method="paper")[0].d_et_px, rel=1e-6)
    assert p.torso_xy == pytest.approx(seen.extra["neck"][:2], abs=1e-6)


def test_distortion_needs_the_camera_matrix():
    # refused where the camera is made (a profile, a file): before any model runs
    with pytest.raises(CameraError, match="distortion needs the camera matrix"):
        CameraModel(image_size=(W, H), distortion=Distortion("plumb_bob", H36M_D))
    pose = shot(bodies(1, 0.5)[0], PLUMB)
    # zero coefficients need nothing
    zero = Profile(CameraModel(image_size=(W, H), distortion=Distortion("plumb_bob", (0, 0, 0, 0))),
                   Equation1(k=180.0, image_size=(W, H)))
    assert people_from_poses([pose], zero)[0].d_et_px is not None


def test_scene_positions_undistorted():
    """The scene back-projects the measured (undistorted) torso point, not the captured pixel."""
    pts = bodies(1, 0.5)[0]
    got = build_scene(Estimator(PLUMB).estimate_poses([shot(pts, PLUMB)], W, H), PLUMB).people[0]
    ref = build_scene(Estimator(PINHOLE).estimate_poses([shot(pts, PINHOLE)], W, H), PINHOLE).people[0]
    assert got.position == pytest.approx(ref.position, abs=1e-6)
    assert got.body_yaw_deg == pytest.approx(ref.body_yaw_deg, abs=1e-4)


DATA = Path(os.environ.get("EGODIST_DATA") or Path(__file__).resolve().parents[1].parent / "shared" / "data")


def test_h36m_cameras_carry_their_distortion():
    """Human3.6M's k [k1 k2 k3] and p [p1 p2] in OpenCV's order: projecting the 3D joints through the
    camera with it reproduces the set's 2D joints (captured frames), the pinhole camera does not."""
    d = DATA / "h36m"
    if not (d / "cameras_used.json").exists():
        pytest.skip(f"{d} absent")
    from egodist.eval import read_h36m

    npz = np.load(d / "test_h36m_body3d.npz")
    names = [Path(str(n)).name for n in npz["imgname"]]
    rows = {r["image"]: r for r in csv.DictReader((d / "people.csv").open())}
    for f in read_h36m(d):
        assert f.distortion is not None and f.distortion.model == "plumb_bob"
        assert -0.25 < f.distortion.coeffs[0] < -0.15  # k1: barrel
        cam = f.camera()
        assert cam.distortion == f.distortion and f.camera(distortion=False).distortion is None
        assert rows[f.name]["camera_or_split"] in f.name
        i = names.index(f.name)
        joints = np.ascontiguousarray(npz["S"][i][:, :3], dtype=np.float64)
        part = npz["part"][i][:, :2]
        with_d = shot(joints, cam).keypoints
        without = shot(joints, f.camera(distortion=False)).keypoints
        assert np.abs(with_d - part).max() < 0.5
        assert np.abs(without - part).max() > 1.0
