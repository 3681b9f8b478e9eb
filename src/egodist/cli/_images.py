"""``egodist estimate`` and ``egodist scene`` over images: the flags parsed into the batch's settings
(``settings_from_args``), then handed over to egodist.batch.images with the paths."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from egodist.batch.settings import ImageBatchSettings
from egodist.camera import CameraError
from egodist.cli._args import backend_spec, camera_from_args, check_scene_arguments


class UsageError(Exception):
    """Flags that cannot make a batch: said on stderr, exit 2 before any work."""


def _parse_size(text: str) -> tuple[int, int]:
    from egodist.sources.images import parse_size

    try:
        return parse_size(text)
    except ValueError as exc:
        raise CameraError(f"--image-size: {exc}") from None


def process_images(args: argparse.Namespace, prog: str, *, scene: bool, plot_dir: str | None) -> int:
    """The image batch of ``estimate`` and ``scene`` (egodist.batch.images.run_image_batch)."""
    from egodist.batch.images import run_image_batch
    from egodist.errors import EXIT_USAGE

    try:
        settings = settings_from_args(args, prog, scene=scene, plot_dir=plot_dir)
    except UsageError as exc:
        print(f"egodist {prog}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return run_image_batch(list(args.paths), settings)


def settings_from_args(args: argparse.Namespace, prog: str, *, scene: bool,
                       plot_dir: str | None) -> ImageBatchSettings:
    """The image batch's settings from the command's flags; UsageError for flags that cannot make one
    (checked in this order, the first one said)."""
    from egodist.batch.journal import settings_digest
    from egodist.batch.work import ImageSettings
    from egodist.distance.methods import METHODS
    from egodist.pose.spec import cores

    try:
        camera = camera_from_args(args)
        if args.keypoints and not args.paths and not args.image_size:
            raise CameraError("--keypoints without images needs --image-size WxH")
        size = _parse_size(args.image_size) if args.image_size else None
        if scene:
            check_scene_arguments(args, camera)
    except CameraError as exc:
        raise UsageError(str(exc)) from None
    if not args.paths and not args.keypoints:
        raise UsageError("give at least one image or folder (see --help)")
    if args.method not in METHODS:
        raise UsageError(f"unknown --method {args.method!r}; choose from {', '.join(sorted(METHODS))}")
    if args.keypoints and not Path(args.keypoints).is_dir():
        raise UsageError(f"{args.keypoints}: keypoint folder not found")
    workers = 1 if args.ray else args.jobs
    # Ray: one actor per CPU, one inference thread each (unless --threads)
    spec = None if args.keypoints else backend_spec(args, cores() if args.ray else workers)
    work = ImageSettings(camera, spec, args.method, args.min_score, size, scene=scene,
                         camera_height=getattr(args, "camera_height", None), pitch=getattr(args, "pitch", None),
                         annotate=args.annotate, plot_dir=plot_dir, summaries=not args.quiet)
    return ImageBatchSettings(prog, work, keypoints=args.keypoints, out=args.out, csv=getattr(args, "csv", None),
                              jobs=args.jobs, ray=args.ray, resume=args.resume,
                              record_digest=settings_digest(_record_settings(args, scene)))


def _record_settings(args: argparse.Namespace, scene: bool) -> dict:
    """The options that change a record (not the number of workers or threads): a journal written
    with other ones is not resumed."""
    names = ("camera", "profile", "intrinsics", "fx", "hfov", "K", "dist", "dist_model", "backend", "model",
             "input_size", "tiles", "tile_px", "min_score", "method", "keypoints", "image_size", "camera_height",
             "pitch")
    return {**{n: getattr(args, n, None) for n in names}, "scene": scene}
