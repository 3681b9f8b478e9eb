"""``egodist run SOURCE...``: a batch of recorded sources (videos, image folders, bags), each one run as
``egodist run SOURCE`` would run it (egodist.batch.one_source), in this process, in a pool of workers,
or as Ray tasks; one log, sources in the order given (the journal and parts: egodist.batch.sources)."""

from __future__ import annotations

import functools
import re
import sys
from typing import Any

from egodist.batch.settings import SourceBatchSettings
from egodist.errors import EXIT_INTERRUPTED, EXIT_SOME_FAILED, EXIT_USAGE, EgodistError, OutputError


def _say(msg: object) -> None:
    print(f"egodist run: {msg}", file=sys.stderr)


def is_live(spec: str) -> bool:
    """A camera index, a device or a stream URL: not a recorded source."""
    return spec.isdigit() or spec in ("realsense", "openni2") or (
        re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*://", spec) is not None and not spec.startswith("file://"))


def run_source_batch(sources: list[str], settings: SourceBatchSettings, backend=None) -> int:
    """Every source into ``settings.out``, in order; the exit status (0, 1 when a source failed, 2
    refused before any work, 130 stopped with the finished sources kept for --resume). ``backend``: the
    pose model already loaded in this process (else loaded here: one that cannot load is refused)."""
    from egodist.batch.one_source import SourceWorker, pose_models
    from egodist.batch.sources import SourceBatch, SourceDone
    from egodist.pose.movenet import ModelError
    from egodist.safe_output import check_output, is_stream_target

    sources = [str(s) for s in sources]
    out = settings.out
    live = [s for s in sources if is_live(s)]
    if live:
        _say(f"{live[0]}: a batch takes recorded sources (video files, image folders, bags, recordings), not a "
             f"camera or stream; run that one on its own")
        return EXIT_USAGE
    if not out or out == "-" or is_stream_target(out):
        _say("a batch of sources needs --out FILE: the log is put together from each source's part, in order")
        return EXIT_USAGE
    dupes = sorted({s for s in sources if sources.count(s) > 1})
    if dupes:
        _say(f"{dupes[0]} is given twice")
        return EXIT_USAGE
    try:
        check_output(out, "--out", inputs=sources)
    except OutputError as exc:
        _say(exc)
        return EXIT_USAGE
    workers = 1 if settings.ray else min(settings.jobs, len(sources))
    spec = settings.source.pipeline.backend
    try:  # a model that cannot load is a usage error, before anything is written
        if backend is None:  # loaded as each source's pipeline will load it, and kept in this process for them
            pose_models(settings.source.pipeline, live=False)
    except (ModelError, ValueError) as exc:
        _say(exc)
        return EXIT_USAGE
    try:
        batch = SourceBatch(out, sources, settings.record_digest, resume=settings.resume)
    except OutputError as exc:
        _say(exc)
        return EXIT_USAGE
    if settings.resume:
        _say(f"resuming: {len(batch.done)} of {len(sources)} sources already done in {batch.journal}")
    todo = batch.jobs()
    failures = sum(1 for e in batch.done.values() if e.get("status") != 0)
    executor: Any = None
    status = None
    completed = False
    frames = sum(int(e.get("frames") or 0) for e in batch.done.values())
    from tqdm import tqdm

    bar = tqdm(total=len(sources), initial=len(batch.done), unit="source", file=sys.stderr, desc="run",
               dynamic_ncols=True, disable=settings.quiet or None)
    try:
        make = functools.partial(SourceWorker, settings.source)  # what a worker builds: picklable
        if settings.ray:
            from egodist.batch.distributed import RaySources

            executor = RaySources(make, settings.ray, threads=spec.threads or 1)
        elif workers > 1:
            from egodist.batch.pool import Pool

            executor = Pool(workers, make, on_crash=lambda job, how: SourceDone(
                job.index, 70, 0, f"{job.source}: {how}", retry=True))
        else:
            from egodist.batch.work import SerialExecutor

            executor = SerialExecutor(SourceWorker(settings.source, backend))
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
            batch.close(ok=ok, append=settings.append)
        except OutputError as exc:
            _say(exc)
            status = status or EXIT_SOME_FAILED
            ok = False
        if not ok:
            _say(f"{'interrupted' if status == EXIT_INTERRUPTED else 'stopped'} after {len(batch.done)} of "
                 f"{len(sources)} sources; the finished sources are kept in {batch.journal} and "
                 f"{batch.parts}; {out} was left as it was; run the same command with --resume to continue")
    if status is not None:
        return status
    if not settings.quiet:
        _say(f"{len(sources)} sources, {frames} frames: {out}")
    if failures:
        _say(f"{failures} of {len(sources)} sources could not be processed to their end")
        return EXIT_SOME_FAILED
    return 0
