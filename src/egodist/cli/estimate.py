"""``egodist estimate``: the distance to every person in images."""

from __future__ import annotations

import argparse

from egodist.cli._args import (
    add_batch_arguments,
    add_camera_arguments,
    add_input_arguments,
    add_pose_arguments,
    add_scene_arguments,
    path_arg,
)

EXAMPLES = """examples:
  egodist estimate photo.jpg --hfov 60
      distances for a camera with a 60 degree horizontal field of view
  egodist estimate phone_photos/ --csv people.csv
      no camera flag: each photo's own EXIF focal length (an image without one is refused, exit 2)
  egodist estimate frames/ --camera xtion-pro --out people.jsonl --csv people.csv --annotate annotated/
      a folder (searched recursively) with the paper's Xtion Pro fit; JSON Lines, CSV and images
  egodist estimate img.png --profile my_camera.json
      a camera profile written by 'egodist fit'
  egodist estimate frames/ --keypoints openpose_json/ --fx 525
      OpenPose's --write_json output instead of the built-in MoveNet model (Neck = torso point)
  egodist estimate street.png --fx 721.5 --method paper
      the paper's ear-torso cue alone (the default, fused, combines every body segment)
  egodist estimate street.png --fx 721.5 --backend yolo --tiles on
      YOLO11n-pose (opt-in, AGPL-3.0) on overlapping tiles, for small far people
  egodist estimate corpus/ --hfov 60 --jobs 4 --out people.jsonl --csv people.csv
      four worker processes (one model each); the same files as one process writes
  egodist estimate corpus/ --hfov 60 --jobs 4 --out people.jsonl --resume
      continue a batch stopped by Ctrl-C, SIGTERM or a kill: finished images are skipped
  egodist estimate /shared/corpus/ --hfov 60 --ray auto --out people.parquet
      on the running Ray cluster (pip install 'egodist[ray]'); Parquet, one row per person (docs/scale.md)

Each person gets depth_m with a 68% and 95% interval (interval68_m, interval95_m); with the fused
method, "cues" lists every body segment measured, its depth and whether it was used.

The camera: a flag or profile, else the photo's EXIF focal length; egodist never guesses one (no
camera: exit 2 before the model loads). Every output says where it came from (camera.source, the
CSV's camera_source, a corner line on annotated images). See docs/camera.md.

Depth is along the optical axis (what a depth camera reports); range and bearing need intrinsics
(--fx, --hfov, or a profile/built-in camera that has them). Bearing is positive to the left (REP 103).
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "estimate",
        help="distance to every person in images",
        description="Distance from the camera to every person in images (Pathi et al. 2019, Equation 1).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_input_arguments(p)
    add_camera_arguments(p)
    add_pose_arguments(p)
    p.add_argument("--out", type=path_arg, metavar="FILE",
                   help="JSON Lines output, one object per image (default: stdout)")
    p.add_argument("--csv", type=path_arg, metavar="FILE", help="CSV output, one row per person")
    p.add_argument("--annotate", type=path_arg, metavar="DIR", help="write annotated images (Figure 1 style) here")
    p.add_argument("--scene", action="store_true",
                   help="add the social scene (floor positions, orientations, zones, groups) to each record; "
                        "with --annotate also a bird's-eye PNG (see 'egodist scene')")
    add_scene_arguments(p)
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    add_batch_arguments(p, "image")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from egodist.cli._images import process_images

    return process_images(args, "estimate", scene=args.scene, plot_dir=args.annotate)
