"""The camera's focal-length uncertainty enters every method's interval as a systematic term."""

import dataclasses
import json
import math

import numpy as np
import pytest

from egodist.camera import CameraError, CameraModel
from egodist.distance.methods import METHODS
from egodist.distance.profiles import load_profile, save_profile
from skeletons import place, pose_of, standing

CAM = CameraModel(fx=1000.0, fy=1000.0, cx=639.5, cy=359.5, image_size=(1280, 720))


@pytest.mark.parametrize("method", sorted(METHODS))
def test_a_focal_length_known_less_well_widens_the_systematic_part_and_the_interval(method):
    pose = pose_of(place(standing(), 0.2, 4.0, 20.0))
    exact = METHODS[method](pose, CAM, 0.2)
    loose = METHODS[method](pose, dataclasses.replace(CAM, focal_log_sd=0.05), 0.2)
    assert loose.depth_m == pytest.approx(exact.depth_m, rel=1e-3)  # the median stays
    assert loose.systematic_log_sd == pytest.approx(math.hypot(exact.systematic_log_sd, 0.05), rel=1e-6)
    w = lambda e: math.log(e.interval68_m[1] / e.interval68_m[0])  # noqa: E731
    half = 0.5 * w(exact)  # the 68% interval's log half-width grows as the SDs add
    assert 0.5 * w(loose) == pytest.approx(math.hypot(half, 0.05), rel=0.05)


def test_profiles_keep_the_focal_uncertainty_and_refuse_a_bad_one(tmp_path):
    p = tmp_path / "cam.json"
    save_profile(dataclasses.replace(CAM, focal_log_sd=0.03), p)
    assert load_profile(p).camera.focal_log_sd == 0.03
    save_profile(CAM, p)
    assert "focal_log_sd" not in json.loads(p.read_text())  # exact: not written
    data = json.loads(p.read_text())
    for bad in (-0.1, float("nan"), 3.0):
        data["focal_log_sd"] = bad
        p.write_text(json.dumps(data))
        with pytest.raises(CameraError, match="focal_log_sd"):
            load_profile(p)
    assert np.isfinite(CAM.focal_log_sd)


def test_exif_cameras_say_how_sure_their_focal_length_is():
    from egodist.camera import exif

    plane = exif.camera_from_tags({exif._FOCAL_LENGTH: 4.0, exif._FOCAL_PLANE_X: 1000.0, exif._FOCAL_PLANE_UNIT: 4},
                                  (1280, 720))
    equiv = exif.camera_from_tags({exif._FOCAL_35MM: 28}, (1280, 720))
    assert plane is not None and equiv is not None
    assert plane.focal_log_sd == exif.FOCAL_PLANE_LOG_SD < equiv.focal_log_sd == exif.FOCAL_35MM_LOG_SD
    assert equiv.for_image(640, 360).focal_log_sd == equiv.focal_log_sd  # kept at another size
