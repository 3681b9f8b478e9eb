"""``egodist run SOURCE...``: the flags of a batch of recorded sources parsed into its settings, then
handed over to egodist.batch.source_batch with the sources."""

from __future__ import annotations

import argparse
import sys

from egodist.batch.settings import SourceBatchSettings
from egodist.errors import EXIT_USAGE


def run_batch(args: argparse.Namespace) -> int:
    """The batch (egodist.batch.source_batch.run_source_batch); the flags that write one source's
    outputs (--video-out, --bag-out, --show) are refused here."""
    from egodist.batch.one_source import silence_opencv
    from egodist.batch.source_batch import run_source_batch

    one_only = [f for f, v in (("--video-out", args.video_out), ("--bag-out", args.bag_out), ("--show", args.show))
                if v]
    if one_only:
        print(f"egodist run: {', '.join(one_only)} take one SOURCE at a time; a batch of sources writes the JSON "
              f"Lines log (--out)", file=sys.stderr)
        return EXIT_USAGE
    if not args.verbose:  # before the camera files are read, as each source's run does
        silence_opencv()
    return run_source_batch([str(s) for s in args.source], settings_from_args(args))


def settings_from_args(args: argparse.Namespace) -> SourceBatchSettings:
    """The batch's settings from the command's flags. The pose model's threads: --threads, else the
    cores shared among the workers (Ray: one per task, one CPU each)."""
    from egodist.batch.journal import settings_digest
    from egodist.cli._run_settings import source_settings_from_args
    from egodist.pose.spec import cores

    workers = 1 if args.ray else min(args.jobs, len(args.source))
    source = source_settings_from_args(args, sharing=cores() if args.ray else workers)
    return SourceBatchSettings(source, args.out, append=args.append, jobs=args.jobs, ray=args.ray,
                               resume=args.resume, quiet=args.quiet,
                               record_digest=settings_digest(_record_settings(args)))


def _record_settings(args: argparse.Namespace) -> dict:
    """The options that change a record (not the number of workers or threads): a journal written
    with other ones is not resumed."""
    names = ("camera", "profile", "intrinsics", "fx", "hfov", "K", "dist", "dist_model", "backend", "model",
             "input_size", "tiles", "tile_px", "min_score", "method", "fps", "folder_fps", "max_frames", "scene",
             "camera_height", "pitch", "no_track", "lost_s")
    return {n: getattr(args, n, None) for n in names}
