"""One frame's people (distances from the core) -> the social scene: floor positions, orientations,
proxemic zones and conversational groups.

Frames: positions are reported in the camera's optical frame (x right, y down, z forward) and on
the floor in ROS REP 103 (x forward, y left, z up; origin below the camera when its height is
given, else at the camera). The robot stands at the floor origin looking along +x. The position
is the torso point's (shoulder midpoint or OpenPose Neck), whose depth the paper's cue measures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import egodist.scene.groups as G
from egodist.camera import CameraModel
from egodist.camera.frames import camera_to_floor
from egodist.distance.profiles import CameraSpec, camera_part, resolve_camera
from egodist.pose.undistort import undistort_pose
from egodist.results import ImageResult, PersonDistance, rounded
from egodist.scene.orientation import estimate_orientation
from egodist.scene.proxemics import hall_zone, pairwise_distances
from egodist.scene.temporal import GroupTracker, Hysteresis

SCHEMA = "egodist.scene/1"


@dataclass
class ScenePerson:
    """One person on the floor. ``id`` is the track id when given, else the person's index."""

    index: int
    id: int
    position_camera: tuple[float, float, float]
    position: tuple[float, float, float]  # REP 103 floor frame (z = torso height or relative height)
    distance_m: float  # on the floor, from the robot (floor origin)
    bearing_deg: float  # REP 103: + = left
    zone: str
    body_yaw_deg: float | None = None
    body_confidence: float | None = None
    body_sd_deg: float | None = None
    view: str | None = None
    head_yaw_deg: float | None = None
    head_confidence: float | None = None
    head_sd_deg: float | None = None
    position_sd: tuple[float, float] | None = None  # floor SD along the viewing ray, across it (m)
    group: int = -1
    group_id: int | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index, "id": self.id,
            "position_camera_m": _r(self.position_camera, 3), "position_m": _r(self.position, 3),
            "distance_m": _r(self.distance_m, 3), "bearing_deg": _r(self.bearing_deg, 2), "zone": self.zone,
            "body_yaw_deg": _r(self.body_yaw_deg, 1), "body_confidence": _r(self.body_confidence, 3),
            "body_sd_deg": _r(self.body_sd_deg, 1),
            "view": self.view, "head_yaw_deg": _r(self.head_yaw_deg, 1),
            "head_confidence": _r(self.head_confidence, 3), "head_sd_deg": _r(self.head_sd_deg, 1),
            "position_sd_m": None if self.position_sd is None else
            {"along_ray": _r(self.position_sd[0], 3), "across_ray": _r(self.position_sd[1], 3)},
            "group": self.group, "group_id": self.group_id,
        }


@dataclass
class ScenePair:
    a: int
    b: int
    distance_m: float
    zone: str

    def to_dict(self) -> dict[str, Any]:
        return {"a": self.a, "b": self.b, "distance_m": _r(self.distance_m, 3), "zone": self.zone}


@dataclass
class SceneGroup:
    """An F-formation: member ids, o-space centre and radius, and where the robot could join."""

    index: int
    members: list[int]
    centre: tuple[float, float]
    radius_m: float
    join_spot: tuple[float, float] | None = None
    join_gap_deg: float | None = None
    group_id: int | None = None  # stable across frames in `run --scene` (GroupTracker); = index for one image

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "group_id": self.group_id, "members": self.members,
                "centre_m": _r(self.centre, 3),
                "radius_m": _r(self.radius_m, 3), "join_spot_m": _r(self.join_spot, 3),
                "join_gap_deg": _r(self.join_gap_deg, 1)}


@dataclass
class Scene:
    """The social scene of one frame. ``skipped`` lists people without a distance and why."""

    people: list[ScenePerson] = field(default_factory=list)
    pairs: list[ScenePair] = field(default_factory=list)
    groups: list[SceneGroup] = field(default_factory=list)
    skipped: list[dict[str, Any]] = field(default_factory=list)
    camera_height_m: float | None = None
    pitch_deg: float = 0.0
    hfov_deg: float | None = None
    params: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "frame": "REP 103 floor: x forward, y left, z up; origin "
                     + ("on the floor below the camera" if self.camera_height_m is not None else "at the camera"),
            "camera_height_m": self.camera_height_m, "pitch_deg": self.pitch_deg,
            "hfov_deg": _r(self.hfov_deg, 2),
            "people": [p.to_dict() for p in self.people],
            "pairs": [p.to_dict() for p in self.pairs],
            "groups": [g.to_dict() for g in self.groups],
            "skipped": self.skipped,
            "params": self.params,
        }

    def person(self, pid: int) -> ScenePerson:
        return next(p for p in self.people if p.id == pid)


