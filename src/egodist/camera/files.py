"""Camera files: a calibration someone already has, read as a CameraModel (k = fx * L).

``read_intrinsics(path)`` takes any of these, told apart by their content (not the file name):

- **ROS camera_info YAML**, as ``camera_calibration_parsers`` writes it (the ROS calibrator's
  ``ost.yaml``): ``image_width``, ``image_height``, ``camera_name``, ``camera_matrix`` and
  ``distortion_coefficients`` as ``{rows, cols, data}``, ``distortion_model`` (plumb_bob,
  rational_polynomial, equidistant; plumb_bob when absent, as in older files),
  ``rectification_matrix``, ``projection_matrix``. K and D are used (keypoints are measured in
  the raw image); R and P describe the rectified image and are not.
  origin ``camera_info:PATH``.
- **OpenCV calibration files**, ``cv2.FileStorage`` YAML, XML or JSON, as OpenCV's calibration
  sample writes them: ``camera_matrix`` (3x3), ``distortion_coefficients``, ``image_width``,
  ``image_height``; also the common other names (``CAMERA_KEYS``, ``DISTORTION_KEYS``,
  ``WIDTH_KEYS``, ``HEIGHT_KEYS``, ``SIZE_KEYS``). The keys read are listed in the camera's
  ``source["keys"]``. origin ``opencv:PATH``. Distortion model: a ``distortion_model`` string
  when the file has one; else ``fisheye_model``/``fisheye`` non-zero (OpenCV's sample writes
  ``fisheye_model``) = equidistant (4 coefficients); else by count: 4 or 5 = plumb_bob, 8 =
  rational_polynomial (plumb_bob when k4..k6 are 0), 12 or 14 only when the thin-prism and tilt
  terms are 0 (read as the 8 before them). All-zero coefficients (in either format) = no distortion.
- **An egodist camera profile** JSON (its camera; ``egodist.distance.profiles.load_profile`` gives
  it with its fitted Equation (1)), so one flag takes them all.

Image size: when the file gives it, the camera holds for that size (and is rescaled to images of
the same aspect ratio, refused for others); without it, the numbers are used as given for images
of any size, which is right only at the resolution the camera was calibrated at.

A file that is none of these, or is malformed, is a CameraError naming the file and the reason.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

from egodist.camera import CameraError, CameraModel, Distortion
from egodist.camera.profiles import read_profile_file

FORMATS = ("ROS camera_info YAML (camera_calibration_parsers)",
           "OpenCV FileStorage YAML/XML/JSON (camera_matrix, distortion_coefficients)",
           "an egodist camera profile JSON")
MAX_BYTES = 4 << 20  # a calibration file is a few kB; OpenCV's sample may add per-view data

CAMERA_KEYS = ("camera_matrix", "cameraMatrix", "CameraMatrix", "K", "intrinsic_matrix", "intrinsicMatrix",
               "intrinsics", "mtx", "M")
DISTORTION_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "distortion_coeffs", "distortion",
                   "dist", "D")
WIDTH_KEYS = ("image_width", "imageWidth", "width")
HEIGHT_KEYS = ("image_height", "imageHeight", "height")
SIZE_KEYS = ("image_size", "imageSize")
FISHEYE_KEYS = ("fisheye_model", "fisheye")

_BINARY = {b"\x89PNG": "a PNG image", b"\xff\xd8\xff": "a JPEG image", b"GIF8": "a GIF image",
           b"II*\x00": "a TIFF image", b"MM\x00*": "a TIFF image", b"BM": "a BMP image",
           b"SQLite format 3": "an SQLite file (a ROS 2 bag's .db3?)", b"#ROSBAG": "a ROS 1 bag",
           b"PK\x03\x04": "a ZIP archive", b"\x1f\x8b": "a gzip archive", b"%PDF": "a PDF"}


def read_intrinsics(path: str | os.PathLike) -> CameraModel:
    """The camera a calibration file describes (format from the content; see the module docstring).
    CameraError "PATH: problem" when the file is missing, none of the formats or malformed."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise CameraError(f"{p}: camera file not found") from None
    except IsADirectoryError:
        raise CameraError(f"{p}: is a folder, not a camera file ({_formats()})") from None
    except OSError as exc:
        raise CameraError(f"{p}: cannot read camera file ({exc.strerror or exc})") from None
    if len(raw) > MAX_BYTES:
        raise CameraError(f"{p}: not a camera file: larger than {MAX_BYTES >> 20} MiB ({_formats()})")
    if not raw.strip():
        raise CameraError(f"{p}: empty file, not a camera file ({_formats()})")
    for magic, what in _BINARY.items():
        if raw.startswith(magic):
            raise CameraError(f"{p}: not a camera file: {what} ({_formats()})")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise CameraError(f"{p}: not a camera file: binary data, not text ({_formats()})") from None
    head = text.lstrip()
    if head.startswith("{"):
        if '"camera_matrix"' in text or '"cameraMatrix"' in text:  # OpenCV's JSON FileStorage
            return _read_opencv(p)
        return read_profile_file(p)[0]  # the camera (egodist.distance.profiles: with its Equation (1))
    if head.startswith("%YAML") or head.startswith("<?xml") or head.startswith("<opencv_storage>") \
            or "!!opencv-matrix" in text:
        return _read_opencv(p)
    return _read_yaml(p, text)


