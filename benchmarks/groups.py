"""Benchmark: F-formation detection on the real annotations (CoffeeBreak Seq1, Seq2; GDet S1, S2;
Synth apart), with nothing tuned on the sequence scored.

    PYTHONPATH=src python benchmarks/groups.py [--data ../shared/data] [--out out/bench-groups]

For every sequence under DATA/fformation/ (any folder with an annotations.csv; a folder named
Synth* is synthetic and never used to choose anything) it reports precision, recall and F1 at
T = 2/3 and T = 1 (singletons removed from detections and ground truth, counts pooled over all
frames; egodist.eval.group_metrics) of:

  - ``default``: the detector `egodist scene` / `run --scene` use (egodist.scene.groups.GroupDetector:
    GCFF whose stride and MDL follow the scene's spacing and facing share over recent frames,
    AdaptiveParams() as shipped; they were chosen on all the real sequences together);
  - ``loso``: the same detector with its AdaptiveParams chosen on the OTHER real sequences only
    (leave-one-sequence-out over a grid): the figure for a scene never tuned for;
  - ``ceiling``: GCFF with stride and MDL grid-searched on that very sequence (what per-sequence
    tuning, as the original evaluation did, reaches);
  - ``floor``: GCFF with the old single setting (stride 0.6 m, MDL 0.6 m^2);
  - ``baseline``: people closer than 0.9 m linked, connected components;
  - ``default_tracked``: ``default`` followed by the temporal state (egodist.scene.temporal.GroupTracker,
    as `run --scene` does), annotated frames taken as --frame-interval-s apart; ``loso`` is this
    pipeline with the adaptive parameters (chosen per frame) and then the temporal state's window and
    band (egodist.scene.temporal.Hysteresis) chosen on the other real sequences,
    ``loso_frame`` the per-frame detector's; ``ceiling_tracked`` the ceiling's setting with the
    temporal state;

then flicker (group-membership changes per person-minute: a person whose set of co-members differs
from the previous frame's) of the ground truth, of ``default`` frame by frame and of ``tracked``;
the range-noise study: positions pushed along the ray from a camera 2 m outside the scene by (1 + e),
e ~ N(0, s), s in {0, 5, 10, 15, 20, 30}% (seeded repeats: --repeats, and --goal-repeats at the
goal's 10%), F1 at T = 2/3 of ``floor``, of ``default`` ignoring the noise and of ``default`` handed
the noise as egodist hands it (SD s * range along the ray, 0.01 * range across it:
egodist.scene.groups.ray_covariance); the goals met per sequence; and the time per frame of 10 people.

Prints a Markdown table and writes results.md and results.json to --out; results[<sequence>]
["default"]["0.667"] (and "1.0") hold tp, fp, fn, precision, recall, f1; the other detectors under
their own keys.
"""

from __future__ import annotations

import argparse
import datetime as dt
import itertools
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from egodist.atomic import atomic_write_text  # noqa: E402
from egodist.eval import data_root  # noqa: E402
from egodist.eval.fformation import read_annotations, sequence_dirs  # noqa: E402
from egodist.eval.group_metrics import Counts, flicker, match_frame  # noqa: E402
from egodist.scene import groups as G  # noqa: E402
from egodist.scene.temporal import GroupTracker, Hysteresis  # noqa: E402

NOISE_LEVELS = (0.0, 0.05, 0.10, 0.15, 0.20, 0.30)
BASELINE_THRESHOLD_M = 0.9  # best single value (mean F1 of Seq1, Seq2) in a 0.6-2.0 m sweep (docs/scene.md)
CAMERA_STANDOFF_M = 2.0
FLOOR = {"stride": 0.60, "mdl": 0.60}  # the single setting before the adaptive detector
BEARING_SD_RAD = 0.01  # across-ray SD handed to the detector: a torso point's ~3 px at fx ~ 500
# Per-sequence grid (the ceiling) and the adaptive detector's grid (LOSO).
CEILING_STRIDES = tuple(np.round(np.arange(0.3, 1.01, 0.1), 2))
CEILING_MDLS = tuple(np.round(np.geomspace(0.1, 2.0, 7), 3))
ADAPTIVE_GRID = {"stride_per_scale": (0.4, 0.5, 0.6, 0.7), "mdl_per_scale2": (0.3, 0.45, 0.65, 0.95),
                 "facing_exponent": (0.0, 2.0, 3.0)}
