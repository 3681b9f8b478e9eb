"""Typed results: one ``PersonDistance`` per detected person, one ``ImageResult`` per image.

``to_dict()`` gives the JSON Lines record (schema ``egodist.estimate/1``, documented in
docs/output.md); ``csv_rows()`` the flat CSV rows; ``depth_m``, ``boxes`` and ``keypoints`` the
people as arrays, and ``to_detections()`` as a ``supervision.Detections``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from egodist.camera import CameraModel
from egodist.distance.equation1 import Equation1
from egodist.distance.methods import DEFAULT_METHOD, Method
from egodist.pose.base import Pose

if TYPE_CHECKING:
    import supervision

SCHEMA = "egodist.estimate/1"

CSV_COLUMNS = (
    "image", "person", "score", "box_x1", "box_y1", "box_x2", "box_y2", "ear_side", "ear_x", "ear_y",
    "torso_x", "torso_y", "torso_source", "d_et_px", "torso_column", "depth_m", "depth_lo68_m",
    "depth_hi68_m", "depth_lo95_m", "depth_hi95_m", "range_m", "bearing_deg", "method", "reason",
    "camera_source", "posture",
)


@dataclass
class PersonDistance:
    """Everything egodist knows about one person in one image.

    Pixel values are in the original image; depth is metres along the optical axis (the paper's
    d), range the Euclidean distance from the camera centre, bearing the azimuth in degrees with
    REP 103's sign (positive = to the camera's left). ``reason`` says why depth is None."""

    index: int
    box: tuple[float, float, float, float] | None
    score: float
    pose: Pose | None = None
    ear_side: str | None = None
    ear_xy: tuple[float, float] | None = None
    torso_xy: tuple[float, float] | None = None
    torso_source: str | None = None
    d_et_px: float | None = None
    depth_m: float | None = None
    depth_sd_m: float | None = None
    interval68_m: tuple[float, float] | None = None
    interval95_m: tuple[float, float] | None = None
    range_m: float | None = None
    bearing_deg: float | None = None
    method: Method = DEFAULT_METHOD
    reason: str | None = None
    cues: list[dict[str, Any]] = field(default_factory=list)
    posture: str | None = None  # standing, seated, crouching, bending or unknown (fused method), else None
    posture_evidence: dict[str, Any] | None = None
    # Log-SD of the part of the interval that is this person's own (size, proportions): the same in
    # every frame, so a track's interval never narrows below it (egodist.stream.smooth).
    systematic_log_sd: float | None = None
    # The optical ray through the undistorted torso point at unit depth (x/z, y/z, 1; OpenCV camera
    # frame): the one back-projection of the torso point, made where it is measured (the estimator).
    # Every camera-frame position of this person (raw or smoothed depth) is a depth times this ray.
    torso_ray: tuple[float, float, float] | None = None
    # The pose without lens distortion, as the estimator measured it (the cues, the torso point, the
    # scene's orientation): ``pose`` itself for a pinhole camera. Not in the record (``pose`` is).
    pose_undistorted: Pose | None = None
    # Keys a record adds to this person beyond to_dict's (a stream's track_id, smoothed, sensor_depth_m),
    # kept when a record is read back (from_dict) and written after the others.
    extra: dict[str, Any] = field(default_factory=dict)
    # A record's own torso_column (from_dict): the column of the unrounded torso point, which the
    # record's 2-decimal torso cannot always give back.
    recorded_column: int | None = field(default=None, repr=False)

    @property
    def depth_sd68_m(self) -> float | None:
        """The depth's one-SD spread: half the 68% interval, else ``depth_sd_m`` (None: neither). The one
        rule every position uncertainty is built from (the scene's floor positions, the ROS messages'
        covariances)."""
        if self.interval68_m is not None:
            return (self.interval68_m[1] - self.interval68_m[0]) / 2
        return self.depth_sd_m

    def position_camera(self, depth_m: float | None = None) -> np.ndarray | None:
        """Camera-frame torso point (m; x right, y down, z forward) at ``depth_m`` (default: this
        person's depth) along ``torso_ray``; None without a depth or a ray."""
        d = self.depth_m if depth_m is None else depth_m
        if d is None or self.torso_ray is None:
            return None
        return np.array(self.torso_ray, dtype=float) * d

    @property
    def torso_column(self) -> int | None:
        """Image column of the torso point (the upper number in the paper's Figure 1)."""
        if self.torso_xy is None:
            return None
        return self.recorded_column if self.recorded_column is not None else int(round(self.torso_xy[0]))

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "index": self.index,
            "box": _r(self.box),
            "score": _r(self.score, 4),
            "ear_side": self.ear_side,
            "ear": _r(self.ear_xy),
            "torso": _r(self.torso_xy),
            "torso_source": self.torso_source,
            "torso_column": self.torso_column,
            "d_et_px": _r(self.d_et_px, 3),
            "depth_m": _r(self.depth_m, 3),
            "depth_sd_m": _r(self.depth_sd_m, 3),
            "interval68_m": _r(self.interval68_m, 3),
            "interval95_m": _r(self.interval95_m, 3),
            "systematic_log_sd": _r(self.systematic_log_sd, 4),
            "range_m": _r(self.range_m, 3),
            "bearing_deg": _r(self.bearing_deg, 2),
            "method": self.method,
            "reason": self.reason,
            "posture": self.posture,
        }
        if self.posture_evidence:
            d["posture_evidence"] = finite_tree(self.posture_evidence)
        if self.cues:
            d["cues"] = finite_tree(self.cues)
        if self.pose is not None:
            d["keypoints"] = self.pose.to_dict()
        d.update(finite_tree(self.extra))
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PersonDistance:
        """The person a JSON Lines record holds (``to_dict``'s inverse, to its rounding)."""
        box = _tuple(d.get("box"))
        kps = d.get("keypoints")
        return cls(
            index=int(d["index"]), box=box, score=float(d["score"]),
            pose=None if kps is None else Pose.from_dict(kps, box, float(d["score"])),
            ear_side=d.get("ear_side"), ear_xy=_tuple(d.get("ear")), torso_xy=_tuple(d.get("torso")),
            torso_source=d.get("torso_source"), d_et_px=d.get("d_et_px"), depth_m=d.get("depth_m"),
            depth_sd_m=d.get("depth_sd_m"), interval68_m=_tuple(d.get("interval68_m")),
            interval95_m=_tuple(d.get("interval95_m")), range_m=d.get("range_m"), bearing_deg=d.get("bearing_deg"),
            method=d.get("method", DEFAULT_METHOD), reason=d.get("reason"), cues=list(d.get("cues") or []),
            posture=d.get("posture"), posture_evidence=d.get("posture_evidence"),
            systematic_log_sd=d.get("systematic_log_sd"),
            extra={k: v for k, v in d.items() if k not in _PERSON_KEYS}, recorded_column=d.get("torso_column"),
        )