def _formats() -> str:
    return "egodist reads: " + "; ".join(FORMATS)


# -- ROS camera_info YAML -------------------------------------------------------------------------
def _read_yaml(p: Path, text: str) -> CameraModel:
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise CameraError(f"{p}: not valid YAML{at} ({problem}); {_formats()}") from None
    if not isinstance(data, dict):
        raise CameraError(f"{p}: not a camera file: {_kind(data)}, not a YAML mapping ({_formats()})")
    if "camera_matrix" not in data:
        if any(k in data for k in CAMERA_KEYS):
            return _read_opencv(p)  # a plain YAML file with OpenCV's other key names
        keys = ", ".join(sorted(map(str, data))[:8]) or "none"
        raise CameraError(f"{p}: no camera_matrix (keys: {keys}); {_formats()}")
    return camera_info_from_dict(data, origin=str(p))


def camera_info_from_dict(data: dict[str, Any], *, origin: str) -> CameraModel:
    """The camera of a parsed camera_info YAML mapping; CameraError "ORIGIN: field problem"."""
    def bad(msg: str) -> CameraError:
        return CameraError(f"{origin}: camera_info {msg}")

    k = _ros_matrix(data.get("camera_matrix"), "camera_matrix", (3, 3), bad)
    assert k is not None
    _check_k(k, bad)
    width, height = (_size_field(data.get(n), n, bad) for n in ("image_width", "image_height"))
    if (width is None) != (height is None):
        raise bad("has one of image_width and image_height without the other")
    model = data.get("distortion_model")
    d = _ros_matrix(data.get("distortion_coefficients"), "distortion_coefficients", None, bad, optional=True)
    distortion = None
    if d and any(d):  # all zero: no distortion (as ROS drivers publish an undistorted camera)
        if model is None:  # older camera_calibration_parsers files: plumb_bob, as its reader takes them
            model = "plumb_bob"
        if not isinstance(model, str):
            raise bad(f"distortion_model must be a string, got {_kind(model)}")
        try:
            distortion = Distortion(model, tuple(d))
        except CameraError as exc:
            raise bad(str(exc)) from None
    name = data.get("camera_name")
    keys = [n for n in ("image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
                        "distortion_coefficients") if n in data]
    cam = _camera(k, width, height, distortion, origin=f"camera_info:{origin}",
                  name=name if isinstance(name, str) and name else Path(origin).stem,
                  source={"format": "ROS camera_info YAML", "file": origin, "keys": keys}, bad=bad)
    return cam