# The temporal state's evidence window (frames; seconds = frames x --frame-interval-s) and band,
# chosen by LOSO after the detector's ratios (stage 2, with the temporal state).
TRACKER_GRID = {"window_frames": (8, 16, 24), "join": (0.5, 0.6, 0.7, 0.8), "leave": (0.25, 0.35, 0.45)}
# Stage 2 chooses by the goals met on the sequences it chooses on (F1 at SELECT_NOISE range
# noise within NOISE_TOLERANCE of noise-free, flicker no higher than the truth's), then by mean F1;
# the noise for choosing is drawn with other seeds than the noise study reports, twice as many draws.
SELECT_NOISE = 0.10
NOISE_TOLERANCE = 0.08
THRESHOLDS = (2 / 3, 1.0)


def is_synthetic(name: str) -> bool:
    return Path(name).name.lower().startswith("synth")


def count(frames, labelled) -> dict[float, Counts]:
    """Counts at each T for per-frame detections ``labelled`` (lists of id tuples)."""
    c = {t: Counts() for t in THRESHOLDS}
    for f, det in zip(frames, labelled, strict=True):
        for t in THRESHOLDS:
            c[t].add(match_frame(det, f.groups, t))
    return c


def ids_of(f, res) -> list[tuple[int, ...]]:
    return [tuple(f.ids[m].tolist()) for m in res.members]


def run_gcff(frames, positions=None, **kw):
    return [ids_of(f, G.gcff(f.xy_m if positions is None else positions[k], f.theta, **kw))
            for k, f in enumerate(frames)]


def run_adaptive(frames, params: G.AdaptiveParams, positions=None, covs=None):
    det = G.GroupDetector(params)
    out = []
    for k, f in enumerate(frames):
        xy = f.xy_m if positions is None else positions[k]
        out.append(ids_of(f, det(xy, f.theta, position_cov=None if covs is None else covs[k])))
    return out


def run_tracked(frames, detections, interval_s: float, hysteresis: Hysteresis | None = None):
    tr = GroupTracker(hysteresis)
    out = []
    for k, (f, det) in enumerate(zip(frames, detections, strict=True)):
        cur = tr.update(k * interval_s, f.ids.tolist(), det)
        out.append([tuple(m) for m in cur.values()])
    return out


def baseline(frames):
    return [ids_of(f, G.distance_groups(f.xy_m, BASELINE_THRESHOLD_M)) for f in frames]


def assumed_camera(frames) -> np.ndarray:
    allxy = np.vstack([f.xy_m for f in frames])
    return np.array([allxy[:, 0].mean(), allxy[:, 1].min() - CAMERA_STANDOFF_M])


def noisy_positions(frames, rel_sd: float, rng: np.random.Generator):
    if rel_sd == 0:
        return [f.xy_m for f in frames]
    cam = assumed_camera(frames)
    out = []
    for f in frames:
        e = rng.normal(0.0, rel_sd, len(f.xy_m))
        out.append(cam + (f.xy_m - cam) * (1 + e)[:, None])
    return out


def handed_noise(frames, positions, rel_sd: float):
    """The covariance egodist would hand over: SD rel_sd * range along the ray (from the measured,
    i.e. noisy, position), BEARING_SD_RAD * range across it."""
    cam = assumed_camera(frames)
    out = []
    for xy in positions:
        rng_m = np.hypot(*(xy - cam).T)
        out.append(G.ray_covariance(xy, cam, rel_sd * rng_m, BEARING_SD_RAD * rng_m))
    return out


