"""``egodist scene`` and ``egodist estimate --scene`` end to end.

The scene command reads OpenPose COCO-18 JSON written from synthetic skeletons (no model run);
one test runs the bundled MoveNet on the example photo through ``estimate --scene``."""

import json
import math
from pathlib import Path

import numpy as np

from egodist.camera import CameraModel
from egodist.cli.main import main
from egodist.distance.equation1 import Equation1
from egodist.distance.profiles import Profile, save_profile
from egodist.pose.base import KP
from egodist.testing.people import skeleton_pose

ROOT = Path(__file__).resolve().parents[1]
W, H, FX = 1280, 720, 600.0
CAM = CameraModel.from_intrinsics(FX, W, H)
# OpenPose COCO-18 index of each COCO-17 name (index 1 is the Neck).
COCO18 = {"nose": 0, "right_shoulder": 2, "right_elbow": 3, "right_wrist": 4, "left_shoulder": 5,
          "left_elbow": 6, "left_wrist": 7, "right_hip": 8, "right_knee": 9, "right_ankle": 10,
          "left_hip": 11, "left_knee": 12, "left_ankle": 13, "right_eye": 14, "left_eye": 15,
          "right_ear": 16, "left_ear": 17}


def openpose_json(poses) -> dict:
    people = []
    for p in poses:
        pts = np.zeros((18, 3))
        for name, j in COCO18.items():
            if p.scores[KP[name]] >= 0.2:
                pts[j] = [*p.keypoints[KP[name]], p.scores[KP[name]]]
        pts[1] = [*(p.keypoints[KP["left_shoulder"]] + p.keypoints[KP["right_shoulder"]]) / 2, 0.9]
        people.append({"pose_keypoints_2d": pts.ravel().tolist()})
    return {"version": 1.3, "people": people}


def test_scene_command_from_keypoints(tmp_path, capsys):
    kp = tmp_path / "kp"
    kp.mkdir()
    pair = [skeleton_pose(CAM, 3.0, -0.6, math.pi / 2), skeleton_pose(CAM, 3.0, 0.6, -math.pi / 2),
            skeleton_pose(CAM, 5.0, 2.5, 0.0)]
    (kp / "frame1_keypoints.json").write_text(json.dumps(openpose_json(pair)))
    (kp / "frame2_keypoints.json").write_text("{not json")
    out, plots = tmp_path / "scene.jsonl", tmp_path / "plots"
    rc = main(["scene", "--keypoints", str(kp), "--image-size", f"{W}x{H}", "--fx", str(FX),
               "--camera-height", "1.2", "--out", str(out), "--plot", str(plots)])
    err = capsys.readouterr().err
    assert rc == 1 and "frame2_keypoints.json" in err  # the bad file is named, the good one done
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(records) == 2
    good = next(r for r in records if r["error"] is None)
    sc = good["scene"]
    assert [g["members"] for g in sc["groups"]] == [[0, 1]]
    assert [p["zone"] for p in sc["people"]] == ["social", "social", "public"]
    assert sc["people"][2]["group"] == -1
    assert (plots / "frame1_scene.png").read_bytes()[:4] == b"\x89PNG"


def test_scene_command_needs_intrinsics_and_valid_height(tmp_path, capsys):
    assert main(["scene", "x.png", "--camera-height", "-1", "--fx", "500"]) == 2
    assert "camera-height" in capsys.readouterr().err
    assert main(["scene"]) == 2


def test_estimate_with_scene_on_real_photo(tmp_path):
    photo = ROOT / "examples" / "data" / "astronaut.jpg"
    out, ann = tmp_path / "p.jsonl", tmp_path / "ann"
    rc = main(["estimate", str(photo), "--hfov", "60", "--scene", "--camera-height", "1.3",
               "--out", str(out), "--annotate", str(ann), "--quiet"])
    assert rc == 0
    rec = json.loads(out.read_text().splitlines()[0])
    people = rec["scene"]["people"]
    assert len(people) == len([p for p in rec["people"] if p["depth_m"] is not None]) >= 1
    assert people[0]["distance_m"] > 0 and people[0]["view"] in {"front", "back", "left side", "right side"}
    assert (ann / "astronaut.png").exists() and (ann / "astronaut_scene.png").exists()


def test_estimate_without_scene_is_unchanged(tmp_path):
    photo = ROOT / "examples" / "data" / "astronaut.jpg"
    out = tmp_path / "p.jsonl"
    assert main(["estimate", str(photo), "--hfov", "60", "--out", str(out), "--quiet"]) == 0
    assert "scene" not in json.loads(out.read_text().splitlines()[0])


def test_scene_needs_a_camera_with_intrinsics(tmp_path, capsys):
    prof = tmp_path / "cam.json"
    save_profile(Profile(CameraModel(image_size=(640, 480), name="nofx"), Equation1(k=100.0, image_size=(640, 480))),
                 prof)
    assert main(["estimate", "x.png", "--profile", str(prof), "--scene"]) == 2
    assert "intrinsics" in capsys.readouterr().err
    assert main(["scene", "x.png", "--profile", str(prof)]) == 2
