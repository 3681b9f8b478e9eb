"""The camera's pose on the robot from ROS TF: its pitch and roll against the floor, and its height.

A camera_info carries no rotation; the robot's TF tree does. REP 105 puts ``base_footprint`` on the
floor below the robot (z up, REP 103) and the camera's optical frame somewhere below it (REP 103's
optical convention: z forward, x right, y down). :class:`TransformTree` keeps the transforms of
``/tf_static`` and ``/tf`` (``tf2_msgs/TFMessage``, as rosbags or the ROS node decode them);
:func:`camera_pose` looks the optical frame up in the base frame and gives the optical axis' angle
below the base's horizontal plane (egodist's pitch: positive = looking down, as ``--pitch``), the
image's roll about that axis, and the camera's height above the base frame's origin. A pan-tilt
head (TIAGo, Pepper) moves the camera on ``/tf``: each image gets the pose at its own stamp.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from egodist.errors import EgodistError

# The ROS 2 type of /tf and /tf_static.
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
# REP 105's frame on the floor below the robot: where egodist looks the camera up unless told otherwise.
DEFAULT_BASE_FRAME = "base_footprint"
# How long a moving joint's transforms are kept (tf2's default buffer is 10 s).
BUFFER_S = 10.0
# A moving transform this much older or newer than the image is not used for it.
MAX_GAP_S = 0.5


class TransformError(EgodistError, LookupError):
    """No chain of transforms between two frames (yet); the message names both and what is known."""


@dataclass(frozen=True)
class CameraPose:
    """Where the camera points, from TF: ``pitch_deg`` below the base's horizontal plane (down
    positive), ``roll_deg`` of the image about the optical axis (right side down positive),
    ``height_m`` of the camera above the base frame's origin (above the floor for base_footprint)."""

    pitch_deg: float
    roll_deg: float
    height_m: float
    base_frame: str
    camera_frame: str
    # The whole transform, optical -> base (x_base = R x + t), row-major R: points in the base frame.
    rotation: tuple[float, ...] = field(default=(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), compare=False)
    translation: tuple[float, float, float] = field(default=(0.0, 0.0, 0.0), compare=False)

    def to_base(self, points, *, direction: bool = False) -> np.ndarray:
        """Optical-frame points (..., 3) in the base frame; ``direction``: vectors (rotated only)."""
        rot = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        out = np.asarray(points, dtype=float) @ rot.T
        return out if direction else out + np.asarray(self.translation, dtype=float)

    @property
    def yaw_rad(self) -> float:
        """The optical axis' heading in the base frame (REP 103: about z, 0 = the base's x)."""
        rot = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        return math.atan2(float(rot[1, 2]), float(rot[0, 2]))

    @property
    def origin(self) -> str:
        return f"tf:{self.base_frame}->{self.camera_frame}"

    def to_dict(self) -> dict[str, Any]:
        # + 0.0: no "-0.0" in the records
        return {"pitch_deg": round(self.pitch_deg, 3) + 0.0, "roll_deg": round(self.roll_deg, 3) + 0.0,
                "height_m": round(self.height_m, 4) + 0.0, "base_frame": self.base_frame,
                "camera_frame": self.camera_frame}


def _strip(frame: str) -> str:
    return str(frame).lstrip("/")  # tf2 ignores a leading slash (ROS 1 habit)


