#!/usr/bin/env python3
"""Stable for small people: the same real person, shrunk inside a frame of the usual size.

For each real image (every Human3.6M frame; the KITTI people of kitti-people and kitti-more nearer
than --max-depth with a matched full-size pose), the image is scaled by s (1 down to --min-scale,
geometric steps) and pasted in the middle of a grey canvas of the original size; the camera's fx, fy
are scaled by s and cx, cy moved with the image, so the true depth is unchanged while the person is as
small as one 1/s times farther away. The pose backend is egodist's default (MoveNet MultiPose,
2 threads, wrapped in ``Tiled(mode="auto", tile_px=384)``); the person is matched as
benchmarks/accuracy.py does (the most confident pose for single-person Human3.6M, box IoU >= 0.3
with the shrunk ground-truth box for KITTI) and estimated with ``method="fused"``.

Per image and scale: found or not, the signed error of the fused depth, the 68% / 95% interval
widths relative to the estimate, how many tiles and crops around small people ran (egodist.pose.tiles). Per image:
  full-size error     the signed error at s = 1
  worst |error|       over the scales where the person is found
  within 2x           no found scale has |error| > max(2 |full-size error|, FLOOR) (FLOOR = 5%)
  max jump            the largest change of the signed error between neighbouring found scales
  widening            Spearman rank correlation of the relative 95% width against 1/s (found scales):
                      positive = the interval widens as the person shrinks

    python benchmarks/shrink.py                         # out/bench-shrink
    python benchmarks/shrink.py --sets h36m --steps 12  # a quick look
    python benchmarks/shrink.py --tiles off             # the whole image only (diagnosis)
    python benchmarks/shrink.py --tiles on --crops off  # tiles everywhere, no crops around people (diagnosis)
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import platform
import sys
import time
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from egodist.estimator import people_from_poses  # noqa: E402
from egodist.eval import READERS, box_iou, data_root  # noqa: E402
from egodist.safe_output import atomic_write_bytes, atomic_write_text  # noqa: E402
from egodist.sources.images import read_image  # noqa: E402

IOU_MIN = 0.3  # the match of benchmarks/accuracy.py
GREY = 110  # the canvas colour (benchmarks/recall.py's shrink uses the same)
FLOOR = 0.05  # "twice the full-size error" never asks for better than 5%
SETS = ("h36m", "kitti-people", "kitti-more")


def scales(min_scale: float, steps: int) -> list[float]:
    """1 down to ``min_scale`` in ``steps`` geometric steps (``steps`` + 1 scales)."""
    return [min_scale ** (i / steps) for i in range(steps + 1)]


def shrink(img: np.ndarray, s: float) -> tuple[np.ndarray, float, float]:
    """The image scaled by s, centred on a grey canvas of its own size; (canvas, x offset, y offset).
    A pixel (u, v) of the original lands at (s u + ox, s v + oy)."""
    h, w = img.shape[:2]
    if s >= 1:
        return img, 0.0, 0.0
    sw, sh = max(1, round(w * s)), max(1, round(h * s))
    small = cv2.resize(img, (sw, sh), interpolation=cv2.INTER_AREA)
    canvas = np.full_like(img, GREY)
    ox, oy = (w - sw) // 2, (h - sh) // 2
    canvas[oy:oy + sh, ox:ox + sw] = small
    # the exact map of cv2.resize: pixel centres, u' = (u + 0.5) sw / w - 0.5
    ax, ay = sw / w, sh / h
    return canvas, ox + 0.5 * ax - 0.5, oy + 0.5 * ay - 0.5


def shrunk_frame(frame, img: np.ndarray, s: float):
    """(canvas, frame with the shrunk intrinsics, a function mapping an original box to the canvas)."""
    canvas, ox, oy = shrink(img, s)
    h, w = img.shape[:2]
    ax = (max(1, round(w * s)) / w) if s < 1 else 1.0
    ay = (max(1, round(h * s)) / h) if s < 1 else 1.0
    f = replace(frame, fx=frame.fx * ax, fy=frame.fy * ay, cx=frame.cx * ax + ox, cy=frame.cy * ay + oy)

    def box(b):
        return None if b is None else (b[0] * ax + ox, b[1] * ay + oy, b[2] * ax + ox, b[3] * ay + oy)

    return canvas, f, box


def pick(frame, poses, gt_box):
    """The pose accuracy.py would match to the person: the most confident one (single person), else the
    best box IoU >= IOU_MIN."""
    if frame.single_person:
        return max(poses, key=lambda p: p.score, default=None)
    best = max(poses, key=lambda p: box_iou(p.box, gt_box), default=None)
    return best if best is not None and box_iou(best.box, gt_box) >= IOU_MIN else None


def estimate(pose, frame):
    cam = replace(frame.camera(), pitch_deg=frame.pitch_deg)
    return people_from_poses([pose], cam, method="fused")[0]


def subjects(data: Path, sets, max_depth: float, backend, limit: int | None):
    """[(frame, person index, full-size pose)] of the people the benchmark shrinks."""
    out = []
    for name in sets:
        folder = data / name
        if not folder.is_dir():
            print(f"shrink: {folder} absent; skipping that set")
            continue
        for frame in READERS[name](folder):
            people = [(i, g) for i, g in enumerate(frame.people) if frame.single_person or g.depth_m < max_depth]
            if not people:
                continue
            img = read_image(frame.image_path)
            poses = backend(img)
            for i, g in people:
                pose = pick(frame, poses, g.box)
                if pose is not None and estimate(pose, frame).depth_m is not None:
                    out.append((frame, i, img))
    return out[:limit] if limit else out


def spearman(x, y) -> float:
    if len(x) < 3:
        return float("nan")
    rx, ry = (np.argsort(np.argsort(v)).astype(float) for v in (x, y))
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def run_subject(frame, pi, img, backend, ss):
    g = frame.people[pi]
    rows = []
    full_h = None
    for s in ss:
        canvas, f, box = shrunk_frame(frame, img, s)
        t0 = time.perf_counter()
        poses = backend(canvas)
        dt = time.perf_counter() - t0
        gt_box = box(g.box)
        pose = pick(f, poses, gt_box)
        est = estimate(pose, f) if pose is not None else None
        found = est is not None and est.depth_m is not None
        ref_box = gt_box if gt_box is not None else (pose.box if pose is not None else None)
        if full_h is None and ref_box is not None:
            full_h = (ref_box[3] - ref_box[1]) / s
        row = {"scale": round(s, 4), "person_px": None if full_h is None else round(full_h * s, 1),
               "found": found, "tiles": int(getattr(backend, "last_tiles", 0)),
               "crops": int(getattr(backend, "last_crops", 0)), "seconds": round(dt, 3)}
        if found:
            d, z = est.depth_m, g.depth_m
            row.update(error=(d - z) / z, depth_m=d,
                       i68=[(est.interval68_m[0] - z) / z, (est.interval68_m[1] - z) / z] if est.interval68_m else None,
                       i95=[(est.interval95_m[0] - z) / z, (est.interval95_m[1] - z) / z] if est.interval95_m else None,
                       w68=(est.interval68_m[1] - est.interval68_m[0]) / d if est.interval68_m else None,
                       w95=(est.interval95_m[1] - est.interval95_m[0]) / d if est.interval95_m else None,
                       cues=len(est.cues))
        rows.append(row)
    return {"set": frame.dataset, "image": frame.name, "person": pi, "category": g.category,
            "true_depth_m": round(g.depth_m, 3), "rows": rows, **summarise(rows)}


def summarise(rows):
    found = [r for r in rows if r["found"]]
    full = rows[0]["error"] if rows[0]["found"] else None
    out = {"full_error": full, "found_scales": len(found), "scales": len(rows),
           "smallest_found_px": min((r["person_px"] for r in found if r["person_px"]), default=None),
           # the intervals are relative to the truth: it is inside where the bounds straddle 0
           "held95": sum(r["i95"][0] <= 0 <= r["i95"][1] for r in found if r.get("i95") is not None)}
    if full is None or not found:
        return {**out, "worst": None, "bound": None, "within": None, "max_jump": None, "widening": None}
    worst = max(abs(r["error"]) for r in found)
    bound = max(2 * abs(full), FLOOR)
    jumps = [abs(b["error"] - a["error"]) for a, b in zip(rows, rows[1:]) if a["found"] and b["found"]]
    wid = [(1 / r["scale"], r["w95"]) for r in found if r.get("w95") is not None]
    return {**out, "worst": worst, "bound": bound, "within": worst <= bound,
            "max_jump": max(jumps, default=0.0),
            "widening": spearman([a for a, _ in wid], [b for _, b in wid]) if wid else None}


def pct(v, nd=1, sign=False):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{100 * v:+.{nd}f}%" if sign else f"{100 * v:.{nd}f}%"


def signed(v) -> str:
    return "-" if v is None or math.isnan(v) else f"{v:+.2f}"


def subject_table(res) -> str:
    lines = [f"### {res['set']} {res['image']} person {res['person']} ({res['category']}, "
             f"true depth {res['true_depth_m']:.2f} m)", "",
             "| scale | person px | found | tiles | crops | error | 68% width | 95% width | cues |", "|" + "---|" * 9]
    for r in res["rows"]:
        lines.append(f"| {r['scale']:.3f} | {r['person_px'] or '-'} | {'yes' if r['found'] else 'no'} | "
                     f"{r['tiles']} | {r.get('crops', 0)} | "
                     f"{pct(r.get('error'), sign=True)} | {pct(r.get('w68'))} | {pct(r.get('w95'))} | "
                     f"{r.get('cues', '-')} |")
    return "\n".join(lines)


def summary_table(results) -> str:
    lines = ["| set | image | person | true depth m | found / scales | smallest found px | full-size error | "
             "worst \\|error\\| | bound | within 2x | max jump | widening (Spearman) | 95% holds the truth |",
             "|" + "---|" * 13]
    for r in results:
        within = "-" if r["within"] is None else ("yes" if r["within"] else "**no**")
        lines.append(f"| {r['set']} | {r['image']} | {r['person']} | {r['true_depth_m']:.2f} | "
                     f"{r['found_scales']}/{r['scales']} | {r['smallest_found_px'] or '-'} | "
                     f"{pct(r['full_error'], sign=True)} | {pct(r['worst'])} | {pct(r['bound'])} | {within} | "
                     f"{pct(r['max_jump'])} | {signed(r['widening'])} | {r['held95']}/{r['found_scales']} |")
    return "\n".join(lines)


def totals(results) -> dict:
    judged = [r for r in results if r["within"] is not None]
    jumps = [r["max_jump"] for r in judged]
    wid = [r["widening"] for r in judged if r["widening"] is not None and not math.isnan(r["widening"])]
    by_set = {}
    for r in judged:
        by_set.setdefault(r["set"], []).append(r["within"])
    return {"images": len(results), "judged": len(judged), "within": sum(r["within"] for r in judged),
            "within_by_set": {k: [sum(v), len(v)] for k, v in by_set.items()},
            "median_max_jump": float(np.median(jumps)) if jumps else None,
            "worst_max_jump": max(jumps, default=None),
            "median_widening": float(np.median(wid)) if wid else None,
            "widening_positive": sum(w > 0 for w in wid), "widening_n": len(wid),
            "held95": sum(r["held95"] for r in results), "found_scales": sum(r["found_scales"] for r in results),
            "beyond_2x_held_at_every_scale": sum(r["held95"] == r["found_scales"] for r in judged
                                                 if not r["within"]),
            "beyond_2x": sum(not r["within"] for r in judged)}


def plot(results, path: Path):
    import matplotlib.ticker
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(results)
    cols = min(6, max(1, n))
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(3.0 * cols, 2.4 * nrows + 0.4))
    FigureCanvasAgg(fig)  # its own canvas: no pyplot state
    axes = fig.subplots(nrows, cols, squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax, res in zip(axes.flat, results):
        pts = [r for r in res["rows"] if r["found"] and r["person_px"]]
        if pts:
            x = [r["person_px"] for r in pts]
            for key, alpha, lab in (("i95", 0.15, "95% interval"), ("i68", 0.3, "68% interval")):
                band = [(xx, r[key]) for xx, r in zip(x, pts) if r.get(key)]
                if band:
                    ax.fill_between([b[0] for b in band], [100 * b[1][0] for b in band],
                                    [100 * b[1][1] for b in band], color="C0", alpha=alpha, lw=0, label=lab)
            ax.plot(x, [100 * r["error"] for r in pts], "o-", color="C3", ms=3, lw=1, label="fused error")
        miss = [r["person_px"] for r in res["rows"] if not r["found"] and r["person_px"]]
        if miss:
            ax.plot(miss, [0] * len(miss), "x", color="k", ms=4, label="not found")
        if res["bound"] is not None:
            for sgn in (1, -1):
                ax.axhline(sgn * 100 * res["bound"], color="C1", ls="--", lw=0.8,
                           label="bound max(2|full|, 5%)" if sgn == 1 else None)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(matplotlib.ticker.FixedLocator([10, 20, 50, 100, 200, 400]))
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.set_ylim(-100, 100)
        ax.set_title(f"{res['set']} {Path(res['image']).stem[:18]} #{res['person']} ({res['true_depth_m']:.1f} m)",
                     fontsize=7)
        ax.tick_params(labelsize=6)
        ax.set_xlabel("person height (px)", fontsize=7)
        ax.set_ylabel("depth error (%)", fontsize=7)
    if n:
        axes.flat[0].legend(fontsize=5, loc="lower left")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    atomic_write_bytes(path, buf.getvalue())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=data_root())
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "bench-shrink")
    ap.add_argument("--sets", default=",".join(SETS), help=f"comma list of {', '.join(SETS)}")
    ap.add_argument("--max-depth", type=float, default=15.0, help="KITTI people nearer than this (m)")
    ap.add_argument("--min-scale", type=float, default=0.08)
    ap.add_argument("--steps", type=int, default=16, help="geometric steps from 1 to --min-scale")
    ap.add_argument("--tiles", choices=("auto", "on", "off"), default="auto")
    ap.add_argument("--crops", choices=("on", "off"), default="on",
                    help="off: tiles and the whole image only, no crops around small people (diagnosis)")
    ap.add_argument("--limit", type=int, default=None, help="at most this many people (a quick look)")
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"shrink: no data folder at {args.data}; skipping")
        return 0
    from egodist.pose.movenet import MoveNet
    from egodist.pose.tiles import Tiled

    base = MoveNet(num_threads=2)
    backend = base if args.tiles == "off" else Tiled(base, mode=args.tiles, tile_px=384,
                                                                 refine=args.crops == "on")
    t0 = time.perf_counter()
    subs = subjects(args.data, [s.strip() for s in args.sets.split(",") if s.strip()], args.max_depth, backend,
                    args.limit)
    if not subs:
        print("shrink: no people to shrink; nothing to do")
        return 0
    ss = scales(args.min_scale, args.steps)
    results = [run_subject(frame, pi, img, backend, ss) for frame, pi, img in subs]
    took = time.perf_counter() - t0
    tot = totals(results)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    machine = f"{platform.machine()}, {os.cpu_count()} CPU cores, {platform.python_version()}"
    head = [f"# egodist shrink benchmark\n\n{stamp}; {machine}; backend {backend.name} (tiles {args.tiles}); "
            f"crops {args.crops}; {len(ss)} scales {ss[0]:.2f}..{ss[-1]:.3f}; "
            f"KITTI people nearer than {args.max_depth:g} m; "
            f"{took:.0f} s\n",
            f"Within 2x: every found scale's |error| <= max(2 |full-size error|, {FLOOR:.0%}). Max jump: the "
            "largest change of the signed error between neighbouring found scales. Widening: Spearman of the "
            "95% interval's relative width against 1/s.\n",
            f"**{tot['within']} of {tot['judged']} people within 2x** "
            f"({', '.join(f'{k} {v[0]}/{v[1]}' for k, v in tot['within_by_set'].items())}); max jump median "
            f"{pct(tot['median_max_jump'])}, worst {pct(tot['worst_max_jump'])}; widening median "
            f"{signed(tot['median_widening'])}, positive for "
            f"{tot['widening_positive']} of {tot['widening_n']}. The 95% interval holds the truth at "
            f"{tot['held95']} of {tot['found_scales']} found scales (the same people at several scales: not "
            f"independent, so no binomial band); of the {tot['beyond_2x']} people beyond 2x, "
            f"{tot['beyond_2x_held_at_every_scale']} have the truth inside it at every scale.\n",
            "## Summary\n", summary_table(results), "", "## Per image\n"]
    text = "\n".join(head + [subject_table(r) + "\n" for r in results])
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "results.md", text)
    atomic_write_text(args.out / "results.json", json.dumps(
        {"stamp": stamp, "machine": machine, "backend": backend.name, "tiles": args.tiles, "scales": ss,
         "floor": FLOOR, "totals": tot, "people": results}, indent=1, default=float) + "\n")
    plot(results, args.out / "error_vs_height.png")
    print("\n".join(head[:3]))
    print(summary_table(results))
    print(f"\nwrote {args.out}/results.md, results.json, error_vs_height.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
