"""Benchmark: F-formation detection on the real annotated datasets, every choice made by
leave-one-DATASET-out (LODO).

    PYTHONPATH=src python benchmarks/groups.py [--data ../shared/data] [--out out/bench-groups]

Sequences: every folder under DATA/fformation/ with an annotations.csv, read in metres and seconds
(egodist.eval.fformation documents each dataset's units and time base). Datasets: CoffeeBreak
(Seq1 + Seq2), GDet (S1 + S2), SALSA (PosterSession), ConfLab (camera-6 sample). A folder named
Synth* is synthetic: scored, never used to choose. Scores: precision, recall and F1 at T = 2/3 and
T = 1, singletons removed, counts pooled over frames (egodist.eval.group_metrics); per sequence,
per dataset (its sequences pooled) and over all real datasets pooled.

Detectors, per frame (`egodist scene`) and followed by the temporal state (`run --scene`,
egodist.scene.temporal.GroupTracker fed each frame's REAL timestamp in seconds):

  - ``default`` / ``default_tracked``: what egodist ships (GroupDetector(), Hysteresis());
  - ``floor``: the old single setting, GCFF stride 0.6 m, MDL 0.6 m^2 (``floor_tracked`` with the
    shipped temporal state);
  - ``baseline``: the fixed-metre distance baseline (people closer than 0.9 m linked);
  - ``adaptive_prev``: the scene-adaptive detector shipped before (AdaptiveParams(), its ratios
    chosen on CoffeeBreak and GDet only);
  - ``lodo_frame`` / ``lodo``: the shipped detector per frame / followed by the temporal state
    chosen on the OTHER real datasets only (all sequences of the dataset scored left out);
    ``lodo_chosen_frame`` / ``lodo_chosen``: the detector the selection rule below picks on the
    other datasets (and its temporal state), scored on the left-out one;
  - ``ceiling``: the best fixed setting of the grid on that very sequence (per-sequence tuning, as
    the original GCFF evaluation did); ``ceiling_tracked`` with the shipped temporal state.

Selection rule (the detector): candidates are fixed-metre GCFF settings (stride = o-space radius
FIXED_STRIDES m x MDL FIXED_MDLS m^2) and scene-adaptive ones (ADAPTIVE_GRID); the old setting is
kept unless a candidate beats it on EVERY dataset chosen on, and then the one of those with the
best mean F1 is taken (never lose to the simple setting on the data seen). Under LODO it loses on
CoffeeBreak and SALSA, so the shipped detector is the old setting with nothing chosen from these
data (``lodo_frame`` = its own F1; the rule's picks are reported as ``lodo_chosen_frame`` /
``lodo_chosen``). The temporal state: among TRACKER_GRID (window in seconds, join / leave
thresholds), those whose tracked F1 is at least the per-frame detector's in every BLOCK_S of real
time of every sequence chosen on; of those the longest window (smoother live video, which the
annotations, 1-3 s apart, cannot score), then the widest band, then the best mean tracked F1. The
shipped Hysteresis() is that rule on all four real datasets (the report says if it is not).

Then flicker (group-membership changes per person-minute, real seconds) of the truth, of the
shipped detector frame by frame, tracked, and LODO tracked; the range-noise study (positions pushed
along the ray from a camera 2 m outside the scene by (1 + e), e ~ N(0, s), seeded repeats; F1 at
T = 2/3 of ``floor``, of ``default`` ignoring the noise and handed it as egodist hands it:
egodist.scene.groups.ray_covariance, each also tracked); the time per frame of 10 people; the
real-video check.

Prints Markdown and writes results.md and results.json to --out; results[<sequence>]["default"]
["0.667"] (and "1.0") and ["default_tracked"]["0.667"] hold tp, fp, fn, precision, recall, f1;
the other detectors under their own keys; datasets[<dataset>] and pooled the same, pooled.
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

from egodist.eval import data_root  # noqa: E402
from egodist.eval.fformation import DATASETS, dataset_of, median_nn, read_annotations, sequence_dirs  # noqa: E402
from egodist.eval.group_metrics import Counts, flicker, match_frame  # noqa: E402
from egodist.safe_output import atomic_write_text  # noqa: E402
from egodist.scene import groups as G  # noqa: E402
from egodist.scene.temporal import GroupTracker, Hysteresis  # noqa: E402

NOISE_LEVELS = (0.0, 0.05, 0.10, 0.20, 0.30)
BASELINE_THRESHOLD_M = 0.9  # best single value (mean F1 of CoffeeBreak Seq1, Seq2) in a 0.6-2.0 m sweep (docs/scene.md)
CAMERA_STANDOFF_M = 2.0
FLOOR = {"stride": 0.60, "mdl": 0.60}  # the old single setting
BEARING_SD_RAD = 0.01  # across-ray SD handed to the detector: a torso point's ~3 px at fx ~ 500
# Fixed-metre candidates. Stride = o-space radius: Kendon's o-space of 2-5 people is about 1-1.5 m
# across, Hall's personal distance (0.46-1.22 m between partners) gives a pair 0.23-0.61 m; Setti et
# al. (2015) tune GCFF's stride per sequence within 0.4-1 m. MDL (m^2): a lone person's cost against a
# member's squared distance to the o-space centre; 0.2-1.35 m^2 spans 0.45-1.16 m of tolerance.
FIXED_STRIDES = (0.4, 0.5, 0.6, 0.7, 0.8)
FIXED_MDLS = (0.3, 0.45, 0.6, 0.9, 1.35)
# Scene-adaptive candidates (ratios of the scene's facing-pair spacing; egodist.scene.groups.AdaptiveParams).
ADAPTIVE_GRID = {"stride_per_scale": (0.6,), "mdl_per_scale2": (0.45, 0.65), "facing_exponent": (0.0, 3.0)}
# The temporal state: evidence window tau (s; 0.5-8 s: from half the spacing of the densest
# annotations to several conversational turns) and the band.
TRACKER_GRID = {"window_s": (0.5, 1.0, 2.0, 4.0, 8.0), "join": (0.5, 0.6, 0.7), "leave": (0.25, 0.45)}
# "No worse than the per-frame detector" is asked of every BLOCK_S of real time of every sequence
# chosen on, not only of each dataset's total: a window that gains on a dataset as a whole while
# holding a persistent detector error for a minute somewhere did not transfer (docs/scene.md).
BLOCK_S = 60.0
SELECT_NOISE = 0.10  # the goal's noise level
NOISE_TOLERANCE = 0.08
THRESHOLDS = (2 / 3, 1.0)
# ConfLab has no metric scale: its read-in scale (median nearest-neighbour = CONFLAB_NN_M) is varied by
# these factors to show how much the figures depend on it (never used to choose).
CONFLAB_SCALE_CHECK = (0.8, 1.25)


def is_synthetic(name: str) -> bool:
    return Path(name).name.lower().startswith("synth")


def count(frames, labelled) -> dict[float, Counts]:
    """Counts at each T for per-frame detections ``labelled`` (lists of id tuples)."""
    c = {t: Counts() for t in THRESHOLDS}
    for f, det in zip(frames, labelled, strict=True):
        for t in THRESHOLDS:
            c[t].add(match_frame(det, f.groups, t))
    return c


def pooled(cs) -> dict[float, Counts]:
    out = {t: Counts() for t in THRESHOLDS}
    for c in cs:
        for t in THRESHOLDS:
            out[t].add(c[t])
    return out


def ids_of(f, res) -> list[tuple[int, ...]]:
    return [tuple(f.ids[m].tolist()) for m in res.members]


def run_detector(frames, params, positions=None, covs=None):
    """GroupDetector(params) over a sequence in order (one instance: its spacing estimate pools the frames)."""
    det = G.GroupDetector(params)
    out = []
    for k, f in enumerate(frames):
        xy = f.xy if positions is None else positions[k]
        out.append(ids_of(f, det(xy, f.theta, position_cov=None if covs is None else covs[k])))
    return out


def run_tracked(frames, detections, hysteresis: Hysteresis | None = None):
    """The temporal state over a sequence, fed each frame's real timestamp (seconds)."""
    tr = GroupTracker(hysteresis)
    return [[tuple(m) for m in tr.update(f.timestamp, f.ids.tolist(), det).values()]
            for f, det in zip(frames, detections, strict=True)]


