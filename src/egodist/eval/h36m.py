"""Human3.6M frames as mmpose ships them: images/, people.csv (intrinsics), test_h36m_body3d.npz and
cameras_used.json (each camera's distortion).

The npz's ``S`` holds the 17 Human3.6M joints in camera coordinates (metres) plus a confidence;
joint order: 0 pelvis (root), 1-3 right hip/knee/ankle, 4-6 left hip/knee/ankle, 7 spine,
8 thorax, 9 neck/nose, 10 head, 11-13 left shoulder/elbow/wrist, 14-16 right shoulder/elbow/wrist.
The torso point is the thorax (between the shoulders, where the paper's Neck sits).

cameras_used.json (mmpose's cameras.pkl as JSON) holds, per "SUBJECT_CAMERA" (people.csv's
subject_or_seq and camera_or_split), Human3.6M's radial ``k`` = [k1, k2, k3] and tangential ``p`` =
[p1, p2]; OpenCV's plumb_bob order is k1 k2 p1 p2 k3. The images are the captured (distorted)
frames, k1 about -0.2 (barrel). Human3.6M's own projection (ProjectPointRadial.m) writes the
tangential term as x*(p1 y + p2 x) + p2 r^2, OpenCV's as 2 p1 x y + p2 (r^2 + 2 x^2): with
|p| < 3e-3 they differ by under 1 px at the image corners, and the radial terms are the same.
Without the file (or a camera missing from it) the frames have no distortion.

Each camera's ``R`` (row-major 3x3) also gives its pitch: its third row is the world's up (Human3.6M's
world z) in camera coordinates, which for a camera pitched down by theta is (0, -cos theta, -sin
theta), so theta = asin(-R[2][2]) (10.7-12.6 degrees down here; the roll, R[2][0], under 1.5 degrees).
Checked against the 3D joints: the ankles -> head axis in camera coordinates is within 1.5 degrees
of R's third row for the subject standing still (S1), 4-5 degrees for the greeting and walking ones.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from egodist.camera import CameraError, Distortion
from egodist.errors import DatasetError
from egodist.eval.base import GroundTruthImage, GroundTruthPerson, _need

ROOT, THORAX = 0, 8


def read_h36m(root: str | Path) -> list[GroundTruthImage]:
    root = Path(root)
    csv_path = _need(root / "people.csv")
    npz_path = _need(root / "test_h36m_body3d.npz")
    try:
        data = np.load(npz_path, allow_pickle=False)
        names = [Path(str(n)).name for n in data["imgname"]]
        joints = np.asarray(data["S"], dtype=float)
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(f"{npz_path}: cannot read imgname/S ({exc})") from None
    if joints.ndim != 3 or joints.shape[1:] != (17, 4):
        raise DatasetError(f"{npz_path}: S has shape {joints.shape}, expected (N, 17, 4)")
    by_name = {n: joints[i] for i, n in enumerate(names)}
    lenses = read_h36m_distortion(root / "cameras_used.json")
    pitches = read_h36m_pitch(root / "cameras_used.json")
    frames = []
    with csv_path.open(newline="") as fh:
        for n, row in enumerate(csv.DictReader(fh), 2):
            try:
                img = root / "images" / row["image"]
                fx, fy, cx, cy = (float(row[k]) for k in ("fx", "fy", "cx", "cy"))
                w, h = int(row["img_w"]), int(row["img_h"])
                root_xyz = (float(row["root_x_m"]), float(row["root_y_m"]), float(row["root_z_m"]))
            except (KeyError, ValueError) as exc:
                raise DatasetError(f"{csv_path}:{n}: bad or missing column ({exc})") from None
            s = by_name.get(row["image"])
            torso = (float(s[THORAX, 0]), float(s[THORAX, 1]), float(s[THORAX, 2])) if s is not None else root_xyz
            person = GroundTruthPerson(torso_xyz=torso, centre_xyz=root_xyz, box=None, category="person",
                                       extra={"torso_source": "thorax" if s is not None else "root",
                                              "joints": None if s is None else s[:, :3]})
            key = f"{row.get('subject_or_seq')}_{row.get('camera_or_split')}"
            frames.append(GroundTruthImage("h36m", img, w, h, fx, fy, cx, cy, [person], single_person=True,
                                           distortion=lenses.get(key), pitch_deg=pitches.get(key)))
    return frames


def _per_camera(path: Path, read, what: str) -> dict:
    """"SUBJECT_CAMERA" -> read(camera's entry) for each camera of cameras_used.json that has it
    (``read`` returns None for one without it); {} without the file; DatasetError naming ``what``."""
    if not path.exists():
        return {}
    try:
        cams = json.loads(path.read_text(encoding="utf-8"))
        out = {}
        for key, cam in cams.items():
            value = read(cam)
            if value is not None:
                out[str(key)] = value
        return out
    except (OSError, ValueError, KeyError, TypeError, AttributeError, CameraError) as exc:
        raise DatasetError(f"{path}: cannot read each camera's {what} ({type(exc).__name__}: {exc})") from None


def read_h36m_distortion(path: Path) -> dict[str, Distortion]:
    """"SUBJECT_CAMERA" -> plumb_bob distortion (k1 k2 p1 p2 k3) from cameras_used.json; {} without it."""
    def read(cam) -> Distortion:
        (k1, k2, k3), (p1, p2) = cam["k"], cam["p"]
        return Distortion("plumb_bob", (k1, k2, p1, p2, k3))

    return _per_camera(path, read, "k [k1, k2, k3] and p [p1, p2]")


def read_h36m_pitch(path: Path) -> dict[str, float]:
    """"SUBJECT_CAMERA" -> camera pitch below the horizon, degrees, from each camera's R in
    cameras_used.json; {} without the file, a camera without R left out."""
    def read(cam) -> float | None:
        if "R" not in cam:
            return None
        r = np.asarray(cam["R"], dtype=float).reshape(3, 3)
        return float(np.degrees(np.arcsin(np.clip(-r[2, 2], -1.0, 1.0))))

    return _per_camera(path, read, "R (3x3, row-major)")
