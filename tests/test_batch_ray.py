"""Ray (docs/scale.md): ``--ray`` on a local Ray instance of 2 CPUs, shared by the tests of this
module (Ray takes seconds to start), gives the serial run's records, bad files included, for
``estimate`` (Ray Data, an actor pool) and for ``run SOURCE...`` (one task per source)."""

from __future__ import annotations

import pytest

import batchkit as kit
from fuzzkit import leftovers

# Ray Data's own DataContext warns about its deprecated settings when it is first read
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """One local Ray instance for the module; the command finds it running and leaves it running.
    (Ray is imported here, not at collection: Ray Data takes a second to import.)"""
    ray = pytest.importorskip("ray")
    pytest.importorskip("ray.data")
    from egodist.batch.distributed import connect

    assert connect("local", num_cpus=2)
    yield
    ray.shutdown()


def test_ray_gives_the_serial_records_bad_files_included(forty, tmp_path, cli):
    folder, serial, serial_csv = forty
    out, table = tmp_path / "o.jsonl", tmp_path / "o.csv"
    r = cli("estimate", folder, *kit.FAST, "--ray", "--out", out, "--csv", table).check(1)
    assert out.read_bytes() == serial and table.read_bytes() == serial_csv
    for name in ("bad_empty.jpg", "bad_text.png", "bad_truncated.jpg"):
        assert name in r.err
    assert "3 of 40 inputs could not be processed" in r.err and leftovers(tmp_path) == []


def test_ray_runs_each_source_as_a_task_and_joins_them_in_order(videos, tmp_path, cli):
    paths, serial = videos
    out = tmp_path / "batch.jsonl"
    cli("run", *paths, *kit.FAST, "--ray", "--out", out).check(0)
    assert out.read_bytes() == serial and leftovers(tmp_path) == []


def test_a_signal_stops_a_ray_batch_keeping_its_records_and_resume_completes_it(forty, tmp_path, cli, monkeypatch):
    """Ray's driver takes SIGTERM for itself, and a Ctrl-C that comes while Ray Data waits for a batch
    can end its iteration as if the data were done: the command's own handlers must still stop the
    batch, keep what arrived, and say how to continue."""
    import os
    import signal
    import threading

    from egodist.batch import distributed

    folder, serial, _ = forty
    out = tmp_path / "o.jsonl"
    real_run = distributed.RayImages.run

    def ctrl_c() -> None:  # only while the command's handler is in place (never into pytest itself)
        if getattr(signal.getsignal(signal.SIGINT), "__qualname__", "").startswith("_stop_on_signals"):
            os.kill(os.getpid(), signal.SIGINT)

    def run(self, todo):  # Ctrl-C a second in: Ray is starting its actors, the command waits on it
        threading.Timer(1.0, ctrl_c).start()
        yield from real_run(self, todo)

    monkeypatch.setattr(distributed.RayImages, "run", run)
    r = cli("estimate", folder, *kit.FAST, "--ray", "--out", out).check(130)
    kept = kit.whole_lines(tmp_path / "o.jsonl.partial")
    assert len({x["image"] for x in kept}) == len(kept) <= 40 and not out.exists()
    assert "--resume" in r.err and f"the {len(kept)} finished records are kept" in r.err
    monkeypatch.undo()
    r = cli("estimate", folder, *kit.FAST, "--ray", "--out", out, "--resume").check(1)
    assert f"resuming: {len(kept)} of 40 inputs already done" in r.err
    assert out.read_bytes() == serial and leftovers(tmp_path) == []
