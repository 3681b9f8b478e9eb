"""A batch on Ray (``--ray [ADDRESS]``; ``pip install 'egodist[ray]'``): the cluster at ADDRESS, or a
local Ray instance. Images go through Ray Data: the inputs' paths as a dataset, ``map_batches``
with a pool of actors that each hold one model (``ImageWorker``), batches of ``RAY_BATCH`` inputs so
that a task's overhead is shared by many images. Each actor writes what the local pool's workers
write (annotated images, plots: paths every node sees), and returns each input's ``Done`` as JSON;
the command appends them to its journal as they stream in and writes the outputs in input order,
as for a local run. Videos and bags (``egodist run``) go as one Ray task each. Ray is imported only
here, when asked for. See docs/scale.md."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import signal
import threading
from collections.abc import Iterator
from typing import Any

from egodist.batch.work import Done, ImageJob, ImageSettings
from egodist.errors import EgodistError

RAY_BATCH = 16  # inputs per Ray Data batch: one task's overhead (a few ms) over ~16 model runs
ACTOR_RESTARTS = 2  # an actor that dies (a decoder crash) is restarted this often, its batch retried


class RayError(EgodistError):
    """Ray is missing, cannot connect, or the batch failed on the cluster."""


def import_ray():
    try:
        import ray
        import ray.data  # noqa: F401
    except ImportError:
        raise RayError("--ray needs Ray Data: pip install 'egodist[ray]'") from None
    return ray


def connect(address: str | None, *, num_cpus: int | None = None) -> bool:
    """Ray initialised (reused when it already is); True when this call started it (and so ends it).
    ``address`` None or "local": a local instance of ``num_cpus`` CPUs (default: all)."""
    ray = import_ray()
    if ray.is_initialized():
        return False
    local = address in (None, "local")
    try:
        ray.init(address=None if local else address, num_cpus=num_cpus if local else None,
                 include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING,
                 configure_logging=True)
    except Exception as exc:  # noqa: BLE001 - Ray's own exception types (ConnectionError, RuntimeError, ...)
        where = "a local Ray instance" if local else f"the Ray cluster at {address}"
        raise RayError(f"--ray: cannot start or reach {where}: {exc}") from None
    _quiet_ray_data()
    return True


def _quiet_ray_data() -> None:
    """No Ray Data progress bars or execution banners: the command has its own progress bar."""
    import ray.data

    ctx = ray.data.DataContext.get_current()
    for name in ("enable_progress_bars", "enable_operator_progress_bars"):
        if hasattr(ctx, name):
            setattr(ctx, name, False)
    with contextlib.suppress(AttributeError):
        ctx.print_on_execution_start = False
    for name in ("ray.data", "ray.data._internal.execution.streaming_executor"):
        logging.getLogger(name).setLevel(logging.ERROR)


class _ImageActor:
    """One Ray Data actor: one model, loaded once; a batch of inputs in, their Done as JSON out."""

    def __init__(self, settings: ImageSettings):
        from egodist.batch.work import ImageWorker

        self.worker = ImageWorker(settings)

    def __call__(self, batch: dict[str, Any]) -> dict[str, Any]:
        out = []
        for i, image, kp, stem in zip(batch["index"], batch["image"], batch["kp"], batch["stem"]):
            job = ImageJob(int(i), str(image) or None, str(kp) or None, str(stem))
            out.append(json.dumps(dataclasses.asdict(self.worker.process(job)), ensure_ascii=False,
                                  allow_nan=False))
        return {"done": out}


@contextlib.contextmanager
def _stop_on_signals():
    """Ctrl-C and SIGTERM set the event the loop checks between batches. Ray's driver would otherwise
    keep them from the command: it replaces the SIGTERM handler (ray.init), and a KeyboardInterrupt
    raised while Ray Data waits for a batch can end the iteration as if the data were done."""
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return

    def handler(_signum, _frame):
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def actor_class(base: type, settings: Any) -> type:
    """``base`` with its settings built in: Ray ships the class (cloudpickle, by value) rather than
    keeping constructor arguments in its object store, which an actor restart could not find again."""

    class EgodistActor(base):
        def __init__(self):
            super().__init__(settings)

    return EgodistActor


def map_with_actors(ds, cls, *, size: int, actors: int, num_cpus: float):
    """``ds.map_batches`` with a fixed pool of ``actors`` instances of ``cls``. An actor that dies is
    restarted and its batch retried ACTOR_RESTARTS times (Ray Data's default is forever: an input that
    crashes its decoder every time would stall the batch)."""
    import warnings

    import ray.data

    # one batch in flight per actor: what an actor has is its current batch, not a queue of them
    pool = ray.data.ActorPoolStrategy(size=actors, max_tasks_in_flight_per_actor=1)
    common = dict(batch_size=size, batch_format="numpy", compute=pool, num_cpus=num_cpus)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Ray 2.5x-2.6x: the remote args are deprecated, not yet replaced
        try:
            return ds.map_batches(cls, **common, max_restarts=ACTOR_RESTARTS, max_task_retries=ACTOR_RESTARTS)
        except TypeError:  # a Ray without them: its own defaults
            return ds.map_batches(cls, **common)


def batch_size(n: int, actors: int, preferred: int = RAY_BATCH) -> int:
    """Inputs per batch: ``preferred``, smaller when there are too few inputs to keep every actor busy."""
    return max(1, min(preferred, math.ceil(n / max(1, actors))))


class _RayExecutor:
    """What both Ray executors share: the connection (a local instance started here is also shut
    down here), nothing left to drain (Ray hands results over as they finish), and ``close``."""

    def __init__(self, address: str | None, num_cpus: int | None):
        self.ray = import_ray()
        self.owned = connect(address, num_cpus=num_cpus)

    def drain(self) -> list:
        return []

    def close(self) -> None:
        if self.owned:
            with contextlib.suppress(Exception):
                self.ray.shutdown()
            self.owned = False


class RayImages(_RayExecutor):
    """An image batch on Ray Data (see the module doc); ``run(todo)`` yields each input's Done."""

    def __init__(self, settings: ImageSettings, address: str | None, *, num_cpus: int | None = None,
                 actors: int | None = None, preferred_batch: int = RAY_BATCH):
        super().__init__(address, num_cpus)
        _quiet_ray_data()
        self.settings = settings
        self.threads = (settings.backend.threads if settings.backend is not None else None) or 1
        cpus = int(self.ray.cluster_resources().get("CPU", 1))
        self.actors = actors or max(1, cpus // self.threads)
        self.preferred_batch = preferred_batch

    def run(self, todo: list[ImageJob]) -> Iterator[Done]:
        if not todo:
            return
        import ray.data

        items = [{"index": j.index, "image": j.image or "", "kp": j.keypoints or "", "stem": j.stem} for j in todo]
        size = batch_size(len(items), self.actors, self.preferred_batch)
        ds = ray.data.from_items(items, override_num_blocks=max(1, math.ceil(len(items) / size)))
        ds = map_with_actors(ds, actor_class(_ImageActor, self.settings), size=size,
                             actors=min(self.actors, math.ceil(len(items) / size)), num_cpus=self.threads)
        try:
            with _stop_on_signals() as stop:
                for batch in ds.iter_batches(batch_size=None, batch_format="numpy"):
                    for text in batch["done"]:
                        yield Done(**json.loads(str(text)))
                    if stop.is_set():
                        raise KeyboardInterrupt
                if stop.is_set():
                    raise KeyboardInterrupt
        except (KeyboardInterrupt, GeneratorExit):
            raise
        except Exception as exc:  # noqa: BLE001 - a batch that failed on the cluster after Ray's retries
            raise RayError(f"Ray: the batch failed on the cluster: {type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''}") from None



def _run_source(make, job):
    """One source as one Ray task: processed into a part file on this node, returned compressed
    (the driver may be on another machine)."""
    import dataclasses as dc
    import tempfile
    import zlib
    from pathlib import Path

    worker = make()
    with tempfile.TemporaryDirectory(prefix="egodist-part-") as tmp:
        local = dc.replace(job, part=str(Path(tmp) / "part.jsonl"))
        done = worker.process(local)
        try:
            data = Path(local.part).read_bytes()
        except OSError:
            data = b""
    return done, zlib.compress(data, 3)


class RaySources(_RayExecutor):
    """A batch of sources on Ray, one task each (``make()`` builds the worker: one model per task);
    ``run(todo)`` yields each source's result as its task ends, its part written here."""

    def __init__(self, make, address: str | None, *, threads: int = 1, num_cpus: int | None = None):
        super().__init__(address, num_cpus)
        self.make = make
        self.threads = threads

    def run(self, todo: list) -> Iterator[Any]:
        ray = self.ray
        task = ray.remote(_run_source).options(num_cpus=self.threads, max_retries=ACTOR_RESTARTS)
        pending = {task.remote(self.make, job): job for job in todo}
        try:
            with _stop_on_signals() as stop:
                yield from self._wait(pending, stop)
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)

    def _wait(self, pending: dict, stop: threading.Event) -> Iterator[Any]:
        """Each task's result as it ends (its part written here); KeyboardInterrupt on a stop."""
        import zlib

        from egodist.batch.sources import SourceDone

        while pending:
            if stop.is_set():
                raise KeyboardInterrupt
            ready, _ = self.ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    done, data = self.ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - the task failed after Ray's retries
                    yield SourceDone(job.index, 70, 0, f"{job.source}: the Ray task failed: {type(exc).__name__}",
                                     retry=True)
                    continue
                with open(job.part, "wb") as fh:
                    fh.write(zlib.decompress(data))
                yield done