@dataclass
class ImageResult:
    """The people found in one image (or the error that stopped it)."""

    path: str | None
    width: int | None
    height: int | None
    people: list[PersonDistance] = field(default_factory=list)
    camera: CameraModel | None = None  # the camera at this image's size, as the estimator used it
    backend: str | None = None
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    # The record's "camera" object when read back from a record (from_dict): the record holds the
    # camera in brief, not whole, so it stays the summary it was.
    camera_recorded: dict[str, Any] | None = None
    # Equation (1) at this image's size, as the estimator used it (a profile's fit, else k = fx * L)
    equation1: Equation1 | None = None

    @property
    def ok(self) -> bool:
        return self.error is None

    # --- array views (one row per person, in ``people`` order) ---------------------------------
    @property
    def depth_m(self) -> np.ndarray:
        """(N,) depth in metres, NaN where a person has none."""
        return np.array([np.nan if p.depth_m is None else p.depth_m for p in self.people], dtype=float)

    @property
    def boxes(self) -> np.ndarray:
        """(N, 4) boxes, x1 y1 x2 y2 in pixels, NaN rows where a person has none."""
        rows = [(np.nan,) * 4 if p.box is None else p.box for p in self.people]
        return np.array(rows, dtype=float).reshape(len(self.people), 4)

    @property
    def keypoints(self) -> np.ndarray:
        """(N, 17, 3) COCO-17 keypoints: x, y (pixels) and score; NaN where a person has no pose."""
        out = np.full((len(self.people), 17, 3), np.nan)
        for i, p in enumerate(self.people):
            if p.pose is not None:
                out[i, :, :2] = p.pose.keypoints
                out[i, :, 2] = p.pose.scores
        return out

    def to_detections(self) -> supervision.Detections:
        """The people that have a box, as a ``supervision.Detections`` (class 0 = person), with
        ``data`` holding ``index`` (into ``people``), ``depth_m``, ``depth_sd_m``, ``range_m``,
        ``bearing_deg`` (NaN where none) and ``keypoints`` (M, 17, 3). supervision refuses a box
        that is not finite, so a person without one is left out (``index`` says who is kept).
        Needs supervision: ``pip install 'egodist[track]'``."""
        try:
            import supervision
        except ImportError:
            raise ImportError("ImageResult.to_detections needs supervision: pip install 'egodist[track]'") from None
        boxes = self.boxes
        keep = np.flatnonzero(np.isfinite(boxes).all(axis=1))
        kept = [self.people[i] for i in keep]
        column = lambda name: np.array([np.nan if getattr(p, name) is None else float(getattr(p, name))  # noqa: E731
                                        for p in kept], dtype=float).reshape(len(kept))
        return supervision.Detections(
            xyxy=boxes[keep],
            confidence=np.array([p.score for p in kept], dtype=float).reshape(len(kept)),
            class_id=np.zeros(len(kept), dtype=int),
            data={
                "index": np.array([p.index for p in kept], dtype=int).reshape(len(kept)),
                "depth_m": column("depth_m"),
                "depth_sd_m": column("depth_sd_m"),
                "range_m": column("range_m"),
                "bearing_deg": column("bearing_deg"),
                "keypoints": self.keypoints[keep],
            },
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "image": self.path,
            "width": self.width,
            "height": self.height,
            "backend": self.backend,
            "camera": (camera_summary(self.camera, self.equation1) if self.camera is not None
                       else self.camera_recorded),
            "error": self.error,
            "people": [p.to_dict() for p in self.people],
            **finite_tree(self.extra),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ImageResult:
        """The typed result of one JSON Lines record (``egodist estimate``'s, or a stream's with its
        frame, track and scene keys in ``extra`` and each person's track keys in ``PersonDistance.extra``):
        ``from_dict(rec).to_dict() == rec``. A record of another schema is refused (ValueError)."""
        if d.get("schema") != SCHEMA:
            raise ValueError(f"not an {SCHEMA} record (schema {d.get('schema')!r})")
        return cls(path=d.get("image"), width=d.get("width"), height=d.get("height"),
                   people=[PersonDistance.from_dict(p) for p in d.get("people") or []],
                   backend=d.get("backend"), error=d.get("error"), camera_recorded=d.get("camera"),
                   extra={k: v for k, v in d.items() if k not in _IMAGE_KEYS})

    def csv_rows(self) -> list[list[Any]]:
        rows = []
        for p in self.people:
            box = p.box or (None,) * 4
            lo68, hi68 = p.interval68_m or (None, None)
            lo95, hi95 = p.interval95_m or (None, None)
            ear = p.ear_xy or (None, None)
            torso = p.torso_xy or (None, None)
            vals = [self.path, p.index, _r(p.score, 4), *_r(box), p.ear_side, *_r(ear), *_r(torso),
                    p.torso_source, _r(p.d_et_px, 3), p.torso_column, _r(p.depth_m, 3), _r(lo68, 3),
                    _r(hi68, 3), _r(lo95, 3), _r(hi95, 3), _r(p.range_m, 3), _r(p.bearing_deg, 2),
                    p.method, p.reason, None if self.camera is None else self.camera.origin, p.posture]
            rows.append(["" if v is None else v for v in vals])
        return rows


def camera_summary(cam: CameraModel, equation1: Equation1 | None = None) -> dict[str, Any]:
    """The JSON record's "camera" object: the camera at the image's size, in brief, with the Equation (1)
    it was used with (None: k = fx * L from the camera; k, a, b null for a camera without fx)."""
    eq = equation1 if equation1 is not None else Equation1.of_camera(cam)
    k, a, b = (None, None, None) if eq is None else (round(eq.k, 4), round(eq.a, 4), round(eq.b, 4))
    return {"name": cam.name, "k": k, "a": a, "b": b,
            "fx": None if cam.fx is None else round(cam.fx, 3),
            "image_size": list(cam.image_size) if cam.image_size else None,
            "source": cam.origin,
            "distortion": None if cam.distortion is None else cam.distortion.model,
            "pitch_deg": cam.pitch_deg}


# The keys to_dict writes itself; the rest of a record goes to ``extra`` when read back.
_PERSON_KEYS = frozenset({"index", "box", "score", "ear_side", "ear", "torso", "torso_source", "torso_column",
                          "d_et_px", "depth_m", "depth_sd_m", "interval68_m", "interval95_m", "systematic_log_sd",
                          "range_m", "bearing_deg", "method", "reason", "posture", "posture_evidence", "cues",
                          "keypoints"})
_IMAGE_KEYS = frozenset({"schema", "image", "width", "height", "backend", "camera", "error", "people"})


def _tuple(v: Any) -> Any:
    return None if v is None else tuple(v)


def rounded(v: Any, nd: int = 2) -> Any:
    """Round numbers (and tuples of them) for output; None and non-finite become None."""
    if v is None:
        return None
    if isinstance(v, (tuple, list)):
        return [rounded(x, nd) for x in v]
    v = float(v)
    return round(v, nd) if math.isfinite(v) else None


_r = rounded


def finite_tree(obj: Any) -> Any:
    """``obj`` (dicts, lists, numbers) with every non-finite float as None: JSON has no NaN."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (str, int)):  # ints and bools included: nothing to replace
        return obj
    if isinstance(obj, dict):
        return {k: finite_tree(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_tree(v) for v in obj]
    if hasattr(obj, "dtype") and getattr(obj, "ndim", None) == 0:  # numpy scalars
        return finite_tree(obj.item())
    return obj
