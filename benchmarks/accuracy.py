#!/usr/bin/env python3
"""Accuracy of egodist against 3D ground truth on the real sets in shared/data.

For each pose backend (MoveNet, and YOLO11n-pose when its ONNX export exists), with and without
tiling, runs the pose model once per image and every distance method on the same poses:
  paper  - the paper's ear-torso cue, k = fx * L from the image's true intrinsics
  torso  - geometric baseline: a 0.48 m mid-shoulder to mid-hip segment
  fused  - egodist's fused estimator (all segments, robust, with intervals)
Matching: a detection <-> a ground-truth person by 2D box IoU >= 0.3 (KITTI, nuScenes), the
most confident detection for single-person sets (Human3.6M). Ground truth: depth z of the torso
(KITTI/nuScenes neck = 0.82 of the height; H3.6M thorax joint), the point every method's depth is
for; the range column compares the reported range (of the torso point) with the torso's range
(gt_torso_range_m; gt_range_m keeps the 3D box centre's / pelvis', as before).
Camera pitch: Human3.6M's cameras look down 10.7-12.6 degrees (their R); --pitch truth (default)
gives it to the estimator, --pitch off does not; the section "with and without the camera pitch"
gives both on the same poses. KITTI and nuScenes give no camera rotation here (None: unknown).
Posture: the section "by posture" splits the fused method's people by the posture it read.
Lens distortion: the cameras carry the sets' distortion (Human3.6M's k1 ~ -0.2; KITTI and nuScenes
images are rectified), so the keypoints are undistorted before measuring (--undistort off: not);
the section "with and without undistortion" gives both on the same poses for every set that has any.

    python benchmarks/accuracy.py                      # ../shared/data, out/bench-accuracy
    python benchmarks/accuracy.py --backend movenet --tiles off --data DIR --out DIR
    python benchmarks/accuracy.py --undistort off      # the main tables without undistortion
    python benchmarks/accuracy.py --camera files       # cameras given as OpenCV calibration files (--intrinsics)
    python benchmarks/accuracy.py --camera fx          # cameras given as --fx alone
    python benchmarks/accuracy.py --pitch off          # the main tables without the cameras' pitch
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import platform
import sys
import time
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from egodist.estimator import people_from_poses  # noqa: E402
from egodist.eval import READERS, DatasetError, box_iou, data_root  # noqa: E402
from egodist.eval.calibration_metrics import LEVELS, count_range, pit_histogram, pit_of_interval, reliability  # noqa: E402
from egodist.eval.error_metrics import binned_curve, signed_error  # noqa: E402
from egodist.safe_output import atomic_write_bytes, atomic_write_text  # noqa: E402
from egodist.sources.images import ImageError, read_image  # noqa: E402

METHODS = ("paper", "torso", "fused")
BUCKETS = ((0, 7), (7, 15), (15, 30), (30, math.inf))
IOU_MIN = 0.3


def make_backend(name: str, input_size: int | None, tiles: str, tile_px: int = 384):
    from egodist.pose.tiles import Tiled

    if name == "movenet":
        from egodist.pose.movenet import DEFAULT_INPUT_SIZE, MoveNet

        base = MoveNet(input_size=input_size or DEFAULT_INPUT_SIZE, num_threads=2)
    elif name == "yolo":
        from egodist.pose.yolo import DEFAULT_INPUT_SIZE, YoloPose, default_onnx_path

        if not default_onnx_path().exists():
            return None, f"yolo skipped: no ONNX export at {default_onnx_path()} (run 'egodist models export-yolo')"
        base = YoloPose(input_size=input_size or DEFAULT_INPUT_SIZE, num_threads=2)
    else:
        return None, f"unknown backend {name!r}"
    if tiles == "off":
        return base, None
    return Tiled(base, mode=tiles, tile_px=tile_px), None  # same tiles for both backends


def match(frame, poses):
    """[(gt person, pose or None)] for one frame."""
    if frame.single_person:
        best = max(poses, key=lambda p: p.score, default=None)
        return [(frame.people[0], best)]
    pairs = sorted(((box_iou(p.box, g.box), gi, pi) for gi, g in enumerate(frame.people)
                    for pi, p in enumerate(poses)), reverse=True)
    used_g, used_p, out = set(), set(), {}
    for iou, gi, pi in pairs:
        if iou < IOU_MIN:
            break
        if gi in used_g or pi in used_p:
            continue
        used_g.add(gi), used_p.add(pi)
        out[gi] = poses[pi]
    return [(g, out.get(gi)) for gi, g in enumerate(frame.people)]


def estimates(pose, cam):
    """Every method's estimate of one pose with one camera (JSON-ready)."""
    out = {}
    for m in METHODS:
        p = people_from_poses([pose], cam, method=m)[0]
        out[m] = {"depth_m": p.depth_m, "range_m": p.range_m, "i68": p.interval68_m, "i95": p.interval95_m,
                  "reason": p.reason}
        if m == "fused":
            out[m]["cues"] = p.cues
            out[m]["posture"] = p.posture
    return out


# Keypoint-noise scales the leave-one-dataset-out choice picks from (egodist.distance.fused.NOISE_SCALE,
# egodist.distance.paper.PAPER_NOISE_SCALE).
NOISE_SCALES = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)


def scaled_fusions(pose, cam):
    """Per method (fused, paper), the estimate of one pose at each candidate keypoint-noise scale."""
    from egodist.distance.fused import fuse
    from egodist.distance.paper import paper_distance
    from egodist.pose.undistort import undistort_pose

    seen = undistort_pose(pose, cam)
    out: dict = {"fused": {}, "paper": {}}
    for scale in NOISE_SCALES:
        f, _ = fuse(seen, cam, noise_scale=scale)
        out["fused"][str(scale)] = None if f is None else {"i68": f.interval68, "i95": f.interval95}
        p = paper_distance(seen, cam, noise_scale=scale)
        out["paper"][str(scale)] = None if p.depth_m is None else {"i68": p.interval68_m, "i95": p.interval95_m}
    return out


# Leg allowances (egodist.distance.priors.LEG_ALLOWANCE_LOG) the leave-one-dataset-out table scores.
LEG_ALLOWANCES = tuple(round(0.02 * i, 2) for i in range(9))


def family(dataset: str) -> str:
    """The dataset a folder belongs to, for leave-one-dataset-out: kitti-people and kitti-more are both
    KITTI (one car, one city, one labelling), so they are held out together."""
    return "kitti" if dataset.startswith("kitti") else dataset


# Fold priors (egodist.distance.fused.FOLD_P) the fold table scores.
FOLD_PRIORS = (0.0, 0.05, 0.1, 0.15, 0.2)


def fused_over(pose, cam, parameter: str, values) -> dict:
    """The fused depth and intervals of one pose at each candidate value of one of ``fuse``'s parameters
    (leg_allowance, fold_p), JSON-ready."""
    from egodist.distance.fused import fuse
    from egodist.pose.undistort import undistort_pose

    seen = undistort_pose(pose, cam)
    out = {}
    for v in values:
        f, _ = fuse(seen, cam, **{parameter: v})
        out[str(v)] = None if f is None else {"depth_m": f.depth_m, "i68": f.interval68, "i95": f.interval95}
    return out