def ten_people_ms(repeats: int = 200) -> dict[str, float]:
    """Time per frame of 10 people (two groups of three, a pair, two loners): detector and tracker."""
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(repeats):
        xy, th = [], []
        for c, n in (((0.0, 0.0), 3), ((3.0, 0.5), 3), ((1.5, 3.0), 2)):
            a = 2 * math.pi * np.arange(n) / n + rng.uniform(0, 1)
            xy.append(np.array(c) + 0.6 * np.stack([np.cos(a), np.sin(a)], 1) + rng.normal(0, 0.05, (n, 2)))
            th.append(a + math.pi + rng.normal(0, 0.2, n))
        xy.append(rng.uniform(-2, 5, (2, 2)))
        th.append(rng.uniform(-math.pi, math.pi, 2))
        frames.append((np.vstack(xy), np.concatenate(th)))
    det, tr = G.GroupDetector(), GroupTracker()
    t0 = time.perf_counter()
    results = [det(xy, th) for xy, th in frames]
    t1 = time.perf_counter()
    for k, res in enumerate(results):
        tr.update(k / 30, range(10), res.members)
    t2 = time.perf_counter()
    for xy, th in frames:
        G.gcff(xy, th, **FLOOR)
    t3 = time.perf_counter()
    return {"detector_ms": 1000 * (t1 - t0) / repeats, "tracker_ms": 1000 * (t2 - t1) / repeats,
            "floor_ms": 1000 * (t3 - t2) / repeats}


