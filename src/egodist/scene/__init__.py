"""The social scene: floor positions, orientations, proxemic zones and F-formations (docs/scene.md).

    from egodist.scene import build_scene
    scene = build_scene(result, camera_height_m=1.2)   # result: an ImageResult (its camera is used)
    result.extra["scene"] = scene.to_dict()

Lower level, on arrays (positions N x 2 metres, orientations N radians, 0 along +x):
``egodist.scene.groups.GroupDetector`` (the scene-adaptive default), ``gcff``, ``detect_groups``,
``distance_groups``, ``join_spot``; over frames ``egodist.scene.temporal.GroupTracker``.
"""

from egodist.scene.build import Scene, SceneGroup, SceneGroups, ScenePair, ScenePerson, build_scene, scene_from_people
from egodist.scene.groups import GroupDetector, GroupResult, detect_groups, distance_groups, gcff, join_spot
from egodist.scene.proxemics import hall_zone
from egodist.scene.temporal import GroupTracker, Hysteresis

__all__ = [
    "Scene", "SceneGroup", "SceneGroups", "ScenePair", "ScenePerson", "build_scene", "scene_from_people",
    "GroupDetector", "GroupResult", "GroupTracker", "Hysteresis", "gcff", "detect_groups", "distance_groups",
    "join_spot", "hall_zone",
]
