"""Camera profiles: a camera with its fitted Equation (1) (``Profile``), loading and saving them, the
built-in cameras and ``resolve_camera`` (a name, path, dict, profile or camera -> what an Estimator
holds).

The file's schema and field checks are the camera package's (``egodist.camera.profiles``); this
module turns the file's Equation (1) numbers into an ``Equation1`` and back.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any, TypeAlias

from egodist.camera import Camera, CameraError, CameraModel, HfovCamera
from egodist.camera.profiles import (
    NO_CAMERA_HINT,
    ProfileNumbers,
    profile_file_dict,
    read_profile_dict,
    read_profile_file,
    write_profile_file,
)
from egodist.distance.equation1 import Alignment, Equation1, equation1_of


@dataclass(frozen=True)
class Profile:
    """A camera and its fitted Equation (1) (``egodist fit``, ``egodist align``, the paper's camera).

    ``equation1.image_size`` is the camera's; ``for_image`` scales both to another image size."""

    camera: CameraModel
    equation1: Equation1

    @property
    def name(self) -> str:
        return self.camera.name

    def for_image(self, width: int, height: int) -> Profile:
        camera = self.camera.for_image(width, height)
        equation1 = self.equation1.for_image(width, height)
        if camera is self.camera and equation1 is self.equation1:
            return self
        return Profile(camera, equation1)


def _numbers(eq: Equation1) -> ProfileNumbers:
    return {"k": eq.k, "a": eq.a, "b": eq.b, "alignment.scale": eq.alignment.scale,
            "alignment.offset": eq.alignment.offset}


def _profile(camera: CameraModel, n: ProfileNumbers, origin: str) -> Profile:
    try:
        eq = Equation1(k=n["k"], a=n["a"], b=n["b"], image_size=camera.image_size,
                       alignment=Alignment(n["alignment.scale"], n["alignment.offset"]))
    except CameraError as exc:
        raise CameraError(f"{origin}: {exc}") from None
    return Profile(camera, eq)


def profile_to_dict(profile: Profile) -> dict[str, Any]:
    """The profile file's JSON object for ``profile``."""
    return profile_file_dict(profile.camera, _numbers(profile.equation1))


def profile_from_dict(data: Any, *, origin: str = "profile") -> Profile:
    """A profile from a parsed profile file; every field's type and range is checked first, and a
    CameraError names ``origin`` and the field (a profile is hand-edited as often as written)."""
    camera, numbers = read_profile_dict(data, origin=origin)
    return _profile(camera, numbers, origin)


def load_profile(path: str | os.PathLike) -> Profile:
    """A camera profile file; CameraError naming the file (and the field) when it cannot be used."""
    camera, numbers = read_profile_file(path)
    return _profile(camera, numbers, str(path))


def save_profile(profile: Profile | CameraModel, path: str | os.PathLike) -> None:
    """Write ``profile`` as a profile file (atomically: a reader never sees half a profile). A camera
    alone is written with k = fx * L (CameraError when it has no fx)."""
    if isinstance(profile, CameraModel):
        profile = Profile(profile, equation1_of(profile, None))
    write_profile_file(profile.camera, _numbers(profile.equation1), path)


# The paper's fit (Sec. 5.3-5.4) for the Asus Xtion Pro colour camera at 640x480. The paper gives no
# intrinsics; the nominal ones below (58 deg HFOV, fx = 570.3 px) are the OpenNI defaults for this
# sensor and are used only for range and bearing.
XTION_PRO = Profile(
    CameraModel(
        image_size=(640, 480),
        fx=570.3,
        fy=570.3,
        cx=319.5,
        cy=239.5,
        name="xtion-pro",
        origin="builtin:xtion-pro",
        source={"method": "Pathi et al., Sensors 2019, 19(14):3142, Sec. 5.3: fit of Eq. (1) on 2120 samples",
                "k_sd": 0.43, "intrinsics": "nominal OpenNI values, not from the paper"},
    ),
    Equation1(k=102.9426, image_size=(640, 480)),
)

BUILTIN_CAMERAS: dict[str, Profile] = {"xtion-pro": XTION_PRO}


# What the public API accepts as a camera.
CameraSpec: TypeAlias = "str | os.PathLike[str] | CameraModel | HfovCamera | Profile | dict[str, Any] | None"


def resolve_camera(camera: CameraSpec) -> Camera | Profile:
    """A camera from a built-in name, a profile path, a profile dict, a Profile, a CameraModel or an
    HfovCamera. A CameraModel or HfovCamera stays one (Equation (1) then takes k = fx * L from its
    focal length); a name, path or dict is a Profile. None is refused: egodist never guesses a
    camera (``"xtion-pro"`` names the paper's camera)."""
    if camera is None:
        raise CameraError("no camera given: " + NO_CAMERA_HINT)
    if isinstance(camera, (CameraModel, HfovCamera, Profile)):
        return camera
    if isinstance(camera, dict):
        return profile_from_dict(camera)
    name = str(camera)
    if name in BUILTIN_CAMERAS:
        return BUILTIN_CAMERAS[name]
    if name.endswith(".json") or os.path.exists(name):
        return load_profile(name)
    raise CameraError(f"unknown camera {name!r}: use one of {sorted(BUILTIN_CAMERAS)} or a profile .json file")


def camera_part(camera: Camera | Profile) -> Camera:
    """The camera of a profile (its intrinsics, distortion and provenance); a camera as it is."""
    return camera.camera if isinstance(camera, Profile) else camera


def with_camera(profile: Profile, **changes: Any) -> Profile:
    """``profile`` with its camera's fields changed (``dataclasses.replace`` on the camera)."""
    return replace(profile, camera=replace(profile.camera, **changes))
