"""``egodist collect``: calibration samples from RGB-D recordings and cameras."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from egodist.cli._args import add_pose_arguments, make_backend, path_arg

EXAMPLES = """examples:
  egodist collect corridor.bag --out samples.csv
      a ROS 1 bag (colour, aligned depth and camera_info topics found automatically)
  egodist collect rosbag2_2024_05_01/ --out samples.csv --color-topic /camera/color/image_raw/compressed
      a ROS 2 bag folder, choosing the colour topic
  egodist collect rgbd_dataset_freiburg1_xyz/ --out samples.csv --interval 1
      a TUM RGB-D sequence, one frame a second
  egodist collect lab_2m/ --out lab.csv --true-distance 2.0 --fps 30 --snapshots audit/ --blur-faces
      a folder color/ + depth/ recorded with the person standing at 2 m
  egodist collect realsense --out samples.csv --duration 600
      ten minutes from a live RealSense (pip install 'egodist[realsense]')
  egodist collect corridor.bag --out samples.csv --resume
      continue an interrupted run: frames already in samples.csv are not collected again
  egodist collect lab_2m/ --out lab.csv --fps 30 --intrinsics ost.yaml
      a folder has no intrinsics of its own: name the calibration file, and the command it ends
      with ('egodist fit lab.csv --intrinsics ost.yaml --out cam.json') keeps it in the profile

The colour camera's intrinsics (the bag's CameraInfo, TUM's published calibration, the device's,
or --intrinsics FILE) are printed at the end with the 'egodist fit' command that stores them in
the profile (fit --intrinsics FILE, or --K fx,fy,cx,cy --dist ...); the samples need none.

Every sampled frame: MoveNet on the colour image, D_et (ear to torso point) per person, and the
depth at the torso pixel from the aligned depth image: the pixel itself and the mean of the
valid pixels of the 5x5 patch around it (0 and NaN are no reading). One row per person.
A sample is always the paper's D_et (what 'egodist fit' fits Equation 1 to), so collect has no
--method; the depth image is required (a bag without a depth topic is refused).

--out is appended to, never replaced: it may not be one of the recording's files, a symbolic
link, a folder or a block device (a FIFO or a character device such as /dev/null is streamed to).