def baseline(frames):
    return [ids_of(f, G.distance_groups(f.xy, BASELINE_THRESHOLD_M)) for f in frames]


def assumed_camera(frames) -> np.ndarray:
    allxy = np.vstack([f.xy for f in frames])
    return np.array([allxy[:, 0].mean(), allxy[:, 1].min() - CAMERA_STANDOFF_M])


def noisy_positions(frames, rel_sd: float, rng: np.random.Generator):
    if rel_sd == 0:
        return [f.xy for f in frames]
    cam = assumed_camera(frames)
    out = []
    for f in frames:
        e = rng.normal(0.0, rel_sd, len(f.xy))
        out.append(cam + (f.xy - cam) * (1 + e)[:, None])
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
    adaptive = G.GroupDetector(G.AdaptiveParams())
    for xy, th in frames:
        adaptive(xy, th)
    t3 = time.perf_counter()
    return {"detector_ms": 1000 * (t1 - t0) / repeats, "tracker_ms": 1000 * (t2 - t1) / repeats,
            "adaptive_prev_ms": 1000 * (t3 - t2) / repeats}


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


def prf(c: dict[float, Counts]) -> dict:
    return {str(round(t, 3)): {"tp": v.tp, "fp": v.fp, "fn": v.fn, "precision": v.precision, "recall": v.recall,
                               "f1": v.f1} for t, v in c.items()}


