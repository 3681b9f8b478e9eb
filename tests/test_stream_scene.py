"""``egodist run --scene``: the social scene of every frame, people named by their track ids."""

import json

import streamkit as kit
from egodist.cli.main import main


def test_run_scene_uses_track_ids_and_smoothed_distances(tmp_path):
    n = 12
    a = kit.astronaut_bgr()
    frames = [kit.compose((640, 480), [(a, 0.45, 20 + 2 * i), (a, 0.45, 340 - 2 * i)]) for i in range(n)]
    video = tmp_path / "two.mp4"
    kit.write_video(video, frames, fps=10)
    out = tmp_path / "two.jsonl"
    assert main(["run", str(video), "--hfov", "60", "--scene", "--camera-height", "1.2", "--out", str(out),
                 "--quiet"]) == 0
    recs = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(recs) == n
    for r in recs[2:]:  # tracks are confirmed from their second frame
        scene = r["scene"]
        placed = {p["id"] for p in scene["people"]}
        assert placed == set(r["track_ids"]) and None not in r["track_ids"]
        by_id = {p["track_id"]: p for p in r["people"]}
        for sp in scene["people"]:
            # floor distance from the smoothed depth (the floor origin is below the camera)
            assert abs(sp["distance_m"] - by_id[sp["id"]]["smoothed"]["depth_m"]) < 0.3 * sp["distance_m"]
        assert len(scene["pairs"]) == 1


def test_run_scene_needs_intrinsics(tmp_path):
    video = tmp_path / "v.mp4"
    kit.write_video(video, [kit.compose((640, 480), [(kit.astronaut_bgr(), 0.45, 100)])] * 2, fps=10)
    assert main(["run", str(video), "--profile", str(_profile_without_fx(tmp_path)), "--scene", "--quiet",
                 "--out", str(tmp_path / "o.jsonl")]) == 2


def _profile_without_fx(tmp_path):
    from egodist.camera import CameraModel
    from egodist.distance.equation1 import Equation1
    from egodist.distance.profiles import Profile, save_profile

    path = tmp_path / "nofx.json"
    save_profile(Profile(CameraModel(image_size=(640, 480)), Equation1(k=100.0, image_size=(640, 480))), path)
    return path


def test_a_camera_for_another_aspect_ratio_is_a_clear_error(tmp_path, capsys):
    video = tmp_path / "wide.mp4"
    kit.write_video(video, [kit.compose((1280, 720), [(kit.astronaut_bgr(), 0.45, 100)])] * 2, fps=10)
    assert main(["run", str(video), "--camera", "xtion-pro", "--quiet", "--out", str(tmp_path / "o.jsonl")]) == 2
    assert "wide.mp4: camera 'xtion-pro' holds for 640x480 images" in capsys.readouterr().err


def test_run_scene_group_ids_are_stable_across_frames(tmp_path):
    import cv2
    import numpy as np

    # Two people standing still side by side, turned slightly towards each other (one mirrored).
    a = kit.astronaut_bgr()
    b = cv2.flip(a, 1)
    rng = np.random.default_rng(0)
    n = 12
    frames = [kit.compose((640, 480), [(a, 0.42, 120 + rng.integers(-1, 2)), (b, 0.42, 300 + rng.integers(-1, 2))])
              for _ in range(n)]
    video = tmp_path / "still.mp4"
    kit.write_video(video, frames, fps=10)
    out = tmp_path / "still.jsonl"
    assert main(["run", str(video), "--hfov", "60", "--scene", "--camera-height", "1.2", "--out", str(out),
                 "--quiet"]) == 0
    scenes = [json.loads(line)["scene"] for line in out.read_text().splitlines()]
    with_group = [k for k, s in enumerate(scenes) if s["groups"]]
    # A group appears after the join delay (0.3 s: the 4th frame at 10 fps, tracks confirmed on the
    # 2nd) and then holds, with one id, in every frame.
    assert with_group and with_group == list(range(with_group[0], n)) and with_group[0] <= 5
    ids = {g["group_id"] for k in with_group for g in scenes[k]["groups"]}
    assert len(ids) == 1
    for k in with_group:
        (g,) = scenes[k]["groups"]
        assert {p["id"] for p in scenes[k]["people"] if p["group_id"] == g["group_id"]} == set(g["members"])
        assert all(p["position_sd_m"]["along_ray"] > p["position_sd_m"]["across_ray"] > 0 for p in scenes[k]["people"])
