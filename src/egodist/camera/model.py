"""The camera model: intrinsics, lens distortion, image size and where the camera came from.

The paper's distance model (Equation (1), its k, a, b and the alignment to true distance) is not
the camera's: it lives with the distance model, ``egodist.distance.equation1``. A pinhole camera
gives it k = fx * L, with L the real ear-to-torso length of an average adult (``EAR_TORSO_LENGTH_M``,
kept here as the constant every layer shares).

Profile files and the built-in cameras are in ``egodist.distance.profiles`` (a camera with its
fitted Equation (1)); the profile file's schema and field checks in ``egodist.camera.profiles``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, TypeAlias

from egodist.errors import EgodistError

# Ear-to-torso length, from ANSUR II (2012, US Army; Gordon et al. 2014): tragion height minus
# acromion height, standing. Men 184.3 mm (SD 17.2), women 166.9 mm (SD 15.5); pooled over the
# two samples (4082 men, 1986 women) about 178.6 mm (SD 18.6). The paper's torso point (OpenPose's
# Neck) sits between the two acromia, so this vertical length is the segment it measures when the
# person stands upright; its 10.4% coefficient of variation is the scale uncertainty of the cue.
EAR_TORSO_LENGTH_M = 0.1786
EAR_TORSO_LENGTH_SD_M = 0.0186


class CameraError(EgodistError, ValueError):
    """An invalid camera parameter or profile; the message names the problem."""


# Lens distortion models as ROS's camera_info names them, with the coefficient counts OpenCV takes.
# plumb_bob (radtan): k1 k2 p1 p2 [k3]; rational_polynomial: k1 k2 p1 p2 k3 k4 k5 k6 (OpenCV's 8);
# equidistant (fisheye, cv2.fisheye): k1 k2 k3 k4.
DISTORTION_MODELS: dict[str, tuple[int, ...]] = {"plumb_bob": (4, 5), "rational_polynomial": (8,), "equidistant": (4,)}
DISTORTION_ALIASES = {"radtan": "plumb_bob", "radial-tangential": "plumb_bob", "opencv": "plumb_bob",
                      "fisheye": "equidistant", "kannala_brandt": "equidistant"}


@dataclass(frozen=True)
class Distortion:
    """Lens distortion of the image the keypoints are measured in (normalised image coordinates, so
    the same at every resolution). ``model``: a key of DISTORTION_MODELS; ``coeffs`` in its order."""

    model: str
    coeffs: tuple[float, ...]

    def __post_init__(self) -> None:
        model = DISTORTION_ALIASES.get(self.model.lower(), self.model.lower())
        if model not in DISTORTION_MODELS:
            raise CameraError(f"distortion model {self.model!r} is not one of "
                              f"{', '.join(DISTORTION_MODELS)} (or {', '.join(DISTORTION_ALIASES)})")
        coeffs = tuple(float(c) for c in self.coeffs)
        if model == "plumb_bob" and len(coeffs) in (8, 12, 14):  # OpenCV's longer vectors with k4.. = 0
            if all(c == 0 for c in coeffs[5:]):
                coeffs = coeffs[:5]
        if len(coeffs) not in DISTORTION_MODELS[model]:
            want = " or ".join(str(n) for n in DISTORTION_MODELS[model])
            raise CameraError(f"distortion model {model} takes {want} coefficients, got {len(coeffs)}")
        if not all(math.isfinite(c) for c in coeffs):
            raise CameraError(f"distortion coefficients must be finite numbers, got {list(coeffs)}")
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "coeffs", coeffs)

    @property
    def is_zero(self) -> bool:
        return not any(self.coeffs)


@dataclass(frozen=True)
class CameraModel:
    """One camera at one image size: optional intrinsics, lens distortion and provenance.

    Attributes:
        image_size: (width, height) the intrinsics hold for; ``None`` = any (used as given).
        fx, fy, cx, cy: pinhole intrinsics in pixels at ``image_size``; needed for range/bearing.
        name: short label; ``source``: where the numbers came from (free-form, kept in profiles).
        distortion: the lens distortion of the images (keypoints are undistorted before measuring).
        origin: where this camera was taken from, as the outputs say it ("--fx", "exif",
            "camera_info:PATH", "bag:/topic", "profile:PATH", "builtin:xtion-pro", ...).
        focal_log_sd: how uncertain the focal length is, as a log-SD (0 = exact: a calibration, or
            the number the user gave). EXIF sets it (egodist.camera.exif). Every depth scales with the
            focal length, so it is systematic: the same in every frame and for every person.
        pitch_deg: how far the optical axis points below the horizon, degrees (down positive, as
            egodist.camera.frames and ``--pitch`` have it), or None when unknown. When known, the fused
            estimator measures the body in a level view (egodist.distance.pitch).
    """

    image_size: tuple[int, int] | None = None
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    name: str = "custom"
    source: dict[str, Any] = field(default_factory=dict)
    distortion: Distortion | None = None
    origin: str | None = field(default=None, compare=False)  # provenance, not part of the camera
    focal_log_sd: float = 0.0
    pitch_deg: float | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.focal_log_sd) and 0.0 <= self.focal_log_sd <= 1.0):
            raise CameraError(f"focal_log_sd must be a log-SD in [0, 1], got {self.focal_log_sd!r}")
        for n in ("fx", "fy"):
            v = getattr(self, n)
            if v is not None:
                check_positive(n, v)
        if self.image_size is not None:
            w, h = self.image_size
            if int(w) <= 0 or int(h) <= 0:
                raise CameraError(f"image size must be positive, got {w}x{h}")
        for n in ("cx", "cy"):
            v = getattr(self, n)
            if v is not None and not math.isfinite(v):
                raise CameraError(f"{n} must be a finite number, got {v!r}")
        if self.distortion is not None and not self.distortion.is_zero and self.fx is None:
            raise CameraError("lens distortion needs the camera matrix: give fx (and fy, cx, cy) with it")
        if self.pitch_deg is not None:
            p = self.pitch_deg
            if isinstance(p, bool) or not isinstance(p, (int, float)) or not (math.isfinite(p) and -90 < p < 90):
                raise CameraError(f"pitch must be a number of degrees between -90 and 90 (down positive), got {p!r}")
            object.__setattr__(self, "pitch_deg", float(p))

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def from_intrinsics(
        cls,
        fx: float,
        width: int | None = None,
        height: int | None = None,
        *,
        fy: float | None = None,
        cx: float | None = None,
        cy: float | None = None,
    ) -> CameraModel:
        """A pinhole camera of focal length fx (Equation (1) then takes k = fx * L: egodist.distance.equation1).

        Without width and height, fx holds for every image as given (the principal point is then
        taken at each image's centre)."""
        check_positive("fx", fx)
        size = (int(width), int(height)) if width is not None and height is not None else None
        if size is not None:  # the principal point defaults to the image centre
            cx = (size[0] - 1) / 2 if cx is None else cx
            cy = (size[1] - 1) / 2 if cy is None else cy
        return cls(
            image_size=size,
            fx=float(fx),
            fy=float(fy if fy is not None else fx),
            cx=_opt_float(cx),
            cy=_opt_float(cy),
            name="intrinsics",
            source={"method": "k = fx * L", "fx": float(fx), "L_m": EAR_TORSO_LENGTH_M},
            origin="intrinsics",
        )

    @classmethod
    def from_hfov(cls, hfov_deg: float, width: int, height: int) -> CameraModel:
        """Intrinsics from the horizontal field of view: fx = (W / 2) / tan(HFOV / 2)."""
        if not (math.isfinite(hfov_deg) and 0 < hfov_deg < 180):
            raise CameraError(f"hfov must be in (0, 180) degrees, got {hfov_deg!r}")
        fx = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
        model = cls.from_intrinsics(fx, width, height)
        return replace(model, name="hfov", source={**model.source, "hfov_deg": float(hfov_deg)},
                       origin=f"--hfov {hfov_deg:g}")

    # --- resolution -----------------------------------------------------------------------
    def for_image(self, width: int, height: int) -> CameraModel:
        """The same lens at another resolution: the intrinsics scale with the width.

        A model without an image size holds for any image; it gets this image's centre as its
        principal point when it has none."""
        if self.image_size is None:
            return replace(
                self,
                image_size=(int(width), int(height)),
                cx=(width - 1) / 2 if self.cx is None else self.cx,
                cy=(height - 1) / 2 if self.cy is None else self.cy,
            )
        if tuple(self.image_size) == (width, height):
            return self
        sx, sy = scale_factors(self.image_size, width, height, f"camera '{self.name}'")
        return replace(
            self,
            image_size=(int(width), int(height)),
            fx=_scaled(self.fx, sx),
            fy=_scaled(self.fy, sy),
            cx=None if self.cx is None else (self.cx + 0.5) * sx - 0.5,
            cy=None if self.cy is None else (self.cy + 0.5) * sy - 0.5,
        )

    @property
    def has_intrinsics(self) -> bool:
        return self.intrinsics() is not None

    def intrinsics(self) -> tuple[float, float, float, float] | None:
        """(fx, fy, cx, cy), or None when any is unknown."""
        if self.fx is None or self.fy is None or self.cx is None or self.cy is None:
            return None
        return self.fx, self.fy, self.cx, self.cy

    def bearing_deg(self, u: float) -> float | None:
        """Azimuth of image column u, REP 103 sense: positive = to the camera's left."""
        k = self.intrinsics()
        if k is None:
            return None
        fx, _, cx, _ = k
        return -math.degrees(math.atan2(u - cx, fx))

    def range_m(self, depth: float, u: float, v: float) -> float | None:
        """Euclidean distance from the camera centre to the point at depth z seen at pixel (u, v)."""
        k = self.intrinsics()
        if k is None or not math.isfinite(depth):
            return None
        fx, fy, cx, cy = k
        x, y = (u - cx) / fx, (v - cy) / fy
        return depth * math.sqrt(1 + x * x + y * y)

    def back_project(self, depth: float, u: float, v: float) -> tuple[float, float, float] | None:
        """Camera-frame point (x right, y down, z forward; OpenCV) at depth z seen at (u, v)."""
        k = self.intrinsics()
        if k is None or not math.isfinite(depth):
            return None
        fx, fy, cx, cy = k
        return ((u - cx) / fx * depth, (v - cy) / fy * depth, depth)


def scale_factors(size: tuple[int, int], width: int, height: int, holder: str) -> tuple[float, float]:
    """(sx, sy) from an image of ``size`` to one of width x height; CameraError for another aspect ratio
    (a crop, which no scaling undoes). ``holder``: what holds for ``size``, as the message names it."""
    w0, h0 = size
    sx, sy = width / w0, height / h0
    if abs(sx - sy) > 0.02 * sx:
        raise CameraError(
            f"{holder} holds for {w0}x{h0} images; a {width}x{height} image has another "
            "aspect ratio (cropped?), so k cannot be scaled: use a camera for this image size "
            "(--fx/--hfov, or CameraModel.from_intrinsics/HfovCamera in Python)"
        )
    return sx, sy


def check_positive(name: str, value: Any) -> None:
    """CameraError unless ``value`` is a finite positive number (not a bool); the message names it."""
    try:
        ok = not isinstance(value, bool) and math.isfinite(float(value)) and float(value) > 0
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise CameraError(f"{name} must be a positive number, got {value!r}")


def _opt_float(v: Any) -> float | None:
    return None if v is None else float(v)


def _scaled(v: float | None, s: float) -> float | None:
    return None if v is None else v * s


class HfovCamera:
    """A camera known by its horizontal field of view: fx follows each image's width.

    It holds for no image size in particular, so it has no focal length: ``for_image(w, h)`` gives the
    CameraModel of one image size (the Estimator does this for every image)."""

    name = "hfov"

    def __init__(self, hfov_deg: float):
        CameraModel.from_hfov(hfov_deg, 640, 480)  # validates
        self.hfov_deg = float(hfov_deg)

    def __repr__(self) -> str:
        return f"HfovCamera({self.hfov_deg:g})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, HfovCamera) and other.hfov_deg == self.hfov_deg

    def __hash__(self) -> int:
        return hash(("hfov", self.hfov_deg))

    def __call__(self, width: int, height: int) -> CameraModel:
        return self.for_image(width, height)

    def for_image(self, width: int, height: int) -> CameraModel:
        return CameraModel.from_hfov(self.hfov_deg, width, height)


# What an Estimator can hold: a model for one image size (scaled to others), or a field of view.
# Both give the CameraModel of an image with ``for_image(width, height)``.
Camera: TypeAlias = CameraModel | HfovCamera
