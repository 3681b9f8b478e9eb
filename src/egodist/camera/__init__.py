"""The camera: everything about how a point in the world becomes a pixel, and nothing about people.

- ``model``: the camera model (intrinsics, lens distortion, where it came from); ``HfovCamera`` for a
  field of view alone. Equation (1) and the alignment are the distance model's (egodist.distance.equation1).
- ``undistort``: the lens model applied to pixels (OpenCV).
- ``frames``: coordinate frames (the optical frame, REP 103's floor frame, the pitch between them).
- ``extrinsics``: where the camera is on the robot (TF), its pitch, and the one precedence for it.
- ``files``: camera files egodist reads (ROS camera_info YAML, OpenCV calibration).
- ``profiles``: the schema of egodist's own camera profile files (``egodist fit``) and its field checks;
  a profile (the camera with its fitted Equation (1)), the built-in cameras and ``resolve_camera`` are
  egodist.distance.profiles.
- ``exif``: a photo's own camera, from its EXIF focal length.

``from egodist.camera import CameraModel, CameraError, ...`` gives the model's names.
"""

from egodist.camera.model import (
    DISTORTION_ALIASES,
    DISTORTION_MODELS,
    EAR_TORSO_LENGTH_M,
    EAR_TORSO_LENGTH_SD_M,
    Camera,
    CameraError,
    CameraModel,
    Distortion,
    HfovCamera,
)

__all__ = ["DISTORTION_ALIASES", "DISTORTION_MODELS", "EAR_TORSO_LENGTH_M", "EAR_TORSO_LENGTH_SD_M",
           "Camera", "CameraError", "CameraModel", "Distortion", "HfovCamera"]
