"""``egodist run SOURCE...``: a batch of recorded sources (videos, image folders, bags), each one
run as ``egodist run SOURCE`` would run it, in this process, in a pool of ``--jobs`` workers, or as
Ray tasks; one log, sources in the order given (egodist.batch.sources)."""

from __future__ import annotations

import argparse
import re
import sys
from typing import Any

from egodist.errors import EXIT_INTERRUPTED, EXIT_SOME_FAILED, EXIT_USAGE, EgodistError, OutputError


def _say(msg: object) -> None:
    print(f"egodist run: {msg}", file=sys.stderr)


def _live(spec: str) -> bool:
    return spec.isdigit() or spec in ("realsense", "openni2") or (
        re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*://", spec) is not None and not spec.startswith("file://"))


def _record_settings(args: argparse.Namespace) -> dict:
    names = ("camera", "profile", "intrinsics", "fx", "hfov", "K", "dist", "dist_model", "backend", "model",
             "input_size", "tiles", "tile_px", "min_score", "method", "fps", "folder_fps", "max_frames", "scene",
             "camera_height", "pitch", "no_track", "lost_s")
    return {n: getattr(args, n, None) for n in names}


def run_batch(args: argparse.Namespace, worker: type) -> int:
    """The batch; ``worker(base_args, backend=None)`` runs one source (``cli.run.SourceWorker``)."""
    from egodist.batch.journal import settings_digest
    from egodist.batch.sources import SourceBatch, SourceDone
    from egodist.pose.movenet import ModelError
    from egodist.pose.spec import cores, default_threads
    from egodist.safe_output import check_output, is_stream_target

    sources = [str(s) for s in args.source]
    one_only = [f for f, v in (("--video-out", args.video_out), ("--bag-out", args.bag_out), ("--show", args.show))
                if v]
    if one_only:
        _say(f"{', '.join(one_only)} take one SOURCE at a time; a batch of sources writes the JSON Lines log (--out)")
        return EXIT_USAGE
    live = [s for s in sources if _live(s)]
    if live:
        _say(f"{live[0]}: a batch takes recorded sources (video files, image folders, bags, recordings), not a "
             f"camera or stream; run that one on its own")
        return EXIT_USAGE
    if not args.out or args.out == "-" or is_stream_target(args.out):
        _say("a batch of sources needs --out FILE: the log is put together from each source's part, in order")
        return EXIT_USAGE
    dupes = sorted({s for s in sources if sources.count(s) > 1})
    if dupes:
        _say(f"{dupes[0]} is given twice")
        return EXIT_USAGE
    try:
        check_output(args.out, "--out", inputs=sources)
    except OutputError as exc:
        _say(exc)
        return EXIT_USAGE
    workers = 1 if args.ray else min(args.jobs, len(sources))
    if not args.threads:  # the cores shared among the workers (Ray: one per task, one CPU each)
        args.threads = default_threads(cores() if args.ray else workers)
    from egodist.cli._args import make_backend

    try:  # a model that cannot load is a usage error, before anything is written
        backend = make_backend(args)
    except (ModelError, ValueError) as exc:
        _say(exc)
        return EXIT_USAGE
    base = {k: v for k, v in vars(args).items() if k != "func"}
    base.update(jobs=1, ray=None, resume=False)
    try:
        batch = SourceBatch(args.out, sources, settings_digest(_record_settings(args)), resume=args.resume)
    except OutputError as exc:
        _say(exc)
        return EXIT_USAGE
    if args.resume:
        _say(f"resuming: {len(batch.done)} of {len(sources)} sources already done in {batch.journal}")
    todo = batch.jobs()
    failures = sum(1 for e in batch.done.values() if e.get("status") != 0)
    executor: Any = None
    status = None
    completed = False
    frames = sum(int(e.get("frames") or 0) for e in batch.done.values())
    from tqdm import tqdm

    bar = tqdm(total=len(sources), initial=len(batch.done), unit="source", file=sys.stderr, desc="run",
               dynamic_ncols=True, disable=args.quiet or None)
    try:
        import functools

        make = functools.partial(worker, base)
        if args.ray:
            from egodist.batch.distributed import RaySources

            executor = RaySources(make, args.ray, threads=args.threads)
        elif workers > 1:
            from egodist.batch.pool import Pool

            executor = Pool(workers, make, on_crash=lambda job, how: SourceDone(
                job.index, 70, 0, f"{job.source}: {how}", retry=True))
        else:
            from egodist.batch.work import SerialExecutor

            executor = SerialExecutor(worker(base, backend))
        for d in executor.run(todo):
            batch.add(d)
            bar.update(1)
            frames += d.frames
            bar.set_postfix(frames=frames, refresh=False)
            if d.message:
                bar.write(f"egodist run: {d.message}", file=sys.stderr)
            if d.status == EXIT_INTERRUPTED:
                raise KeyboardInterrupt  # a worker was stopped (Ctrl-C reached it too)
            if d.status != 0:
                failures += 1
                if not d.message:
                    bar.write(f"egodist run: {sources[d.index]}: ended with status {d.status} after {d.frames} "
                              f"frames (said above)", file=sys.stderr)
        completed = True
    except KeyboardInterrupt:
        status = EXIT_INTERRUPTED
        if executor is not None:
            for d in executor.drain():
                batch.add(d)
    except EgodistError as exc:
        status = EXIT_SOME_FAILED
        _say(exc)
    finally:
        bar.close()
        if executor is not None:
            executor.close()
        ok = completed and status is None
        try:
            batch.close(ok=ok, append=args.append)
        except OutputError as exc:
            _say(exc)
            status = status or EXIT_SOME_FAILED
            ok = False
        if not ok:
            _say(f"{'interrupted' if status == EXIT_INTERRUPTED else 'stopped'} after {len(batch.done)} of "
                 f"{len(sources)} sources; the finished sources are kept in {batch.journal} and "
                 f"{batch.parts}; {args.out} was left as it was; run the same command with --resume to continue")
    if status is not None:
        return status
    if not args.quiet:
        _say(f"{len(sources)} sources, {frames} frames: {args.out}")
    if failures:
        _say(f"{failures} of {len(sources)} sources could not be processed to their end")
        return EXIT_SOME_FAILED
    return 0

