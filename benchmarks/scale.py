"""Whole corpora: images per second on this machine for one process, a local pool (--jobs) and a
local Ray instance (--ray), over the same images; Ray's overhead per batch; and the projected time
of a 100-hour, 30 fps corpus on N such machines (docs/scale.md).

Images: real photos with people (KITTI, Human3.6M, nuScenes from $EGODIST_DATA or ../shared/data when
present, else the shipped astronaut photo), letterboxed to 640x480 (a robot camera's frame), mirrored
in turn, 300 of them, as JPEG files.

Two figures per mode: the steady throughput (the model loaded, workers and Ray started: what a long
corpus sees) and the wall time of the whole command as a user types it (process start, model load,
worker start, Ray start included). Each steady figure is the best of --repeats runs, interleaved, as
the machine is shared.

    python benchmarks/scale.py [--images 300] [--repeats 2] [--jobs 2] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from egodist.batch.distributed import RAY_BATCH
from egodist.batch.work import ImageJob, ImageSettings, ImageWorker
from egodist.camera import HfovCamera
from egodist.eval import data_root
from egodist.pose.spec import BackendSpec, cores

sys.path.insert(0, str(Path(__file__).resolve().parent))
from speed import letterbox  # noqa: E402  (the speed benchmark's 640x480 frames)

REPO = Path(__file__).resolve().parents[1]
PHOTO = REPO / "examples" / "data" / "astronaut.jpg"
CORPUS_HOURS, CORPUS_FPS = 100, 30


def make_images(folder: Path, n: int) -> list[Path]:
    data = data_root()
    srcs = []
    if data.is_dir():
        srcs = sorted((data / "kitti-people" / "image_2").glob("*.png"))
        srcs += sorted((data / "h36m" / "images").glob("*.jpg")) + sorted((data / "nuscenes").rglob("*.jpg"))
    photos = [letterbox(cv2.imread(str(p))) for p in (srcs or [PHOTO])]
    paths = []
    for i in range(n):
        im = photos[i % len(photos)]
        if (i // len(photos)) % 2:
            im = np.ascontiguousarray(im[:, ::-1])
        p = folder / f"img{i:04d}.jpg"
        cv2.imwrite(str(p), im)
        paths.append(p)
    return paths


def settings(threads: int) -> ImageSettings:
    return ImageSettings(HfovCamera(60), BackendSpec(threads=threads), "fused", 0.2, summaries=False)


def jobs_of(paths: list[Path]) -> list[ImageJob]:
    return [ImageJob(i, str(p), None, p.stem) for i, p in enumerate(paths)]


SMALL = 20  # the short run whose time, taken from the long one's, leaves the per-image cost


def timed(results, n: int) -> float:
    t0 = time.perf_counter()
    count = sum(1 for _ in results)
    assert count == n, (count, n)
    return time.perf_counter() - t0


def marginal(run, paths: list[Path]) -> tuple[float, float]:
    """(images per second, fixed seconds): ``run(paths)`` on all the images and on the first SMALL,
    each with everything started afresh (workers, actors, models); the difference is the cost of the
    other images alone, which is what a long corpus sees."""
    t_all, t_small = run(paths), run(paths[:SMALL])
    rate = (len(paths) - SMALL) / max(1e-9, t_all - t_small)
    return rate, max(0.0, t_small - SMALL / rate)


def serial_run(paths: list[Path], threads: int) -> float:
    w = ImageWorker(settings(threads))  # the model loads here, as in a worker
    return timed((w.process(j) for j in jobs_of(paths)), len(paths))


def pool_run(paths: list[Path], workers: int) -> float:
    from egodist.batch.pool import image_pool

    pool = image_pool(settings(max(1, cores() // workers)), workers)
    try:
        return timed(pool.run(jobs_of(paths)), len(paths))
    finally:
        pool.close()


def ray_run(paths: list[Path], batch: int = 0) -> float:
    """Seconds for the images on the running Ray instance, ``batch`` images per batch (0: the default)."""
    from egodist.batch.distributed import RAY_BATCH, RayImages

    ex = RayImages(settings(1), "local", preferred_batch=batch or RAY_BATCH)
    return timed(ex.run(jobs_of(paths)), len(paths))


class _Noop:
    """A Ray Data actor that does nothing: what is left is Ray's own cost per batch."""

    def __init__(self, settings):
        pass

    def __call__(self, batch):
        return {"done": batch["image"]}


def ray_overhead(n: int, actors: int) -> float:
    """Ray's cost per batch and actor: n inputs in n batches of 1, and in one batch per actor, through
    actors that do nothing; the difference over the extra batches."""
    import ray.data

    from egodist.batch.distributed import actor_class, map_with_actors

    def run(size: int) -> float:
        t0 = time.perf_counter()
        ds = ray.data.from_items([{"image": str(i)} for i in range(n)], override_num_blocks=math.ceil(n / size))
        ds = map_with_actors(ds, actor_class(_Noop, None), size=size, actors=actors, num_cpus=1)
        assert sum(len(b["done"]) for b in ds.iter_batches(batch_size=None, batch_format="numpy")) == n
        return time.perf_counter() - t0

    few = math.ceil(n / actors)
    t_many, t_few = min(run(1) for _ in range(2)), min(run(few) for _ in range(2))
    return (t_many - t_few) / (n - actors) * actors


