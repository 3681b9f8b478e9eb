"""The image batch of ``egodist estimate`` and ``egodist scene``: every input gets its record (with the
error, naming the file, when it cannot be read), the others go on, outputs are checked before any
work, and finished records survive an interrupt (``TARGET.partial``, egodist.batch.journal)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from egodist.batch.settings import ImageBatchSettings


def run_image_batch(paths: list[str], settings: ImageBatchSettings) -> int:
    """Every image of ``paths`` (files and folders, searched recursively; with ``settings.keypoints``
    and no paths, its OpenPose files) through the estimator; the exit status (0, 1 when an input could
    not be processed, 2 refused before any work, 130 stopped with the finished records kept).

    Every output is checked before the model loads (never an input, a link, a folder or a device);
    records are appended as each input finishes, so an interrupted run keeps them (``*.partial``)."""
    from egodist.batch.journal import BatchOutputs
    from egodist.batch.work import ImageJob
    from egodist.errors import EXIT_INTERRUPTED, EXIT_SOME_FAILED, EXIT_USAGE, EgodistError, OutputError
    from egodist.output.parquet import is_parquet, require_pyarrow
    from egodist.safe_output import is_stream_target
    from egodist.sources.images import IMAGE_SUFFIXES, expand_paths, not_images

    prog = settings.command
    err = lambda msg: print(f"egodist {prog}: {msg}", file=sys.stderr)  # noqa: E731
    work = settings.work
    jobs = image_inputs(paths, settings.keypoints)
    failures = 0
    for raw in paths:  # a folder with no images is named, not passed over in silence
        if Path(raw).is_dir() and not any(expand_paths([raw])):
            err(f"{raw}: no image files ({', '.join(sorted(IMAGE_SUFFIXES))})")
            failures += 1
    for folder, names in not_images(paths):
        shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
        err(f"{folder}: skipped {len(names)} {'file' if len(names) == 1 else 'files'} that egodist does not "
            f"read as images: {shown}")
    inputs = len(jobs) + failures
    if not jobs:
        if settings.keypoints and not paths:
            err(f"{settings.keypoints}: no OpenPose files (*_keypoints.json)")
        return EXIT_USAGE
    if work.camera is None:  # no flag: each image's EXIF camera, checked for all of them before the model loads
        refusal = no_camera(jobs)
        if refusal:
            err(refusal)
            return EXIT_USAGE
    output_names = OutputNames(paths)
    stems = [output_names.stem(job[0] or job[1]) for job in jobs]
    csv_path = settings.csv
    parquet = None
    if is_parquet(settings.out):  # --out results.parquet: Parquet instead of JSON Lines
        parquet, jsonl = settings.out, None
    else:
        jsonl = settings.out or "-"
    try:  # every output is checked before the model loads: a refusal costs nothing and writes nothing
        check_outputs(settings, jobs, stems)
        if parquet:
            require_pyarrow()
        if settings.resume and not any(t and t != "-" and not is_stream_target(t) for t in (settings.out, csv_path)):
            raise OutputError("--resume continues the batch kept beside a result file: give --out FILE or --csv FILE")
    except OutputError as exc:
        err(exc)
        return EXIT_USAGE

    from egodist.pose.movenet import ModelError

    workers = 1 if settings.ray else settings.jobs
    try:  # load the model before any output is opened: a model that cannot load is a usage error
        backend = None if work.backend is None else work.backend.build()
    except (ModelError, ValueError) as exc:
        err(exc)
        return EXIT_USAGE
    todo_all = [ImageJob(i, None if im is None else str(im), None if kp is None else str(kp), stem)
                for i, ((im, kp), stem) in enumerate(zip(jobs, stems, strict=True))]
    try:
        outputs = BatchOutputs([j.key for j in todo_all], jsonl=jsonl, csv=csv_path, parquet=parquet,
                               run=settings.record_digest, resume=settings.resume)
    except OutputError as exc:
        err(exc)
        return EXIT_USAGE
    before = set(outputs.done_before)
    for i in outputs.done_before:  # done before --resume: counted (and named) as in one run
        rec = outputs.record_of(i)
        if rec.get("error"):
            failures += 1
            err(rec["error"])
    if settings.resume and outputs.kept_in is not None:
        err(f"resuming: {len(before)} of {len(jobs)} inputs already done in {outputs.kept_in}")
    todo = [j for j in todo_all if j.index not in before]
    done = len(before)
    status = None
    completed = False
    executor = None
    from tqdm import tqdm

    bar = tqdm(total=len(jobs), initial=done, unit="img", disable=len(jobs) <= 3 or None, file=sys.stderr,
               desc=prog, dynamic_ncols=True, smoothing=0.1)
    try:
        executor = image_executor(settings, backend, workers)
        for d in executor.run(todo):
            outputs.add(d)
            done += 1
            bar.update(1)
            if d.error:
                failures += 1
                bar.write(f"egodist {prog}: {d.error}", file=sys.stderr)
            elif d.summary:
                bar.write(d.summary, file=sys.stderr)
        completed = True
    except KeyboardInterrupt:
        status = EXIT_INTERRUPTED
        if executor is not None:  # the inputs the workers are on, if they finish at once
            for d in executor.drain():
                outputs.add(d)
                done += 1
    except OutputError as exc:
        status = EXIT_SOME_FAILED
        err(exc)
    except EgodistError as exc:  # the workers cannot start (PoolError, Ray)
        status = EXIT_SOME_FAILED
        err(exc)
    finally:
        bar.close()
        if executor is not None:
            executor.close()
        ok = completed and status is None
        kept = outputs.kept_in
        try:
            outputs.close(ok=ok)
        except OutputError as exc:
            err(exc)
            status = status or EXIT_SOME_FAILED
            ok = False
        if status == EXIT_INTERRUPTED:
            err(f"interrupted after {done} of {len(jobs)} inputs")
        if not ok and kept is not None:
            targets = " and ".join(str(t) for t in (settings.out, csv_path)
                                   if t and t != "-" and not is_stream_target(t))
            err(f"the {done} finished records are kept in {kept}; {targets} "
                f"{'were' if ' and ' in targets else 'was'} left as it was; run the same command with --resume "
                f"to continue")
    if status is not None:
        return status
    if outputs.retries and kept is not None:
        err(f"{outputs.retries} of {len(jobs)} inputs lost their worker (their records say so); {kept} is kept: "
            f"the same command with --resume processes them again")
    if failures:
        err(f"{failures} of {inputs} inputs could not be processed")
        return EXIT_SOME_FAILED
    return 0


def image_executor(settings: ImageBatchSettings, backend, workers: int):
    """Serial (this process, the model already loaded), a local pool of ``workers``, or Ray; each
    worker receives ``settings.work``."""
    if settings.ray:
        from egodist.batch.distributed import RayImages

        return RayImages(settings.work, settings.ray)
    if workers > 1:
        from egodist.batch.pool import image_pool

        return image_pool(settings.work, workers)
    from egodist.batch.work import ImageWorker, SerialExecutor

    return SerialExecutor(ImageWorker(settings.work, backend))


def no_camera(jobs) -> str | None:
    """With no camera given: why not every input has its own (EXIF) camera, naming the images
    without one, or None when they all have one. Only EXIF headers are read. Files Pillow cannot
    open are left to the loop, which names them with the reason they cannot be read."""
    from egodist.camera.exif import ExifUnreadable, camera_from_tags, exif_tags
    from egodist.camera.profiles import NO_CAMERA_HINT

    if any(image is None for image, _ in jobs):
        return f"no camera: keypoint files without images have no EXIF to take one from; {NO_CAMERA_HINT}"
    missing = []
    for image, _ in jobs:
        try:
            tags, size = exif_tags(image)
        except ExifUnreadable:
            continue
        if camera_from_tags(tags, size) is None:
            missing.append(str(image))
    if not missing:
        return None
    if len(missing) == 1:
        return f"{missing[0]}: no camera: the image has no EXIF focal length and none was given; {NO_CAMERA_HINT}"
    shown = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5 else "")
    return (f"no camera: {len(missing)} of {len(jobs)} images have no EXIF focal length and none was given "
            f"({shown}); {NO_CAMERA_HINT}")


def check_outputs(settings: ImageBatchSettings, jobs, stems) -> None:
    """OutputError for any output that would overwrite an input, write through a link, or replace
    something that is not a regular file (see egodist.safe_output)."""
    from egodist.errors import OutputError
    from egodist.safe_output import check_output, check_output_dir, is_stream_target

    out, csv_path = settings.out, settings.csv
    inputs = [p for job in jobs for p in job if p is not None]
    if (out or "-") == "-" and csv_path == "-":  # JSON Lines go to stdout when no --out is given
        raise OutputError("--out and --csv cannot both go to stdout")
    if out:
        check_output(out, "--out", inputs=inputs, stream_ok=True)
    if csv_path:
        check_output(csv_path, "--csv", inputs=inputs, stream_ok=True)
        if out and not is_stream_target(csv_path) and os.path.abspath(out) == os.path.abspath(csv_path):
            raise OutputError(f"--out and --csv name the same file ({csv_path})")
    annotate, plot_dir = settings.work.annotate, settings.work.plot_dir
    for flag, folder, suffix in (("--annotate", annotate, ".png"), ("--plot", plot_dir, "_scene.png")):
        if not folder or (flag == "--plot" and folder == annotate and suffix == ".png"):
            continue
        check_output_dir(folder, flag)
        for stem in stems:
            check_output(Path(folder) / f"{stem}{suffix}", flag, inputs=inputs)


class OutputNames:
    """Names for per-image output files (annotated images, plots) that never collide: an image found
    in a folder keeps its path below that folder (``ann/s1/000.png`` for ``frames/s1/000.png``), and a
    name met twice (``a.jpg`` and ``a.png``) gets ``_2``, ``_3``, ..."""

    def __init__(self, roots):
        self.roots = [Path(r) for r in roots if Path(r).is_dir()]
        self.used: set[str] = set()

    def stem(self, path) -> str:
        p = Path(path)
        name = p.stem.removesuffix("_keypoints") if p.name.endswith("_keypoints.json") else p.stem
        for root in self.roots:
            try:
                name = p.relative_to(root).with_name(name).as_posix()
                break
            except ValueError:
                continue
        out, n = name, 1
        while out in self.used:
            n += 1
            out = f"{name}_{n}"
        self.used.add(out)
        return out


def image_inputs(paths: list[str], keypoints: str | None) -> list[tuple[Path | None, Path | None]]:
    """(image, keypoint file) pairs: the images of ``paths``, each with its OpenPose file when
    ``keypoints`` names their folder; or, with no paths, every OpenPose file in ``keypoints``."""
    from egodist.sources.images import expand_paths

    images = list(expand_paths(paths))
    if not keypoints:
        return [(p, None) for p in images]
    from egodist.pose.openpose import keypoint_file_for

    if images:
        return [(p, keypoint_file_for(p, keypoints)) for p in images]
    return [(None, f) for f in sorted(Path(keypoints).rglob("*_keypoints.json"))]
