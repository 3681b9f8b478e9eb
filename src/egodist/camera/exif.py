"""A photo's focal length in pixels from its EXIF header (read with Pillow): the camera of a phone or
camera photo without any flag.

Two ways, the first that the photo's tags allow:

1. ``FocalLength`` (mm) with ``FocalPlaneXResolution`` and ``FocalPlaneResolutionUnit`` (pixels per
   inch, cm or mm on the sensor): fx = FocalLength * XResolution / unit_mm. The resolution holds for
   the image size the camera wrote (``PixelXDimension``, "ExifImageWidth"); a photo resized since
   then gets fx scaled by its width over that one. A ``DigitalZoomRatio`` > 1 multiplies fx.
2. ``FocalLengthIn35mmFilm`` (mm): the focal length a 36 x 24 mm frame (diagonal 43.27 mm) would
   need for the same field of view. Makers compute it from the diagonal (the crop factor), so
   fx = f35 / 43.27 mm * image diagonal in pixels. For a 3:2 photo that is f35 / 36 mm * the long
   side; for a 4:3 phone photo the 36 mm-on-the-long-side reading would be about 4% short. The
   diagonal does not change when the photo is rotated (EXIF Orientation), so neither does fx.

Limits: the tag is rounded to a whole millimetre (about 2-4% at phone focal lengths of 24-28 mm);
a photo cropped after it was taken keeps its tags but not its field of view (fx from the 35 mm tag
is then too small; the focal-plane resolution with its reference width stays right); a digital
zoom that the camera does not record is not seen. Pixels are taken as square (fy = fx).
"""

from __future__ import annotations

import math
import os
from dataclasses import replace
from typing import Any

from egodist.camera import CameraModel

DIAGONAL_35MM = math.hypot(36.0, 24.0)  # 43.27 mm

# EXIF tag numbers (Exif 2.32): IFD0 and the Exif sub-IFD.
_EXIF_IFD = 0x8769
_ORIENTATION = 0x0112
_FOCAL_LENGTH = 0x920A
_FOCAL_35MM = 0xA405
_FOCAL_PLANE_X = 0xA20E
_FOCAL_PLANE_UNIT = 0xA210
_PIXEL_X = 0xA002  # PixelXDimension (ExifImageWidth)
_PIXEL_Y = 0xA003
_DIGITAL_ZOOM = 0xA404
# FocalPlaneResolutionUnit: 2 inch, 3 centimetre (Exif); 4 mm and 5 micrometre (written by some makers).
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}


class ExifUnreadable(Exception):
    """The file cannot be opened as an image by Pillow (its own reader says why)."""


def _number(v: Any) -> float | None:
    """An EXIF rational or integer as a finite positive float, else None (0 means 'unknown' in EXIF)."""
    if isinstance(v, tuple) and len(v) == 1:
        v = v[0]
    try:
        f = float(v)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return None
    return f if math.isfinite(f) and f > 0 else None


def exif_tags(path: str | os.PathLike[str]) -> tuple[dict[int, Any], tuple[int, int]]:
    """(the focal-length tags of IFD0 and the Exif IFD, the stored image's (width, height)).

    ExifUnreadable when Pillow cannot open the file."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            exif = img.getexif()
            size = img.size
            tags: dict[int, Any] = {k: v for k, v in exif.items() if k == _ORIENTATION}
            try:
                tags.update(exif.get_ifd(_EXIF_IFD))
            except Exception:  # noqa: BLE001 - a broken Exif IFD: no focal length, the image still reads
                pass
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError) as exc:  # SyntaxError: Pillow's bad-header
        raise ExifUnreadable(str(exc)) from None
    return tags, size


def camera_from_exif(path: str | os.PathLike[str], image_size: tuple[int, int] | None = None) -> CameraModel | None:
    """The camera of one photo from its EXIF focal length, at ``image_size`` (the decoded image's
    (width, height); default the stored size), or None when the photo has no usable focal length
    or cannot be opened by Pillow. ``origin`` is "exif"; ``source`` names the tags used."""
    try:
        tags, stored = exif_tags(path)
    except ExifUnreadable:
        return None
    return camera_from_tags(tags, stored, image_size)


# How far an EXIF focal length is from the true one (log-SD; docs/camera.md): the focal length and
# the focal-plane resolution are rounded and the lens breathes with focus (~2%); the 35 mm
# equivalent is rounded to a whole millimetre and assumes the sensor's full diagonal (~4%).
FOCAL_PLANE_LOG_SD = 0.02
FOCAL_35MM_LOG_SD = 0.04


def camera_from_tags(tags: dict[int, Any], stored_size: tuple[int, int],
                     image_size: tuple[int, int] | None = None) -> CameraModel | None:
    """``camera_from_exif`` on tags already read (see the module's docstring for the formulas)."""
    sw, sh = stored_size
    if sw <= 0 or sh <= 0:
        return None
    fx: float | None = None
    used: dict[str, Any] = {}
    f_mm, xres = _number(tags.get(_FOCAL_LENGTH)), _number(tags.get(_FOCAL_PLANE_X))
    unit = tags.get(_FOCAL_PLANE_UNIT, 2)  # the Exif default is inches
    unit_mm = _UNIT_MM.get(unit) if isinstance(unit, int) else None
    if f_mm is not None and xres is not None and unit_mm is not None:
        fx = f_mm * xres / unit_mm
        ref_w = _number(tags.get(_PIXEL_X))
        ref_h = _number(tags.get(_PIXEL_Y))
        if ref_w is not None:
            # the reference may be written for the other orientation: match the long sides
            long_ref = max(ref_w, ref_h) if ref_h is not None else ref_w
            scale = (max(sw, sh) if ref_h is not None else sw) / long_ref
            fx *= scale
        zoom = _number(tags.get(_DIGITAL_ZOOM))
        if zoom is not None and zoom > 1:
            fx *= zoom
            used["DigitalZoomRatio"] = zoom
        used.update({"FocalLength": f_mm, "FocalPlaneXResolution": xres, "FocalPlaneResolutionUnit": unit,
                     "PixelXDimension": ref_w})
    focal_log_sd = FOCAL_PLANE_LOG_SD
    f35 = _number(tags.get(_FOCAL_35MM))
    if fx is None and f35 is not None:
        fx = f35 / DIAGONAL_35MM * math.hypot(sw, sh)
        used = {"FocalLengthIn35mmFilm": f35}
        focal_log_sd = FOCAL_35MM_LOG_SD
    if fx is None or not (math.isfinite(fx) and 1 <= fx <= 1e6):
        return None
    w, h = image_size if image_size is not None else (sw, sh)
    if {w, h} != {sw, sh}:  # decoded at another size than stored (a thumbnail, a resize): fx follows the long side
        fx *= max(w, h) / max(sw, sh)
    model = CameraModel.from_intrinsics(fx, w, h)
    return replace(model, name="exif", origin="exif", focal_log_sd=focal_log_sd,
                   source={**model.source, "method": "EXIF focal length, k = fx * L", "exif": used,
                           "fx": round(fx, 3), "focal_log_sd": focal_log_sd})