# Across the viewing ray a torso point is placed to about this many pixels (its bearing error).
TORSO_PX_SD = 3.0


class SceneGroups:
    """The group detector's state over a stream: GCFF (``GroupDetector``: the fixed metric setting
    by default, ``params=AdaptiveParams()`` for the scene-adaptive one, whose spacing estimate pools
    the recent frames) and, with ``tracked``, the temporal state giving stable group ids
    (egodist.scene.temporal). One per stream (``run --scene``); a fresh untracked one per image."""

    def __init__(self, tracked: bool = True, params: G.AdaptiveParams | G.FixedParams | None = None,
                 hysteresis: Hysteresis | None = None):
        self.detector = G.GroupDetector(params)
        self.tracker = GroupTracker(hysteresis) if tracked else None


def scene_from_people(
    people: list[PersonDistance],
    camera: CameraModel,
    *,
    camera_height_m: float | None = None,
    pitch_deg: float = 0.0,
    ids: list[int] | None = None,
    min_score: float = 0.2,
    stride: float | None = None,
    mdl: float | None = None,
    min_orientation_sd_deg: float = 10.0,
    groups: SceneGroups | None = None,
    timestamp_s: float = 0.0,
) -> Scene:
    """The per-frame entry point (streaming calls this with track ids): people of one frame,
    measured with ``camera`` (already at the frame's resolution, with intrinsics).

    Groups: the detector of ``groups`` (a stream's ``SceneGroups``, its tracker fed
    with ``timestamp_s`` and the ids; None: a fresh untracked one, this frame alone). ``stride`` and
    ``mdl`` (metres, m^2) override GCFF's parameters for this call."""
    if not camera.has_intrinsics:
        raise ValueError(f"camera '{camera.name}' has no intrinsics: positions need fx, fy, cx, cy "
                         "(give --fx or --hfov)")
    if ids is not None and len(ids) != len(people):
        raise ValueError(f"{len(ids)} ids for {len(people)} people")
    state = groups if groups is not None else SceneGroups(tracked=False)
    scene = Scene(camera_height_m=camera_height_m, pitch_deg=float(pitch_deg),
                  params={"groups": "GCFF (Setti et al. 2015), alpha-expansion with label costs, stride and MDL "
                                    "in metres, costs weighted by each person's orientation "
                                    "and position SDs" + ("; groups tracked over frames" if state.tracker else "")})
    if camera.image_size and camera.fx is not None:
        scene.hfov_deg = math.degrees(2 * math.atan2(camera.image_size[0] / 2, camera.fx))
    for k, p in enumerate(people):
        pid = ids[k] if ids is not None else p.index
        pc = p.position_camera()  # along the ray the estimator back-projected (PersonDistance.torso_ray)
        if pc is None:
            scene.skipped.append({"index": p.index, "id": pid, "reason": p.reason or "no distance"})
            continue
        fl = camera_to_floor(pc, camera_height_m, pitch_deg)
        dist = float(math.hypot(fl[0], fl[1]))  # from the floor origin = below the camera
        dist_cam = dist  # horizontal distance from the camera (same x, y in either origin)
        bearing = math.atan2(fl[1], fl[0])
        sp = ScenePerson(p.index, int(pid), tuple(pc.tolist()), tuple(fl.tolist()), dist,
                         math.degrees(bearing), hall_zone(dist))
        sp.position_sd = _position_sd(p, dist, camera)
        if p.pose is not None:
            seen = p.pose_undistorted if p.pose_undistorted is not None else undistort_pose(p.pose, camera)
            body, head = estimate_orientation(seen, camera, dist_cam, bearing,
                                              pitch_deg=pitch_deg, min_score=min_score)
            if body is not None:
                sp.body_yaw_deg, sp.body_confidence, sp.view = math.degrees(body.yaw), body.confidence, body.view
                sp.body_sd_deg = math.degrees(body.sd)
            if head is not None:
                sp.head_yaw_deg, sp.head_confidence = math.degrees(head.yaw), head.confidence
                sp.head_sd_deg = math.degrees(head.sd)
        scene.people.append(sp)

    xy = np.array([p.position[:2] for p in scene.people]).reshape(-1, 2)
    d = pairwise_distances(xy)
    for i in range(len(scene.people)):
        for j in range(i + 1, len(scene.people)):
            scene.pairs.append(ScenePair(scene.people[i].id, scene.people[j].id, float(d[i, j]), hall_zone(d[i, j])))

    # Groups among people with an orientation (body, else head), each weighted by its own SD
    # (floored: the skeleton model itself is no better than about 10 degrees).
    oriented: list[int] = []
    yaw: list[float] = []
    sd: list[float] = []
    for i, sp in enumerate(scene.people):
        if sp.body_yaw_deg is not None:
            y, s = sp.body_yaw_deg, sp.body_sd_deg
        elif sp.head_yaw_deg is not None:
            y, s = sp.head_yaw_deg, sp.head_sd_deg
        else:
            continue
        oriented.append(i)
        yaw.append(y)
        sd.append(max(s or 0.0, min_orientation_sd_deg))
    if len(oriented) >= 2:
        oxy = xy[oriented]
        th = np.radians(yaw)
        psd = np.array([scene.people[i].position_sd or (0.0, 0.0) for i in oriented])
        cov = G.ray_covariance(oxy, (0.0, 0.0), psd[:, 0], psd[:, 1])
        if stride is not None or mdl is not None:
            st = G.DEFAULT_STRIDE if stride is None else stride
            res = G.gcff(oxy, th, stride=st, mdl=G.DEFAULT_MDL if mdl is None else mdl,
                         orientation_sd=np.radians(sd), position_cov=cov)
            scene.params.update({"stride_m": st, "mdl_m2": G.DEFAULT_MDL if mdl is None else mdl})
        else:
            res = state.detector(oxy, th, orientation_sd=np.radians(sd), position_cov=cov)
            last = state.detector.last
            st = last["stride"]
            scene.params.update({"scale_m": _r(last["scale_m"]), "facing_share": _r(last["facing_share"]),
                                 "stride_m": _r(st), "mdl_m2": _r(last["mdl"]),
                                 "proposal_sd_m": _r(last["proposal_sd"])})
        ids_o = [scene.people[i].id for i in oriented]
        found = [[ids_o[i] for i in idx] for idx in res.members]
        if state.tracker is not None:
            # A track not yet confirmed (negative id, its first frame) has no history to hold and its
            # id will change: it is grouped over time once confirmed.
            tracked = state.tracker.update(timestamp_s, [i for i in ids_o if i >= 0],
                                           [[i for i in f if i >= 0] for f in found])
        else:
            tracked = dict(enumerate(found))
        where = {pid: k for k, pid in enumerate(ids_o)}
        for g, (gid, members) in enumerate(tracked.items()):
            idx = [where[pid] for pid in members]
            c, r = G.group_geometry(oxy[idx], th[idx], st)  # plain mean: unbiased for a symmetric group
            for i in idx:
                scene.people[oriented[i]].group = g
                scene.people[oriented[i]].group_id = gid
            spot, gap = G.join_spot(oxy[idx], c, r)
            scene.groups.append(SceneGroup(g, list(members), (float(c[0]), float(c[1])), r,
                                           (float(spot[0]), float(spot[1])), math.degrees(gap), group_id=gid))
    return scene


