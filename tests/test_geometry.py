"""The geometry of the paper's cue on projected 3D skeletons with known depth.

A person's head and shoulders are built in 3D with realistic proportions, turned to a given yaw,
placed at a known depth and bearing, projected through a pinhole camera with pixel noise, and the
estimator must recover depth as Equation (1) with k = fx * L says it should."""

import math
from functools import partial

import numpy as np
import pytest

from egodist.camera import EAR_TORSO_LENGTH_M, CameraModel
from egodist.estimator import people_from_poses as _people_from_poses
from egodist.pose.base import KP, Pose

# These tests are about the paper's cue itself (Equation 1 on the ear-torso segment).
people_from_poses = partial(_people_from_poses, method="paper")

FX, W, H = 600.0, 1280, 960
CAM = CameraModel.from_intrinsics(FX, W, H)


def head_and_shoulders(ear_torso_m=EAR_TORSO_LENGTH_M, ear_lateral_m=0.0, yaw_rad=0.0):
    """Body-frame points (x right, y down, z away from camera when yaw = 0; origin = torso point).

    The torso point is the shoulders' midpoint; the ears sit ear_torso_m above it (vertical
    tragion-acromion height), ear_lateral_m to either side; the person faces the camera at yaw 0."""
    pts = {
        "left_shoulder": (0.19, 0.0, 0.0), "right_shoulder": (-0.19, 0.0, 0.0),
        "left_ear": (ear_lateral_m, -ear_torso_m, 0.0), "right_ear": (-ear_lateral_m, -ear_torso_m, 0.0),
        "nose": (0.0, -ear_torso_m + 0.02, -0.1),
    }
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # about the vertical (y) axis
    return {k: rot @ np.array(v) for k, v in pts.items()}


def project(points, depth, bearing_deg=0.0, height_m=0.0, noise_px=0.0, rng=None):
    """Place the torso point at depth z along a ray of the given bearing, then project."""
    x0 = depth * math.tan(math.radians(-bearing_deg))
    kps, scores = np.full((17, 2), np.nan), np.zeros(17)
    for name, p in points.items():
        X, Y, Z = p[0] + x0, p[1] + height_m, p[2] + depth
        uv = np.array([FX * X / Z + CAM.for_image(W, H).cx, FX * Y / Z + CAM.for_image(W, H).cy])
        if noise_px:
            uv = uv + rng.normal(0, noise_px, 2)
        kps[KP[name]] = uv
        scores[KP[name]] = 0.9 if "ear" not in name else (0.8 if name == "left_ear" else 0.7)
    return Pose(kps, scores, (0, 0, 1, 1), 0.9)


@pytest.mark.parametrize("depth", [0.5, 1.0, 2.0, 3.5, 5.0, 8.0])
@pytest.mark.parametrize("bearing", [0.0, 25.0])
def test_depth_recovered_for_a_vertical_segment(depth, bearing):
    rng = np.random.default_rng(int(depth * 10 + bearing))
    pose = project(head_and_shoulders(), depth, bearing, height_m=0.3, noise_px=0.5, rng=rng)
    (p,) = people_from_poses([pose], CAM.for_image(W, H))
    # Noise of 0.5 px on each end of a segment of fx*L/d pixels: relative SD ~ 0.7/(fx L / d).
    tol = 4 * 0.71 / (FX * EAR_TORSO_LENGTH_M / depth)
    assert p.depth_m == pytest.approx(depth, rel=max(tol, 1e-3))
    # Depth is along the optical axis; range grows with the bearing.
    assert p.range_m >= p.depth_m
    assert p.bearing_deg == pytest.approx(bearing, abs=1.0)


def test_lateral_ear_offset_shortens_depth_as_the_model_predicts():
    # Seen frontally, the ear is also offset sideways from the torso point: the image segment is
    # sqrt(L^2 + l^2) long, so the estimate is d * L / sqrt(L^2 + l^2).
    L, lat, d = EAR_TORSO_LENGTH_M, 0.075, 3.0
    (p,) = people_from_poses([project(head_and_shoulders(L, lat), d)], CAM.for_image(W, H))
    assert p.depth_m == pytest.approx(d * L / math.hypot(L, lat), rel=1e-6)


def test_turning_the_person_keeps_the_vertical_cue():
    # With the ears straight above the torso point, yaw barely changes the image length (only
    # through perspective: the image midpoint of the turned shoulders is not the image of their
    # 3D midpoint).
    for yaw in np.radians([0, 45, 90, 135, 180]):
        (p,) = people_from_poses([project(head_and_shoulders(yaw_rad=yaw), 4.0)], CAM.for_image(W, H))
        assert p.depth_m == pytest.approx(4.0, rel=1e-3)


def test_more_confident_ear_is_used():
    (p,) = people_from_poses([project(head_and_shoulders(ear_lateral_m=0.07), 2.0)], CAM.for_image(W, H))
    assert p.ear_side == "left"  # scored 0.8 against 0.7


def test_intervals_cover_body_size_variation():
    # Real ANSUR II people's ear-torso lengths (with where a model marks ear and shoulder) at random
    # depths, orientations and bearings: the paper method's 68% / 95% intervals should contain the
    # truth about that often.
    from skeletons import ansur_people

    rng = np.random.default_rng(7)
    inside68 = inside95 = 0
    n = 400
    for body in ansur_people(rng, n):
        L = body.ear_torso
        d = rng.uniform(0.8, 7.0)
        pose = project(head_and_shoulders(L, 0.0, rng.uniform(0, 2 * math.pi)), d, rng.uniform(-25, 25),
                       noise_px=3.0, rng=rng)  # the keypoint noise the error bar assumes
        (p,) = people_from_poses([pose], CAM.for_image(W, H))
        inside68 += p.interval68_m[0] <= d <= p.interval68_m[1]
        inside95 += p.interval95_m[0] <= d <= p.interval95_m[1]
    # 3 px is less keypoint noise than the error bar assumes at these sizes (COCO's sigmas at the
    # person's scale, egodist.distance.cues.keypoint_sd_px): the intervals hold more often than nominal.
    assert 0.68 <= inside68 / n <= 0.97
    assert 0.95 <= inside95 / n <= 1.0


def test_missing_points_give_a_reason():
    pts = head_and_shoulders()
    pose = project(pts, 2.0)
    pose.scores[KP["left_ear"]] = pose.scores[KP["right_ear"]] = 0.0
    (p,) = people_from_poses([pose], CAM.for_image(W, H))
    assert p.depth_m is None and p.reason == "no ear detected"
    pose = project(pts, 2.0)
    pose.scores[KP["right_shoulder"]] = 0.05
    (p,) = people_from_poses([pose], CAM.for_image(W, H))
    assert p.depth_m is None and "torso" in p.reason