def _ros_matrix(v: Any, name: str, shape: tuple[int, int] | None, bad, *, optional: bool = False
                ) -> list[float] | None:
    """A camera_info matrix {rows, cols, data}: its data as floats, checked against rows x cols."""
    if v is None:
        if optional:
            return None
        raise bad(f"has no {name}")
    if not isinstance(v, dict) or "data" not in v:
        raise bad(f"{name} must be a mapping {{rows, cols, data}}, got {_kind(v)}")
    data = v["data"]
    if not isinstance(data, list):
        raise bad(f"{name}.data must be a list of numbers, got {_kind(data)}")
    vals = [_number(x, f"{name}.data[{i}]", bad) for i, x in enumerate(data)]
    rows, cols = v.get("rows"), v.get("cols")
    for n, x in (("rows", rows), ("cols", cols)):
        if x is not None and (isinstance(x, bool) or not isinstance(x, int) or x < 0):
            raise bad(f"{name}.{n} must be a whole number, got {_kind(x)}")
    if rows is not None and cols is not None and rows * cols != len(vals):
        raise bad(f"{name} says {rows}x{cols} but its data has {len(vals)} numbers")
    if shape is not None and (len(vals) != shape[0] * shape[1]
                              or (rows is not None and (rows, cols) != shape)):
        got = f"{rows}x{cols}" if rows is not None and cols is not None else f"{len(vals)} numbers"
        raise bad(f"{name} must be {shape[0]}x{shape[1]}, got {got}")
    return vals


# -- OpenCV FileStorage ---------------------------------------------------------------------------
def _read_opencv(p: Path) -> CameraModel:
    import cv2
    import numpy as np

    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:  # OpenCV's parse errors (SystemError: raised from its C++ side)
        cause: BaseException = exc.__cause__ or exc
        msg = str(cause).strip().splitlines()[-1] if str(cause).strip() else type(cause).__name__
        msg = msg.split(" error: ", 1)[-1]  # OpenCV's "OpenCV(4.x) /path/file.cpp:482: error: (-212:...) ..."
        raise CameraError(f"{p}: not a valid OpenCV FileStorage file ({msg}); {_formats()}") from None
    if not fs.isOpened():
        raise CameraError(f"{p}: OpenCV cannot open it as a FileStorage file; {_formats()}")

    def bad(msg: str) -> CameraError:
        return CameraError(f"{p}: OpenCV calibration {msg}")

    try:
        root = fs.root()
        present = set(root.keys()) if root.isMap() else set()
        read: list[str] = []

        def first(keys: tuple[str, ...]) -> str | None:
            return next((k for k in keys if k in present), None)

        def numbers(key: str) -> list[float]:
            node = fs.getNode(key)
            if node.isSeq():
                vals = [node.at(i) for i in range(node.size())]
                if not all(v.isInt() or v.isReal() for v in vals):
                    raise bad(f"{key} must be a matrix or a list of numbers")
                out = [v.real() for v in vals]
            elif node.isInt() or node.isReal():
                out = [node.real()]
            else:
                m = node.mat()
                if m is None:
                    raise bad(f"{key} must be a matrix (!!opencv-matrix) or a list of numbers")
                out = [float(x) for x in np.asarray(m, dtype=float).ravel()]
            return [_number(x, key, bad) for x in out]

        kkey = first(CAMERA_KEYS)
        if kkey is None:
            keys = ", ".join(sorted(present)[:8]) or "none"
            raise bad(f"has no camera matrix (looked for {', '.join(CAMERA_KEYS)}; keys: {keys})")
        k = numbers(kkey)
        read.append(kkey)
        if len(k) != 9:
            shape = fs.getNode(kkey).mat()
            got = "x".join(map(str, shape.shape)) if shape is not None else f"{len(k)} numbers"
            raise bad(f"{kkey} must be 3x3, got {got}")
        _check_k(k, bad)
        width = height = None
        wkey, hkey, skey = first(WIDTH_KEYS), first(HEIGHT_KEYS), first(SIZE_KEYS)
        if wkey and hkey:
            width, height = (_size_field(_scalar(fs.getNode(n)), n, bad) for n in (wkey, hkey))
            read += [wkey, hkey]
        elif skey:
            size = numbers(skey)
            if len(size) != 2:
                raise bad(f"{skey} must be [width, height], got {len(size)} numbers")
            width, height = (_size_field(v, skey, bad) for v in size)
            read.append(skey)
        elif wkey or hkey:
            raise bad(f"has {wkey or hkey} without the other image dimension")
        distortion = None
        dkey = first(DISTORTION_KEYS)
        if dkey:
            read.append(dkey)
            d = numbers(dkey)
            model = None
            if "distortion_model" in present:
                model = _scalar(fs.getNode("distortion_model"))
                if not isinstance(model, str):
                    raise bad(f"distortion_model must be a string, got {_kind(model)}")
                read.append("distortion_model")
            else:
                fkey = first(FISHEYE_KEYS)
                if fkey is not None:
                    read.append(fkey)
                    if _scalar(fs.getNode(fkey)) not in (0, 0.0, "0", "false", "False", None):
                        model = "equidistant"
            if d and any(d):
                try:
                    distortion = Distortion(model or _opencv_model(d, bad), tuple(_opencv_coeffs(d, model, bad)))
                except CameraError as exc:
                    raise bad(f"{dkey}: {exc}") from None
        name = Path(p).stem
        return _camera(k, width, height, distortion, origin=f"opencv:{p}", name=name,
                       source={"format": "OpenCV FileStorage", "file": str(p), "keys": read}, bad=bad)
    finally:
        fs.release()