def _position_sd(p: PersonDistance, floor_dist: float, camera: CameraModel) -> tuple[float, float]:
    """A person's floor position SD along the viewing ray (the depth interval's, scaled from depth
    to floor distance) and across it (the torso point's bearing error, TORSO_PX_SD pixels)."""
    depth = p.depth_m or 0.0
    sd_depth = p.depth_sd68_m or 0.0
    along = sd_depth * floor_dist / depth if depth > 0 else 0.0
    across = TORSO_PX_SD / camera.fx * floor_dist if camera.fx else 0.0
    return float(along), float(across)


def build_scene(
    result: ImageResult,
    camera: CameraSpec = None,
    camera_height_m: float | None = None,
    pitch_deg: float = 0.0,
    **kwargs: Any,
) -> Scene:
    """The scene of one estimated image, with the camera the Estimator used (``result.camera``).

    ``camera`` overrides it (a name, profile, CameraModel or HfovCamera, scaled to the image's
    size). Keyword arguments go to ``scene_from_people`` (ids, min_score, stride, mdl,
    min_orientation_sd_deg)."""
    if camera is None:
        if result.camera is None:
            raise ValueError(f"{result.path}: the result has no camera (an error result?): give one")
        cam = result.camera
    else:
        spec = camera_part(resolve_camera(camera))
        if result.width and result.height:
            cam = spec.for_image(result.width, result.height)
        elif isinstance(spec, CameraModel):
            cam = spec
        else:
            raise ValueError(f"{result.path}: the result has no image size, so a field of view gives no camera")
    return scene_from_people(result.people, cam, camera_height_m=camera_height_m, pitch_deg=pitch_deg, **kwargs)


def _r(v: Any, nd: int = 3) -> Any:
    return rounded(v, nd)