def _synthetic_draws(n, seed):
    """{population: [(pose, camera, true depth)]}: n real ANSUR II people standing as people do
    (tests/test_population.py's draw: 2-10 m, yaw +-60, pitch 0-20 given, the assumed keypoint noise), n
    walking (tests/postures.py's gait cycle at a random phase, in any direction: yaw +-180) and n riding a
    bicycle (tests/postures.py, in any direction: a posture the estimator reads as standing, mostly); None
    when the ANSUR II data or the test helpers are absent."""
    import dataclasses

    sys.path.insert(0, str(ROOT / "tests"))
    try:
        from postures import POSTURE_MAKERS, pitched, riding_at_random, walking_at_random
        from skeletons import ansur_people, place, project, torso_depth
    except Exception:  # noqa: BLE001 - the data or the helpers absent: no check
        return None
    from egodist.camera import CameraModel
    from egodist.distance.cues import keypoint_sd_px
    from egodist.pose.base import Pose

    if not (data_root() / "anthropometry" / "ANSUR_II_MALE_Public.csv").exists():
        return None
    # A 1280 px square frame, the principal point at its centre: it holds the whole body of nearly every
    # person drawn (a keypoint the frame cuts off is not seen: egodist.distance.fused.at_frame_edge), with
    # the pixel floor of the keypoint noise of a 1280 px image.
    cam0 = CameraModel(fx=1000.0, fy=1000.0, cx=639.5, cy=639.5, image_size=(1280, 1280))
    out = {}
    for population, make, yaw in (("standing", POSTURE_MAKERS["standing"], 60), ("walking", walking_at_random, 180),
                                  ("riding", riding_at_random, 180)):
        rng = np.random.default_rng(seed)
        draws = []
        for body in ansur_people(rng, n):
            z, pitch = rng.uniform(2, 10), rng.uniform(0, 20)
            pts = pitched(place(make(rng, body), rng.uniform(-0.3, 0.3) * z, z, rng.uniform(-yaw, yaw)), pitch)
            sd = keypoint_sd_px(float(pts[:, 2].mean()), 1000.0, cam0.image_size)
            xy = project(pts, cy=cam0.cy) + rng.normal(0, 1, (17, 2)) * sd[:, None]
            draws.append((Pose(xy, np.full(17, 0.9), None, 0.9), dataclasses.replace(cam0, pitch_deg=pitch),
                          torso_depth(pts)))
        out[population] = draws
    return out


def _synthetic_figures(draws, **fuse_args) -> dict:
    """Coverage of both intervals, the 95% interval's misses (near, far) and the bias of the depth."""
    from egodist.distance.fused import fuse

    hits, errs, near, far = [], [], 0, 0
    for pose, cam, zt in draws:
        f, _ = fuse(pose, cam, **fuse_args)
        if f is not None:
            hits.append((f.interval68[0] <= zt <= f.interval68[1], f.interval95[0] <= zt <= f.interval95[1]))
            near += zt < f.interval95[0]
            far += zt > f.interval95[1]
            errs.append(math.log(f.depth_m / zt))
    c68, c95 = np.mean(hits, axis=0)
    return {"n": len(hits), "cov68": float(c68), "cov95": float(c95), "bias": float(np.expm1(np.mean(errs))),
            "near": near, "far": far}


def synthetic_checks(n=600, seed=5):
    """The synthetic populations' figures at each leg allowance and at each fold prior, as
    {"leg": {population: {allowance: figures}}, "fold": {population: {prior: figures}}}; None without the data."""
    draws = _synthetic_draws(n, seed)
    if draws is None:
        return None
    return {"leg": {pop: {str(a): _synthetic_figures(d, leg_allowance=a) for a in LEG_ALLOWANCES}
                    for pop, d in draws.items() if pop != "riding"},
            "fold": {pop: {str(p): _synthetic_figures(d, fold_p=p) for p in FOLD_PRIORS} for pop, d in draws.items()}}


def fold_table(rows_by_config, synthetic):
    """Leave one dataset out for the fold prior: chosen on the other datasets' people (each of the intervals'
    four tails nearest its nominal share), scored on the held-out one beside none and the shipped one; and
    the synthetic populations at each prior: the shipped value is the smallest with which the riders' 95%
    interval holds 95% of them, if the standing and walking populations stay within 3 points of 68% / 95%."""
    from egodist.distance.fused import FOLD_P

    shipped = str(FOLD_P)
    lines = ["| config | held-out dataset | n | chosen on the others | cov68 at 0 / chosen / shipped | "
             "cov95 at 0 / chosen / shipped | 95% misses near / far at 0 / chosen / shipped |", "|" + "---|" * 7]
    for label, rows in rows_by_config.items():
        people = [(family(r["dataset"]), r["gt_depth_m"], r["by_fold"]) for r in rows if r.get("by_fold")]

        def intervals(sel, p):  # (intervals at prior p, true depth) of the people fused at p
            return [(e[p], g) for _, g, e in sel if e.get(p)]

        def figures(sel, p):
            got = intervals(sel, p)
            c68 = np.mean([i["i68"][0] <= g <= i["i68"][1] for i, g in got])
            c95 = np.mean([i["i95"][0] <= g <= i["i95"][1] for i, g in got])
            return c68, c95, sum(g < i["i95"][0] for i, g in got), sum(g > i["i95"][1] for i, g in got)

        def tails(sel, p):  # each of the four tails' share against its nominal 15.87% / 2.5%
            got = intervals(sel, p)
            share = [np.mean([g < i[k][0] for i, g in got]) for k in ("i68", "i95")] + \
                    [np.mean([g > i[k][1] for i, g in got]) for k in ("i68", "i95")]
            return sum(abs(v - t) for v, t in zip(share, (0.1587, 0.025, 0.1587, 0.025), strict=True))

        for held in sorted({f for f, *_ in people}):
            others = [p for p in people if p[0] != held]
            mine = [p for p in people if p[0] == held]
            if not others or not mine:
                continue
            best = min((str(p) for p in FOLD_PRIORS), key=lambda p, o=others: (tails(o, p), float(p)))
            fig = [figures(mine, p) for p in ("0.0", best, shipped)]
            lines.append(f"| {label} | {held} | {len(mine)} | {best} | "
                         + " / ".join(f"{100 * f[0]:.0f}%" for f in fig) + " | "
                         + " / ".join(f"{100 * f[1]:.0f}%" for f in fig) + " | "
                         + " / ".join(f"{f[2]}, {f[3]}" for f in fig) + " |")
    if synthetic:
        def ok(v):
            return abs(v["cov68"] - 0.683) <= 0.03 and abs(v["cov95"] - 0.95) <= 0.03

        lines += ["", "| fold prior | synthetic people standing / walking / riding | "
                  "cov68 standing / walking / riding | cov95 standing / walking / riding | "
                  "95% misses near, far: standing / walking / riding | standing and walking within 3 points | "
                  "riders' 95% holds 95% |", "|---|---|---|---|---|---|---|"]
        pops = [synthetic["fold"][k] for k in ("standing", "walking", "riding")]
        for p in pops[0]:
            v = [q[p] for q in pops]
            mark = " (shipped)" if p == shipped else ""
            lines.append(f"| {p}{mark} | {' / '.join(str(x['n']) for x in v)} | "
                         + " / ".join(f"{100 * x['cov68']:.1f}%" for x in v) + " | "
                         + " / ".join(f"{100 * x['cov95']:.1f}%" for x in v) + " | "
                         + " / ".join(f"{x['near']}, {x['far']}" for x in v) + " | "
                         f"{'yes' if ok(v[0]) and ok(v[1]) else 'no'} | {'yes' if v[2]['cov95'] >= 0.95 else 'no'} |")
    return "\n".join(lines)


