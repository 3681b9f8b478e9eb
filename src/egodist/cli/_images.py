"""The image loop shared by ``egodist estimate`` and ``egodist scene``: every input gets its record
(with the error when it cannot be read), the others go on, outputs are checked before any work and
finished records survive an interrupt (``TARGET.partial``)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from egodist.camera import CameraError
from egodist.cli._args import camera_from_args, check_scene_arguments, make_backend, scene_pitch

if TYPE_CHECKING:
    from egodist.results import ImageResult


def _parse_size(text: str) -> tuple[int, int]:
    from egodist.sources.images import parse_size

    try:
        return parse_size(text)
    except ValueError as exc:
        raise CameraError(f"--image-size: {exc}") from None


def process_images(args: argparse.Namespace, prog: str, *, scene: bool, plot_dir: str | None) -> int:
    """The image loop shared by ``estimate`` and ``scene``: every input gets its JSON Lines record
    (with the error when it cannot be read), the others go on, and the exit status says if any failed.

    Every output is checked before the model loads (never an input, a link, a folder or a device);
    records are appended as each input finishes, so an interrupted run keeps them (``*.partial``)."""
    from egodist.distance.methods import METHODS
    from egodist.errors import EXIT_INTERRUPTED, EXIT_SOME_FAILED, EXIT_USAGE, OutputError
    from egodist.estimator import Estimator
    from egodist.output.writers import CsvWriter, JsonlWriter
    from egodist.sources.images import expand_paths, not_images

    err = lambda msg: print(f"egodist {prog}: {msg}", file=sys.stderr)  # noqa: E731
    try:
        camera = camera_from_args(args)
        if args.keypoints and not args.paths and not args.image_size:
            raise CameraError("--keypoints without images needs --image-size WxH")
        size = _parse_size(args.image_size) if args.image_size else None
        if scene:
            check_scene_arguments(args, camera)
    except CameraError as exc:
        err(exc)
        return EXIT_USAGE
    if not args.paths and not args.keypoints:
        err("give at least one image or folder (see --help)")
        return EXIT_USAGE
    if args.method not in METHODS:
        err(f"unknown --method {args.method!r}; choose from {', '.join(sorted(METHODS))}")
        return EXIT_USAGE
    if args.keypoints and not Path(args.keypoints).is_dir():
        err(f"{args.keypoints}: keypoint folder not found")
        return EXIT_USAGE
    jobs = _jobs(args, expand_paths(args.paths))
    failures = 0
    from egodist.sources.images import IMAGE_SUFFIXES

    for raw in args.paths:  # a folder with no images is named, not passed over in silence
        if Path(raw).is_dir() and not any(expand_paths([raw])):
            err(f"{raw}: no image files ({', '.join(sorted(IMAGE_SUFFIXES))})")
            failures += 1
    for folder, names in not_images(args.paths):
        shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
        err(f"{folder}: skipped {len(names)} {'file' if len(names) == 1 else 'files'} that egodist does not "
            f"read as images: {shown}")
    inputs = len(jobs) + failures
    if not jobs:
        if args.keypoints and not args.paths:
            err(f"{args.keypoints}: no OpenPose files (*_keypoints.json)")
        return EXIT_USAGE
    if camera is None:  # no flag: each image's EXIF camera, checked for all of them before the model loads
        refusal = _no_camera(jobs)
        if refusal:
            err(refusal)
            return EXIT_USAGE
    output_names = OutputNames(args.paths)
    stems = [output_names.stem(job[0] or job[1]) for job in jobs]
    csv_path = getattr(args, "csv", None)
    try:  # every output is checked before the model loads: a refusal costs nothing and writes nothing
        _check_outputs(args, jobs, stems, plot_dir, csv_path)
    except OutputError as exc:
        err(exc)
        return EXIT_USAGE

    from egodist.pose.movenet import ModelError

    try:  # load the model before any output is opened: a model that cannot load is a usage error
        backend = None if args.keypoints else make_backend(args)
    except (ModelError, ValueError) as exc:
        err(exc)
        return EXIT_USAGE
    estimator = Estimator(camera, backend, method=args.method, min_score=args.min_score,
                          pitch_deg=getattr(args, "pitch", None))
    out = csv_out = None
    try:
        out = JsonlWriter(args.out or "-", "--out")
        csv_out = CsvWriter(csv_path) if csv_path else None
    except OutputError as exc:
        err(exc)
        if out is not None:
            out.discard()
        return EXIT_USAGE
    done = 0
    status = None
    completed = False
    try:
        from tqdm import tqdm

        results = estimator.estimate_many(jobs, image_size=size)
        for (result, image), stem in tqdm(zip(results, stems, strict=True), total=len(jobs), unit="img",
                                          disable=len(jobs) <= 3 or None, file=sys.stderr, desc=prog):
            if scene and not result.error:
                result = _with_scene(result, args, plot_dir, stem)
            if result.error:
                failures += 1
                err(result.error)
            out.write(result)
            if csv_out:
                csv_out.write(result)
            done += 1
            if args.annotate and image is not None and not result.error:
                from egodist.output.annotate import annotate, write_image

                write_image(Path(args.annotate) / f"{stem}.png", annotate(image, result, args.min_score))
            if not args.quiet and not result.error:
                if scene:
                    scene_summary(result)
                else:
                    _summary(result)
        completed = True
    except KeyboardInterrupt:
        status = EXIT_INTERRUPTED
        err(f"interrupted after {done} of {len(jobs)} inputs")
    except OutputError as exc:
        status = EXIT_SOME_FAILED
        err(exc)
    finally:
        ok = completed and status is None
        for w in (out, csv_out):
            if w is None:
                continue
            try:
                where = w.close(ok=ok)
            except OutputError as exc:
                err(exc)
                status = EXIT_SOME_FAILED
                continue
            if not ok and where is not None:
                err(f"the {w.records if w is out else max(w.records - 1, 0)} finished records are kept in {where}; "
                    f"{w.name} was left as it was")
    if status is not None:
        return status
    if failures:
        err(f"{failures} of {inputs} inputs could not be processed")
        return EXIT_SOME_FAILED
    return 0


def _no_camera(jobs) -> str | None:
    """With no camera given: why not every input has its own (EXIF) camera, naming the images
    without one, or None when they all have one. Only EXIF headers are read. Files Pillow cannot
    open are left to the loop, which names them with the reason they cannot be read."""
    from egodist.exif import ExifUnreadable, camera_from_tags, exif_tags
    from egodist.profile import NO_CAMERA_HINT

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


def _check_outputs(args, jobs, stems, plot_dir, csv_path) -> None:
    """OutputError for any output that would overwrite an input, write through a link, or replace
    something that is not a regular file (see egodist.atomic)."""
    from egodist.atomic import check_output, check_output_dir, is_stream_target
    from egodist.errors import OutputError

    inputs = [p for job in jobs for p in job if p is not None]
    if (args.out or "-") == "-" and csv_path == "-":  # JSON Lines go to stdout when no --out is given
        raise OutputError("--out and --csv cannot both go to stdout")
    if args.out:
        check_output(args.out, "--out", inputs=inputs, stream_ok=True)
    if csv_path:
        check_output(csv_path, "--csv", inputs=inputs, stream_ok=True)
        if args.out and not is_stream_target(csv_path) and os.path.abspath(args.out) == os.path.abspath(csv_path):
            raise OutputError(f"--out and --csv name the same file ({csv_path})")
    for flag, folder, suffix in (("--annotate", args.annotate, ".png"), ("--plot", plot_dir, "_scene.png")):
        if not folder or (flag == "--plot" and folder == args.annotate and suffix == ".png"):
            continue
        check_output_dir(folder, flag)
        for stem in stems:
            check_output(Path(folder) / f"{stem}{suffix}", flag, inputs=inputs)


def _with_scene(result: ImageResult, args: argparse.Namespace, plot_dir: str | None, stem: str) -> ImageResult:
    """The result with its scene attached; a failure is carried in its record, so it never costs the others."""
    from egodist.errors import OutputError
    from egodist.results import ImageResult

    try:
        attach_scene(result, args.camera_height, scene_pitch(args, result.camera), args.min_score,
                     plot_dir=plot_dir, stem=stem)
    except (CameraError, ValueError) as exc:
        result.error = f"{result.path}: {exc}"
    except (KeyboardInterrupt, OutputError, MemoryError):
        raise
    except Exception as exc:  # a bug met on this input: named, and the batch goes on
        name = str(result.path)
        return ImageResult(name, None, None, error=f"{name}: internal error: {type(exc).__name__}: {exc}")
    return result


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


def _jobs(args, image_paths) -> list[tuple[Path | None, Path | None]]:
    """(image, keypoint file) pairs."""
    images = list(image_paths)
    if not args.keypoints:
        return [(p, None) for p in images]
    from egodist.pose.openpose import keypoint_file_for

    if images:
        return [(p, keypoint_file_for(p, args.keypoints)) for p in images]
    return [(None, f) for f in sorted(Path(args.keypoints).rglob("*_keypoints.json"))]


def _summary(result) -> None:
    if not result.ok:
        return
    parts = []
    for p in result.people:
        parts.append(f"#{p.index} {p.depth_m:.2f} m" if p.depth_m is not None else f"#{p.index} ({p.reason})")
    n = len(result.people)
    print(f"{result.path}: {n} {'person' if n == 1 else 'people'}" + (": " + ", ".join(parts) if parts else ""),
          file=sys.stderr)


def attach_scene(result, camera_height_m, pitch_deg, min_score=0.2, plot_dir=None, stem=None):
    """Build the scene of one ImageResult (with the camera it was estimated with), put it in
    ``result.extra["scene"]`` and optionally write its bird's-eye PNG to ``plot_dir/<stem>_scene.png``.
    Returns the Scene."""
    from egodist.scene import build_scene

    scene = build_scene(result, None, camera_height_m, pitch_deg, min_score=min_score)
    result.extra["scene"] = scene.to_dict()
    if plot_dir:
        from egodist.output.birdseye import save_scene_plot

        save_scene_plot(scene, Path(plot_dir) / f"{stem or _stem(result)}_scene.png", title=str(result.path))
    return scene


def _stem(result) -> str:
    return Path(result.path).stem if result.path else "image"


def scene_summary(result) -> None:
    sc = result.extra.get("scene", {})
    parts = [f"#{p['id']} {p['distance_m']:.2f} m {p['zone']}" for p in sc.get("people", [])]
    groups = ["{" + ",".join(str(m) for m in g["members"]) + "}" for g in sc.get("groups", [])]
    print(f"{result.path}: {len(parts)} placed" + (": " + ", ".join(parts) if parts else "")
          + (f"; groups {' '.join(groups)}" if groups else ""), file=sys.stderr)
