"""``egodist align``: store true = scale * depth + offset in a camera profile (paper Sec. 5.4)."""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from egodist.calibration.align import METHODS, fit_alignment
from egodist.calibration.refusal import Refused
from egodist.calibration.samples import DEPTH_COLUMNS, SkipReport
from egodist.camera import Alignment, CameraError, CameraModel
from egodist.cli import _calib

EPILOG = """examples:
  egodist align cam.json lab.csv
      line through (mean depth reading, true distance) at each key distance, the
      paper's way; cam.json is rewritten (atomically) with the alignment
  egodist align cam.json lab.csv --method samples --out cam-aligned.json
  egodist align cam.json lab.csv --against estimate
      align the profile's own estimate from D_et (not the depth sensor) to the truth

After this, egodist estimate --profile cam.json reports true distance.
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("align", help="store a depth -> true distance alignment in a camera profile",
                       description=__doc__.replace("``", ""), epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("profile", metavar="PROFILE", help="camera profile written by egodist fit")
    p.add_argument("samples", nargs="+", metavar="SAMPLES", help="laboratory samples CSV file(s) with true_distance_m")
    p.add_argument("--method", choices=METHODS, default="means",
                   help="means: line through the per-key-distance means (paper; default); samples: least squares "
                        "over every sample")
    p.add_argument("--against", choices=("sensor", "estimate"), default="sensor",
                   help="sensor: align the depth reading (paper; default); estimate: align the profile's own "
                        "distance from D_et")
    p.add_argument("--depth", choices=("patch", "pixel"), default="patch", help="depth column (default patch)")
    p.add_argument("--out", metavar="FILE", help="write the aligned profile here instead of rewriting PROFILE")
    _calib.add_skip_limit(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    cmd = "align"
    try:
        profile = CameraModel.load(args.profile)
    except CameraError as exc:
        return _calib.error(cmd, str(exc))
    samples = _calib.load(cmd, args.samples)
    if samples is None:
        return _calib.EXIT_REFUSED
    _calib.report_skips(cmd, samples.skipped, args.show_skipped, "while reading")
    if not samples.has_true_distance:
        return _calib.error(cmd, "refused: no row has a true_distance_m: alignment needs a laboratory set")
    if args.against == "sensor":
        ok, skipped = samples.depth(args.depth)
        measured = np.where(ok, getattr(samples, DEPTH_COLUMNS[args.depth]), np.nan)
    else:
        try:
            measured, skipped = _estimates(profile, samples)
        except CameraError as exc:
            return _calib.error(cmd, f"{args.profile}: {exc}")
    for i in np.flatnonzero(np.isfinite(measured) & ~np.isfinite(samples.true_distance_m)):
        skipped.add(*samples.where(i), "true_distance_m empty")
    _calib.report_skips(cmd, skipped, args.show_skipped, "from the alignment")
    try:
        fit = fit_alignment(measured, samples.true_distance_m, args.method)
    except Refused as exc:
        return _calib.error(cmd, f"refused: {exc.reason}")
    se = lambda v: "" if v is None else f" (SE {v:.4f})"  # noqa: E731
    print(f"alignment ({fit.method}, {fit.points} points from {fit.n_samples} samples, key distances "
          f"{', '.join(f'{k:g}' for k in fit.key_distances)} m):")
    sign = "-" if fit.offset < 0 else "+"
    print(f"  true = {fit.scale:.5f}{se(fit.scale_se)} * {args.against} {sign} {abs(fit.offset):.5f}{se(fit.offset_se)} m")
    print(f"  r = {fit.r_value:.5f}, residual RMSE {fit.rmse_m:.4f} m")
    if profile.alignment != Alignment():
        print(f"  replaces the previous alignment scale {profile.alignment.scale:g}, offset {profile.alignment.offset:g}")
    source = {**profile.source, "alignment": {**fit.to_dict(), "against": args.against, "depth": args.depth,
                                              "files": samples.files, "date": _calib.today()}}
    out = args.out or args.profile
    replace(profile, alignment=fit.alignment, source=source).save(out)
    print(f"profile written: {out}")
    return _calib.EXIT_OK


def _estimates(profile: CameraModel, samples) -> tuple[np.ndarray, SkipReport]:
    """The profile's unaligned distance from each row's D_et, at that row's image size."""
    raw = replace(profile, alignment=Alignment())
    est = np.full(len(samples), np.nan)
    sizes = set(zip(samples.image_width.tolist(), samples.image_height.tolist()))
    for w, h in sorted(sizes):
        rows = (samples.image_width == w) & (samples.image_height == h)
        est[rows] = raw.for_image(w, h).depth(samples.d_et_px[rows])
    skipped = SkipReport()
    for i in np.flatnonzero(~np.isfinite(est)):
        skipped.add(*samples.where(i), f"D_et <= a: {samples.d_et_px[i]:.4g} px has no distance in the profile")
    return est, skipped
