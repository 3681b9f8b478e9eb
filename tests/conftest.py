from __future__ import annotations

import csv
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from egodist.calibration.samples import COLUMNS
from egodist.pose import spec
from egodist.pose.movenet import MoveNet

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("EGODIST_DATA") or REPO.parent / "shared" / "data")  # as the benchmarks
sys.path.insert(0, str(Path(__file__).parent))  # tests/skeletons.py, tests/rgbd_recordings.py

from batchkit import forty, videos  # noqa: E402, F401  (real images and videos with their serial runs: batch tests)
from fuzzkit import cli  # noqa: E402, F401  (the in-process ``egodist`` fixture, for every test file)


@pytest.fixture(scope="session")
def astronaut_bgr() -> np.ndarray:
    """A real photo of a person (NASA, public domain), shipped by scikit-image."""
    skimage_data = pytest.importorskip("skimage.data")
    return np.ascontiguousarray(skimage_data.astronaut()[:, :, ::-1])


@pytest.fixture(scope="session")
def movenet():
    """The bundled MoveNet at its default input size: the process's shared one (egodist.pose.spec)."""
    from egodist.pose.spec import shared_model

    return shared_model()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"{SHARED_DATA} not present")
    return SHARED_DATA

@pytest.fixture
def write_csv(tmp_path):
    """write_csv(name, rows, header=COLUMNS) -> path; rows are lists of cells (or dicts by column)."""

    def write(name, rows, header=COLUMNS):
        path = tmp_path / name
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(header)
            for r in rows:
                w.writerow([r.get(c, "") for c in header] if isinstance(r, dict) else r)
        return path

    return write


def row(**over):
    """One valid samples row as a dict, with fields overridden."""
    base = {"timestamp": "0", "source": "t", "frame": "0", "person": "0", "ear_side": "left", "d_et_px": "51.47",
            "image_width": "640", "image_height": "480", "depth_pixel_m": "2.01", "depth_patch_m": "2.0",
            "true_distance_m": ""}
    base.update({k: str(v) for k, v in over.items()})
    return base


# In parallel (make test: pytest-xdist, -n 2 --dist loadgroup) each of these sets runs on one worker, one
# test after another: the ROS tests (those that join DDS domains take their domain ids from the process
# id, so two workers' could meet), and the batch tests (they share the session's image sets and serial
# runs, made once, and Ray's local instance). By file name prefix: a new ROS test joins its set.
WORKER_GROUPS = {"test_ros_": "dds", "test_batch": "batch"}


DURATIONS_KEY = "egodist/durations"  # seconds per test of the last run, in .pytest_cache
# For a first run (a fresh clone, CI): the tests of 0.05 s or more in a full run on the development
# machine (2-core x86_64), 2026-12-21; the others count as short. To refresh it, copy
# .pytest_cache/v/egodist/durations there (pytest-split's .test_durations file, in the same spirit).
DURATIONS_FILE = Path(__file__).parent / "durations.json"


def pytest_collection_modifyitems(config, items):
    """Each worker set above as one unit, and the longest work first (the durations of the last run,
    else of tests/durations.json; a test the last run did not see counts as long): the workers end
    together instead of one running the last long test alone. The order of the tests is all this changes."""
    cache = getattr(config, "cache", None)  # None with -p no:cacheprovider
    cached = cache.get(DURATIONS_KEY, {}) if cache is not None else {}
    shipped = json.loads(DURATIONS_FILE.read_text(encoding="utf-8")) if DURATIONS_FILE.is_file() else {}
    last = {**shipped, **cached}
    unseen = 60.0 if cached else 0.0
    unit_of: dict[str, str] = {}
    for item in items:
        unit_of[item.nodeid] = item.nodeid
        for prefix, group in WORKER_GROUPS.items():
            if item.path.name.startswith(prefix):
                item.add_marker(pytest.mark.xdist_group(group))
                unit_of[item.nodeid] = group
    cost: dict[str, float] = {}
    for item in items:
        unit = unit_of[item.nodeid]
        cost[unit] = cost.get(unit, 0.0) + last.get(item.nodeid, unseen)
    for unit in set(WORKER_GROUPS.values()) & set(cost):
        cost[unit] += 1000.0  # the sets first, also on a first run
    items.sort(key=lambda item: -cost[unit_of[item.nodeid]])  # stable: a set's tests keep their order


_durations: dict[str, float] = {}


def pytest_runtest_logreport(report):
    _durations[report.nodeid] = _durations.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session):
    cache = getattr(session.config, "cache", None)
    if hasattr(session.config, "workerinput") or cache is None or not _durations:
        return  # the workers' reports reach the controller, which keeps them
    kept = cache.get(DURATIONS_KEY, {})
    kept.update({k: round(v, 3) for k, v in _durations.items()})
    cache.set(DURATIONS_KEY, kept)


# The pose network once per distinct input in each test process. MoveNet is deterministic (the same
# padded input gives the same rows bit for bit, at any thread count: tests/test_model.py checks it), so
# a test that runs a photo the suite has run before gets the rows the network gave then, and the suite
# does not spend 30 s of CPU recomputing them. Everything around the network (resizing, decoding the rows,
# tiles, the distance model) runs every time. The tests of the network itself (marker "model_every_call") run
# it on every call.
_network = MoveNet._infer
_NETWORK_ROWS: dict[tuple, np.ndarray] = {}
_run_network_every_call = False


def _remembered_network(self, canvas: np.ndarray) -> np.ndarray:
    if _run_network_every_call:
        return _network(self, canvas)
    key = (self.model_path, canvas.shape, hashlib.blake2b(canvas.tobytes(), digest_size=16).digest())
    rows = _NETWORK_ROWS.get(key)
    if rows is None:
        rows = _NETWORK_ROWS[key] = _network(self, canvas)
    return rows.copy()


MoveNet._infer = _remembered_network  # type: ignore[method-assign]


@pytest.fixture(autouse=True)
def _model_every_call(request):
    global _run_network_every_call
    _run_network_every_call = request.node.get_closest_marker("model_every_call") is not None
    yield
    _run_network_every_call = False


# Each test worker is one of several processes sharing the machine, as --jobs workers are: it gets the
# cores shared out among the workers (egodist.pose.spec.default_threads's rule), not all of them, so two
# or three workers' models do not oversubscribe the cores and spin on each other. Results are the same:
# MoveNet gives the same rows bit for bit at any thread count (tests/test_model.py).
_all_cores = spec.cores
_test_workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
spec.cores = lambda: max(1, _all_cores() // _test_workers)