exit status: 0 all sampled frames used; 1 finished, but some frames were skipped as bad (each
named on stderr); 2 bad arguments, unusable source or refused output (nothing written); 3 the
output could not be written mid-run (rows already written are whole: fix it and --resume);
130 interrupted by Ctrl-C or SIGTERM (--resume continues).
"""


def _number(what: str, *, low: float, low_ok: bool, high: float = math.inf):
    """An argparse type: a finite number in [low or (low, high]; the range is in the message."""
    rng = f"{'at least' if low_ok else 'more than'} {low:g}" + ("" if high == math.inf else f" and at most {high:g}")

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r} (give {what}, {rng})") from None
        if not (math.isfinite(v) and (v >= low if low_ok else v > low) and v <= high):
            raise argparse.ArgumentTypeError(f"must be a finite number of {what}, {rng}; got {text}")
        return v

    return parse


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "collect",
        help="calibration samples (D_et + depth at the torso) from RGB-D recordings and cameras",
        description="Record calibration samples from an RGB-D camera or recording: D_et and the "
                    "depth at the torso point, one frame every --interval seconds (paper, Sections 4.3 and 5.3).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="SOURCE", type=path_arg,
                   help="folder of colour + depth images, TUM RGB-D folder, ROS bag (.bag, ROS 2 bag folder), "
                        "or a camera: realsense[:SERIAL], openni2[:INDEX]")
    p.add_argument("--out", type=path_arg, required=True, metavar="SAMPLES.csv",
                   help="samples CSV to write (appended frame by frame)")
    p.add_argument("--resume", action="store_true",
                   help="continue an existing --out: frames of SOURCE already in it are not collected again "
                        "(also how to add another recording to a file)")
    g = p.add_argument_group("sampling")
    g.add_argument("--interval", type=_number("seconds", low=0, low_ok=True), default=2.0, metavar="SECONDS",
                   help="seconds between sampled frames: source time for recordings, wall time for cameras; "
                        "0 = every frame (default 2, as the paper)")
    g.add_argument("--max-depth", type=_number("metres", low=0, low_ok=False), default=5.99, metavar="M",
                   help="drop rows whose depth reading is at or beyond this (default 5.99, the Xtion's range)")
    g.add_argument("--true-distance", type=_number("metres", low=0, low_ok=False), default=None, metavar="M",
                   help="laboratory sets: the distance the person stood at, written to every row")
    g = p.add_argument_group("source")
    g.add_argument("--depth-scale", type=_number("depth units per metre", low=0, low_ok=False), default=None,
                   metavar="UNITS",
                   help="16-bit depth units per metre (default 1000 = millimetres; 5000 for TUM RGB-D)")
    g.add_argument("--tolerance", type=_number("seconds", low=0, low_ok=True, high=60), default=0.02, metavar="SECONDS",
                   help="largest colour-depth time difference when pairing by timestamp (default 0.02)")
    g.add_argument("--fps", type=_number("frames per second", low=0, low_ok=False, high=100_000), default=None,
                   help="frame rate of a folder whose file names are not timestamps; camera frame rate (default 30)")
    g.add_argument("--color-topic", metavar="TOPIC", help="bag colour topic (Image or CompressedImage)")
    g.add_argument("--depth-topic", metavar="TOPIC", help="bag depth topic aligned to colour (16UC1 or 32FC1 Image)")
    g.add_argument("--size", default="640x480", metavar="WxH", help="camera resolution (default 640x480)")
    g.add_argument("--duration", type=_number("seconds", low=0, low_ok=False), default=None, metavar="SECONDS",
                   help="cameras: stop after this long (default: until Ctrl-C)")
    g.add_argument("--source-name", metavar="NAME",
                   help="the 'source' column (default: the recording's file or folder name, or the camera)")
    g.add_argument("--intrinsics", type=path_arg, metavar="FILE",
                   help="the colour camera's calibration (ROS camera_info YAML, OpenCV FileStorage YAML/XML, a "
                        "profile), checked before any work and named in the 'egodist fit' command printed at the end "
                        "in place of the source's own intrinsics")
    add_pose_arguments(p, method=False)  # no --method: a sample is the paper's D_et, whatever run uses
    g = p.add_argument_group("audit")
    g.add_argument("--snapshots", type=path_arg, metavar="DIR",
                   help="write the annotated frames that produced rows here")
    g.add_argument("--blur-faces", action="store_true", help="blur each head in the snapshots (as the paper did)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _fail(msg: str, code: int) -> int:
    print(f"egodist collect: {msg}", file=sys.stderr)
    return code


def _recording_files(spec: str):
    """The files of SOURCE when it is a path (lazily: only walked when --out already exists)."""
    p = Path(spec)
    if not p.exists():
        return
    yield p
    if p.is_dir():
        yield from p.rglob("*")


def fit_command(out: str, *, intrinsics: str | None = None, K: tuple[float, float, float, float] | None = None,
                distortion=None) -> str:
    """The 'egodist fit' command that keeps this camera in the profile."""
    if intrinsics is not None:
        flags = f"--intrinsics {intrinsics}"
    else:
        assert K is not None
        flags = "--K=" + ",".join(f"{v:.6g}" for v in K)
        if distortion is not None:
            flags += " --dist=" + ",".join(f"{c:.6g}" for c in distortion.coeffs)
            if distortion.model != "plumb_bob":
                flags += f" --dist-model {distortion.model}"
    return f"egodist fit {out} {flags} --out PROFILE.json"


def _report_camera(args: argparse.Namespace, source, camera_file) -> None:
    """The colour camera's intrinsics and the fit command that stores them (stderr)."""
    say = lambda msg: print(f"egodist collect: {msg}", file=sys.stderr)  # noqa: E731
    if camera_file is not None:
        c = camera_file
        size = f" at {c.image_size[0]}x{c.image_size[1]}" if c.image_size else ""
        pp = f" cx={c.cx:.2f} cy={c.cy:.2f}" if c.cx is not None and c.cy is not None else ""
        say(f"colour intrinsics from --intrinsics {args.intrinsics}: fx={c.fx:.2f} fy={c.fy:.2f}{pp}{size}")
        say(f"keep them in the profile: {fit_command(args.out, intrinsics=args.intrinsics)}")
        return
    i = source.intrinsics
    if i is None:
        say("the source has no intrinsics: give the calibration to fit with --intrinsics FILE or "
            "--K fx,fy,cx,cy to keep them in the profile")
        return
    where = f" ({i.origin})" if i.origin else ""
    dist = f", distortion {i.distortion.model} {list(i.distortion.coeffs)}" if i.distortion else ""
    say(f"colour intrinsics from the source{where}: fx={i.fx:.2f} fy={i.fy:.2f} "
        f"cx={i.cx:.2f} cy={i.cy:.2f} at {i.width}x{i.height}{dist}")
    say(f"keep them in the profile: {fit_command(args.out, K=(i.fx, i.fy, i.cx, i.cy), distortion=i.distortion)}")


def run(args: argparse.Namespace) -> int:
    from egodist.calibration.collect import CollectOptions, CollectStats, collect, existing_rows
    from egodist.camera import CameraError
    from egodist.cli._args import intrinsics_from_path
    from egodist.errors import EXIT_INTERRUPTED, EXIT_SOME_FAILED, EXIT_USAGE, OutputError
    from egodist.pose.movenet import ModelError
    from egodist.safe_output import check_output, check_output_dir
    from egodist.sources.base import SourceError
    from egodist.sources.rgbd.devices import parse_size
    from egodist.sources.rgbd.open import open_rgbd

    camera_file = None
    if args.intrinsics:
        try:
            camera_file = intrinsics_from_path(args.intrinsics)
        except CameraError as exc:
            return _fail(str(exc), EXIT_USAGE)
    if args.blur_faces and not args.snapshots:
        return _fail("--blur-faces applies to --snapshots: give --snapshots DIR", EXIT_USAGE)
    if args.out == "-":
        return _fail("--out -: samples are appended to a file and resumed from it; give a file name", EXIT_USAGE)
    out = Path(args.out)
    try:  # before any work: never a file of the recording, a link, a folder or a block device
        check_output(out, "--out", inputs=_recording_files(args.source), stream_ok=True)
        if args.snapshots:
            check_output_dir(args.snapshots, "--snapshots")
        have = existing_rows(out) if out.is_file() else 0
    except OutputError as exc:
        return _fail(str(exc), EXIT_USAGE)
    except OSError as exc:
        return _fail(f"{out}: cannot read ({exc.strerror or exc})", EXIT_USAGE)
    if have and not args.resume:
        return _fail(f"{out} already holds {have} rows: pass --resume to continue it (frames of SOURCE "
                     "already there are not collected again) or choose another --out", EXIT_USAGE)
    try:
        source = open_rgbd(
            args.source, depth_scale=args.depth_scale, tolerance=args.tolerance, fps=args.fps,
            color_topic=args.color_topic, depth_topic=args.depth_topic, size=parse_size(args.size),
            duration=args.duration,
        )
    except SourceError as exc:
        return _fail(str(exc), EXIT_USAGE)
    if args.source_name:
        source.name = args.source_name
    if not source.timed and args.interval > 0:
        return _fail(f"{args.source}: the frames have no timestamps (file names are not times): pass "
                     "--fps N (the rate they were recorded at), or --interval 0 to take every frame", EXIT_USAGE)
    opts = CollectOptions(
        interval=args.interval, max_depth=args.max_depth, min_score=args.min_score,
        true_distance=math.nan if args.true_distance is None else args.true_distance,
        snapshots=Path(args.snapshots) if args.snapshots else None, blur_faces=args.blur_faces,
        resume=args.resume,
    )
    try:
        backend = make_backend(args)
    except ModelError as exc:
        return _fail(str(exc), EXIT_USAGE)
    stats = CollectStats()
    try:
        collect(source, out, backend, opts, progress=not args.quiet, stats=stats)
    except SourceError as exc:
        print(f"egodist collect: {stats.summary()}", file=sys.stderr)
        return _fail(str(exc), EXIT_USAGE)
    except OutputError as exc:
        return _fail(str(exc), EXIT_SOME_FAILED)
    except KeyboardInterrupt:
        print(f"egodist collect: interrupted; {stats.summary()}. Rows written are whole: run again "
              "with --resume to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"egodist collect: {out}: {stats.summary()}", file=sys.stderr)
    _report_camera(args, source, camera_file)
    if stats.bad_frames:
        return _fail(f"{stats.bad_frames} frames or messages were skipped as bad (named above)", 1)
    return 0
