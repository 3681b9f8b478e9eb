"""Old place of the lens model on pixels and poses (before issue 24's camera package): now
``egodist.camera.undistort`` (points) and ``egodist.pose.undistort`` (a pose)."""

from egodist.camera.undistort import distort_points, has_distortion, undistort_points
from egodist.pose.undistort import undistort_pose

__all__ = ["distort_points", "has_distortion", "undistort_points", "undistort_pose"]
