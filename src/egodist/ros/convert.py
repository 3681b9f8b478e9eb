"""egodist's per-frame results -> ROS 2 messages (rosbags message objects of a ROS 2 type store).

Every message is stamped with the image's own header (stamp and frame_id), never the wall clock.
What goes where (docs/ros.md has the table):

- ROS4HRI (REP 155): ``/humans/bodies/tracked`` (hri_msgs/IdsList of body ids), ``/tf`` (one
  ``body_<id>`` frame per body, parent = the camera frame, origin at the hip midpoint, x out of the
  body, z up), ``/humans/bodies/<id>/skeleton2d`` (hri_msgs/Skeleton2D), ``/humans/candidate_matches``
  (hri_msgs/IdsMatch: each body matched to an anonymous person id, confidence 1 when it appears and 0
  when it ends: REP 155 groups are between persons), ``/humans/interactions/groups`` (hri_msgs/Group).
- ``/egodist/detections`` (vision_msgs/Detection3DArray), ``/people`` (people_msgs/People),
  ``/egodist/markers`` (visualization_msgs/MarkerArray), ``/egodist/join_goals``
  (geometry_msgs/PoseArray), ``/egodist/people_json`` (std_msgs/String).

Ids: track id 7 is body ``b00007`` and anonymous person ``p00007`` (REP 155: unique within the run,
starting with a letter). People without a track id (``--no-track``) appear only in the detections and
the JSON. Detections carry the frame's raw measurement; bodies, people and markers the smoothed one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from egodist.camera import CameraModel
from egodist.camera.extrinsics import CameraPose
from egodist.camera.frames import camera_to_floor, floor_to_camera
from egodist.camera.undistort import undistort_points
from egodist.pose.base import Pose
from egodist.results import PersonDistance

Message = tuple[str, str, Any]  # (topic, msgtype, message object)

# Skeleton2D's 18 points (OpenPose COCO order) from COCO-17 names; "neck" is the model's own or the
# shoulder midpoint.
OPENPOSE18 = ("nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
              "left_wrist", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee", "left_ankle",
              "left_eye", "right_eye", "left_ear", "right_ear")
ACROSS_RAY_SD_M = 0.05  # position SD across the viewing ray (keypoint noise and body width), metres
UNKNOWN_ANGLE_VAR = 1e6  # rad^2: the detections carry no orientation
BODY_DEPTH_M = 0.3  # the box's extent along the optical axis


def body_id(track_id: int) -> str:
    return f"b{track_id:05d}"


def person_id(track_id: int) -> str:
    return f"p{track_id:05d}"




@dataclass(frozen=True)
class PeopleFrame:
    """The frame People and join goals are given in: REP 103 on the floor (x forward, y left, z up),
    origin below the camera when its height is given, else at the camera; x along the optical axis's
    floor projection. ``name`` is its TF frame id (e.g. base_footprint)."""

    name: str
    camera_height_m: float | None = None
    pitch_deg: float = 0.0


def stamp_of(frame, default_frame_id: str) -> tuple[int, int, str]:
    """(sec, nanosec, frame_id) of a processed frame: a ROS image's own header where the source was a
    bag, else the source's clock (a video's media position, a capture time) with ``default_frame_id``."""
    hdr = frame.extra.get("ros_header") if frame.extra else None
    if hdr is not None:
        return int(hdr[0]), int(hdr[1]), str(hdr[2]) or default_frame_id
    t = frame.source_time_s
    if t is None or not math.isfinite(t):
        t = frame.timestamp_s
    ns = int(round(max(float(t), 0.0) * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000, default_frame_id


def quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (columns = the rotated frame's axes)."""
    m = np.asarray(r, dtype=float)
    t = m[0, 0] + m[1, 1] + m[2, 2]
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return x / n, y / n, z / n, w / n


def group_name(group, sec: int, ns: int) -> str:
    """hri_msgs/Group.group_id: "g<id>" from the stream's stable group id (the same group keeps its name
    across frames, docs/scene.md); a group without one (a single image) is named by its stamp and index."""
    gid = getattr(group, "group_id", None)
    return f"g{gid}" if gid is not None else f"g{sec}_{ns:09d}_{group.index}"


