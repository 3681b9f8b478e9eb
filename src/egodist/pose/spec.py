"""Which pose backend to build, as a small picklable value: a batch's workers (processes, Ray
actors) each build their own model from it, once; and the process's loaded models, shared
(:func:`shared_model`)."""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path

from egodist.pose.base import PoseBackend

SHARED_MODELS = 8  # loaded models kept per process (each distinct file, input size, thread count and copy)
_shared: OrderedDict[tuple, PoseBackend] = OrderedDict()
_shared_lock = threading.Lock()


def cores() -> int:
    """CPU cores this process may use (its affinity mask, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def default_threads(jobs: int = 1) -> int:
    """Inference threads per worker when none are asked for: the cores shared out among ``jobs``
    workers (at least one each), at most 4 (MoveNet gains little beyond that on a CPU)."""
    return max(1, min(4, cores() // max(1, jobs)))


def _file_key(kind: str, model: str | os.PathLike | None) -> tuple:
    """The model file as a cache key: its resolved path and its version (modification time, size), so
    that a file replaced in place is loaded again. None (the bundled MoveNet) is the same for the life
    of the install; the default YOLO file is the user cache's."""
    if model is None and kind == "yolo":
        from egodist.pose.yolo import default_onnx_path

        model = default_onnx_path()
    if model is None:
        return (None, None, None)
    p = Path(model)
    try:
        st = p.stat()
        return (str(p.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        return (str(p), None, None)  # loading it fails with the reason, and nothing is kept


def shared_model(kind: str = "movenet", model: str | os.PathLike | None = None, input_size: int | None = None,
                 threads: int | None = None, copy: int = 0) -> PoseBackend:
    """The pose model for ``kind`` ("movenet" or "yolo"), ``model`` file (None: the default one), input
    size (None: the backend's default) and inference threads (None: as the backends take it), loaded
    once per process and shared by everyone who asks for the same (the most recent
    :data:`SHARED_MODELS` kept). A model keeps nothing from one call to the next that changes its
    output: each call sizes the input to its own image; a MoveNet call holds that model's lock while
    it runs (LiteRT's interpreter is one set of tensors), onnxruntime's ``run`` is thread-safe. Tiles
    and crops (egodist.pose.tiles.Tiled) are each caller's own, around the shared model. ModelError
    or ValueError when it cannot be loaded (nothing is kept then). ``copy``: another instance of the
    same model (its own interpreter, so its own lock), for callers that run several at once."""
    threads = threads or min(4, os.cpu_count() or 1)  # what the backends do with None
    if kind == "yolo":
        from egodist.pose import yolo

        size = input_size or yolo.DEFAULT_INPUT_SIZE
    else:
        from egodist.pose import movenet

        size = input_size or movenet.DEFAULT_INPUT_SIZE
    key = (kind, *_file_key(kind, model), size, threads, copy)
    with _shared_lock:
        base = _shared.get(key)
        if base is None:
            if kind == "yolo":
                base = yolo.YoloPose(model, input_size=size, num_threads=threads)
            else:
                base = movenet.MoveNet(model, input_size=size, num_threads=threads)
            _shared[key] = base
            while len(_shared) > SHARED_MODELS:
                _shared.popitem(last=False)
        else:
            _shared.move_to_end(key)
        return base


@dataclass(frozen=True)
class BackendSpec:
    """``kind`` "movenet" or "yolo"; ``model`` a model file (None: the bundled/default one);
    ``input_size`` None = the backend's default; ``tiles`` "auto", "on" or "off"; ``crops``: look again
    at each small person in a crop around them (egodist.pose.tiles; one more model call each; only with
    tiles not "off"); ``threads`` the inference threads (None: ``default_threads()``)."""

    kind: str = "movenet"
    model: str | None = None
    input_size: int | None = None
    tiles: str = "auto"
    tile_px: int = 384
    threads: int | None = None
    crops: bool = True

    def build(self, copy: int = 0) -> PoseBackend:
        """The backend, loaded now or the process's already loaded one of the same model file, input
        size and threads (:func:`shared_model`; ``copy``: another instance); tiles and crops around it
        are this caller's own (ModelError or ValueError when it cannot be loaded)."""
        base = shared_model(self.kind, self.model, self.input_size, self.threads or default_threads(), copy)
        if self.tiles == "off":
            return base
        from egodist.pose.tiles import Tiled

        return Tiled(base, mode=self.tiles, tile_px=self.tile_px, refine=self.crops)

    def one_thread_models(self) -> tuple[PoseBackend, ...]:
        """The backend as one-thread instances, as many as its threads: for a run with the model on
        every frame of a file, which calls them on successive frames at once (egodist.stream.runner).
        On the 2-core development machine two one-thread MoveNets on alternate frames take 4-5% less
        time than one two-thread MoveNet at 384 px (18% at 256), and a video's run 13-18% less: their
        Python pre- and post-processing overlap and their threads never wait on each other; the poses
        are the same (benchmarks/stream.py's ratio and ratio_split)."""
        one = replace(self, threads=1)
        return tuple(one.build(copy=i) for i in range(self.threads or default_threads()))
