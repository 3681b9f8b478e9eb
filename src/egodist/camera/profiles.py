"""Camera profile files: the schema (``egodist.camera-profile/1``), reading and writing, and how a
command is told to give a camera.

A profile holds a camera and its fitted Equation (1): this module reads and writes the camera and the
Equation (1) numbers as the file has them (k, a, b, alignment); ``egodist.distance.profiles`` makes
a ``Profile`` of them, and holds the built-in cameras and ``resolve_camera``.

A profile is hand-edited as often as written by ``egodist fit``/``align``: every field's type and
finiteness is checked on load, and a CameraError names the file and the field.
"""

from __future__ import annotations

import difflib
import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any, TypeAlias

from egodist.camera import CameraError, CameraModel, Distortion
from egodist.jsonfile import JsonFileError, read_json_file
from egodist.safe_output import atomic_write_text

SCHEMA = "egodist.camera-profile/1"


# The Equation (1) numbers of a profile file, by field name ("alignment.scale"/"alignment.offset" for
# the alignment object): read and written here as numbers; egodist.distance.equation1 gives them meaning.
ProfileNumbers: TypeAlias = dict[str, float]


def profile_file_dict(camera: CameraModel, numbers: ProfileNumbers) -> dict[str, Any]:
    """The profile file's JSON object for ``camera`` and its Equation (1) ``numbers`` (k, a, b,
    alignment.scale, alignment.offset), its fields in the order profiles have always had."""
    cam = asdict(camera)
    d: dict[str, Any] = {"schema": SCHEMA, "k": numbers["k"], "a": numbers["a"], "b": numbers["b"]}
    d["image_size"] = list(camera.image_size) if camera.image_size else None
    d.update({n: cam[n] for n in ("fx", "fy", "cx", "cy")})
    d["alignment"] = {"scale": numbers["alignment.scale"], "offset": numbers["alignment.offset"]}
    d["name"], d["source"] = cam["name"], cam["source"]
    # origin (where this run took the camera from) is not part of the camera
    if camera.distortion is not None:
        d["distortion"] = {"model": camera.distortion.model, "coeffs": list(camera.distortion.coeffs)}
    if camera.focal_log_sd:  # exact (a calibration) is left out: the field is for cameras known less well
        d["focal_log_sd"] = camera.focal_log_sd
    if camera.pitch_deg is not None:  # unknown: left out, as profiles before it were written
        d["pitch_deg"] = camera.pitch_deg
    return d


def read_profile_dict(data: Any, *, origin: str = "profile") -> tuple[CameraModel, ProfileNumbers]:
    """The camera and the Equation (1) numbers of a parsed profile; every field's type and range is
    checked first, and a CameraError names ``origin`` and the field (a profile is hand-edited as
    often as written)."""
    if not isinstance(data, dict):
        raise CameraError(f"{origin}: a camera profile is a JSON object, not {_kind(data)}")
    if "k" not in data:
        raise CameraError(f"{origin}: camera profile has no 'k'")
    # A misspelt optional field would silently change the distances (an unscaled k, a lost
    # alignment): refuse it and name the field.
    _check_fields(data, PROFILE_FIELDS, origin)
    bad = lambda field, problem: CameraError(f"{origin}: invalid camera profile field: {field} {problem}")
    schema = data.get("schema")
    if schema is not None and schema != SCHEMA:
        raise bad("schema", f"must be {SCHEMA!r}, got {_short(schema)}")
    al = data.get("alignment")
    if al is None:
        al = {}
    if not isinstance(al, dict):
        raise bad("alignment", f"must be an object {{\"scale\": S, \"offset\": M}}, got {_kind(al)}")
    _check_fields(al, ("scale", "offset"), f"{origin}: alignment")
    try:
        k = _required_number(data, "k", positive=True)
        a, b = (_required_number(data, n, default=0.0) for n in ("a", "b"))
        fx, fy = (_field_number(data, n, positive=True, optional=True) for n in ("fx", "fy"))
        cx, cy = (_field_number(data, n, optional=True) for n in ("cx", "cy"))
        pitch = _field_number(data, "pitch_deg", optional=True)
        focal_log_sd = _required_number(data, "focal_log_sd", default=0.0)
        scale = _required_number(al, "scale", default=1.0, positive=True, prefix="alignment.")
        offset = _required_number(al, "offset", default=0.0, prefix="alignment.")
    except CameraError as exc:
        raise CameraError(f"{origin}: invalid camera profile field: {exc}") from None
    size = _field_size(data.get("image_size"), bad)
    name = data.get("name", Path(origin).stem)
    if not isinstance(name, str):
        raise bad("name", f"must be a string, got {_kind(name)}")
    source = data.get("source")
    if source is not None and not isinstance(source, dict):
        raise bad("source", f"must be an object, got {_kind(source)}")
    distortion = _field_distortion(data.get("distortion"), bad)
    try:
        camera = CameraModel(image_size=size, fx=fx, fy=fy, cx=cx, cy=cy, name=name, source=dict(source or {}),
                             distortion=distortion, origin=f"profile:{origin}", focal_log_sd=focal_log_sd,
                             pitch_deg=pitch)
    except CameraError as exc:
        raise CameraError(f"{origin}: {exc}") from None
    return camera, {"k": k, "a": a, "b": b, "alignment.scale": scale, "alignment.offset": offset}