def body_rotation(yaw_floor_rad: float, pitch_deg: float) -> np.ndarray:
    """Rotation (columns: body x, y, z in the optical camera frame) of a body facing floor yaw
    ``yaw_floor_rad`` (REP 103, about the floor's z) with z up, seen by a camera pitched down by
    ``pitch_deg``."""
    fx = np.array([math.cos(yaw_floor_rad), math.sin(yaw_floor_rad), 0.0])
    fz = np.array([0.0, 0.0, 1.0])
    x = floor_to_camera(fx, None, pitch_deg)
    z = floor_to_camera(fz, None, pitch_deg)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def position_camera(camera: CameraModel, depth_m: float, xy: tuple[float, float]) -> np.ndarray | None:
    """The optical-frame point at depth ``depth_m`` seen at captured pixel ``xy`` (undistorted first): for
    the points other than the torso (the hips, the box's centre); the torso's is PersonDistance.torso_ray's."""
    u, v = undistort_points(np.array([xy], dtype=float), camera)[0]
    p = camera.back_project(depth_m, float(u), float(v))
    return None if p is None else np.array(p, dtype=float)


def position_covariance(p: np.ndarray, depth_sd_m: float | None, depth_m: float,
                        across_sd_m: float = ACROSS_RAY_SD_M) -> np.ndarray:
    """3x3 camera-frame position covariance: ``depth_sd_m`` (PersonDistance.depth_sd68_m, the one rule;
    scaled from depth to range by |p|/z) along the viewing ray through ``p``, ``across_sd_m`` across it.
    No depth spread at all (None) is an unknown one: the depth itself as its SD, not a made-up fraction."""
    r = p / np.linalg.norm(p)
    sd_depth = depth_m if depth_sd_m is None else depth_sd_m
    sd_along = sd_depth * float(np.linalg.norm(p)) / depth_m
    rr = np.outer(r, r)
    return sd_along ** 2 * rr + across_sd_m ** 2 * (np.eye(3) - rr)


def skeleton_points(pose: Pose | None, width: int, height: int) -> list[tuple[float, float, float]]:
    """18 (x, y, c) in OpenPose-COCO order, normalised to [0, 1] by the image size; (0, 0, 0) where absent."""
    out = []
    for name in OPENPOSE18:
        if pose is None:
            out.append((0.0, 0.0, 0.0))
            continue
        xy, c = pose.point(name)
        if name == "neck" and c <= 0:
            (ls, cl), (rs, cr) = pose.point("left_shoulder"), pose.point("right_shoulder")
            xy, c = (ls + rs) / 2, min(cl, cr)
        if c <= 0 or not np.isfinite(xy).all():
            out.append((0.0, 0.0, 0.0))
            continue
        out.append((min(max(float(xy[0]) / width, 0.0), 1.0), min(max(float(xy[1]) / height, 0.0), 1.0),
                    min(max(float(c), 0.0), 1.0)))
    return out


def _hip_pixel(p: PersonDistance) -> tuple[float, float] | None:
    if p.pose is not None:
        (lh, cl), (rh, cr) = p.pose.point("left_hip"), p.pose.point("right_hip")
        if cl > 0 and cr > 0 and np.isfinite(lh).all() and np.isfinite(rh).all():
            return float(lh[0] + rh[0]) / 2, float(lh[1] + rh[1]) / 2
    return p.torso_xy  # no hips seen: the torso point