class TransformTree:
    """A TF tree: each child frame has one parent, a static transform or a time series of moving ones.

    ``add(parent, child, translation, quaternion_xyzw, t, static)`` one transform; ``add_message(msg,
    static)`` every transform of a tf2_msgs/TFMessage; ``lookup(target, source, t)`` the rotation and
    translation that take ``source`` coordinates into ``target`` at time ``t`` (None: the latest)."""

    def __init__(self, buffer_s: float = BUFFER_S, max_gap_s: float = MAX_GAP_S):
        self.buffer_s, self.max_gap_s = buffer_s, max_gap_s
        self._parent: dict[str, str] = {}
        self._static: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._times: dict[str, list[float]] = {}
        self._moving: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}

    def __len__(self) -> int:
        return len(self._parent)

    @property
    def frames(self) -> set[str]:
        return set(self._parent) | set(self._parent.values())

    def add(self, parent: str, child: str, translation, quaternion_xyzw, t: float = 0.0,
            static: bool = False) -> None:
        parent, child = _strip(parent), _strip(child)
        p = np.asarray(translation, dtype=float).reshape(3)
        q = np.asarray(quaternion_xyzw, dtype=float).reshape(4)
        if not (parent and child) or parent == child or not (np.isfinite(p).all() and np.isfinite(q).all()) \
                or float(q @ q) < 1e-12:
            raise ValueError(f"not a transform: {parent!r} -> {child!r}, translation {p.tolist()}, "
                             f"rotation {q.tolist()}")
        from scipy.spatial.transform import Rotation  # here: scipy.spatial costs every command's start

        rot = Rotation.from_quat(q).as_matrix()  # normalises the quaternion
        self._parent[child] = parent
        if static:
            self._static[child] = (rot, p)
            self._times.pop(child, None)
            self._moving.pop(child, None)
            return
        self._static.pop(child, None)
        times = self._times.setdefault(child, [])
        vals = self._moving.setdefault(child, [])
        i = bisect.bisect_right(times, t)
        times.insert(i, t)
        vals.insert(i, (rot, p))
        cut = bisect.bisect_left(times, times[-1] - self.buffer_s)
        if cut:
            del times[:cut], vals[:cut]

    def add_message(self, msg: Any, static: bool = False) -> int:
        """Every TransformStamped of a tf2_msgs/TFMessage; returns how many were usable."""
        n = 0
        for ts in getattr(msg, "transforms", ()):
            tr, q, st = ts.transform.translation, ts.transform.rotation, ts.header.stamp
            try:
                self.add(ts.header.frame_id, ts.child_frame_id, (tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w),
                         float(st.sec) + float(st.nanosec) * 1e-9, static)
            except ValueError:
                continue
            n += 1
        return n

    def _edge(self, child: str, t: float | None) -> tuple[np.ndarray, np.ndarray]:
        """child -> parent at time t."""
        if child in self._static:
            return self._static[child]
        times, vals = self._times[child], self._moving[child]
        if t is None:
            return vals[-1]
        i = bisect.bisect_left(times, t)
        near = min((j for j in (i - 1, i) if 0 <= j < len(times)), key=lambda j: abs(times[j] - t))
        if abs(times[near] - t) > self.max_gap_s:
            raise TransformError(f"TF {self._parent[child]} -> {child}: nearest transform {times[near] - t:+.3f} s "
                                 f"from the image's stamp (more than {self.max_gap_s:g} s)")
        return vals[near]

    def _to_root(self, frame: str) -> list[str]:
        chain = [frame]
        while chain[-1] in self._parent:
            chain.append(self._parent[chain[-1]])
            if len(chain) > 1000:
                raise TransformError(f"TF: a loop of parents above {frame}")
        return chain

    def lookup(self, target: str, source: str, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(R, p): x_target = R @ x_source + p."""
        target, source = _strip(target), _strip(source)
        up_s, up_t = self._to_root(source), self._to_root(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            known = ", ".join(sorted(self.frames)) or "none"
            raise TransformError(f"TF: no chain of transforms from {source} to {target} (frames known: {known})")

        def to_common(chain: list[str]) -> tuple[np.ndarray, np.ndarray]:
            rot, p = np.eye(3), np.zeros(3)
            for child in chain[:chain.index(common)]:
                r_e, p_e = self._edge(child, t)  # child -> parent
                rot, p = r_e @ rot, r_e @ p + p_e
            return rot, p

        r_s, p_s = to_common(up_s)  # source -> common
        r_t, p_t = to_common(up_t)  # target -> common
        return r_t.T @ r_s, r_t.T @ (p_s - p_t)


def pose_from_rotation(rot: np.ndarray, translation: np.ndarray, base_frame: str = "base",
                       camera_frame: str = "camera") -> CameraPose:
    """The CameraPose of an optical frame given in a z-up base frame (R: optical -> base)."""
    axis, right = rot[:, 2], rot[:, 0]  # optical z (forward) and x (image right), in the base frame
    pitch = math.degrees(math.atan2(-float(axis[2]), math.hypot(float(axis[0]), float(axis[1]))))
    roll = math.degrees(math.asin(max(-1.0, min(1.0, -float(right[2])))))
    return CameraPose(pitch, roll, float(translation[2]), _strip(base_frame), _strip(camera_frame),
                      tuple(float(x) for x in np.asarray(rot, dtype=float).ravel()),
                      (float(translation[0]), float(translation[1]), float(translation[2])))


def camera_pose(tree: TransformTree, camera_frame: str, base_frame: str = DEFAULT_BASE_FRAME,
                t: float | None = None) -> CameraPose:
    """The pose of ``camera_frame`` (an image's header.frame_id: the optical frame) in ``base_frame``
    at time ``t``; TransformError when the tree does not connect them."""
    rot, p = tree.lookup(base_frame, camera_frame, t)
    return pose_from_rotation(rot, p, base_frame, camera_frame)


def camera_pitch_deg(given: float | None, from_source: float | None = None,
                     own: float | None = None) -> float | None:
    """The camera's pitch (degrees below the horizon) an image is measured with, by one precedence:
    the pitch the user gave (``--pitch``), else the source's for that frame (TF on a robot, a bag's
    /tf), else the camera's own (a profile's), else None (unknown: the distances take a level camera;
    EXIF gives no pitch)."""
    for pitch in (given, from_source, own):
        if pitch is not None:
            return float(pitch)
    return None


def scene_pitch_deg(given: float | None, camera: Any = None) -> float:
    """The camera's pitch the scene places the floor with: ``camera_pitch_deg`` of the camera the image
    was measured with (its pitch already the source's when it had one), 0 (level) when none is known.
    Every command (estimate, scene, run, the batch workers, the ROS node) asks here."""
    pitch = camera_pitch_deg(given, None, getattr(camera, "pitch_deg", None))
    return 0.0 if pitch is None else pitch
