"""Equation (1) of Pathi et al. (2019), the paper's distance model, and the alignment of Sec. 5.4.

    D_et = a + k / (d - b)        (Equation 1)        =>        d = b + k / (D_et - a)

d is depth along the optical axis (what the paper's depth sensor measured at the torso pixel).
k is in pixel-metres and holds for one sensor + lens at one image resolution; it scales linearly
with the resolution for the same lens (so does a, in pixels; b, in metres, does not).

With intrinsics and no data at all, a pinhole camera gives k = fx * L, with L the real
ear-to-torso length of an average adult (``egodist.camera.EAR_TORSO_LENGTH_M``):
``Equation1.from_focal_length`` / ``Equation1.of_camera``. A fitted Equation (1) (``egodist fit``,
the paper's own) comes with its camera in a profile (``egodist.distance.profiles.Profile``).

The camera (``egodist.camera.CameraModel``) holds intrinsics, distortion and provenance only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from egodist.camera import EAR_TORSO_LENGTH_M, CameraError, CameraModel
from egodist.camera.model import check_positive, scale_factors


@dataclass(frozen=True)
class Alignment:
    """Maps depth-sensor distance to true distance: true = scale * depth + offset (paper, Sec. 5.4)."""

    scale: float = 1.0
    offset: float = 0.0

    def apply(self, depth: Any) -> Any:
        return self.scale * depth + self.offset

    @property
    def identity(self) -> bool:
        return self.scale == 1.0 and self.offset == 0.0


@dataclass(frozen=True)
class Equation1:
    """Equation (1)'s parameters for one camera at one image size, and the alignment to true distance.

    Attributes:
        k: pixel-metres at ``image_size``.
        a: pixel offset (0 in the paper).
        b: metre offset (0 in the paper).
        image_size: (width, height) the parameters hold for; ``None`` = any (used as given).
        alignment: depth-sensor -> true distance map stored by ``egodist align``.
    """

    k: float
    a: float = 0.0
    b: float = 0.0
    image_size: tuple[int, int] | None = None
    alignment: Alignment = field(default_factory=Alignment)

    def __post_init__(self) -> None:
        check_positive("k", self.k)
        for n in ("a", "b"):
            if not math.isfinite(getattr(self, n)):
                raise CameraError(f"{n} must be a finite number, got {getattr(self, n)!r}")
        if self.image_size is not None:
            w, h = self.image_size
            if int(w) <= 0 or int(h) <= 0:
                raise CameraError(f"image size must be positive, got {w}x{h}")
        if not (math.isfinite(self.alignment.scale) and self.alignment.scale > 0):
            raise CameraError(f"alignment scale must be > 0, got {self.alignment.scale!r}")
        if not math.isfinite(self.alignment.offset):
            raise CameraError(f"alignment offset must be a finite number, got {self.alignment.offset!r}")

    # --- construction ---------------------------------------------------------------------
    @classmethod
    def from_focal_length(cls, fx: float, image_size: tuple[int, int] | None = None, *,
                          length_m: float = EAR_TORSO_LENGTH_M) -> Equation1:
        """k = fx * L: the pinhole model with the anthropometric ear-torso length L (a = b = 0)."""
        check_positive("fx", fx)
        check_positive("ear-torso length", length_m)
        return cls(k=fx * length_m, image_size=None if image_size is None else (int(image_size[0]), int(image_size[1])))

    @classmethod
    def of_camera(cls, camera: CameraModel) -> Equation1 | None:
        """k = fx * L from the camera's focal length, at the camera's image size; None without fx."""
        if camera.fx is None:
            return None
        return cls.from_focal_length(camera.fx, camera.image_size)

    # --- resolution -----------------------------------------------------------------------
    def for_image(self, width: int, height: int) -> Equation1:
        """The same lens at another resolution: k and a scale with the width (b, in metres, does not).
        Without an image size the parameters hold for any image: they get this one's."""
        if self.image_size is None:
            return replace(self, image_size=(int(width), int(height)))
        if tuple(self.image_size) == (width, height):
            return self
        sx, _ = scale_factors(self.image_size, width, height, "Equation (1)")
        return replace(self, k=self.k * sx, a=self.a * sx, image_size=(int(width), int(height)))

    # --- the equation -----------------------------------------------------------------------
    def depth(self, d_et_px: Any, *, aligned: bool = True) -> Any:
        """Depth in metres (aligned to true distance when there is an alignment, unless
        ``aligned=False``). NaN where D_et <= a (the equation has no positive solution there)."""
        d = np.asarray(d_et_px, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(d > self.a, self.b + self.k / (d - self.a), np.nan)
        if aligned:
            z = self.alignment.apply(z)
        return float(z) if z.ndim == 0 else z

    def d_et(self, depth_m: Any) -> Any:
        """The forward model, Equation (1), without alignment: expected D_et at depth d."""
        d = np.asarray(depth_m, dtype=float)
        out = self.a + self.k / (d - self.b)
        return float(out) if out.ndim == 0 else out

    def from_focal_length_of(self, camera: CameraModel) -> bool:
        """Whether k is the camera's fx times the vertical ear-torso length (intrinsics, EXIF, --fx,
        camera_info), not a fit of Equation 1 to people (a fitted profile, the paper's own camera)."""
        return camera.fx is not None and self.a == 0 and self.b == 0 and \
            math.isclose(self.k, camera.fx * EAR_TORSO_LENGTH_M, rel_tol=1e-6)


def equation1_of(camera: CameraModel, equation1: Equation1 | None) -> Equation1:
    """``equation1``, else k = fx * L from the camera; CameraError when the camera has no fx either."""
    if equation1 is not None:
        return equation1
    eq = Equation1.of_camera(camera)
    if eq is None:
        raise CameraError(f"camera '{camera.name}' has no focal length (fx) and no Equation (1) k: give its "
                          "intrinsics or a profile (egodist fit)")
    return eq
