"""One input of an image batch, from the file to everything the outputs need: the JSON Lines record,
the CSV rows, the annotated image and scene plot (written by whoever processes the input), and the
line said on stderr. The same code runs in the command's own process, in a pool worker and in a Ray
actor, so the records are the same however the batch is run."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from egodist.camera import Camera, CameraError
from egodist.distance.methods import Method
from egodist.distance.profiles import Profile
from egodist.pose.base import PoseBackend
from egodist.pose.spec import BackendSpec
from egodist.results import ImageResult


@dataclass(frozen=True)
class ImageSettings:
    """Everything a worker needs to process images as the command would (picklable)."""

    camera: Camera | Profile | None
    backend: BackendSpec | None  # None: OpenPose keypoint files, no model
    method: Method
    min_score: float
    image_size: tuple[int, int] | None = None
    scene: bool = False
    camera_height: float | None = None
    pitch: float | None = None  # --pitch: the distances' and the scene's; None = the camera's own, else level
    annotate: str | None = None
    plot_dir: str | None = None
    summaries: bool = True


@dataclass(frozen=True)
class ImageJob:
    """Input ``index`` of the batch: an image, an OpenPose keypoint file, or both; ``stem`` names its
    annotated image and plot."""

    index: int
    image: str | None
    keypoints: str | None
    stem: str

    @property
    def name(self) -> str:
        return str(self.image or self.keypoints)

    @property
    def key(self) -> list[str | None]:
        return [self.image, self.keypoints]


@dataclass
class Done:
    """What one input gave: ``record`` its JSON Lines object, ``rows`` its CSV rows (cells as the
    CSV writes them), ``error`` the message for stderr, ``summary`` the result line (or None);
    ``retry`` marks a record made for an input whose worker died, which ``--resume`` processes again."""

    index: int
    record: dict[str, Any]
    rows: list[list[Any]] = field(default_factory=list)
    error: str | None = None
    summary: str | None = None
    retry: bool = False


def failed(job: ImageJob, message: str, *, retry: bool = False) -> Done:
    """The record of an input that could not be processed, as the image loop writes it."""
    result = ImageResult(job.name, None, None, error=f"{job.name}: {message}")
    return Done(job.index, result.to_dict(), [], result.error, None, retry)


class ImageWorker:
    """Processes ImageJobs with one model, loaded once (``backend`` given, or built from the settings),
    through the per-frame pipeline's still-image path (egodist.stream.process.Pipeline.process_still)."""

    def __init__(self, settings: ImageSettings, backend: PoseBackend | None = None):
        from egodist.estimator import Estimator
        from egodist.stream.process import Pipeline, SceneSettings

        self.settings = settings
        if backend is None and settings.backend is not None:
            backend = settings.backend.build()
        self.estimator = Estimator(settings.camera, backend, method=settings.method, min_score=settings.min_score,
                                   pitch_deg=settings.pitch)
        scene = SceneSettings(settings.camera_height, settings.pitch, settings.min_score) if settings.scene else None
        self.pipeline = Pipeline(self.estimator, scene=scene)

    def process(self, job: ImageJob) -> Done:
        from egodist.output.writers import finite_or_none

        s = self.settings
        result, image, scene = self.pipeline.process_still(job.image, job.keypoints, image_size=s.image_size)
        if scene is not None and s.plot_dir:
            result = with_plot(result, scene, Path(s.plot_dir) / f"{job.stem}_scene.png")
        if s.annotate and image is not None and not result.error:
            from egodist.output.annotate import annotate, write_image

            write_image(Path(s.annotate) / f"{job.stem}.png", annotate(image, result, s.min_score))
        summary = None
        if s.summaries and not result.error:
            summary = scene_summary(result) if s.scene else image_summary(result)
        rows = [finite_or_none(list(row)) for row in result.csv_rows()]
        return Done(job.index, result.to_dict(), rows, result.error, summary)


def with_plot(result: ImageResult, scene, path: Path) -> ImageResult:
    """The result after its bird's-eye PNG is written to ``path``; a plot that fails on this input is
    carried in its record (named), so it never costs the others. Output errors stop the batch."""
    from egodist.errors import OutputError
    from egodist.output.birdseye import save_scene_plot

    try:
        save_scene_plot(scene, path, title=str(result.path))
    except (KeyboardInterrupt, OutputError, MemoryError):
        raise
    except (CameraError, ValueError) as exc:
        result.error = f"{result.path}: {exc}"
    except Exception as exc:  # a bug met on this input: named, and the batch goes on
        name = str(result.path)
        return ImageResult(name, None, None, error=f"{name}: internal error: {type(exc).__name__}: {exc}")
    return result


def image_summary(result: ImageResult) -> str | None:
    """'PATH: 2 people: #0 3.10 m, #1 (no ear detected)' for stderr."""
    if not result.ok:
        return None
    parts = []
    for p in result.people:
        parts.append(f"#{p.index} {p.depth_m:.2f} m" if p.depth_m is not None else f"#{p.index} ({p.reason})")
    n = len(result.people)
    return f"{result.path}: {n} {'person' if n == 1 else 'people'}" + (": " + ", ".join(parts) if parts else "")


def scene_summary(result: ImageResult) -> str:
    sc = result.extra.get("scene", {})
    parts = [f"#{p['id']} {p['distance_m']:.2f} m {p['zone']}" for p in sc.get("people", [])]
    groups = ["{" + ",".join(str(m) for m in g["members"]) + "}" for g in sc.get("groups", [])]
    return (f"{result.path}: {len(parts)} placed" + (": " + ", ".join(parts) if parts else "")
            + (f"; groups {' '.join(groups)}" if groups else ""))


def identity(path: str | os.PathLike | None) -> list[int] | None:
    """[size, mtime in ns] of an input file (what ``--resume`` matches besides its path), or None
    when it cannot be read (a missing file: its error record stands until the file appears)."""
    if path is None:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns]


class SerialExecutor:
    """A batch in this process, one input after the other: the executor interface of ``Pool`` and the
    Ray executors (``run``, ``drain``, ``close``) for ``--jobs 1``."""

    def __init__(self, worker):
        self.worker = worker

    def run(self, todo):
        for job in todo:
            yield self.worker.process(job)

    def drain(self) -> list:
        return []

    def close(self) -> None:
        pass