def command(args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "src"), os.environ.get("PYTHONPATH", "")]))
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "egodist", *args], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"egodist {' '.join(args)}: exit {r.returncode}: {r.stderr[-2000:]}")
    return wall


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--images", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=cores())
    ap.add_argument("--no-ray", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    have_ray = not a.no_ray
    if have_ray:
        try:
            import ray  # noqa: F401
            import ray.data  # noqa: F401
        except ImportError:
            have_ray = False
    tmp = Path(tempfile.mkdtemp(prefix="egodist-scale-"))
    paths = make_images(tmp, a.images)
    n, c = len(paths), cores()
    load = os.getloadavg()[0]
    print(f"{n} images of 640x480 (real photos), {c} cores, {platform.machine()}, Python {platform.python_version()}, "
          f"load average {load:.1f} at the start (other work on the machine slows every mode)")
    best: dict[str, float] = {}
    fixed: dict[str, float] = {}

    def keep(name: str, rate: float, t_fixed: float) -> None:
        if rate > best.get(name, 0.0):
            best[name], fixed[name] = rate, t_fixed

    for _ in range(a.repeats):  # interleaved: a busy moment of the shared machine costs each mode alike
        keep(f"serial ({c} threads)", *marginal(lambda p: serial_run(p, c), paths))
        keep("serial (1 thread)", *marginal(lambda p: serial_run(p, 1), paths))
        keep(f"--jobs {a.jobs} (1 thread each)", *marginal(lambda p: pool_run(p, a.jobs), paths))
    ray_info = {}
    if have_ray:
        import ray

        from egodist.batch.distributed import connect

        t0 = time.perf_counter()
        connect("local", num_cpus=c)
        ray_start = time.perf_counter() - t0
        for _ in range(a.repeats):
            keep(f"--ray local ({c} actors x 1 thread, batches of {RAY_BATCH})", *marginal(ray_run, paths))
        ray_info = {"start_s": ray_start, "overhead_per_batch_s": ray_overhead(n, c)}
        ray.shutdown()

    top_single = max(v for k, v in best.items() if k.startswith("serial"))
    print(f"\nper-image cost (model loaded, workers started): {n} images less {SMALL}, best of {a.repeats}")
    for k, v in best.items():
        print(f"  {k:<48} {v:6.1f} img/s  {1000 / v:6.1f} ms/img  x{v / top_single:4.2f} of the best single process"
              f"  (fixed cost {fixed[k]:.1f} s)")
    if ray_info:
        print(f"\nRay: the local instance starts in {ray_info['start_s']:.1f} s; "
              f"{1000 * ray_info['overhead_per_batch_s']:.1f} ms of overhead per batch and actor "
              f"({n} no-op batches of 1 against {c} of {math.ceil(n / c)})")

    print("\nthe whole command, wall time (start, model, workers, Ray included)")
    out = tmp / "o.jsonl"
    walls_cmd = {}
    for name, extra in ((f"serial --threads {c}", ["--threads", str(c)]), (f"--jobs {a.jobs}", ["--jobs", str(a.jobs)]),
                        *((("--ray", ["--ray"]),) if have_ray else ())):
        walls_cmd[name] = command(["estimate", str(tmp), "--hfov", "60", "--quiet", "--out", str(out), *extra])
        print(f"  egodist estimate {n} images {name:<16} {walls_cmd[name]:6.1f} s  ({n / walls_cmd[name]:5.1f} img/s)")

    frames = CORPUS_HOURS * 3600 * CORPUS_FPS
    overhead = ray_info.get("overhead_per_batch_s", 0.0)
    local_rate = max(v for k, v in best.items() if not k.startswith("--ray"))
    rates = {"one process or --jobs": (local_rate, 0.0)}
    ray_rates = [v for k, v in best.items() if k.startswith("--ray")]
    if ray_rates:
        rates["--ray"] = (ray_rates[0], overhead)
    print(f"\nprojected: {CORPUS_HOURS} h of {CORPUS_FPS} fps video = {frames / 1e6:.1f} M frames; Ray's overhead "
          f"{1000 * overhead:.1f} ms per batch of {RAY_BATCH} frames and actor")
    projection: dict[str, dict[int, float]] = {}
    for label, (rate, per_batch) in rates.items():
        projection[label] = {}
        print(f"  {label}: {1000 / rate:.1f} ms per frame per machine ({rate:.1f} frames/s)")
        for machines in (1, 10, 50, 100):
            hours = (frames / rate + frames / RAY_BATCH * per_batch / c) / machines / 3600
            projection[label][machines] = hours
            print(f"    {machines:>4} machines like this one: {hours:8.1f} h")
    print(f"\nload average {os.getloadavg()[0]:.1f} at the end")
    if a.json:
        Path(a.json).write_text(json.dumps({"images": n, "cores": c, "img_s": best, "fixed_s": fixed,
                                            "ray": ray_info, "command_wall_s": walls_cmd,
                                            "projection_hours": projection}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