def leg_lodo_table(rows_by_config, synthetic):
    """Leave one dataset out for the leg allowance: chosen on the other datasets' people (smallest median
    |log error| of the fused depth), scored on the held-out one beside no allowance and the shipped one;
    and the synthetic standing and walking populations' coverage and bias at each allowance (the bound that
    sets the shipped value: both within 3 points of 68% / 95% and 3% of bias)."""
    from egodist.distance.priors import LEG_ALLOWANCE_LOG

    shipped = str(LEG_ALLOWANCE_LOG)
    lines = ["| config | held-out dataset | n | chosen on the others | MARE at 0 / chosen / shipped | "
             "signed at 0 / chosen / shipped | cov68 / cov95 at shipped |", "|" + "---|" * 7]
    for label, rows in rows_by_config.items():
        people = [(family(r["dataset"]), r["gt_depth_m"], r["by_leg"]) for r in rows if r.get("by_leg")]
        fams = sorted({f for f, *_ in people})

        def err(sel, a):
            return [math.log(e[str(a)]["depth_m"] / g) for _, g, e in sel if e.get(str(a))]

        for held in fams:
            others = [p for p in people if p[0] != held]
            mine = [p for p in people if p[0] == held]
            if not others or not mine:
                continue
            best = min(LEG_ALLOWANCES, key=lambda a, o=others: float(np.median(np.abs(err(o, a)))))
            rel = [np.expm1(err(mine, a)) for a in (0.0, best, LEG_ALLOWANCE_LOG)]  # (estimate - truth) / truth
            cells = [" / ".join(f"{100 * np.abs(e).mean():.1f}%" for e in rel),
                     " / ".join(f"{100 * e.mean():+.1f}%" for e in rel)]
            cov = [np.mean([e[shipped][k][0] <= g <= e[shipped][k][1] for _, g, e in mine if e.get(shipped)])
                   for k in ("i68", "i95")]
            lines.append(f"| {label} | {held} | {len(mine)} | {best} | {cells[0]} | {cells[1]} | "
                         f"{100 * cov[0]:.0f}% / {100 * cov[1]:.0f}% |")
    if synthetic:
        def ok(v):
            return abs(v["cov68"] - 0.683) <= 0.03 and abs(v["cov95"] - 0.95) <= 0.03 and abs(v["bias"]) <= 0.03

        lines += ["", "| leg allowance | synthetic people standing / walking | cov68 standing / walking | "
                  "cov95 standing / walking | bias standing / walking | both within bounds |",
                  "|---|---|---|---|---|---|"]
        stand, walk = synthetic["leg"]["standing"], synthetic["leg"]["walking"]
        for a in stand:
            v, w = stand[a], walk[a]
            mark = " (shipped)" if a == shipped else ""
            lines.append(f"| {a}{mark} | {v['n']} / {w['n']} | {100 * v['cov68']:.1f}% / {100 * w['cov68']:.1f}% | "
                         f"{100 * v['cov95']:.1f}% / {100 * w['cov95']:.1f}% | "
                         f"{100 * v['bias']:+.1f}% / {100 * w['bias']:+.1f}% | {'yes' if ok(v) and ok(w) else 'no'} |")
    return "\n".join(lines)


def _coverage(people):
    n = len(people)
    return (sum(a for a, _ in people) / n, sum(b for _, b in people) / n) if n else (float("nan"), float("nan"))


def lodo_table(rows_by_config):
    """Leave one dataset out: the noise scale chosen on the other sets (68% and 95% coverage nearest
    nominal), and the held-out set's coverage with it, beside the default scale's."""
    lines = ["| config | method | held-out set | n | scale chosen on the others | coverage68 | coverage95 | "
             "coverage68 at 1.0 | coverage95 at 1.0 |", "|" + "---|" * 9]
    for (label, rows), method in itertools.product(rows_by_config.items(), ("fused", "paper")):
        people = {}
        for r in rows:
            for scale, e in ((r.get("by_noise_scale") or {}).get(method) or {}).items():
                if e is not None:
                    g = r["gt_depth_m"]
                    people.setdefault(scale, []).append((family(r["dataset"]), e["i68"][0] <= g <= e["i68"][1],
                                                         e["i95"][0] <= g <= e["i95"][1]))
        sets = sorted({d for v in people.values() for d, *_ in v})
        for held in [*sets, "(all)"]:
            def loss(scale, held=held, people=people):
                c68, c95 = _coverage([(a, b) for d, a, b in people[scale] if d != held])
                return abs(c68 - 0.683) + abs(c95 - 0.95) + 1e-3 * abs(float(scale) - 1.0)

            def test(sc, held=held, people=people):
                return [(a, b) for d, a, b in people[sc] if held == "(all)" or d == held]

            if not any(d != held for d, *_ in people.get("1.0", [])):
                continue
            best = min(people, key=loss)
            c68, c95 = _coverage(test(best))
            d68, d95 = _coverage(test("1.0"))
            pct = [fmt(100 * v, pct=True) for v in (c68, c95, d68, d95)]
            lines.append(f"| {label} | {method} | {held} | {len(test(best))} | {best} | " + " | ".join(pct) + " |")
    return "\n".join(lines)