@dataclass
class Converter:
    """Turns each processed frame into messages; remembers which bodies were published (their
    markers are deleted and their person matches withdrawn when they end) and the group markers."""

    typestore: Any
    people_frame: PeopleFrame | None = None
    camera_frame_id: str = "camera_optical_frame"
    _bodies: set[int] = field(default_factory=set)
    _groups: int = 0
    _tf_pose: CameraPose | None = None  # this frame's camera pose in the people frame, from TF

    def _t(self, name: str):
        return self.typestore.types[name]

    def header(self, sec: int, nanosec: int, frame_id: str):
        return self._t("std_msgs/msg/Header")(stamp=self._t("builtin_interfaces/msg/Time")(sec=sec, nanosec=nanosec),
                                             frame_id=frame_id)

    def _point(self, p):
        return self._t("geometry_msgs/msg/Point")(x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def _quat(self, q):
        return self._t("geometry_msgs/msg/Quaternion")(x=q[0], y=q[1], z=q[2], w=q[3])

    def _pose(self, p, q=(0.0, 0.0, 0.0, 1.0)):
        return self._t("geometry_msgs/msg/Pose")(position=self._point(p), orientation=self._quat(q))

    def frame(self, fr, camera: CameraModel, scene=None, stamp: tuple[int, int, str] | None = None,
              record: dict | None = None) -> list[Message]:
        """All messages of one processed frame (``fr``: a stream.process.FrameResult; ``scene``: its
        scene.build.Scene or None; ``record``: its JSON Lines record, default ``fr.record()``)."""
        sec, ns, fid = stamp if stamp is not None else stamp_of(fr.frame, self.camera_frame_id)
        T, hdr = self._t, self.header(sec, ns, fid)
        res = fr.result
        w, h = res.width or 1, res.height or 1
        pframe = self.people_frame
        pfid = pframe.name if pframe is not None else fid
        # The robot's TF placed the camera in the people frame: positions go there exactly (the camera's
        # offset and heading on the robot included), not by the floor model of height and pitch.
        pose = getattr(fr.frame, "camera_pose", None)
        self._tf_pose = pose if pframe is not None and pose is not None and pose.base_frame == pframe.name else None
        pitch = scene.pitch_deg if scene is not None else (pframe.pitch_deg if pframe else 0.0)
        out: list[Message] = []

        smoothed = fr.display_people()
        tracked: list[tuple[int, PersonDistance, np.ndarray]] = []  # (track id, smoothed person, torso point)
        for p, tid in zip(smoothed, fr.track_ids, strict=True):
            pc = p.position_camera()  # the smoothed depth along the estimator's torso ray
            if tid is not None and pc is not None:
                tracked.append((tid, p, pc))
        seen = {tid for tid, _, _ in tracked}
        ended = sorted(self._bodies - seen)
        new = sorted(seen - self._bodies)

        # ROS4HRI
        out.append(("/humans/bodies/tracked", "hri_msgs/msg/IdsList",
                    T("hri_msgs/msg/IdsList")(header=hdr, ids=[body_id(t) for t, _, _ in tracked])))
        match = T("hri_msgs/msg/IdsMatch")
        for tid, conf in [(t, 1.0) for t in new] + [(t, 0.0) for t in ended]:
            out.append(("/humans/candidate_matches", "hri_msgs/msg/IdsMatch",
                        match(id1=body_id(tid), id1_type=3, id2=person_id(tid), id2_type=1, confidence=conf)))
        yaws = {sp.id: sp.body_yaw_deg for sp in scene.people} if scene is not None else {}
        transforms = []
        for tid, p, pc in tracked:
            hip = _hip_pixel(p)
            origin = position_camera(camera, p.depth_m, hip) if hip is not None else None  # type: ignore[arg-type]
            origin = pc if origin is None else origin
            yaw = yaws.get(tid)
            if yaw is not None:
                rot = body_rotation(math.radians(yaw), pitch)
            else:  # no orientation: facing the camera (x along the floor projection of the ray back to it)
                fl = camera_to_floor(pc, None, pitch)
                rot = body_rotation(math.atan2(-fl[1], -fl[0]), pitch)
            tr = T("geometry_msgs/msg/Transform")(
                translation=T("geometry_msgs/msg/Vector3")(x=float(origin[0]), y=float(origin[1]), z=float(origin[2])),
                rotation=self._quat(quaternion(rot)))
            transforms.append(T("geometry_msgs/msg/TransformStamped")(header=hdr, child_frame_id=f"body_{body_id(tid)}",
                                                                       transform=tr))
            poi = T("hri_msgs/msg/NormalizedPointOfInterest2D")
            pts = [poi(x=x, y=y, c=c) for x, y, c in skeleton_points(p.pose, w, h)]
            out.append((f"/humans/bodies/{body_id(tid)}/skeleton2d", "hri_msgs/msg/Skeleton2D",
                        T("hri_msgs/msg/Skeleton2D")(header=hdr, skeleton=pts)))
        out.append(("/tf", "tf2_msgs/msg/TFMessage", T("tf2_msgs/msg/TFMessage")(transforms=transforms)))
        groups = scene.groups if scene is not None else []
        for g in groups:
            members = [person_id(m) for m in g.members if m >= 0]
            if len(members) < 2:  # members without a track id yet (a new track): no Group of fewer than two persons
                continue
            out.append(("/humans/interactions/groups", "hri_msgs/msg/Group",
                        T("hri_msgs/msg/Group")(header=hdr, group_id=group_name(g, sec, ns), members=members)))

        out.append(("/egodist/detections", "vision_msgs/msg/Detection3DArray", self._detections(fr, camera, hdr)))
        out.append(("/people", "people_msgs/msg/People", self._people(fr, tracked, hdr, pfid, pitch)))
        out.append(("/egodist/markers", "visualization_msgs/msg/MarkerArray",
                    self._markers(tracked, ended, groups, scene, hdr, pfid, pitch)))
        out.append(("/egodist/join_goals", "geometry_msgs/msg/PoseArray",
                    self._join_goals(groups, scene, hdr, pfid, pitch)))
        from egodist.output.writers import json_line

        out.append(("/egodist/people_json", "std_msgs/msg/String",
                    T("std_msgs/msg/String")(data=json_line(record if record is not None else fr.record()))))
        self._bodies = seen
        self._groups = len(groups)
        return out

    def finish(self, stamp: tuple[int, int, str]) -> list[Message]:
        """At the end of a run: every body's markers deleted and its person match withdrawn."""
        sec, ns, fid = stamp
        hdr = self.header(sec, ns, fid)
        out: list[Message] = [
            ("/humans/candidate_matches", "hri_msgs/msg/IdsMatch",
             self._t("hri_msgs/msg/IdsMatch")(id1=body_id(t), id1_type=3, id2=person_id(t), id2_type=1, confidence=0.0))
            for t in sorted(self._bodies)]
        pfid = self.people_frame.name if self.people_frame is not None else fid
        out.append(("/egodist/markers", "visualization_msgs/msg/MarkerArray",
                    self._markers([], sorted(self._bodies), [], None, hdr, pfid, 0.0)))
        self._bodies, self._groups = set(), 0
        return out

    # ----- per topic -----

    def _detections(self, fr, camera: CameraModel, hdr):
        T = self._t
        dets = []
        for p, tid in zip(fr.result.people, fr.track_ids, strict=True):
            pc = p.position_camera()
            if pc is None:
                continue
            cov = np.zeros((6, 6))
            cov[:3, :3] = position_covariance(pc, p.depth_sd68_m, p.depth_m)
            cov[3, 3] = cov[4, 4] = cov[5, 5] = UNKNOWN_ANGLE_VAR
            pwc = T("geometry_msgs/msg/PoseWithCovariance")(pose=self._pose(pc), covariance=cov.reshape(36))
            hyp = T("vision_msgs/msg/ObjectHypothesisWithPose")(
                hypothesis=T("vision_msgs/msg/ObjectHypothesis")(class_id="person", score=float(p.score)), pose=pwc)
            centre, size = pc, (0.5, 1.7, BODY_DEPTH_M)
            k = camera.intrinsics()
            if p.box is not None and k is not None:
                x1, y1, x2, y2 = p.box
                c2 = position_camera(camera, p.depth_m, ((x1 + x2) / 2, (y1 + y2) / 2))
                centre = c2 if c2 is not None else pc
                size = ((x2 - x1) * p.depth_m / k[0], (y2 - y1) * p.depth_m / k[1], BODY_DEPTH_M)
            bbox = T("vision_msgs/msg/BoundingBox3D")(
                center=self._pose(centre), size=T("geometry_msgs/msg/Vector3")(x=float(size[0]), y=float(size[1]),
                                                                                 z=float(size[2])))
            dets.append(T("vision_msgs/msg/Detection3D")(header=hdr, results=[hyp], bbox=bbox,
                                                         id=body_id(tid) if tid is not None else ""))
        return T("vision_msgs/msg/Detection3DArray")(header=hdr, detections=dets)

    def _to_people_frame(self, pc: np.ndarray, pitch: float, direction: bool = False) -> np.ndarray:
        pf = self.people_frame
        if pf is None:
            return pc
        if self._tf_pose is not None:
            return self._tf_pose.to_base(pc, direction=direction)
        return camera_to_floor(pc, None if direction else pf.camera_height_m, pitch)

    def _people(self, fr, tracked, hdr, pfid: str, pitch: float):
        T = self._t
        people = []
        hdr_p = self.header(hdr.stamp.sec, hdr.stamp.nanosec, pfid)
        for tid, p, pc in tracked:
            s = fr.smoothed.get(tid)
            vel_c = (pc / pc[2]) * s.rate_mps if s is not None and math.isfinite(s.rate_mps) else np.zeros(3)
            pos = self._to_people_frame(pc, pitch)
            vel = self._to_people_frame(vel_c, pitch, direction=True)
            lo, hi = p.interval68_m if p.interval68_m is not None else (math.nan, math.nan)
            people.append(T("people_msgs/msg/Person")(
                name=body_id(tid), position=self._point(pos), velocity=self._point(vel), reliability=float(p.score),
                tagnames=["person_id", "depth_m", "depth_lo68_m", "depth_hi68_m"],
                tags=[person_id(tid), f"{p.depth_m:.3f}", f"{lo:.3f}", f"{hi:.3f}"]))
        return T("people_msgs/msg/People")(header=hdr_p, people=people)

    def _floor_pose(self, scene, xy, facing: float, pitch: float):
        """A pose at the scene's floor point ``xy`` (on the floor when the camera height is known, else
        at the camera's height), yaw ``facing`` (REP 103), in the people frame, else the camera frame."""
        p = floor_to_camera(np.array([xy[0], xy[1], 0.0]), scene.camera_height_m, scene.pitch_deg)
        pf = self.people_frame
        if pf is not None:
            if self._tf_pose is not None:  # the scene's x is the optical axis' heading on the floor
                facing += self._tf_pose.yaw_rad
            return self._pose(self._to_people_frame(p, pitch),
                              (0.0, 0.0, math.sin(facing / 2), math.cos(facing / 2)))
        return self._pose(p, quaternion(body_rotation(facing, scene.pitch_deg)))

    def _markers(self, tracked, ended, groups, scene, hdr, pfid: str, pitch: float):
        T = self._t
        M = T("visualization_msgs/msg/Marker")
        colour = T("std_msgs/msg/ColorRGBA")
        vec = T("geometry_msgs/msg/Vector3")
        dur = T("builtin_interfaces/msg/Duration")(sec=0, nanosec=0)

        def marker(ns, mid, mtype, action, pose=None, scale=(1.0, 1.0, 1.0), rgba=(1.0, 1.0, 1.0, 1.0), text="",
                   header=hdr):
            return M(header=header, ns=ns, id=int(mid), type=mtype, action=action,
                     pose=pose if pose is not None else self._pose((0.0, 0.0, 0.0)),
                     scale=vec(x=scale[0], y=scale[1], z=scale[2]), color=colour(r=rgba[0], g=rgba[1], b=rgba[2],
                                                                                  a=rgba[3]),
                     lifetime=dur, frame_locked=False, points=[], colors=[], texture_resource="",
                     texture=T("sensor_msgs/msg/CompressedImage")(header=header, format="", data=np.zeros(0, np.uint8)),
                     uv_coordinates=[], text=text, mesh_resource="",
                     mesh_file=T("visualization_msgs/msg/MeshFile")(filename="", data=np.zeros(0, np.uint8)),
                     mesh_use_embedded_materials=False)

        out = []
        for tid, p, pc in tracked:
            out.append(marker("egodist/bodies", tid, M.CYLINDER, M.ADD, self._pose(pc), (0.4, 0.4, 1.7),
                              (0.2, 0.6, 1.0, 0.6)))  # in the optical frame: the cylinder's axis is along z
            lo, hi = p.interval68_m if p.interval68_m is not None else (p.depth_m, p.depth_m)
            label = self._pose(pc - np.array([0.0, 1.1, 0.0]))  # above the torso point (optical y is down)
            out.append(marker("egodist/labels", tid, M.TEXT_VIEW_FACING, M.ADD, label, (0.0, 0.0, 0.25),
                              text=f"{p.depth_m:.1f} m ({lo:.1f}\u2013{hi:.1f})"))
        for tid in ended:
            out.append(marker("egodist/bodies", tid, M.CYLINDER, M.DELETE))
            out.append(marker("egodist/labels", tid, M.TEXT_VIEW_FACING, M.DELETE))
        hdr_p = self.header(hdr.stamp.sec, hdr.stamp.nanosec, pfid)
        for g in groups:
            pose = self._floor_pose(scene, g.centre, 0.0, pitch)  # a flat disc: its axis is the floor's up
            out.append(marker("egodist/groups", g.index, M.CYLINDER, M.ADD, pose,
                              (2 * g.radius_m, 2 * g.radius_m, 0.02), (1.0, 0.6, 0.1, 0.4), header=hdr_p))
        for gi in range(len(groups), self._groups):
            out.append(marker("egodist/groups", gi, M.CYLINDER, M.DELETE, header=hdr_p))
        return T("visualization_msgs/msg/MarkerArray")(markers=out)

    def _join_goals(self, groups, scene, hdr, pfid: str, pitch: float):
        T = self._t
        poses = []
        for g in groups:
            if g.join_spot is None:
                continue
            facing = math.atan2(g.centre[1] - g.join_spot[1], g.centre[0] - g.join_spot[0])
            poses.append(self._floor_pose(scene, g.join_spot, facing, pitch))
        return T("geometry_msgs/msg/PoseArray")(header=self.header(hdr.stamp.sec, hdr.stamp.nanosec, pfid),
                                                poses=poses)