def read_profile_file(path: str | os.PathLike) -> tuple[CameraModel, ProfileNumbers]:
    """A camera profile file's camera and Equation (1) numbers; CameraError naming the file (and the
    field) when it cannot be used. ``egodist.distance.profiles.load_profile`` makes the profile of them."""
    p = Path(path)
    try:
        # NaN and Infinity parse (a profile's free-form 'source' may hold them, as json.dumps
        # writes them); every number field is then checked to be finite.
        data = read_json_file(p, max_bytes=MAX_PROFILE_BYTES)
    except JsonFileError as exc:
        words = {"missing": "camera profile not found", "unreadable": f"cannot read camera profile ({exc})",
                 "too-large": f"not a camera profile ({exc})",
                 "not-utf8": f"camera profile is not UTF-8 text ({exc}; save it as UTF-8)"}
        raise CameraError(f"{p}: " + words.get(exc.kind, f"camera profile is not valid JSON ({exc})")) from None
    return read_profile_dict(data, origin=str(p))


def write_profile_file(camera: CameraModel, numbers: ProfileNumbers, path: str | os.PathLike) -> None:
    """Write a profile file (atomically: a reader never sees half a profile)."""
    atomic_write_text(path, json.dumps(profile_file_dict(camera, numbers), indent=2) + "\n")


PROFILE_FIELDS = ("schema", "k", "a", "b", "image_size", "fx", "fy", "cx", "cy", "alignment", "name", "source",
                  "distortion", "focal_log_sd", "pitch_deg")


def _field_distortion(v: Any, bad: Callable[[str, str], CameraError]) -> Distortion | None:
    """The profile's optional {"model": NAME, "coeffs": [..]}."""
    if v is None:
        return None
    if not isinstance(v, dict) or set(v) - {"model", "coeffs"} or not isinstance(v.get("model"), str):
        raise bad("distortion", 'must be an object {"model": "plumb_bob", "coeffs": [k1, k2, p1, p2, k3]}')
    coeffs = v.get("coeffs")
    if not isinstance(coeffs, list) or not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                               for c in coeffs):
        raise bad("distortion", f"coeffs must be a list of numbers, got {_short(coeffs)}")
    try:
        return Distortion(v["model"], tuple(coeffs))
    except CameraError as exc:
        raise bad("distortion", str(exc)) from None


def _check_fields(data: dict, known: tuple[str, ...], origin: str) -> None:
    for key in data:
        if key not in known:
            near = difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else f"; known fields: {', '.join(known)}"
            raise CameraError(f"{origin}: unknown field '{key}'{hint}")


MAX_PROFILE_BYTES = 1 << 20  # a profile is a few hundred bytes


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return f"a boolean ({'true' if v else 'false'})"
    if v is None:
        return "null"
    if isinstance(v, str):
        return f"a string ({_short(v)})"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _field_number(data: dict, name: str, *, default: float | None = None, positive: bool = False,
                  optional: bool = False, prefix: str = "") -> float | None:
    """A number field: a JSON number (not a boolean or string), finite, > 0 when ``positive``."""
    if name not in data or (data[name] is None and (optional or default is not None)):
        return default
    v = data[name]
    field_name = prefix + name
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CameraError(f"{field_name} must be a number, got {_kind(v)}")
    try:
        f = float(v)
    except OverflowError:
        raise CameraError(f"{field_name} must be a finite number, got an integer of {len(str(v))} digits") from None
    if not math.isfinite(f):
        spelt = "NaN" if math.isnan(f) else ("Infinity" if f > 0 else "-Infinity")  # as JSON writes them
        raise CameraError(f"{field_name} must be a finite number, got {spelt}")
    if positive and not f > 0:
        raise CameraError(f"{field_name} must be a positive number, got {v!r}")
    return f


def _required_number(data: dict, name: str, *, default: float | None = None, positive: bool = False,
                     prefix: str = "") -> float:
    """``_field_number`` of a field that always has a value (present, or a default)."""
    v = _field_number(data, name, default=default, positive=positive, prefix=prefix)
    if v is None:  # null where there is no default
        raise CameraError(f"{prefix}{name} must be a number, got null")
    return v


def _field_size(v: Any, bad: Callable[[str, str], CameraError]) -> tuple[int, int] | None:
    """image_size: null, or [width, height] of two positive whole numbers."""
    if v is None:
        return None
    hint = ""
    if isinstance(v, str):
        hint = "; write it as [W, H], e.g. [512, 512]"
    ok = isinstance(v, list) and len(v) == 2 and all(
        not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and x > 0 and float(x).is_integer()
        and x < 1_000_000 for x in v)
    if not ok:
        raise bad("image_size", f"must be [width, height], two positive whole numbers of pixels, got {_kind(v)}"
                  + (f" {_short(v)}" if isinstance(v, list) else "") + hint)
    return int(v[0]), int(v[1])


# How to give a camera, as every refusal says it.
NO_CAMERA_HINT = ("give one: --hfov 60 (a usual webcam), --intrinsics FILE (ROS camera_info or OpenCV "
                  "calibration), --fx PIXELS, --profile FILE, or --camera xtion-pro (the paper's camera)")



def no_camera_message(path: str | os.PathLike[str] | None) -> str:
    """Why an image has no camera, and the ways to give one (Python and command line)."""
    api = ("pass camera= (HfovCamera(60), CameraModel.from_intrinsics(fx), a profile path, or 'xtion-pro' "
           "for the paper's camera); on the command line " + NO_CAMERA_HINT)
    if path is None:
        return "no camera given, and an image array has no EXIF to take one from: " + api
    return (f"{path}: no camera: the image has no EXIF focal length (FocalLengthIn35mmFilm, or FocalLength with "
            "FocalPlaneXResolution) and none was given: " + api)
