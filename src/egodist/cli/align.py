"""``egodist align``: store true = scale * depth + offset in a camera profile (paper Sec. 5.4)."""

from __future__ import annotations

import argparse
import json
import math
import os

from egodist.calibration.align import AGAINST, METHODS, aligned_profile, fit_alignment, measured_distances, shortfall
from egodist.calibration.refusal import Refused
from egodist.camera import CameraError
from egodist.cli import _calib
from egodist.cli._args import path_arg
from egodist.distance.equation1 import Alignment
from egodist.distance.profiles import Profile, save_profile
from egodist.distance.profiles import load_profile as read_profile
from egodist.errors import EXIT_OK, EXIT_USAGE
from egodist.output.writers import finite_or_none

EPILOG = """examples:
  egodist align cam.json lab.csv
      line through (mean depth reading, true distance) at each key distance, the
      paper's way; cam.json is rewritten (atomically) with the alignment
  egodist align cam.json lab.csv --method samples --out cam-aligned.json
  egodist align cam.json lab.csv --against estimate
      align the profile's own estimate from D_et (not the depth sensor) to the truth

After this, egodist estimate --profile cam.json reports true distance.

A profile or samples that cannot be read, fewer than 2 key distances (--method means) or 3
samples at 2 distances (--method samples), or an output that is an input, a link, a folder
or a device, are refused before any work (exit status 2); an absurd alignment (scale <= 0)
is refused with exit status 1. PROFILE is rewritten only when it is a regular file (not a
link): give --out otherwise.
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("align", help="store a depth -> true distance alignment in a camera profile",
                       description=__doc__.replace("``", ""), epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("profile", metavar="PROFILE", type=path_arg, help="camera profile written by egodist fit")
    p.add_argument("samples", nargs="+", metavar="SAMPLES", type=path_arg,
                   help="laboratory samples CSV file(s) with true_distance_m")
    p.add_argument("--method", choices=METHODS, default="means",
                   help="means: line through the per-key-distance means (paper; default); samples: least squares "
                        "over every sample")
    p.add_argument("--against", choices=AGAINST, default="sensor",
                   help="sensor: align the depth reading (paper; default); estimate: align the profile's own "
                        "distance from D_et")
    p.add_argument("--depth", choices=("patch", "pixel"), default="patch", help="depth column (default patch)")
    p.add_argument("--out", type=path_arg, metavar="FILE",
                   help="write the aligned profile here instead of rewriting PROFILE")
    _calib.add_skip_limit(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    cmd = "align"
    out = args.out or args.profile
    # The profile is rewritten in place by default (that is the command's job); it may never be
    # one of the samples files, and --out may be neither a samples file nor, spelt otherwise, the
    # profile's link.
    inputs = [*args.samples] if args.out is None else [*args.samples, args.profile]
    if args.out is not None and _same_file(args.out, args.profile):
        inputs = list(args.samples)  # --out naming the profile itself is the default, spelt out
    if not _calib.check_outputs(cmd, [(out, "--out" if args.out else "PROFILE")], inputs):
        return EXIT_USAGE
    profile = load_profile(cmd, args.profile)
    if profile is None:
        return EXIT_USAGE
    samples = _calib.load(cmd, args.samples, args.show_skipped)
    if samples is None:
        return EXIT_USAGE
    files = ", ".join(samples.files)
    if not samples.has_true_distance:
        return _calib.error(cmd, f"{files}: refused: no row has a true_distance_m: alignment needs a laboratory "
                                 f"set; {_calib.usable_rows(samples, args.depth)}; "
                                 "it needs at least 2 rows at 2 or more key distances", EXIT_USAGE)
    try:
        measured, skipped = measured_distances(profile, samples, args.against, args.depth)
    except (CameraError, ValueError) as exc:
        return _calib.error(cmd, f"{args.profile}: {exc}", EXIT_USAGE)
    _calib.report_skips(cmd, skipped, args.show_skipped, "from the alignment")
    short = shortfall(measured, samples.true_distance_m, args.method)
    if short is not None:
        return _calib.error(cmd, f"{files}: refused: {short[0]} ({len(samples.skipped)} skipped as malformed, "
                                 f"{len(skipped)} left out of the alignment); {short[1]}", EXIT_USAGE)
    try:
        fit = fit_alignment(measured, samples.true_distance_m, args.method)
    except Refused as exc:
        return _calib.error(cmd, f"{files}: refused: {exc.reason}")
    se = lambda v: "" if v is None else f" (SE {v:.4f})"  # noqa: E731
    print(f"alignment ({fit.method}, {fit.points} points from {fit.n_samples} samples, key distances "
          f"{', '.join(f'{k:g}' for k in fit.key_distances)} m):")
    sign = "-" if fit.offset < 0 else "+"
    print(f"  true = {fit.scale:.5f}{se(fit.scale_se)} * {args.against} {sign} "
          f"{abs(fit.offset):.5f}{se(fit.offset_se)} m")
    print(f"  r = {fit.r_value:.5f}, residual RMSE {fit.rmse_m:.4f} m")
    previous = profile.equation1.alignment
    if previous != Alignment():
        print(f"  replaces the previous alignment scale {previous.scale:g}, offset {previous.offset:g}")
    save_profile(aligned_profile(profile, fit, against=args.against, depth=args.depth, files=samples.files,
                                 date=_calib.today()), out)
    print(f"profile written: {out}")
    return EXIT_OK


def _same_file(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b) and not os.path.islink(a)
    except (OSError, ValueError):
        return False


def load_profile(cmd: str, path: str) -> Profile | None:
    """The profile, or None after a message naming it: unreadable, not JSON, not UTF-8, nested too
    deeply, wrong types, or non-finite numbers (JSON's NaN / Infinity extensions)."""
    try:
        profile = read_profile(path)
    except CameraError as exc:
        text = str(exc)
        _calib.error(cmd, text if path in text else f"{path}: {text}")
        return None
    except UnicodeDecodeError as exc:
        _calib.error(cmd, f"{path}: camera profile is not UTF-8 text (byte {exc.start}: {exc.reason})")
        return None
    except RecursionError:
        _calib.error(cmd, f"{path}: camera profile is nested too deeply to be a profile")
        return None
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError) as exc:
        _calib.error(cmd, f"{path}: invalid camera profile ({type(exc).__name__}: {exc})")
        return None
    eq = profile.equation1
    numbers = {"k": eq.k, "a": eq.a, "b": eq.b, "alignment.scale": eq.alignment.scale,
               "alignment.offset": eq.alignment.offset}
    bad = [f"{n} = {v!r}" for n, v in numbers.items() if not (isinstance(v, float) and math.isfinite(v))]
    if bad or not eq.k > 0:
        _calib.error(cmd, f"{path}: invalid camera profile: {', '.join(bad) or f'k = {eq.k!r}'} "
                          "(each must be a finite number, k > 0)")
        return None
    try:
        json.dumps(finite_or_none(profile.camera.source), allow_nan=False)
    except (TypeError, ValueError, RecursionError):
        _calib.error(cmd, f"{path}: invalid camera profile: 'source' holds values that are not JSON")
        return None
    return profile
