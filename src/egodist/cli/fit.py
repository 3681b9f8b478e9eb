"""``egodist fit``: fit Equation (1) to calibration samples and write a camera profile."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from egodist.calibration.fit import (
    FORMS,
    TooFewSamples,
    excluded_report,
    fit_forms,
    format_p,
    intrinsics_for,
    prepare_for,
    profile_from_fit,
)
from egodist.camera import DISTORTION_ALIASES, DISTORTION_MODELS, CameraError, CameraModel
from egodist.cli import _calib
from egodist.cli._args import camera_from_flags, dist_values, k_values, path_arg
from egodist.distance.profiles import BUILTIN_CAMERAS, camera_part, save_profile
from egodist.errors import EXIT_OK, EXIT_USAGE

EPILOG = """examples:
  egodist fit corridor.csv --out xtion.json
      the paper's form, D_et = k / d, from the 5x5-patch depth; writes a profile for
      egodist estimate --profile xtion.json
  egodist fit day1.csv day2.csv --form full --out cam.json
      a, b and k all free; the profile keeps the full form
  egodist fit crowd.csv --robust soft_l1 --f-scale 2 --out cam.json
      robust fit: residuals beyond 2 px weigh less (depth pixel on the wall behind a person)
  egodist fit corridor.csv --depth pixel --json fit.json
  egodist fit corridor.csv --intrinsics ost.yaml --out cam.json
      keep the camera's fx, fy, cx, cy and lens distortion in the profile (range, bearing,
      undistorted keypoints): a ROS camera_info YAML, an OpenCV calibration file, a profile,
      a built-in camera (xtion-pro) or the ROS bag the samples came from (its CameraInfo)
  egodist fit corridor.csv --K 612.3,611.8,319.5,239.5 --dist=-0.2,0.1,0,0,0 --out cam.json
      the same from numbers, e.g. those 'egodist collect' prints at the end