def _opencv_model(d: list[float], bad) -> str:
    n = len(d)
    if n in (4, 5):
        return "plumb_bob"
    if n in (8, 12, 14):
        return "plumb_bob" if all(c == 0 for c in d[5:]) else "rational_polynomial"
    raise bad(f"distortion has {n} coefficients; OpenCV's are 4, 5, 8, 12 or 14")


def _opencv_coeffs(d: list[float], model: str | None, bad) -> list[float]:
    """OpenCV's 12 and 14 coefficients hold thin-prism and tilt terms after the 8 of the rational
    model: read as those 8 when the extra terms are 0, refused otherwise."""
    if len(d) in (12, 14) and (model is None or model == "rational_polynomial"):
        if any(d[8:]):
            raise bad(f"distortion has thin-prism/tilt terms ({len(d)} coefficients, not all 0 after the 8th): "
                      "not supported")
        return d[:8] if any(d[5:8]) else d[:5]
    if len(d) == 8 and model is None and not any(d[5:]):
        return d[:5]
    return d


def _scalar(node) -> Any:
    if node.isInt():
        return int(node.real())
    if node.isReal():
        return node.real()
    if node.isString():
        return node.string()
    return None if node.empty() else "a " + ("list" if node.isSeq() else "mapping")


# -- shared -------------------------------------------------------------------------------------
def _check_k(k: list[float], bad) -> None:
    fx, skew, cx, z0, fy, cy, z1, z2, one = k
    if not (fx > 0 and fy > 0):
        raise bad(f"camera matrix has fx = {fx:g}, fy = {fy:g}: both must be > 0")
    if (z0, z1, z2) != (0, 0, 0) or abs(one - 1) > 1e-9:
        raise bad(f"camera matrix is not a pinhole K [fx 0 cx; 0 fy cy; 0 0 1]: its rows 2-3 are "
                  f"[{z0:g} {fy:g} {cy:g}; {z1:g} {z2:g} {one:g}]")
    if abs(skew) > 1e-6 * fx:
        raise bad(f"camera matrix has skew {skew:g}: egodist takes a pinhole camera without skew")


def _size_field(v: Any, name: str, bad) -> int | None:
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not float(v).is_integer() or not 0 < v < 1_000_000:
        raise bad(f"{name} must be a positive whole number of pixels, got {_kind(v)}")
    return int(v)


def _number(v: Any, name: str, bad) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise bad(f"{name} must be a number, got {_kind(v)}")
    f = float(v)
    if not math.isfinite(f):
        raise bad(f"{name} must be a finite number, got {f}")
    return f


def _camera(k: list[float], width: int | None, height: int | None, distortion: Distortion | None, *,
            origin: str, name: str, source: dict[str, Any], bad) -> CameraModel:
    fx, _, cx, _, fy, cy, _, _, _ = k
    try:
        model = CameraModel.from_intrinsics(fx, width, height, fy=fy, cx=cx, cy=cy)
    except CameraError as exc:
        raise bad(str(exc)) from None
    return replace(model, name=name, source={**model.source, **source}, distortion=distortion, origin=origin)


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return f"a boolean ({'true' if v else 'false'})"
    if v is None:
        return "nothing (null)"
    if isinstance(v, str):
        return f"a string ({v[:30]!r})"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "a mapping"
    return type(v).__name__