def params_of(cand: dict):
    """A grid candidate -> the detector's parameters."""
    if cand["kind"] == "fixed":
        return G.FixedParams(stride_m=cand["stride"], mdl_m2=cand["mdl"])
    return G.AdaptiveParams(**{k: v for k, v in cand.items() if k != "kind"})


def candidates() -> list[dict]:
    out = [{"kind": "fixed", "stride": s, "mdl": m} for s, m in itertools.product(FIXED_STRIDES, FIXED_MDLS)]
    out += [{"kind": "adaptive", **dict(zip(ADAPTIVE_GRID, v, strict=True))}
            for v in itertools.product(*ADAPTIVE_GRID.values())]
    return out


def choose_detector(f1: list[dict[str, float]], on: list[str], old: int) -> int:
    """The rule: the old setting unless some candidates beat it on every dataset in ``on``; then
    the best mean F1 of those. ``f1[k][dataset]``: candidate k's pooled F1 on the dataset."""
    beat = [k for k in range(len(f1)) if all(f1[k][d] > f1[old][d] + 1e-9 for d in on)]
    if not beat:
        return old
    return max(beat, key=lambda k: float(np.mean([f1[k][d] for d in on])))


def block_counts(frames, labelled) -> list[Counts]:
    """Counts at T = 2/3 per BLOCK_S of the sequence's real time."""
    out: dict[int, Counts] = {}
    t0 = frames[0].timestamp if frames else 0.0
    for f, det in zip(frames, labelled, strict=True):
        out.setdefault(int((f.timestamp - t0) // BLOCK_S), Counts()).add(match_frame(det, f.groups, 2 / 3))
    return [out[k] for k in sorted(out)]


def choose_tracker(worst: list[dict[str, float]], tf1: list[dict[str, float]], on: list[str], tgrid: list[dict]) -> int:
    """Among tracker settings no worse than the per-frame detector in any block of any dataset in ``on``
    (``worst[k][d]``: the smallest tracked - per-frame F1 over d's blocks), the longest window, then
    the widest band, then the best mean tracked F1."""
    ok = [k for k in range(len(tgrid)) if all(worst[k][d] >= -1e-9 for d in on)]
    if not ok:  # the shortest window follows the detector: the fallback
        ok = [min(range(len(tgrid)), key=lambda k: tgrid[k]["window_s"])]
    return max(ok, key=lambda k: (tgrid[k]["window_s"], tgrid[k]["join"] - tgrid[k]["leave"],
                                  float(np.mean([tf1[k][d] for d in on]))))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", default=str(data_root()),
                    help="folder with an fformation/ subfolder (default $EGODIST_DATA, else ../shared/data)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench-groups"), help="output folder")
    ap.add_argument("--repeats", type=int, default=2, help="noise repeats per level (default 2)")
    ap.add_argument("--goal-repeats", type=int, default=4, help="noise repeats at the goal's level, 10%% (default 4)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-video", action="store_true", help="skip the real-video flicker check (it runs MoveNet)")
    args = ap.parse_args(argv)

    root = Path(args.data) / "fformation"
    if not root.is_dir():
        print(f"groups.py: {root} not found (give --data DIR holding fformation/)", file=sys.stderr)
        return 2
    seqs: dict[str, list] = {}
    ds_of: dict[str, str] = {}
    for d in sequence_dirs(root):
        name = str(d.relative_to(root)) if d != root else d.name
        try:
            seqs[name] = read_annotations(d)
        except ValueError as exc:
            print(f"groups.py: skipping {d}: {exc}", file=sys.stderr)
            continue
        ds_of[name] = dataset_of(d) or name
    if not seqs:
        print(f"groups.py: no annotations.csv under {root}", file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    real = [n for n in seqs if not is_synthetic(n)]
    datasets: dict[str, list[str]] = {}
    for n in real:
        datasets.setdefault(ds_of[n], []).append(n)
    dnames = list(datasets)

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t_start:6.0f} s] {msg}", file=sys.stderr, flush=True)

    # --- The data, per dataset -----------------------------------------------------------------
    data_rows = {}
    for dsn, names in [*datasets.items(), *[(ds_of[n], [n]) for n in seqs if is_synthetic(n)]]:
        frames = [f for n in names for f in seqs[n]]
        gaps = np.concatenate([np.diff([f.timestamp for f in seqs[n]]) for n in names])
        u = DATASETS.get(dsn)
        data_rows[dsn] = {"sequences": names, "frames": len(frames),
                          "people_per_frame": float(np.mean([len(f.ids) for f in frames])),
                          "gt_groups": sum(1 for f in frames for g in f.groups if len(g) >= 2),
                          "units": u.units if u else "as written", "time_base": u.time_base if u else "as written",
                          "metres_per_unit": sorted({round(f.metres_per_unit, 6) for f in frames}),
                          "median_frame_gap_s": float(np.median(gaps)) if len(gaps) else 0.0,
                          "median_nn_m": median_nn([f.xy for f in frames])}

    # --- Every candidate detector on every sequence (per frame) --------------------------------
    cands = candidates()
    old = cands.index({"kind": "fixed", **FLOOR})
    prev = cands.index({"kind": "adaptive", **{k: getattr(G.AdaptiveParams(), k) for k in ADAPTIVE_GRID}})
    dets: list[dict[str, list]] = []
    counts: list[dict[str, dict[float, Counts]]] = []
    for k, c in enumerate(cands):
        p = params_of(c)
        dets.append({n: run_detector(seqs[n], p) for n in seqs})
        counts.append({n: count(seqs[n], dets[k][n]) for n in seqs})
        if k % 10 == 0:
            log(f"detector grid {k + 1}/{len(cands)}")

    def ds_counts(cs: dict[str, dict[float, Counts]], dsn: str) -> dict[float, Counts]:
        return pooled(cs[n] for n in datasets[dsn])

    f1 = [{d: ds_counts(counts[k], d)[2 / 3].f1 for d in dnames} for k in range(len(cands))]

    tgrid = [dict(zip(TRACKER_GRID, v, strict=True)) for v in itertools.product(*TRACKER_GRID.values())]
    tcache: dict[tuple[int, int], dict[str, tuple]] = {}
    pf_blocks: dict[int, dict[str, list[Counts]]] = {}

    def tracked(k: int, t: int) -> dict[str, tuple]:
        """Detector k, tracker setting t: {sequence: (counts, tracked groups, the smallest tracked -
        per-frame F1 over the sequence's blocks)} over the real sequences."""
        if (k, t) not in tcache:
            if k not in pf_blocks:
                pf_blocks[k] = {n: block_counts(seqs[n], dets[k][n]) for n in real}
            h = Hysteresis(**tgrid[t])
            tcache[(k, t)] = {}
            for n in real:
                trk = run_tracked(seqs[n], dets[k][n], h)
                diff = min(a.f1 - b.f1 for a, b in zip(block_counts(seqs[n], trk), pf_blocks[k][n], strict=True))
                tcache[(k, t)][n] = (count(seqs[n], trk), trk, diff)
        return tcache[(k, t)]

    def tracker_scores(k: int) -> tuple[list[dict[str, float]], list[dict[str, float]]]:
        """Per tracker setting: worst block difference and pooled tracked F1, per dataset."""
        worst = [{d: min(tracked(k, t)[n][2] for n in datasets[d]) for d in dnames} for t in range(len(tgrid))]
        tf = [{d: pooled(tracked(k, t)[n][0] for n in datasets[d])[2 / 3].f1 for d in dnames}
              for t in range(len(tgrid))]
        return worst, tf

    def pick_tracker(k: int, on: list[str]) -> int:
        worst, tf = tracker_scores(k)
        return choose_tracker(worst, tf, on, tgrid)

    sp, sh = G.GroupDetector().params, Hysteresis()
    shipped_cand = ({"kind": "fixed", "stride": sp.stride_m, "mdl": sp.mdl_m2} if isinstance(sp, G.FixedParams)
                    else {"kind": "adaptive", **{k: getattr(sp, k) for k in ADAPTIVE_GRID}})
    shipped_trk = {k: getattr(sh, k) for k in TRACKER_GRID}
    ks = cands.index(shipped_cand)

    # --- Leave-one-dataset-out -----------------------------------------------------------------
    # The shipped detector has no constant chosen from these data (it is the old setting: the rule
    # below, which would choose one, does not transfer); its temporal state is chosen per fold.
    table: dict[str, dict] = {n: {"dataset": ds_of[n], "frames": len(seqs[n]), "synthetic": is_synthetic(n),
                                  "gt_groups": sum(1 for f in seqs[n] for g in f.groups if len(g) >= 2)}
                              for n in seqs}
    lodo: dict[str, dict] = {}
    for d in dnames:
        on = [x for x in dnames if x != d]
        k = choose_detector(f1, on, old)
        tk = pick_tracker(k, on)
        t = pick_tracker(ks, on)
        lodo[d] = {"tracker": tgrid[t], "chosen_detector": cands[k], "chosen_detector_tracker": tgrid[tk],
                   "chosen_on": on}
        for n in datasets[d]:
            table[n]["lodo_frame"] = {**prf(counts[ks][n]), "params": cands[ks], "chosen_on": on}
            table[n]["lodo"] = {**prf(tracked(ks, t)[n][0]), "params": {**cands[ks], **tgrid[t]}, "chosen_on": on}
            table[n]["lodo_chosen_frame"] = {**prf(counts[k][n]), "params": cands[k], "chosen_on": on}
            table[n]["lodo_chosen"] = {**prf(tracked(k, tk)[n][0]), "params": {**cands[k], **tgrid[tk]},
                                       "chosen_on": on}
            table[n]["_lodo_trk"] = tracked(ks, t)[n][1]
        log(f"LODO {d}: tracker {tgrid[t]}; the rule's detector {cands[k]} with tracker {tgrid[tk]}")
    k_all = choose_detector(f1, dnames, old)
    t_all = pick_tracker(ks, dnames)
    chosen_all = {"detector_rule": cands[k_all], "tracker": tgrid[t_all]}
    consistent = shipped_trk == tgrid[t_all]
    if not consistent:
        log(f"WARNING: the rule on all real datasets picks {chosen_all}; egodist ships {shipped_cand}, {shipped_trk}")

    # --- Shipped, old setting, baselines, ceiling ----------------------------------------------
    for n, frames in seqs.items():
        t0 = time.perf_counter()
        dflt = run_detector(frames, None)
        ms = 1000 * (time.perf_counter() - t0) / len(frames)
        trk = run_tracked(frames, dflt)
        r = table[n]
        r.update({"default_ms_per_frame": ms, "default": prf(count(frames, dflt)),
                  "default_tracked": prf(count(frames, trk)),
                  "floor": prf(counts[old][n]), "floor_tracked": prf(count(frames, run_tracked(frames, dets[old][n]))),
                  "adaptive_prev": prf(counts[prev][n]),
                  "adaptive_prev_tracked": prf(count(frames, run_tracked(frames, dets[prev][n]))),
                  "baseline": prf(count(frames, baseline(frames)))})
        fixed = [k for k, c in enumerate(cands) if c["kind"] == "fixed"]
        kc = max(fixed, key=lambda k: counts[k][n][2 / 3].f1)
        r["ceiling"] = {**prf(counts[kc][n]), "params": {"stride": cands[kc]["stride"], "mdl": cands[kc]["mdl"]}}
        r["ceiling_tracked"] = prf(count(frames, run_tracked(frames, dets[kc][n])))
        ts = [f.timestamp for f in frames]
        present = [f.ids.tolist() for f in frames]
        truth = [[g for g in f.groups if len(g) >= 2] for f in frames]
        fl = {"truth": truth, "default": dflt, "tracked": trk}
        if "_lodo_trk" in r:
            fl["lodo"] = r.pop("_lodo_trk")
        r["flicker"] = {key: flicker(present, g, timestamps=ts) for key, g in fl.items()}
    log("shipped, floor, ceiling, flicker done")

    # Per dataset and pooled over the real datasets: the same keys, counts pooled.
    keys = ("default", "default_tracked", "floor", "floor_tracked", "adaptive_prev", "adaptive_prev_tracked",
            "baseline", "ceiling", "ceiling_tracked", "lodo_frame", "lodo", "lodo_chosen_frame", "lodo_chosen")

    def pool_keys(names: list[str]) -> dict:
        out = {}
        for key in keys:
            out[key] = {}
            for t in ("0.667", "1.0"):
                c = Counts()
                for n in names:
                    v = table[n][key][t]
                    c.add(Counts(v["tp"], v["fp"], v["fn"]))
                out[key][t] = {"tp": c.tp, "fp": c.fp, "fn": c.fn, "precision": c.precision, "recall": c.recall,
                               "f1": c.f1}
        return out

    by_ds = {d: {**pool_keys(datasets[d]), "lodo_choice": lodo[d],
                 "data": data_rows[d]} for d in dnames}
    pooled_all = pool_keys(real)

    # --- Range-noise study ---------------------------------------------------------------------
    noise: dict[str, dict] = {}
    shipped_is_floor = shipped_cand == cands[old]
    for n, frames in seqs.items():
        noise[n] = {}
        for s in NOISE_LEVELS:
            vals: dict[str, list[float]] = {"floor": [], "ignores": [], "given": [], "ignores_tracked": [],
                                            "given_tracked": []}
            reps = 1 if s == 0 else max(args.repeats, args.goal_repeats) if s == SELECT_NOISE else args.repeats
            for rep in range(reps):
                rng = np.random.default_rng([args.seed, rep, int(round(s * 1000))])
                pos = noisy_positions(frames, s, rng)
                fl_d = [ids_of(f, G.gcff(pos[i], f.theta, **FLOOR)) for i, f in enumerate(frames)]
                ign = fl_d if shipped_is_floor else run_detector(frames, None, pos)
                given = run_detector(frames, None, pos, handed_noise(frames, pos, s)) if s > 0 else ign
                vals["floor"].append(count(frames, fl_d)[2 / 3].f1)
                vals["ignores"].append(count(frames, ign)[2 / 3].f1)
                vals["given"].append(count(frames, given)[2 / 3].f1)
                vals["ignores_tracked"].append(count(frames, run_tracked(frames, ign))[2 / 3].f1)
                vals["given_tracked"].append(count(frames, run_tracked(frames, given))[2 / 3].f1)
            noise[n][f"{s:.2f}"] = {**{f"{k}_f1_mean": float(np.mean(v)) for k, v in vals.items()},
                                    **{f"{k}_f1_sd": float(np.std(v)) for k, v in vals.items()},
                                    **{f"{k}_f1_se": float(np.std(v, ddof=1) / np.sqrt(len(v))) if len(v) > 1
                                       else 0.0 for k, v in vals.items()},
                                    "repeats": reps}
        table[n]["noise"] = noise[n]
        log(f"noise {n}")

    # ConfLab's derived scale: the old setting's F1 with the scale changed (reported, never used to choose).
    scale_check = {}
    for n in seqs:
        if ds_of[n] == "ConfLab":
            scale_check[n] = {f"{m:g}": count(seqs[n], [ids_of(f, G.gcff(f.xy * m, f.theta, **FLOOR))
                                                         for f in seqs[n]])[2 / 3].f1 for m in CONFLAB_SCALE_CHECK}
    timing = ten_people_ms()
    video = video_flicker() if not args.no_video else None
    elapsed = time.perf_counter() - t_start

    # --- Report --------------------------------------------------------------------------------
    date = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")

    def f(r: dict, key: str) -> str:
        return f"{r[key]['0.667']['f1']:.3f}"

    md = [f"# F-formation detection, leave-one-dataset-out ({date}, {platform.machine()}, data {root})", "",
          f"Shipped: GroupDetector() = {shipped_cand}, Hysteresis({shipped_trk}). The selection rule on all four "
          f"real datasets picks {chosen_all} ({'the same' if consistent else 'NOT what is shipped'}). "
          f"Old setting = GCFF stride {FLOOR['stride']} m, MDL {FLOOR['mdl']} m². Singletons removed (GCFF "
          "convention); counts pooled over frames; the temporal state fed the frames' real timestamps.", "",
          "## Data", "",
          "| dataset | sequences | frames | people / frame | GT groups | units in the file | m per unit | "
          "time base | median gap (s) | median NN (m) |", "|" + "---|" * 10]
    for dsn, r in data_rows.items():
        md.append(f"| {dsn} | {', '.join(r['sequences'])} | {r['frames']} | {r['people_per_frame']:.1f} | "
                  f"{r['gt_groups']} | {r['units']} | {', '.join(f'{v:.4g}' for v in r['metres_per_unit'])} | "
                  f"{r['time_base']} | {r['median_frame_gap_s']:.2f} | {r['median_nn_m']:.2f} |")
    md += ["", "## F1 at T = 2/3, per dataset (LODO: chosen without the dataset scored)", "",
           "LODO = the shipped detector (no constant chosen from these data) with the temporal state chosen on "
           "the other datasets; 'rule's detector' = the detector the selection rule picks on the other datasets "
           "(evidence for shipping none).", "",
           "| dataset | LODO per frame | LODO tracked | shipped per frame | shipped tracked | old setting per frame | "
           "old setting tracked | rule's detector under LODO, per frame / tracked | previous adaptive per frame / "
           "tracked | ceiling per frame / tracked | 0.9 m baseline | LODO ≥ old (frame, tracked) |", "|" + "---|" * 12]
    for label, r in [*by_ds.items(), ("**pooled (real)**", pooled_all)]:
        ok = (r["lodo_frame"]["0.667"]["f1"] >= r["floor"]["0.667"]["f1"] - 1e-9,
              r["lodo"]["0.667"]["f1"] >= max(r["floor"]["0.667"]["f1"], r["floor_tracked"]["0.667"]["f1"]) - 1e-9)
        md.append(f"| {label} | **{f(r, 'lodo_frame')}** | **{f(r, 'lodo')}** | {f(r, 'default')} | "
                  f"{f(r, 'default_tracked')} | {f(r, 'floor')} | {f(r, 'floor_tracked')} | "
                  f"{f(r, 'lodo_chosen_frame')} / {f(r, 'lodo_chosen')} | "
                  f"{f(r, 'adaptive_prev')} / {f(r, 'adaptive_prev_tracked')} | {f(r, 'ceiling')} / "
                  f"{f(r, 'ceiling_tracked')} | {f(r, 'baseline')} | {'yes' if ok[0] else 'NO'}, "
                  f"{'yes' if ok[1] else 'NO'} |")
    md += ["", "LODO choices: " + "; ".join(f"without {d}: tracker {v['tracker']} (the rule's detector "
                                            f"{v['chosen_detector']}, its tracker {v['chosen_detector_tracker']})"
                                            for d, v in lodo.items()), "",
           "## Per sequence", "",
           "| sequence | frames | GT groups | LODO frame / tracked | shipped frame / tracked | old setting | "
           "ceiling (stride, MDL) | baseline | shipped P / R | shipped F1 (T=1) |", "|" + "---|" * 10]
    for n, r in table.items():
        cp = r["ceiling"]["params"]
        lo = f"{f(r, 'lodo_frame')} / {f(r, 'lodo')}" if "lodo" in r else "-"
        a = r["default"]["0.667"]
        md.append(f"| {n}{' (synthetic)' if r['synthetic'] else ''} | {r['frames']} | {r['gt_groups']} | {lo} | "
                  f"{f(r, 'default')} / {f(r, 'default_tracked')} | {f(r, 'floor')} | {f(r, 'ceiling')} "
                  f"({cp['stride']:g}, {cp['mdl']:g}) | {f(r, 'baseline')} | "
                  f"{a['precision']:.3f} / {a['recall']:.3f} | "
                  f"{r['default']['1.0']['f1']:.3f} |")
    md += ["", "## Flicker: group-membership changes per person-minute (real seconds)", "",
           "| sequence | truth | shipped, frame by frame | shipped, tracked | LODO, tracked |", "|---|---|---|---|---|"]
    for n, r in table.items():
        fl = r["flicker"]
        lo = f"{fl['lodo']['per_person_minute']:.2f}" if "lodo" in fl else "-"
        md.append(f"| {n} | {fl['truth']['per_person_minute']:.2f} | {fl['default']['per_person_minute']:.2f} | "
                  f"{fl['tracked']['per_person_minute']:.2f} | {lo} |")
    md += ["", f"## F1 (T=2/3) vs relative range noise (camera {CAMERA_STANDOFF_M} m outside the scene; "
           f"{args.repeats} repeats, {max(args.repeats, args.goal_repeats)} at {int(SELECT_NOISE * 100)}%; "
           "mean ± SD)", "",
           "| sequence | detector | " + " | ".join(f"{int(s * 100)}%" for s in NOISE_LEVELS) + " |",
           "|" + "---|" * (2 + len(NOISE_LEVELS))]
    for n in seqs:
        for key, label in (("given_tracked", "shipped + temporal state, noise handed over"),
                           ("ignores_tracked", "shipped + temporal state, noise ignored"),
                           ("given", "shipped, noise handed over"), ("ignores", "shipped, noise ignored"),
                           ("floor", "old setting")):
            cells = " | ".join(f"{noise[n][f'{s:.2f}'][f'{key}_f1_mean']:.3f} ± "
                               f"{noise[n][f'{s:.2f}'][f'{key}_f1_sd']:.3f}" for s in NOISE_LEVELS)
            md.append(f"| {n} | {label} | {cells} |")
    lvl = f"{SELECT_NOISE:.2f}"
    md += ["", f"## Goals: `run --scene` (shipped + temporal state, noise handed over) at {int(SELECT_NOISE * 100)}% "
           f"range noise within {NOISE_TOLERANCE} of noise-free; flicker no higher than the truth's", "",
           "| sequence | F1 noise-free | F1 at 10% (mean ± SE, draws) | change | within | flicker truth / tracked | "
           "no higher |", "|---|---|---|---|---|---|---|"]
    for n in seqs:
        n0 = noise[n]["0.00"]["given_tracked_f1_mean"]
        nz = noise[n][lvl]
        fl = table[n]["flicker"]
        ft, fk = fl["truth"]["per_person_minute"], fl["tracked"]["per_person_minute"]
        md.append(f"| {n}{' (synthetic)' if table[n]['synthetic'] else ''} | {n0:.3f} | "
                  f"{nz['given_tracked_f1_mean']:.3f} ± {nz['given_tracked_f1_se']:.3f} ({nz['repeats']}) | "
                  f"{nz['given_tracked_f1_mean'] - n0:+.3f} | "
                  f"{'yes' if nz['given_tracked_f1_mean'] >= n0 - NOISE_TOLERANCE else 'no'} | "
                  f"{ft:.2f} / {fk:.2f} | {'yes' if fk <= ft + 1e-9 else 'no'} |")
    if scale_check:
        md += ["", "ConfLab's derived metric scale (median nearest neighbour = 0.76 m), old setting F1 with the "
               "scale times " + ", ".join(f"{m:g}" for m in CONFLAB_SCALE_CHECK) + ": " +
               "; ".join(f"{n}: " + ", ".join(f"x{m}: {v:.3f}" for m, v in c.items()) for n, c in scale_check.items())
               + f" (at x1: {', '.join(f(table[n], 'floor') for n in scale_check)}). Not used to choose."]
    if video is not None and "error" not in video:
        md += ["", f"Real video ({video['frames']} frames at {video['fps']:g} fps, two people standing still): "
               f"group present in {video['frames_with_group']['default']} frames frame by frame, "
               f"{video['frames_with_group']['tracked']} tracked (from frame {video['first_tracked_frame']}, "
               f"group ids {video['group_ids']}); membership changes: truth 0, frame by frame "
               f"{video['changes']['default']}, tracked {video['changes']['tracked']}."]
    jd, ld = sh.delays_s()
    md += ["", f"Shipped temporal state at a high frame rate: joins after {jd:.1f} s together, leaves after "
           f"{ld:.1f} s apart (30 fps: {sh.delays_frames(30.0)} frames).",
           "", f"Time per frame of 10 people: detector {timing['detector_ms']:.2f} ms, temporal state "
           f"{timing['tracker_ms']:.3f} ms (previous adaptive detector: {timing['adaptive_prev_ms']:.2f} ms). "
           f"Benchmark wall time {elapsed:.0f} s.", ""]
    text = "\n".join(md)
    print(text)
    out = Path(args.out)
    atomic_write_text(out / "results.md", text + "\n")
    params = {"shipped_detector": shipped_cand, "shipped_tracker": {**shipped_trk, "missing_frames": sh.missing_frames,
                                                                     "missing_s": sh.missing_s},
              "chosen_on_all_real": chosen_all, "shipped_matches_rule": consistent, "floor": FLOOR,
              "baseline_threshold_m": BASELINE_THRESHOLD_M,
              "fixed_grid": {"stride": list(FIXED_STRIDES), "mdl": list(FIXED_MDLS)},
              "adaptive_grid": {k: list(v) for k, v in ADAPTIVE_GRID.items()},
              "tracker_grid": {k: list(v) for k, v in TRACKER_GRID.items()}, "bearing_sd_rad": BEARING_SD_RAD}
    atomic_write_text(out / "results.json", json.dumps(
        {"date": date, "machine": platform.machine(), "data": str(root), "params": params,
         "data_per_dataset": data_rows, "results": table, "datasets": by_ds, "pooled": pooled_all,
         "lodo": lodo, "block_s": BLOCK_S,
         "range_noise": noise, "noise_levels": list(NOISE_LEVELS), "conflab_scale_check": scale_check,
         "timing_10_people": timing, "video_flicker": video, "camera_standoff_m": CAMERA_STANDOFF_M,
         "seed": args.seed, "wall_s": elapsed}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