Both forms are fitted and printed; --form picks the one written to --out. Samples that
cannot be read, or too few usable rows at too few distances for the --form asked, are
refused before any work with exit status 2 (as is an output that is an input, a link, a
folder or a device). A fit that cannot be trusted (no convergence, k <= 0, singular
covariance) is refused with the reason and exit status 1. A parameter not significantly
different from 0 is shown with a warning.
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("fit", help="fit Equation (1) to calibration samples, write a camera profile",
                       description=__doc__.replace("``", ""), epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("samples", nargs="+", metavar="SAMPLES", type=path_arg,
                   help="samples CSV file(s) written by egodist collect")
    p.add_argument("--depth", choices=("patch", "pixel"), default="patch",
                   help="depth column used as d: 5x5 patch mean (default) or single torso pixel")
    p.add_argument("--form", choices=tuple(FORMS), default="paper",
                   help="form written to the profile: paper (a = b = 0, k free; default) or full (a, b, k free)")
    p.add_argument("--robust", choices=("soft_l1", "huber"), default=None,
                   help="robust loss instead of plain least squares")
    p.add_argument("--f-scale", type=_calib.positive_px, default=1.0, metavar="PX",
                   help="residual (D_et pixels) beyond which the robust loss down-weights (default 1.0)")
    p.add_argument("--out", type=path_arg, metavar="PROFILE.json", help="write the camera profile here")
    g = p.add_argument_group("intrinsics (one of)").add_mutually_exclusive_group()
    g.add_argument("--intrinsics", type=path_arg, metavar="FILE", default=None,
                   help="copy fx, fy, cx, cy (scaled to the samples' image size) and the distortion into the profile "
                        "from a calibration file (ROS camera_info YAML, OpenCV FileStorage YAML/XML, a profile), "
                        "a ROS bag's CameraInfo or a built-in camera (xtion-pro), so estimates also get range and "
                        "bearing")
    g.add_argument("--K", dest="K", type=k_values, metavar="FX,FY,CX,CY",
                   help="the same from numbers: pinhole intrinsics in pixels at the samples' image size")
    p.add_argument("--dist", type=dist_values, metavar="K1,K2,P1,P2[,K3]",
                   help="with --K: lens distortion coefficients (OpenCV's order; --dist=-0.2,... when the first "
                        "is negative)")
    p.add_argument("--dist-model", default=None, metavar="MODEL", choices=(*DISTORTION_MODELS, *DISTORTION_ALIASES),
                   help="with --dist: plumb_bob (default), rational_polynomial or equidistant")
    p.add_argument("--name", default=None, help="camera name stored in the profile (default: the file's stem)")
    p.add_argument("--json", type=path_arg, metavar="FILE", help="write all fit results as JSON")
    _calib.add_skip_limit(p)
    p.set_defaults(func=run)
    return p


def _fmt(v: float) -> str:
    if v == 0:
        return "<1e-300"  # underflow of the tail probability, not an exact zero
    return f"{v:.4g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.2e}"


def format_result(r) -> str:
    lines = [f"  {'param':5s} {'value':>11s} {'std.err':>10s} {'t':>9s} {'p':>10s}"]
    for p in r.params.values():
        lines.append(f"  {p.name:5s} {p.value:11.4f} {p.stderr:10.4f} {p.tvalue:9.1f} {_fmt(p.pvalue):>10s}")
    lines += [
        f"  n = {r.n} (dof {r.dof}), loss {r.loss}" + (f", f_scale {r.f_scale:g} px" if r.loss != "linear" else ""),
        f"  R^2 = {r.r_squared:.4f}   RMSE(D_et) = {r.rmse_px:.3f} px",
        f"  distance from D_et vs depth: RMSE = {r.rmse_m:.3f} m = {r.rmse_pct:.2f}% "
        f"(median |error| {r.median_abs_pct:.2f}%)",
        f"  Spearman r_s = {r.spearman_r:.4f}, p {format_p(r.spearman_p)}",
    ]
    if r.excluded.size:
        lines.append(f"  {r.excluded.size} sample(s) left out: D_et <= a")
    return "\n".join(lines)


def _intrinsics_camera(args) -> CameraModel:
    """The camera of --intrinsics (a built-in name, or any file camera_from_flags reads) or --K."""
    if args.intrinsics in BUILTIN_CAMERAS:
        return BUILTIN_CAMERAS[args.intrinsics].camera
    camera = camera_from_flags(args)
    assert camera is not None
    part = camera_part(camera)
    assert isinstance(part, CameraModel)
    return part


def run(args) -> int:
    cmd = "fit"
    intr_files = _calib.existing_files([args.intrinsics])
    if not _calib.check_outputs(cmd, [(args.out, "--out"), (args.json, "--json")], [*args.samples, *intr_files]):
        return EXIT_USAGE
    samples = _calib.load(cmd, args.samples, args.show_skipped)
    if samples is None:
        return EXIT_USAGE
    files = ", ".join(samples.files)
    try:
        data = prepare_for(samples, args.depth, args.form)
    except TooFewSamples as exc:
        return _calib.error(cmd, f"{files}: refused: {exc.reason}", EXIT_USAGE)
    _calib.report_skips(cmd, data.skipped, args.show_skipped, f"without a valid {args.depth} depth")
    intr = None
    intr_origin = None
    if args.intrinsics or args.K or args.dist or args.dist_model:
        flag = f"--intrinsics {args.intrinsics}" if args.intrinsics else "--K"
        try:
            camera = _intrinsics_camera(args)
            intr = intrinsics_for(camera, data.image_size)
            intr_origin = args.intrinsics if args.intrinsics in BUILTIN_CAMERAS else camera.origin
        except (CameraError, ValueError, RecursionError) as exc:  # a file that cannot be used
            return _calib.error(cmd, f"{flag}: {exc}", EXIT_USAGE)
    if data.rescaled:
        print(f"egodist {cmd}: note: D_et of {data.rescaled} sample(s) rescaled to "
              f"{data.image_size[0]}x{data.image_size[1]} (image sizes {data.sizes})", file=sys.stderr)
    loss = args.robust or "linear"
    print(f"samples: {data.d_et.size} usable of {len(samples) + len(samples.skipped)} rows in "
          f"{len(samples.files)} file(s); depth = {args.depth}; image {data.image_size[0]}x{data.image_size[1]}")
    results, refusals, warnings = fit_forms(samples, data, loss=loss, f_scale=args.f_scale)
    for form in FORMS:
        title = {"paper": "paper form  D_et = k / d", "full": "full form   D_et = a + k / (d - b)"}[form]
        print(f"\n{title}")
        print(format_result(results[form]) if form in results else f"  refused: {refusals[form]}")
        for w in warnings.get(form, []):
            print(f"  warning: {w}")
            print(f"egodist {cmd}: warning ({form} form): {w}", file=sys.stderr)
    for form, r in results.items():
        _calib.report_skips(cmd, excluded_report(samples, data, r), args.show_skipped, f"by the {form} form fit")
    if args.json:
        _calib.write_json(args.json, {"data": data.to_dict(), "files": samples.files,
                                      "fits": {f: r.to_dict() for f, r in results.items()},
                                      "refused": refusals, "warnings": warnings})
    if args.form not in results:
        return _calib.error(cmd, f"refused ({args.form} form): {refusals[args.form]}")
    if args.out:
        r = results[args.form]
        save_profile(profile_from_fit(r, data, samples, name=args.name or Path(args.out).stem, depth=args.depth,
                                      date=_calib.today(), intrinsics=intr_origin, intrinsic_values=intr,
                                      warnings=warnings.get(args.form, [])), args.out)
        print(f"\nprofile written: {args.out} (k = {r.k:.4f}, a = {r.a:.4f}, b = {r.b:.4f})")
    return EXIT_OK