def write_camera_file(frame, folder: Path) -> Path:
    """The frame's calibration as an OpenCV calibration file (cv2.FileStorage YAML, as OpenCV's
    calibration sample writes it): what a user hands to ``--intrinsics``."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{frame.dataset}_{Path(frame.name).stem}.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", int(frame.width))
    fs.write("image_height", int(frame.height))
    fs.write("camera_matrix", np.array([[frame.fx, 0, frame.cx], [0, frame.fy, frame.cy], [0, 0, 1]], float))
    d = frame.distortion.coeffs if frame.distortion is not None else (0.0, 0.0, 0.0, 0.0, 0.0)
    fs.write("distortion_coefficients", np.array(d, float).reshape(1, -1))
    fs.release()
    return path


def frame_camera(frame, mode: str, folder: Path):
    """The camera a user would give for this frame: ``truth`` (the reader's calibration), ``files``
    (that calibration written to a camera file and read back as --intrinsics does), ``fx`` (--fx only:
    the principal point at the centre, no distortion)."""
    if mode == "files":
        from egodist.camera.files import read_intrinsics

        return read_intrinsics(write_camera_file(frame, folder))
    if mode == "fx":
        from egodist.camera import CameraModel

        return CameraModel.from_intrinsics(frame.fx, frame.width, frame.height)
    return frame.camera()


def run_config(frames, backend, label, undistort=True, camera_mode="truth", camera_dir=Path("cameras"),
               pitch=True):
    """Rows of one configuration. A frame whose camera has distortion also gets the estimates of the
    other choice (with the distortion when ``undistort`` is off, without it when on) in
    row["other"], on the same poses; a frame whose set gives the camera's pitch gets those of the
    other pitch choice in row["pitch_other"]."""
    rows, t_pose = [], 0.0
    for frame in frames:
        try:
            img = read_image(frame.image_path)
        except ImageError as exc:
            print(f"accuracy: {exc}", file=sys.stderr)
            continue
        t0 = time.perf_counter()
        poses = backend(img)
        t_pose += time.perf_counter() - t0
        lens = frame_camera(frame, camera_mode, camera_dir)
        pitched = replace(lens, pitch_deg=frame.pitch_deg)  # None where the set gives no rotation
        level = replace(lens, pitch_deg=None)
        lens, pitch_alt = (pitched, level) if pitch else (level, pitched)
        bare = replace(lens, distortion=None)
        cam, other = (lens, bare) if undistort else (bare, lens)
        if not undistort:
            pitch_alt = replace(pitch_alt, distortion=None)
        for gt, pose in match(frame, poses):
            torso_range = float(np.linalg.norm(gt.torso_xyz))
            row = {"config": label, "dataset": frame.dataset, "image": frame.name, "category": gt.category,
                   "gt_depth_m": round(gt.depth_m, 3), "gt_range_m": round(gt.range_m, 3),
                   "gt_torso_range_m": round(torso_range, 3), "matched": pose is not None,
                   "gt_box_h_px": None if gt.box is None else round(gt.box[3] - gt.box[1], 1),
                   "undistorted": bool(undistort and frame.distortion is not None),
                   "pitch_deg": cam.pitch_deg}
            if pose is not None:
                row.update(estimates(pose, cam))
                row["by_noise_scale"] = scaled_fusions(pose, cam)
                row["by_leg"] = fused_over(pose, cam, "leg_allowance", LEG_ALLOWANCES)
                row["by_fold"] = fused_over(pose, cam, "fold_p", FOLD_PRIORS)
                if frame.distortion is not None:
                    row["other"] = {"undistorted": not row["undistorted"], **estimates(pose, other)}
                if frame.pitch_deg is not None:
                    row["pitch_other"] = {"pitch_deg": pitch_alt.pitch_deg, **estimates(pose, pitch_alt)}
            rows.append(row)
    return rows, t_pose / max(len(frames), 1)


def distortion_table(rows_by_config):
    """MARE (and ALE, bias) with and without undistortion, per set with distortion, same poses."""
    lines = ["| config | set | method | people | MARE undistorted | MARE as captured | ALE m undistorted | "
             "ALE m as captured | bias m undistorted | bias m as captured |", "|" + "---|" * 10]
    for label, rows in rows_by_config.items():
        for d in sorted({r["dataset"] for r in rows if "other" in r}):
            mine = [r for r in rows if r["dataset"] == d and "other" in r]
            with_u = [r if r["undistorted"] else {**r, **r["other"]} for r in mine]
            without = [{**r, **r["other"]} if r["undistorted"] else r for r in mine]
            for m in METHODS:
                a, b = metrics(with_u, m), metrics(without, m)
                lines.append(f"| {label} | {d} | {m} | {a['n']}/{a['n_gt']} | {fmt(a.get('mare'), 1)}% | "
                             f"{fmt(b.get('mare'), 1)}% | {fmt(a.get('ale'), 3)} | {fmt(b.get('ale'), 3)} | "
                             f"{fmt(a.get('bias'), 3)} | {fmt(b.get('bias'), 3)} |")
    return "\n".join(lines) if len(lines) > 2 else None


def cue_spread(rows):
    """Mean over people of the SD of the used cues' log-depths (how well the fused cues agree)."""
    sds = []
    for r in rows:
        logs = [math.log(c["depth_m"]) for c in r["fused"].get("cues", ()) if c.get("used") and c["depth_m"] > 0]
        if len(logs) >= 2:
            sds.append(float(np.std(logs, ddof=1)))
    return float(np.mean(sds)) if sds else None


def signed_rel(rows, method):
    """Mean signed relative error (%) of ``method`` over rows with an estimate."""
    e = [(r[method]["depth_m"] - r["gt_depth_m"]) / r["gt_depth_m"] for r in rows
         if r["matched"] and r[method]["depth_m"] is not None]
    return float(np.mean(e) * 100) if e else None


def pitch_table(rows_by_config):
    """The fused method with the cameras' pitch and without (level), same poses, per set that gives it."""
    lines = ["| config | set | people | pitch (deg) | MARE with pitch | MARE level | signed error with pitch | "
             "signed error level | cov68 with / level | cov95 with / level | cue spread with / level (log-SD) |",
             "|" + "---|" * 11]
    for label, rows in rows_by_config.items():
        for d in sorted({r["dataset"] for r in rows if "pitch_other" in r}):
            mine = [r for r in rows if r["dataset"] == d and "pitch_other" in r]
            on = [r if r["pitch_deg"] is not None else {**r, **r["pitch_other"]} for r in mine]
            off = [{**r, **r["pitch_other"]} if r["pitch_deg"] is not None else r for r in mine]
            a, b = metrics(on, "fused"), metrics(off, "fused")
            deg = sorted(r["pitch_deg"] for r in on)
            lines.append(f"| {label} | {d} | {a['n']}/{a['n_gt']} | {deg[0]:.1f}-{deg[-1]:.1f} | "
                         f"{fmt(a.get('mare'), 1)}% | {fmt(b.get('mare'), 1)}% | {fmt(signed_rel(on, 'fused'), 1)}% | "
                         f"{fmt(signed_rel(off, 'fused'), 1)}% | {fmt(a.get('cov68'), pct=True)} / "
                         f"{fmt(b.get('cov68'), pct=True)} | {fmt(a.get('cov95'), pct=True)} / "
                         f"{fmt(b.get('cov95'), pct=True)} | {fmt(cue_spread(on), 3)} / {fmt(cue_spread(off), 3)} |")
            for r_on, r_off in zip(on, off):
                if r_on["matched"] and r_on["fused"]["depth_m"] and r_off["fused"]["depth_m"]:
                    g = r_on["gt_depth_m"]
                    lines.append(f"| | {r_on['image']} | 1 | {r_on['pitch_deg']:.1f} | "
                                 f"{100 * (r_on['fused']['depth_m'] - g) / g:+.1f}% | "
                                 f"{100 * (r_off['fused']['depth_m'] - g) / g:+.1f}% | | | | | |")
    return "\n".join(lines) if len(lines) > 2 else None


def posture_table(rows_by_config):
    """Per config and posture the fused method read: n, MARE and coverage of fused and paper."""
    from egodist.distance.posture import POSTURES

    lines = ["| config | posture | people | fused MARE | fused signed error | fused cov68 | fused cov95 | "
             "paper MARE | paper cov68 | paper cov95 | who |", "|" + "---|" * 11]
    for label, rows in rows_by_config.items():
        est = [r for r in rows if r["matched"] and r["fused"]["depth_m"] is not None]
        for posture in POSTURES:
            mine = [r for r in est if (r["fused"].get("posture") or "unknown") == posture]
            if not mine:
                continue
            f, p = metrics(mine, "fused"), metrics(mine, "paper")
            who = ", ".join(f"{r['dataset']}:{Path(r['image']).stem[:24]}" for r in mine) if len(mine) <= 3 else ""
            lines.append(f"| {label} | {posture} | {f['n']} | {fmt(f.get('mare'), 1)}% | "
                         f"{fmt(signed_rel(mine, 'fused'), 1)}% | {fmt(f.get('cov68'), pct=True)} | "
                         f"{fmt(f.get('cov95'), pct=True)} | {fmt(p.get('mare'), 1)}% | "
                         f"{fmt(p.get('cov68'), pct=True)} | "
                         f"{fmt(p.get('cov95'), pct=True)} | {who} |")
    return "\n".join(lines)


HEIGHT_BINS = (0, 40, 80, 160, math.inf)  # the person's 2D box height in pixels (recall by size)


def _sets(rows):
    return [(d, [r for r in rows if r["dataset"] == d]) for d in sorted({r["dataset"] for r in rows})] + \
        [("**pooled**", rows)]


def per_set_table(rows_by_config, methods=("fused", "paper")):
    """Issue 22's table: per set and pooled, people found (recall, and by box height), MARE, the signed
    mean error with its bootstrap 95% CI, ALE, and each interval's coverage with the central binomial
    range a calibrated interval holds on that many people in 95% of samples; the 95% interval's
    misses split by side (near: the truth nearer than the interval)."""
    hb = " | ".join(f"recall {lo:g}-{hi:g} px" for lo, hi in zip(HEIGHT_BINS[:-1], HEIGHT_BINS[1:]))
    lines = [f"| config | set | method | found | {hb} | MARE | signed mean [95% CI] | ALE m | cov68 (calibrated) | "
             "cov95 (calibrated) | 95% misses near / far |", "|" + "---|" * (11 + len(HEIGHT_BINS) - 2)]
    for label, rows in rows_by_config.items():
        for name, sel in _sets(rows):
            by_h = []
            for lo, hi in zip(HEIGHT_BINS[:-1], HEIGHT_BINS[1:]):
                b = [r for r in sel if r.get("gt_box_h_px") is not None and lo <= r["gt_box_h_px"] < hi]
                by_h.append(f"{sum(r['matched'] for r in b)}/{len(b)}" if b else "-")
            for m in methods:
                est = [r for r in sel if r["matched"] and r[m]["depth_m"] is not None]
                n = len(est)
                if not n:
                    lines.append(f"| {label} | {name} | {m} | 0/{len(sel)} | " + " | ".join(by_h)
                                 + " | - | - | - | - | - | - |")
                    continue
                se = signed_error([r[m]["depth_m"] for r in est], [r["gt_depth_m"] for r in est])
                summary = metrics(sel, m)
                mare, ale = summary["mare"], summary["ale"]
                cov = []
                for key, level in (("i68", 0.68), ("i95", 0.95)):
                    iv = [(r[m][key], r["gt_depth_m"]) for r in est if r[m][key]]
                    k = sum(lo <= g <= hi for (lo, hi), g in iv)
                    lo_k, hi_k = count_range(len(iv), level)
                    flag = "" if lo_k <= k <= hi_k else " **out**"
                    cov.append(f"{100 * k / max(len(iv), 1):.0f}% {k}/{len(iv)} ({lo_k}-{hi_k}){flag}")
                near = sum(1 for r in est if r[m]["i95"] and r["gt_depth_m"] < r[m]["i95"][0])
                far = sum(1 for r in est if r[m]["i95"] and r["gt_depth_m"] > r[m]["i95"][1])
                ci = f"[{100 * se.ci95[0]:+.1f}, {100 * se.ci95[1]:+.1f}]{' *' if se.significant else ''}"
                lines.append(f"| {label} | {name} | {m} | {n}/{len(sel)} | " + " | ".join(by_h) +
                             f" | {mare:.1f}% | {100 * se.mean:+.1f}% {ci} | {ale:.2f} | {cov[0]} | {cov[1]} | "
                             f"{near} / {far} |")
    return "\n".join(lines)


CUE_HEIGHT_EDGES = (0, 60, 100, 160, 1e9)
CUE_ORDER = ("ear_torso", "shoulder_hip", "hip_knee", "knee_ankle", "ear_ankle")  # head and torso, then legs


def _median_cell(b) -> str:
    """A CurveBin as its table cell: median [95% CI] n."""
    return "-" if b is None else f"{b.median:+.3f} [{b.ci95[0]:+.3f}, {b.ci95[1]:+.3f}] n {b.n}"


def cue_curve_table(rows_by_config):
    """Per cue of the fused method: the median signed log error (log(cue depth / true depth), > 0 reads
    far) by the person's box height in pixels, with its bootstrap CI; every matched person, the cue
    used or not. The sets without 2D boxes (Human3.6M) are their own row."""
    lines = ["| config | cue | set | " + " | ".join(f"{lo:g}-{hi:g} px" if hi < 1e9 else f">= {lo:g} px"
                                               for lo, hi in zip(CUE_HEIGHT_EDGES[:-1], CUE_HEIGHT_EDGES[1:]))
             + " |", "|" + "---|" * (3 + len(CUE_HEIGHT_EDGES) - 1)]
    for label, rows in rows_by_config.items():
        est = [r for r in rows if r["matched"] and r["fused"]["depth_m"] is not None]
        names = sorted({c["cue"] for r in est for c in r["fused"].get("cues", ())})
        for cue in names:
            for boxed in (True, False):
                pts = [(r["gt_box_h_px"] if boxed else 500.0, math.log(c["depth_m"] / r["gt_depth_m"]))
                       for r in est if (r.get("gt_box_h_px") is not None) == boxed
                       for c in r["fused"].get("cues", ()) if c["cue"] == cue and c["depth_m"] > 0]
                if not pts:
                    continue
                bins = {(b.lo, b.hi): b for b in binned_curve([p[0] for p in pts], [p[1] for p in pts],
                                                              CUE_HEIGHT_EDGES)}
                cells = []
                for lo, hi in zip(CUE_HEIGHT_EDGES[:-1], CUE_HEIGHT_EDGES[1:]):
                    b = bins.get((float(lo), float(hi)))
                    cells.append(_median_cell(b))
                set_name = "boxed (KITTI, nuScenes)" if boxed else "no box (Human3.6M; one column)"
                lines.append(f"| {label} | {cue} | {set_name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cue_class_table(rows_by_config):
    """Per KITTI class and fused cue: the median signed log error over the class's people (as
    cue_curve_table, all sizes together), with its bootstrap CI: does a class read far in every cue, the
    torso's too, or only in its legs?"""
    lines = ["| config | KITTI class | " + " | ".join(CUE_ORDER) + " | fused |", "|" + "---|" * (len(CUE_ORDER) + 3)]
    for label, rows in rows_by_config.items():
        est = [r for r in rows if r["matched"] and r["dataset"].startswith("kitti")
               and r["fused"]["depth_m"] is not None]
        for cls in sorted({r["category"] for r in est}):
            mine = [r for r in est if r["category"] == cls]
            cells = []
            for cue in (*CUE_ORDER, "fused"):
                errs = ([math.log(r["fused"]["depth_m"] / r["gt_depth_m"]) for r in mine] if cue == "fused" else
                        [math.log(c["depth_m"] / r["gt_depth_m"]) for r in mine for c in r["fused"].get("cues", ())
                         if c["cue"] == cue and c["depth_m"] > 0])
                whole = binned_curve([1.0] * len(errs), errs, (0.0, math.inf))  # one bin: every size
                cells.append(_median_cell(whole[0] if whole else None))
            lines.append(f"| {label} | {cls} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def metrics(rows, method):
    """Metrics over rows that have an estimate of ``method``."""
    est = [r for r in rows if r["matched"] and r[method]["depth_m"] is not None]
    n_gt = len(rows)
    out = {"n_gt": n_gt, "n": len(est), "recall": (len(est) / n_gt) if n_gt else float("nan")}
    if not est:
        return out
    gt = np.array([r["gt_depth_m"] for r in est])
    pr = np.array([r[method]["depth_m"] for r in est])
    err = pr - gt
    ae = np.abs(err)
    out.update(ale=float(ae.mean()), mare=float((ae / gt).mean() * 100), bias=float(err.mean()),
               alp05=float((ae <= 0.5).mean() * 100), alp1=float((ae <= 1).mean() * 100),
               alp2=float((ae <= 2).mean() * 100))
    rng = [(r[method]["range_m"], r.get("gt_torso_range_m", r["gt_range_m"])) for r in est
           if r[method]["range_m"] is not None]
    if rng:
        out["range_ale"] = float(np.mean([abs(a - b) for a, b in rng]))
    for key, name in (("i68", "cov68"), ("i95", "cov95")):
        iv = [(r[method][key], r["gt_depth_m"]) for r in est if r[method][key]]
        if iv:
            out[name] = float(np.mean([lo <= g <= hi for (lo, hi), g in iv]) * 100)
    return out


def fmt(v, nd=2, pct=False):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.0f}%" if pct else f"{v:.{nd}f}"


def table(rows_by_config, timings):
    head = ("| config | set | method | people | recall | ALE m | MARE | bias m | ≤0.5 m | ≤1 m | ≤2 m | "
            "range ALE m | cov68 | cov95 |\n|" + "---|" * 14)
    lines = [head]
    for label, rows in rows_by_config.items():
        groups = [("all", rows)] + [(d, [r for r in rows if r["dataset"] == d])
                                    for d in sorted({r["dataset"] for r in rows})]
        groups += [(f"{lo:g}-{hi:g} m", [r for r in rows if lo <= r["gt_depth_m"] < hi]) for lo, hi in BUCKETS]
        for gname, grows in groups:
            if not grows:
                continue
            for m in METHODS:
                s = metrics(grows, m)
                lines.append(f"| {label} | {gname} | {m} | {s['n']}/{s['n_gt']} | {fmt(s['recall'] * 100, pct=True)} | "
                             f"{fmt(s.get('ale'))} | {fmt(s.get('mare'), pct=True)} | {fmt(s.get('bias'))} | "
                             f"{fmt(s.get('alp05'), pct=True)} | {fmt(s.get('alp1'), pct=True)} | "
                             f"{fmt(s.get('alp2'), pct=True)} | {fmt(s.get('range_ale'))} | "
                             f"{fmt(s.get('cov68'), pct=True)} | {fmt(s.get('cov95'), pct=True)} |")
    lines.append("")
    lines.append("| config | pose time per image (ms) | people matched |\n|---|---|---|")
    for label, rows in rows_by_config.items():
        lines.append(f"| {label} | {timings[label] * 1000:.0f} | {sum(r['matched'] for r in rows)}/{len(rows)} |")
    return "\n".join(lines)


def paired(rows):
    """Fused vs paper MARE on the people both estimated; fused MARE on h36m; coverage of fused 68%."""
    both = [r for r in rows if r["matched"] and r["paper"]["depth_m"] and r["fused"]["depth_m"]]
    if not both:
        return None
    rel = lambda r, m: abs(r[m]["depth_m"] - r["gt_depth_m"]) / r["gt_depth_m"]  # noqa: E731
    paper = float(np.mean([rel(r, "paper") for r in both]) * 100)
    fused = float(np.mean([rel(r, "fused") for r in both]) * 100)
    h = [rel(r, "fused") for r in rows if r["dataset"] == "h36m" and r["matched"] and r["fused"]["depth_m"]]
    f = metrics(rows, "fused")
    return {"n": len(both), "paper_mare": paper, "fused_mare": fused, "reduction": 100 * (1 - fused / paper),
            "h36m_fused_mare": float(np.mean(h) * 100) if h else None, "fused_cov68": f.get("cov68")}


def calibration_people(rows, method):
    """[(dataset, in 68%, in 95%, PIT)] of the matched people with an estimate and intervals of ``method``:
    the truth's PIT under the method's (two-piece) log-normal with its median and 68% interval."""
    out = []
    for r in rows:
        e = r.get(method) if r["matched"] else None
        if not e or e["depth_m"] is None or not e["i68"] or not e["i95"]:
            continue
        g = r["gt_depth_m"]
        out.append((r["dataset"], e["i68"][0] <= g <= e["i68"][1], e["i95"][0] <= g <= e["i95"][1],
                    pit_of_interval(g, e["depth_m"], e["i68"])))
    return out


def calibration_table(rows_by_config):
    """Per config, set and method: n, coverage of the reported 68% / 95% intervals, mean PIT; and pooled."""
    lines = ["| config | set | method | n | coverage68 | coverage95 | calibrated would hold (68% / 95%) | consistent | "
             "mean PIT | PITs |", "|" + "---|" * 10]
    for label, rows in rows_by_config.items():
        sets = sorted({r["dataset"] for r in rows})
        for gname in sets + ["pooled"]:
            for m in METHODS:
                people = [p for p in calibration_people(rows, m) if gname in ("pooled", p[0])]
                n = len(people)
                name = f"**{gname}**" if gname == "pooled" else gname
                if not n:
                    lines.append(f"| {label} | {name} | {m} | 0 | - | - | - | - | - | |")
                    continue
                k68, k95 = sum(p[1] for p in people), sum(p[2] for p in people)
                r68, r95 = count_range(n, 0.68), count_range(n, 0.95)
                ok = r68[0] <= k68 <= r68[1] and r95[0] <= k95 <= r95[1]
                pits = sorted(p[3] for p in people)
                lines.append(f"| {label} | {name} | {m} | {n} | {100 * k68 / n:.0f}% ({k68}/{n}) | "
                             f"{100 * k95 / n:.0f}% ({k95}/{n}) | {r68[0]}-{r68[1]} / {r95[0]}-{r95[1]} | "
                             f"{'yes' if ok else 'no'} | {np.mean(pits):.2f} | {' '.join(f'{u:.2f}' for u in pits)} |")
    return "\n".join(lines)


def plot_calibration(rows_by_config, path):
    """Reliability diagram (nominal central level vs observed coverage, pooled over sets, one line per
    method) and PIT histogram, one column per config."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(4.6 * len(rows_by_config), 8))
    FigureCanvasAgg(fig)  # its own canvas: no pyplot state
    axes = fig.subplots(2, len(rows_by_config), squeeze=False)
    nbins = 5
    for col, (label, rows) in enumerate(rows_by_config.items()):
        rel_ax, hist_ax = axes[0][col], axes[1][col]
        rel_ax.plot([0, 100], [0, 100], color="k", lw=0.8, ls="--", label="calibrated")
        pit_sets, names = [], []
        for m, mk in zip(METHODS, "osD"):
            pits = [p[3] for p in calibration_people(rows, m)]
            if not pits:
                continue
            curve = reliability(pits)
            rel_ax.plot([100 * p for p, _ in curve], [100 * c for _, c in curve], marker=mk, ms=4,
                        label=f"{m} (n = {len(pits)} people)")
            pit_sets.append(pits)
            names.append(f"{m} (n = {len(pits)})")
        if pit_sets:  # what a calibrated method's curve may do on this few people (binomial, 95%)
            n = max(len(p) for p in pit_sets)
            band = [count_range(n, p) for p in LEVELS]
            rel_ax.fill_between([100 * p for p in LEVELS], [100 * lo / n for lo, _ in band],
                                [100 * hi / n for _, hi in band], color="0.85", zorder=0,
                                label=f"calibrated, 95% of samples of {n}")
        rel_ax.set_xlim(0, 100), rel_ax.set_ylim(0, 102)
        rel_ax.set_xlabel("nominal central-interval level (%)")
        rel_ax.set_ylabel("observed coverage (% of people)")
        rel_ax.set_title(f"{label}: reliability, all sets", fontsize=9)
        rel_ax.legend(fontsize=7, loc="upper left")
        if pit_sets:
            width = 1 / nbins / (len(pit_sets) + 1)
            for k, (pits, name) in enumerate(zip(pit_sets, names)):
                counts = pit_histogram(pits, nbins)
                x = [(b + (k + 0.5) / (len(pit_sets) + 1)) / nbins for b in range(nbins)]
                hist_ax.bar(x, counts, width=width, label=name)
            expected = len(pit_sets[0]) / nbins
            hist_ax.axhline(expected, color="k", lw=0.8, ls="--", label=f"uniform ({expected:.1f} per bin)")
        hist_ax.set_xlim(0, 1)
        hist_ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        hist_ax.set_xlabel("PIT of the true depth (0: truth nearer than every draw)")
        hist_ax.set_ylabel("people")
        hist_ax.set_title(f"{label}: PIT histogram, {nbins} bins", fontsize=9)
        hist_ax.legend(fontsize=7)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def plot(rows_by_config, path):
    import matplotlib.ticker
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5 * len(rows_by_config), 4))
    FigureCanvasAgg(fig)  # its own canvas: no pyplot state, no backend switch
    axes = fig.subplots(1, len(rows_by_config), squeeze=False)
    for ax, (label, rows) in zip(axes[0], rows_by_config.items()):
        for m, mk in zip(METHODS, "osD"):
            pts = [(r["gt_depth_m"], 100 * (r[m]["depth_m"] - r["gt_depth_m"]) / r["gt_depth_m"])
                   for r in rows if r["matched"] and r[m]["depth_m"]]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, marker=mk, label=m, alpha=0.75)
        fused = [r for r in rows if r["matched"] and r["fused"]["depth_m"] and r["fused"]["i68"]]
        for r in fused:
            lo, hi = r["fused"]["i68"]
            g = r["gt_depth_m"]
            ax.plot([g, g], [100 * (lo - g) / g, 100 * (hi - g) / g], color="C2", alpha=0.4, lw=3)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_xticks([t for t in (4, 5, 7, 10, 15, 20, 30, 50) if t <= max(r["gt_depth_m"] for r in rows) * 1.3])
        ax.set_xlabel("true depth (m)")
        ax.set_ylabel("depth error (%)")
        ax.set_title(label)
        ax.legend(fontsize=8)
    fig.tight_layout()
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(path, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=data_root(),
                    help="folder laid out as shared/data (default $EGODIST_DATA or ../shared/data)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench-accuracy")
    ap.add_argument("--backend", default="movenet,yolo", help="comma list of movenet, yolo")
    ap.add_argument("--tiles", default="off,auto", help="comma list of off, auto, on (each a separate run)")
    ap.add_argument("--input-size", type=int, default=None, help="model input long side (default per backend)")
    ap.add_argument("--tile-px", type=int, default=384, help="tile side in image pixels (default 384)")
    ap.add_argument("--camera", choices=("truth", "files", "fx"), default="truth",
                    help="truth: each set's calibration (default); files: that calibration written to an OpenCV "
                         "camera file and read back as --intrinsics does; fx: only fx, as --fx gives it")
    ap.add_argument("--pitch", choices=("truth", "off"), default="truth",
                    help="truth: give the estimator each set's camera pitch where the set has it (Human3.6M's R; "
                         "default); off: none (a level camera assumed); the with/without section shows both")
    ap.add_argument("--undistort", choices=("on", "off"), default="on",
                    help="undistort the keypoints with the sets' lens distortion in the main tables (default on; "
                         "the with/without section shows both)")
    args = ap.parse_args(argv)

    if not args.data.is_dir():
        print(f"accuracy: no data folder at {args.data}; skipping (give --data DIR)")
        return 0
    frames = []
    for name, reader in READERS.items():
        d = args.data / name
        if not d.is_dir():
            print(f"accuracy: {d} absent; skipping that set")
            continue
        try:
            frames += reader(d)
        except DatasetError as exc:
            print(f"accuracy: {exc}; skipping that set", file=sys.stderr)
    if not frames:
        print("accuracy: no frames found; nothing to do")
        return 0

    rows_by_config, timings = {}, {}
    for bname in [b.strip() for b in args.backend.split(",") if b.strip()]:
        for tiles in [t.strip() for t in args.tiles.split(",") if t.strip()]:
            backend, msg = make_backend(bname, args.input_size, tiles, args.tile_px)
            if backend is None:
                print(f"accuracy: {msg}")
                break
            label = bname if tiles == "off" else f"{bname}+tiles({tiles}, {args.tile_px} px)"
            backend(read_image(frames[0].image_path))  # warm-up, not timed
            rows, t = run_config(frames, backend, label, undistort=args.undistort == "on", camera_mode=args.camera,
                                 camera_dir=args.out / "cameras", pitch=args.pitch == "truth")
            rows_by_config[label], timings[label] = rows, t
    if not rows_by_config:
        return 0

    args.out.mkdir(parents=True, exist_ok=True)
    md = table(rows_by_config, timings)
    summary = {label: paired(rows) for label, rows in rows_by_config.items()}
    synthetic = synthetic_checks()
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    machine = f"{platform.machine()}, {os.cpu_count()} CPU cores, {platform.python_version()}"
    lines = [f"# egodist accuracy benchmark\n\n{stamp}; {machine}; data {args.data}; "
             f"undistortion {args.undistort}; camera pitch {args.pitch}\n",
             "## Per set and pooled", "",
             "Found: people matched with an estimate / people in the set (recall), and by the 2D box's height. "
             "Signed mean: (estimate - truth) / truth averaged over people, with its percentile-bootstrap 95% CI "
             "(egodist.eval.error_metrics; * = the CI excludes 0). Coverage: share of people whose true depth lies "
             "in the interval, with the central binomial range a calibrated interval holds on that many people in "
             "95% of samples (**out** = outside it). Misses near / far: the truth nearer / farther than the 95% "
             "interval.", "", per_set_table(rows_by_config), "",
             "### KITTI by class (kitti-people and kitti-more together)", "",
             "Cyclists and people sitting are not standing, whatever the posture read from their keypoints.", "",
             per_set_table({label: [{**r, "dataset": f"kitti {r['category']}"} for r in rows
                                    if r["dataset"].startswith("kitti")]
                            for label, rows in rows_by_config.items()}), "",
             "## Per-cue error by the person's height in pixels (fused cues)", "",
             "Median of log(cue depth / true depth) over people (> 0: the cue reads far), with its bootstrap 95% CI "
             "and n; each cue's depth is its segment's prior length over its normalised image length, used in the "
             "fusion or not.", "", cue_curve_table(rows_by_config), "",
             "### Per-cue error by KITTI class (all sizes)", "",
             "The same median log error per class: a class whose torso cues read far as well as its legs is not "
             "told apart by refusing its legs (docs/accuracy.md, what is left of the far bias).", "",
             cue_class_table(rows_by_config), "", "## All tables", "", md, "",
             "## Fused vs paper on the same matched people", "",
             "| config | people | paper MARE | fused MARE | reduction | fused MARE h36m | fused cov68 |",
             "|---|---|---|---|---|---|---|"]
    for label, s in summary.items():
        if s:
            lines.append(f"| {label} | {s['n']} | {s['paper_mare']:.1f}% | {s['fused_mare']:.1f}% | "
                         f"{s['reduction']:.0f}% | "
                         f"{fmt(s['h36m_fused_mare'], 1)}% | {fmt(s['fused_cov68'], pct=True)} |")
    dist = distortion_table(rows_by_config)
    if dist:
        lines += ["", "## With and without undistortion (the sets with lens distortion, same poses)", "",
                  "Undistorted: keypoints undistorted with the camera's distortion before measuring; as captured: "
                  "the keypoints used as the pose model found them (the pinhole camera alone).", "", dist]
    pt = pitch_table(rows_by_config)
    if pt:
        lines += ["", "## With and without the camera pitch (the sets that give it, same poses)", "",
                  "With pitch: the fused cues measured in the level view (egodist.distance.pitch), every depth the "
                  "torso point's; level: the pitch unknown, as before. Signed error: mean (estimate - truth) / truth. "
                  "Cue spread: mean over people of the SD of the used cues' log-depths. Then each person's signed "
                  "error, with and level.", "", pt]
    lines += ["", "## By posture (the fused method's reading of each pose)", "",
              "Posture from the 2D keypoints (egodist.distance.posture): seated and crouching people have their "
              "standing height and foreshortened leg segments refused, bent torsos widened. Both methods on the "
              "same people.", "", posture_table(rows_by_config)]
    lines += ["", "## Are the intervals calibrated?", "",
              "Per matched person: is the true depth inside the reported 68% / 95% interval, and its PIT under "
              "the method's log-normal (median depth_m, log-SD from the 68% interval, each side its own: "
              "uniform on [0, 1] when calibrated, mean 0.5; below 0.5 the estimates read far). "
              f"calibration.png: observed coverage of the central {LEVELS[0]:.0%}..{LEVELS[-1]:.0%} "
              "intervals (from the PITs), pooled over sets, with the band a calibrated method's curve stays "
              "in on that many people in 95% of samples, and the PIT histogram. Calibrated would hold: "
              "how many of the n people calibrated 68% / 95% intervals hold in 95% of samples (central binomial "
              "range, egodist.eval.calibration_metrics.count_range); consistent: both counts inside it. On a "
              "few people a coverage moves in steps of 1/n and cannot land in 63-73% / 92-98%; this is the "
              "test that n allows.", "",
              calibration_table(rows_by_config),
              "", "### Noise scale by leave-one-dataset-out", "",
              "Each method's one tunable, a factor on the keypoint-noise SD, chosen on the other sets "
              "(coverage of both intervals nearest nominal) and reported on the held-out one; (all): the "
              "choice on every set (egodist.distance.fused.NOISE_SCALE, paper.PAPER_NOISE_SCALE).", "",
              lodo_table(rows_by_config),
              "", "### Leg allowance by leave-one-dataset-out", "",
              "egodist.distance.priors.LEG_ALLOWANCE_LOG: how much shorter the leg cues' prior lengths are taken "
              "(and as much again as their log-SD) for legs that walk, step and pedal. KITTI's two folders are one "
              "dataset. Chosen on the other datasets' people (smallest median |log error|), reported on the one "
              "held out; then the synthetic populations at each value, standing (as people do) and walking (a gait "
              "cycle, tests/postures.py): the shipped value is the largest that keeps both within bounds.", "",
              leg_lodo_table(rows_by_config, synthetic),
              "", "### Fold prior by leave-one-dataset-out", "",
              "egodist.distance.fused.FOLD_P: the prior probability of a fold of the whole body the keypoints "
              "cannot show (a rider over the bars, a crouch that still looks upright), the near-side tail of the "
              "intervals (the depth does not change). Chosen on the other datasets' people (each of the intervals' "
              "four tails nearest its nominal share: 15.87% / 2.5% on each side), reported on the one held out; "
              "then the synthetic populations at each value: the shipped value is the smallest with which the "
              "riders' 95% interval holds 95% of them, if standing and walking stay within 3 points of nominal.", "",
              fold_table(rows_by_config, synthetic)]
    text = "\n".join(lines) + "\n"
    atomic_write_text(args.out / "accuracy.md", text)
    atomic_write_text(args.out / "people.jsonl", "".join(json.dumps(r, default=float) + "\n"
                                                          for rows in rows_by_config.values() for r in rows))
    plot(rows_by_config, args.out / "error_vs_distance.png")
    plot_calibration(rows_by_config, args.out / "calibration.png")
    print(text)
    print(f"wrote {args.out}/accuracy.md, people.jsonl, error_vs_distance.png, calibration.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
