"""collect measures D_et as estimate does: on keypoints undistorted with the source's lens."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from egodist.calibration.collect import CollectOptions, CollectStats, frame_samples
from egodist.camera import Distortion
from egodist.distance.measure import measure_ear_torso
from egodist.pose.base import Pose
from egodist.pose.undistort import undistort_pose
from egodist.sources.base import Intrinsics
from egodist.sources.rgbd.frames import RGBDFrame
from skeletons import place, standing

W, H, F = 640, 480, 500.0
LENS = Distortion("plumb_bob", (-0.21, 0.05, 0.0, 0.0, 0.0))  # Human3.6M-like barrel distortion


def captured_pose(distortion: Distortion | None) -> Pose:
    """A standing body near the image's edge, projected through the lens (cv2.projectPoints)."""
    pts = place(standing(), x=1.1, z=3.0, camera_height=1.2)
    k = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1]])
    d = np.array(distortion.coeffs if distortion else (0.0,) * 5)
    xy, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), k, d)
    xy = xy.reshape(-1, 2)
    box = (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()), float(xy[:, 1].max()))
    return Pose(xy, np.full(17, 0.9), box, 0.9)


def frame(intr: Intrinsics | None) -> RGBDFrame:
    return RGBDFrame(0.0, "f0", np.zeros((H, W, 3), np.uint8), np.full((H, W), 3.0, np.float32), intr)


@pytest.mark.parametrize("known", [True, False])
def test_collect_undistorts_keypoints_when_the_source_knows_its_lens(known):
    pose = captured_pose(LENS)
    intr = Intrinsics(F, F, (W - 1) / 2, (H - 1) / 2, W, H, distortion=LENS if known else None)
    rows, _ = frame_samples(frame(intr), [pose], "t", CollectOptions(), CollectStats())
    pinhole = measure_ear_torso(captured_pose(None)).value.d_et_px  # the same body through a perfect lens
    as_captured = measure_ear_torso(pose).value.d_et_px
    assert abs(as_captured / pinhole - 1) > 0.02  # the lens matters this far off-axis
    if known:
        assert rows[0].d_et_px == pytest.approx(pinhole, rel=1e-4)
        assert rows[0].d_et_px == pytest.approx(
            measure_ear_torso(undistort_pose(pose, intr.to_camera())).value.d_et_px)
    else:
        assert rows[0].d_et_px == pytest.approx(as_captured)
