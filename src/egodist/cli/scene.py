"""``egodist scene``: where everyone stands, which way they face, and who talks with whom."""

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
  egodist scene photo.jpg --hfov 60 --camera-height 1.2 --plot out/birdseye
      floor positions, orientations, Hall zones and F-formations; a bird's-eye PNG per image
  egodist scene frames/ --fx 525 --camera-height 1.1 --pitch 10 --out scene.jsonl --annotate out/img
      a camera 1.1 m up, pitched down 10 degrees; JSON Lines (key "scene") and annotated images
  egodist scene frames/ --keypoints openpose_json/ --fx 525
      OpenPose JSON instead of the built-in MoveNet model

Positions are ROS REP 103 (x forward, y left, z up) on the floor below the camera (at the camera
when --camera-height is not given); orientations are floor yaw in degrees, 0 = forward, + = left.
Zones: intimate < 0.45 m, personal < 1.2 m, social < 3.6 m, public beyond (Hall 1966).
The camera: a flag or profile, else each photo's EXIF focal length; none: exit 2 (docs/camera.md).
Groups: GCFF (Setti et al. 2015) on positions and body orientations. See docs/scene.md.
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "scene",
        help="floor positions, orientations, proxemic zones and conversational groups",
        description="The social scene in images: positions on the floor, body/head orientation, "
                    "Hall's proxemic zones and F-formations (GCFF).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_input_arguments(p)
    add_camera_arguments(p)
    add_pose_arguments(p)
    add_scene_arguments(p)
    p.add_argument("--out", type=path_arg, metavar="FILE",
                   help="JSON Lines output, one object per image (default: stdout)")
    p.add_argument("--plot", type=path_arg, metavar="DIR", help="write a bird's-eye PNG per image here")
    p.add_argument("--annotate", type=path_arg, metavar="DIR", help="write annotated images here")
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    add_batch_arguments(p, "image")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from egodist.cli._images import process_images

    return process_images(args, "scene", scene=True, plot_dir=args.plot)
