"""Where MoveNet puts its keypoints against Human3.6M's motion-capture joints (egodist.eval.placement):
the measurement behind egodist.distance.population.KEYPOINT_PLACEMENT_M."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from egodist.distance.population import JOINT_CENTRE_OFFSET_M, KEYPOINT_PLACEMENT_M, LANDMARK_OFFSET_M
from egodist.eval.placement import LANDMARKS, keypoint_offsets, up_axis

ROOT = Path(__file__).resolve().parents[1]


def _joints_and_keypoints(pitch_deg: float, lift_m: dict[str, float]):
    """Human3.6M joints of a person 5 m away under a camera pitched down, and COCO keypoints projected
    from those joints moved up (the world's up) by ``lift_m`` per landmark."""
    up = up_axis(pitch_deg)
    joints = np.zeros((17, 3))
    rng = np.random.default_rng(1)
    joints[:, :2] = rng.uniform(-0.8, 0.8, (17, 2))
    joints[:, 2] = 5.0 + rng.uniform(-0.2, 0.2, 17)
    xy = np.zeros((17, 2))
    for name, (coco, h36m) in LANDMARKS.items():
        for c, j in zip(coco, h36m):
            p = joints[j] + lift_m[name] * up
            xy[c] = (1000.0 * p[0] / p[2] + 500.0, 1000.0 * p[1] / p[2] + 500.0)
    return joints, xy


@pytest.mark.parametrize("pitch", [0.0, 11.0])
def test_offsets_recover_a_known_lift_along_the_up_axis(pitch):
    lift = {"shoulder": -0.01, "hip": 0.0, "knee": 0.02, "ankle": 0.03}
    joints, xy = _joints_and_keypoints(pitch, lift)
    got = keypoint_offsets(xy, joints, 1000.0, 1000.0, 500.0, 500.0, pitch)
    for name, want in lift.items():
        # back-projection at the joint's depth loses the lift's small depth component: under 2 mm here
        assert got[name] == pytest.approx(want, abs=0.002), name


def test_the_landmark_offsets_are_the_joint_centres_plus_the_placement():
    for m in LANDMARK_OFFSET_M:
        assert LANDMARK_OFFSET_M[m] == pytest.approx(JOINT_CENTRE_OFFSET_M[m] + KEYPOINT_PLACEMENT_M[m])


def test_movenet_on_human36m_places_the_ankle_as_documented(shared_data):
    """benchmarks/placement.py's figures: the ankle keypoint 2.7 cm above the joint centre (every person
    above it), the others within 1.1 SE of zero, so only the ankle's placement is applied."""
    if not (shared_data / "h36m" / "test_h36m_body3d.npz").exists():
        pytest.skip("Human3.6M data absent")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from placement import measure

    found = measure(shared_data)
    assert len(found.people) == 4
    assert found.mean_m("ankle") == pytest.approx(KEYPOINT_PLACEMENT_M["ankle"], abs=0.003)
    assert (found.offsets_m["ankle"] > 0).all()
    assert found.mean_m("ankle") > 3 * found.se_m("ankle")
    for m in ("shoulder", "hip", "knee"):
        assert KEYPOINT_PLACEMENT_M[m] == 0.0
        assert abs(found.mean_m(m)) < 1.5 * found.se_m(m), m
    assert all(math.isfinite(found.se_m(m)) for m in LANDMARKS)