def video_flicker(n: int = 30, fps: float = 30.0) -> dict:
    """Flicker on a real video: two copies of a real photo's person (skimage's astronaut, one
    mirrored so they turn slightly towards each other) standing still side by side, 1 px jitter, as
    tests/streamkit.py builds them, through `egodist run --scene` (MoveNet, tracking, smoothing, the
    stream's group state). The truth: nobody moves, so no membership change. Frame by frame =
    a fresh detector on each frame's scene people (what `egodist scene` does with each frame)."""
    import tempfile

    import cv2

    sys.path.insert(0, str(ROOT / "tests"))
    import streamkit as kit
    from egodist.cli.main import main as egodist

    a = kit.astronaut_bgr()
    b = cv2.flip(a, 1)
    rng = np.random.default_rng(0)
    frames = [kit.compose((640, 480), [(a, 0.42, 120 + rng.integers(-1, 2)), (b, 0.42, 300 + rng.integers(-1, 2))])
              for _ in range(n)]
    with tempfile.TemporaryDirectory() as d:
        video, log = Path(d) / "still.mp4", Path(d) / "still.jsonl"
        kit.write_video(video, frames, fps=fps)
        if egodist(["run", str(video), "--hfov", "60", "--scene", "--camera-height", "1.2", "--out", str(log),
                    "--quiet"]) != 0:
            return {"error": "egodist run failed"}
        recs = [json.loads(line) for line in log.read_text().splitlines()]
    present, tracked, fresh = [], [], []
    for r in recs:
        people = [p for p in r["scene"]["people"] if p["body_yaw_deg"] is not None]
        present.append([p["id"] for p in people])
        tracked.append([g["members"] for g in r["scene"]["groups"]])
        xy = np.array([p["position_m"][:2] for p in people]).reshape(-1, 2)
        th = np.radians([p["body_yaw_deg"] for p in people])
        sd = np.radians([max(p["body_sd_deg"] or 0.0, 10.0) for p in people])
        res = G.GroupDetector()(xy, th, orientation_sd=sd) if len(people) >= 2 else G.GroupResult(
            np.zeros(0, int), np.zeros((0, 2)), np.zeros(0), [])
        fresh.append([[people[i]["id"] for i in m] for m in res.members])
    interval = 1.0 / fps
    k0 = next((k for k, g in enumerate(tracked) if g), len(tracked))  # the first frame with a tracked group
    return {"frames": len(recs), "fps": fps,
            "frames_with_group": {"default": sum(1 for g in fresh if g), "tracked": sum(1 for g in tracked if g)},
            "first_tracked_frame": k0,
            "group_ids": sorted({g["group_id"] for r in recs for g in r["scene"]["groups"]}),
            "changes": {"truth": 0, "default": flicker(present, fresh)["changes"],
                        "tracked": flicker(present, tracked)["changes"]},
            "flicker_after_join": {
                "truth": 0.0, "default": flicker(present[k0:], fresh[k0:], interval)["per_person_minute"],
                "tracked": flicker(present[k0:], tracked[k0:], interval)["per_person_minute"]}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=str(data_root()),
                    help="folder with an fformation/ subfolder (default $EGODIST_DATA, else ../shared/data)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench-groups"), help="output folder")
    ap.add_argument("--units-per-metre", type=float, default=100.0, help="annotation units per metre (cm: 100)")
    ap.add_argument("--repeats", type=int, default=5, help="noise repeats per level (default 5)")
    ap.add_argument("--goal-repeats", type=int, default=20,
                    help="noise repeats at the goal's level, 10%% (default 20: one draw's F1 varies by up to "
                         "0.1 on Seq1, so 5 draws leave the goal's figure uncertain by about 0.04)")
    ap.add_argument("--frame-interval-s", type=float, default=1.0,
                    help="time between annotated frames for the temporal state and flicker per minute "
                         "(default 1 s; the annotations give frame numbers only)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-video", action="store_true", help="skip the real-video flicker check (it runs MoveNet)")
    args = ap.parse_args(argv)

    root = Path(args.data) / "fformation"
    if not root.is_dir():
        print(f"groups.py: {root} not found (give --data DIR holding fformation/)", file=sys.stderr)
        return 2
    seqs = {}
    for d in sequence_dirs(root):
        name = str(d.relative_to(root)) if d != root else d.name
        try:
            frames = read_annotations(d)
        except ValueError as exc:
            print(f"groups.py: skipping {d}: {exc}", file=sys.stderr)
            continue
        for f in frames:
            f.xy_m = f.xy / args.units_per_metre
        seqs[name] = frames
    if not seqs:
        print(f"groups.py: no annotations.csv under {root}", file=sys.stderr)
        return 2
    real = [n for n in seqs if not is_synthetic(n)]
    t_start = time.perf_counter()

    table: dict[str, dict] = {}
    for name, frames in seqs.items():
        n_gt = sum(1 for f in frames for g in f.groups if len(g) >= 2)
        t0 = time.perf_counter()
        dflt = run_adaptive(frames, G.AdaptiveParams())
        ms = 1000 * (time.perf_counter() - t0) / len(frames)
        table[name] = {"frames": len(frames), "gt_groups": n_gt, "synthetic": is_synthetic(name),
                       "default_ms_per_frame": ms, "_default_det": dflt,
                       "default": prf(count(frames, dflt)),
                       "floor": prf(count(frames, run_gcff(frames, **FLOOR))),
                       "baseline": prf(count(frames, baseline(frames)))}
    # Ceiling: per-sequence grid search of GCFF's two parameters.
    for name, frames in seqs.items():
        best = None
        for stride, mdl in itertools.product(CEILING_STRIDES, CEILING_MDLS):
            c = count(frames, run_gcff(frames, stride=float(stride), mdl=float(mdl)))
            if best is None or c[2 / 3].f1 > best[0][2 / 3].f1:
                best = (c, {"stride": float(stride), "mdl": float(mdl)})
        assert best is not None
        table[name]["ceiling"] = {**prf(best[0]), "params": best[1]}
        table[name]["ceiling_tracked"] = prf(count(frames, run_tracked(
            frames, run_gcff(frames, **best[1]), args.frame_interval_s)))
        print(f"ceiling {name}: {best[0][2 / 3].f1:.3f} at {best[1]}", file=sys.stderr)
    # Leave-one-sequence-out over the adaptive detector's grid, per frame (`egodist scene` on an
    # image). With the temporal state (`run --scene`) in two stages, both on the other real
    # sequences only: the detector's ratios as chosen per frame, then the temporal state's window
    # and band given that detector.
    grid = [dict(zip(ADAPTIVE_GRID, v, strict=True)) for v in itertools.product(*ADAPTIVE_GRID.values())]
    tgrid = [dict(zip(TRACKER_GRID, v, strict=True)) for v in itertools.product(*TRACKER_GRID.values())]
    dets_of: list[dict[str, list]] = []
    scores: list[dict[str, dict[float, Counts]]] = []
    for p in grid:
        params = G.AdaptiveParams(**p)
        dets = {name: run_adaptive(frames, params) for name, frames in seqs.items()}
        dets_of.append(dets)
        scores.append({name: count(seqs[name], d) for name, d in dets.items()})

    def hysteresis(t: dict) -> Hysteresis:
        return Hysteresis(window_frames=t["window_frames"], window_s=t["window_frames"] * args.frame_interval_s,
                          join=t["join"], leave=t["leave"])

    tracked_cache: dict[int, list[dict]] = {}
    present_of = {name: [f.ids.tolist() for f in frames] for name, frames in seqs.items()}
    truth_flicker = {name: flicker(present_of[name], [[g for g in f.groups if len(g) >= 2] for f in frames],
                                   args.frame_interval_s)["per_person_minute"] for name, frames in seqs.items()}

    def tracked_scores(k: int) -> list[dict]:
        """The temporal state's grid on detector setting k: per tracker setting {name: (counts,
        tracked groups, flicker per person-minute, mean F1 at SELECT_NOISE over the choosing draws)}."""
        if k not in tracked_cache:
            params = G.AdaptiveParams(**grid[k])
            noisy = {}
            for name, frames in seqs.items():
                noisy[name] = []
                for r in range(2 * args.repeats):  # twice the study's draws: the noise F1 varies much between draws
                    rng = np.random.default_rng([args.seed + 1, r, int(round(SELECT_NOISE * 1000))])
                    pos = noisy_positions(frames, SELECT_NOISE, rng)
                    noisy[name].append(run_adaptive(frames, params, pos, handed_noise(frames, pos, SELECT_NOISE)))
            tracked_cache[k] = []
            for t in tgrid:
                h = hysteresis(t)
                row = {}
                for name, d in dets_of[k].items():
                    trk = run_tracked(seqs[name], d, args.frame_interval_s, h)
                    f1_noisy = float(np.mean([count(seqs[name], run_tracked(seqs[name], nd, args.frame_interval_s, h))
                                              [2 / 3].f1 for nd in noisy[name]]))
                    row[name] = (count(seqs[name], trk), trk,
                                 flicker(present_of[name], trk, args.frame_interval_s)["per_person_minute"], f1_noisy)
                tracked_cache[k].append(row)
        return tracked_cache[k]

    def choose(sc, on: list[str]) -> int:
        return int(np.argmax([np.mean([s[n][2 / 3].f1 for n in on]) for s in sc]))

    def choose_tracked(sc, on: list[str]) -> int:
        def key(s: dict) -> tuple[int, float]:
            goals = sum(int(s[n][3] >= s[n][0][2 / 3].f1 - NOISE_TOLERANCE) + int(s[n][2] <= truth_flicker[n] + 1e-9)
                        for n in on)
            return goals, float(np.mean([s[n][0][2 / 3].f1 for n in on]))
        keys = [key(s) for s in sc]
        return max(range(len(sc)), key=lambda i: keys[i])

    shipped = grid.index({k: getattr(G.AdaptiveParams(), k) for k in ADAPTIVE_GRID})
    for name in seqs:
        others = [n for n in real if n != name]
        k = choose(scores, others)
        ts = tracked_scores(k)
        kt = choose_tracked(ts, others)
        table[name]["loso_frame"] = {**prf(scores[k][name]), "params": grid[k], "chosen_on": others}
        table[name]["loso"] = {**prf(ts[kt][name][0]), "params": {**grid[k], **tgrid[kt]}, "chosen_on": others}
        table[name]["_loso_trk"] = ts[kt][name][1]
    k_all = choose(scores, real)
    chosen_all = {"per_frame": grid[k_all],
                  "tracked_two_stage": {**grid[k_all], **tgrid[choose_tracked(tracked_scores(k_all), real)]},
                  "tracked_with_shipped_detector": {**grid[shipped],
                                                    **tgrid[choose_tracked(tracked_scores(shipped), real)]}}

    # Temporal state and flicker.
    for name, frames in seqs.items():
        dflt = table[name].pop("_default_det")
        trk = run_tracked(frames, dflt, args.frame_interval_s)
        table[name]["default_tracked"] = prf(count(frames, trk))
        truth = [[g for g in f.groups if len(g) >= 2] for f in frames]
        loso_trk = table[name].pop("_loso_trk")
        table[name]["flicker"] = {
            key: flicker([f.ids.tolist() for f in frames], dets, args.frame_interval_s)
            for key, dets in (("truth", truth), ("default", dflt), ("tracked", trk), ("loso", loso_trk))}

    # Range-noise study.
    noise: dict[str, dict] = {}
    for name, frames in seqs.items():
        noise[name] = {}
        for s in NOISE_LEVELS:
            f1: dict[str, list[float]] = {"floor": [], "ignores": [], "given": [], "ignores_tracked": [],
                                          "given_tracked": []}
            reps = 1 if s == 0 else max(args.repeats, args.goal_repeats) if s == SELECT_NOISE else args.repeats
            for r in range(reps):
                rng = np.random.default_rng([args.seed, r, int(round(s * 1000))])
                pos = noisy_positions(frames, s, rng)
                f1["floor"].append(count(frames, run_gcff(frames, pos, **FLOOR))[2 / 3].f1)
                ign = run_adaptive(frames, G.AdaptiveParams(), pos)
                given = run_adaptive(frames, G.AdaptiveParams(), pos, handed_noise(frames, pos, s))
                f1["ignores"].append(count(frames, ign)[2 / 3].f1)
                f1["given"].append(count(frames, given)[2 / 3].f1)
                f1["ignores_tracked"].append(count(frames, run_tracked(frames, ign, args.frame_interval_s))[2 / 3].f1)
                f1["given_tracked"].append(count(frames, run_tracked(frames, given, args.frame_interval_s))[2 / 3].f1)
            noise[name][f"{s:.2f}"] = {**{f"{k}_f1_mean": float(np.mean(v)) for k, v in f1.items()},
                                       **{f"{k}_f1_sd": float(np.std(v)) for k, v in f1.items()},
                                       **{f"{k}_f1_se": float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1
                                          else 0.0 for k, v in f1.items()},
                                       "repeats": reps}
        table[name]["noise"] = noise[name]
    timing = ten_people_ms()
    video = video_flicker() if not args.no_video else None
    elapsed = time.perf_counter() - t_start

    date = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    dp = G.AdaptiveParams()
    dh = Hysteresis()
    md = [f"# F-formation detection ({date}, {platform.machine()}, data {root})", "",
          f"default = GroupDetector(AdaptiveParams(stride_per_scale={dp.stride_per_scale}, "
          f"mdl_per_scale2={dp.mdl_per_scale2}, proposal_sd_per_scale={dp.proposal_sd_per_scale}, "
          f"facing_exponent={dp.facing_exponent})), temporal state Hysteresis(window_frames={dh.window_frames}, "
          f"window_s={dh.window_s:g}, join={dh.join}, leave={dh.leave}); the grids' choices on all real sequences: "
          f"{chosen_all}. "
          f"floor = GCFF stride {FLOOR['stride']} m, MDL {FLOOR['mdl']} m²; ceiling = GCFF grid-searched on "
          "the sequence itself; loso = adaptive parameters chosen on the other real sequences. "
          "Singletons removed (GCFF convention); counts pooled over frames.", "",
          "| sequence | frames | GT groups | loso F1 (tracked) | loso F1 (per frame) | default F1 (tracked) | "
          "default F1 (per frame) | ceiling F1 (stride, MDL) | floor F1 | baseline F1 | default P / R | "
          "default F1 (T=1) |",
          "|" + "---|" * 12]
    for name, r in table.items():
        a = r["default"]["0.667"]
        cp = r["ceiling"]["params"]
        md.append(f"| {name}{' (synthetic)' if r['synthetic'] else ''} | {r['frames']} | {r['gt_groups']} | "
                  f"**{r['loso']['0.667']['f1']:.3f}** | {r['loso_frame']['0.667']['f1']:.3f} | "
                  f"{r['default_tracked']['0.667']['f1']:.3f} | {a['f1']:.3f} | {r['ceiling']['0.667']['f1']:.3f} "
                  f"({cp['stride']:g}, {cp['mdl']:g}) | {r['floor']['0.667']['f1']:.3f} | "
                  f"{r['baseline']['0.667']['f1']:.3f} | "
                  f"{a['precision']:.3f} / {a['recall']:.3f} | {r['default']['1.0']['f1']:.3f} |")
    md += ["", "LOSO choices (tracked): " + "; ".join(f"{n}: {table[n]['loso']['params']}" for n in seqs), "",
           f"## Flicker: group-membership changes per person-minute (frames {args.frame_interval_s:g} s apart)", "",
           "| sequence | truth | default, frame by frame | tracked | loso, tracked |", "|---|---|---|---|---|"]
    for name, r in table.items():
        fl = r["flicker"]
        md.append(f"| {name} | {fl['truth']['per_person_minute']:.2f} | {fl['default']['per_person_minute']:.2f} | "
                  f"{fl['tracked']['per_person_minute']:.2f} | {fl['loso']['per_person_minute']:.2f} |")
    md += ["", f"## F1 (T=2/3) vs relative range noise (camera {CAMERA_STANDOFF_M} m outside the scene; "
           f"{args.repeats} repeats, {max(args.repeats, args.goal_repeats)} at {int(SELECT_NOISE * 100)}%; "
           "mean ± SD)", "",
           "| sequence | detector | " + " | ".join(f"{int(s * 100)}%" for s in NOISE_LEVELS) + " |",
           "|" + "---|" * (2 + len(NOISE_LEVELS))]
    for name in seqs:
        for key, label in (("given_tracked", "default + temporal state, noise handed over"),
                           ("ignores_tracked", "default + temporal state, noise ignored"),
                           ("given", "default, noise handed over"), ("ignores", "default, noise ignored"),
                           ("floor", "floor")):
            cells = " | ".join(f"{noise[name][f'{s:.2f}'][f'{key}_f1_mean']:.3f} ± "
                               f"{noise[name][f'{s:.2f}'][f'{key}_f1_sd']:.3f}" for s in NOISE_LEVELS)
            md.append(f"| {name} | {label} | {cells} |")
    lvl = f"{SELECT_NOISE:.2f}"
    md += ["", f"## Goals: `run --scene` (default + temporal state, noise handed over) at {int(SELECT_NOISE * 100)}% "
           f"range noise within {NOISE_TOLERANCE} of noise-free; flicker no higher than the truth's", "",
           "| sequence | F1 noise-free | F1 at 10% (mean ± SE, draws) | change | within | flicker truth / tracked | "
           "no higher |", "|---|---|---|---|---|---|---|"]
    for name in seqs:
        n0 = noise[name]["0.00"]["given_tracked_f1_mean"]
        nz = noise[name][lvl]
        fl = table[name]["flicker"]
        ft, fk = fl["truth"]["per_person_minute"], fl["tracked"]["per_person_minute"]
        md.append(f"| {name}{' (synthetic)' if table[name]['synthetic'] else ''} | {n0:.3f} | "
                  f"{nz['given_tracked_f1_mean']:.3f} ± {nz['given_tracked_f1_se']:.3f} ({nz['repeats']}) | "
                  f"{nz['given_tracked_f1_mean'] - n0:+.3f} | "
                  f"{'yes' if nz['given_tracked_f1_mean'] >= n0 - NOISE_TOLERANCE else 'no'} | "
                  f"{ft:.2f} / {fk:.2f} | {'yes' if fk <= ft + 1e-9 else 'no'} |")
    if video is not None and "error" not in video:
        md += ["", f"Real video ({video['frames']} frames at {video['fps']:g} fps, two people standing still): "
               f"group present in {video['frames_with_group']['default']} frames frame by frame, "
               f"{video['frames_with_group']['tracked']} tracked (from frame {video['first_tracked_frame']}, "
               f"group ids {video['group_ids']}); membership changes: truth 0, frame by frame "
               f"{video['changes']['default']}, tracked {video['changes']['tracked']}; from the first tracked group "
               f"on, per person-minute: frame by frame {video['flicker_after_join']['default']:.1f}, "
               f"tracked {video['flicker_after_join']['tracked']:.1f}."]
    md += ["", f"Time per frame of 10 people: detector {timing['detector_ms']:.2f} ms, temporal state "
           f"{timing['tracker_ms']:.3f} ms (floor GCFF, same frames: {timing['floor_ms']:.2f} ms). "
           f"Benchmark wall time {elapsed:.0f} s.", ""]
    text = "\n".join(md)
    print(text)
    out = Path(args.out)
    atomic_write_text(out / "results.md", text + "\n")
    params = {"default": {"stride_per_scale": dp.stride_per_scale, "mdl_per_scale2": dp.mdl_per_scale2,
                          "proposal_sd_per_scale": dp.proposal_sd_per_scale, "facing_exponent": dp.facing_exponent,
                          "orientation_sd_rad": dp.orientation_sd, "body_radius_m": dp.body_radius_m},
              "chosen_on_all_real": chosen_all, "floor": FLOOR, "baseline_threshold_m": BASELINE_THRESHOLD_M,
              "ceiling_grid": {"stride": list(map(float, CEILING_STRIDES)), "mdl": list(map(float, CEILING_MDLS))},
              "adaptive_grid": {k: list(v) for k, v in ADAPTIVE_GRID.items()},
              "tracker_grid": {k: list(v) for k, v in TRACKER_GRID.items()},
              "tracker_default": {"window_frames": dh.window_frames, "window_s": dh.window_s, "join": dh.join,
                                  "leave": dh.leave, "missing_frames": dh.missing_frames, "missing_s": dh.missing_s},
              "bearing_sd_rad": BEARING_SD_RAD, "frame_interval_s": args.frame_interval_s}
    atomic_write_text(out / "results.json", json.dumps(
        {"date": date, "machine": platform.machine(), "data": str(root), "params": params,
         "results": table, "range_noise": noise, "noise_levels": list(NOISE_LEVELS), "timing_10_people": timing,
         "video_flicker": video,
         "camera_standoff_m": CAMERA_STANDOFF_M, "seed": args.seed}, indent=2) + "\n")
    return 0


def prf(c: dict[float, Counts]) -> dict:
    return {str(round(t, 3)): {"tp": v.tp, "fp": v.fp, "fn": v.fn, "precision": v.precision, "recall": v.recall,
                               "f1": v.f1} for t, v in c.items()}


if __name__ == "__main__":
    sys.exit(main())
