"""What a batch is run with, as typed, frozen (and so picklable) settings: the command line parses its
flags into these and hands them over with the list of inputs; the workers (this process, the local
pool, Ray) receive them. Nothing here knows of argparse.

- ``ImageBatchSettings``: ``egodist estimate`` / ``egodist scene`` over images (egodist.batch.images);
  each worker gets its ``work`` (``ImageSettings``, egodist.batch.work).
- ``SourceBatchSettings``: ``egodist run SOURCE...`` (egodist.batch.source_batch); each worker gets its
  ``source`` (``SourceSettings``), which holds the per-frame ``PipelineSettings``.
"""

from __future__ import annotations

from dataclasses import dataclass

from egodist.batch.work import ImageSettings
from egodist.camera import Camera
from egodist.camera.extrinsics import DEFAULT_BASE_FRAME
from egodist.distance.methods import DEFAULT_METHOD, Method
from egodist.distance.profiles import Profile
from egodist.pose.spec import BackendSpec
from egodist.stream.process import SceneSettings


@dataclass(frozen=True)
class ImageBatchSettings:
    """An image batch: what each worker does (``work``), where the records go, and how it is spread."""

    command: str  # "estimate" or "scene": the messages' "egodist COMMAND:" and the progress bar's name
    work: ImageSettings
    keypoints: str | None = None  # a folder of OpenPose files (beside the images, or instead of them)
    out: str | None = None  # JSON Lines (None or "-": stdout), or Parquet when it ends in .parquet
    csv: str | None = None
    jobs: int = 1  # worker processes (1: this process)
    ray: str | None = None  # a Ray address ("local": a local instance); then ``jobs`` is not used
    resume: bool = False
    record_digest: str = ""  # of the options that change a record: a journal is resumed only with the same


@dataclass(frozen=True)
class PipelineSettings:
    """The per-frame pipeline's (egodist.stream.process.Pipeline): the estimator's camera, model, method
    and pitch; tracking and smoothing; key frames; the scene."""

    camera: Camera | Profile | None  # the user's (a Profile: with its Equation (1)); None: the source's, EXIF, refused
    backend: BackendSpec
    method: Method = DEFAULT_METHOD
    min_score: float = 0.2
    pitch_deg: float | None = None  # the user's; None: the frames' own (TF), the camera's, else level
    track: bool = True  # False: no ids and no smoothing
    lost_s: float = 1.0
    pose_rate_hz: float | None = None  # key frames (egodist.stream.keyframes)
    cpu_fraction: float | None = None
    every_frame: bool = False
    scene: SceneSettings | None = None


@dataclass(frozen=True)
class SourceSettings:
    """How one recorded source is opened and run into its JSON Lines log (one ``egodist run SOURCE``)."""

    pipeline: PipelineSettings
    # a usage error every source meets (camera flags that do not resolve): said and refused per source,
    # as one run of each would
    refusal: str | None = None
    sample_fps: float | None = None  # files: frames per second of media time (None: every frame)
    folder_fps: float = 30.0
    open_timeout_s: float = 10.0
    read_timeout_s: float = 5.0
    give_up_s: float | None = 60.0  # None: never
    base_frame: str = DEFAULT_BASE_FRAME
    queue: int | None = None  # None: 2, or 4 with key frames
    max_frames: int | None = None
    verbose: bool = False  # keep OpenCV's own log lines


@dataclass(frozen=True)
class SourceBatchSettings:
    """A batch of recorded sources into one log ``out``, sources in the order given."""

    source: SourceSettings
    out: str
    append: bool = False
    jobs: int = 1
    ray: str | None = None
    resume: bool = False
    quiet: bool = False
    record_digest: str = ""
