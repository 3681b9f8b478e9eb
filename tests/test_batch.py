"""Whole corpora on one machine (docs/scale.md): ``--jobs`` gives the serial records, a stopped batch
(SIGINT, SIGTERM, kill -9 of the command or of a worker) keeps every finished record and ``--resume``
completes it with each input exactly once, Parquet holds the CSV's numbers, and ``run SOURCE...``
joins its sources' logs in order. Every image is a real photo (batchkit), downscaled for speed."""

from __future__ import annotations

import csv
import json
import os
import random
import signal

import pytest

import batchkit as kit
from egodist.cli.main import main
from fuzzkit import leftovers


@pytest.fixture(scope="module")
def batch200(tmp_path_factory):
    """200 inputs (197 real images, 3 bad files) and the serial run's JSON Lines."""
    root = tmp_path_factory.mktemp("b200")
    kit.make_images(root / "in", 197, width=160)
    out = root / "serial.jsonl"
    assert main(["estimate", str(root / "in"), *kit.FAST, "--out", str(out)]) == 1
    return root / "in", out.read_bytes()


def test_jobs_2_gives_the_serial_records_bad_files_included(forty, tmp_path, cli):
    folder, serial, serial_csv = forty
    out, table = tmp_path / "o.jsonl", tmp_path / "o.csv"
    r = cli("estimate", folder, *kit.FAST, "--jobs", "2", "--out", out, "--csv", table).check(1)
    assert out.read_bytes() == serial and table.read_bytes() == serial_csv
    recs = kit.whole_lines(out)
    assert len(recs) == 40 and sum(x["error"] is not None for x in recs) == 3
    for name in ("bad_empty.jpg", "bad_text.png", "bad_truncated.jpg"):
        assert name in r.err
    assert "3 of 40 inputs could not be processed" in r.err
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=lambda s: s.name)
def test_a_stopped_batch_resumes_to_the_serial_file(batch200, tmp_path, cli, sig):
    folder, serial = batch200
    target = tmp_path / "people.jsonl"
    partial = tmp_path / "people.jsonl.partial"
    at = random.Random(int(sig)).randrange(5, 120)  # a random point of the batch, the same on every run
    p = kit.start("estimate", folder, *kit.FAST, "--jobs", "2", "--out", target)
    kit.wait_for_lines(partial, at, p)
    workers, servers = kit.workers_of(p.pid), kit.servers_of(p.pid)
    if sig == signal.SIGINT:  # a terminal's Ctrl-C: to the whole group, the fork server and workers too
        os.killpg(p.pid, sig)
    else:  # kill, systemd, the OOM killer: to the command alone
        p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert "Traceback" not in err
    assert not target.exists()
    kept = kit.whole_lines(partial)  # every line whole, each input at most once
    names = [x["image"] for x in kept]
    assert at <= len(names) < 200 and len(set(names)) == len(names)
    if sig == signal.SIGKILL:
        assert p.returncode == -signal.SIGKILL
    else:
        assert p.returncode == 130, err
        assert f"finished records are kept in {partial}" in err and "--resume" in err, err
    assert workers and kit.gone(workers + servers)  # no worker (nor the server they fork from) outlives its command
    jobs = ["--jobs", "2"] if sig == signal.SIGKILL else []  # the others resume in this process: faster
    r = cli("estimate", folder, *kit.FAST, *jobs, "--out", target, "--resume").check(1)
    assert f"resuming: {len(kept)} of 200 inputs already done" in r.err
    assert target.read_bytes() == serial  # every image exactly once, in order, as one serial run
    assert leftovers(tmp_path) == []


def test_a_worker_killed_mid_batch_costs_one_input_and_resume_redoes_it(batch200, tmp_path, cli):
    folder, serial = batch200
    target = tmp_path / "people.jsonl"
    p = kit.start("estimate", folder, *kit.FAST, "--jobs", "2", "--out", target)
    kit.wait_for_lines(tmp_path / "people.jsonl.partial", 20, p)
    workers = kit.workers_of(p.pid)
    assert len(workers) == 2
    os.kill(workers[0], signal.SIGKILL)
    _, err = p.communicate(timeout=90)
    assert p.returncode == 1 and "Traceback" not in err, err
    recs = kit.whole_lines(target)
    want = [json.loads(x) for x in serial.decode().splitlines()]
    assert [x["image"] for x in recs] == [x["image"] for x in want]  # the batch completed
    lost = [x for x, w in zip(recs, want) if x != w]
    assert len(lost) <= 1  # only the input it was on (none when it was between two)
    for x in lost:
        assert "the worker processing it stopped (killed by SIGKILL)" in x["error"] and x["image"] in err
    if lost:
        assert "--resume processes them again" in err
        cli("estimate", folder, *kit.FAST, "--jobs", "2", "--out", target, "--resume").check(1)
    assert target.read_bytes() == serial and leftovers(tmp_path) == []


def test_parquet_holds_the_csv_numbers(forty, tmp_path, cli):
    pq = pytest.importorskip("pyarrow.parquet")
    folder, _, serial_csv = forty
    out = tmp_path / "people.parquet"
    cli("estimate", folder, *kit.FAST, "--out", out, "--csv", tmp_path / "p.csv").check(1)
    assert (tmp_path / "p.csv").read_bytes() == serial_csv
    table = pq.read_table(out)
    rows = list(csv.reader(serial_csv.decode().splitlines()))
    header, body = rows[0], rows[1:]
    assert table.column_names == header and table.num_rows == len(body) > 5
    cols = table.to_pydict()
    for j, name in enumerate(header):
        for i, row in enumerate(body):
            got, cell = cols[name][i], row[j]
            if cell == "":
                assert got is None, (name, i)
            elif isinstance(got, str):
                assert got == cell
            else:
                assert got == pytest.approx(float(cell), abs=0, rel=0), (name, i, got, cell)
    assert table.schema.field("depth_m").type == "double" and table.schema.field("person").type == "int64"


def test_run_sources_in_two_workers_give_one_process_logs_in_order(videos, tmp_path, cli):
    paths, serial = videos
    first = _one(paths[0], tmp_path, cli)
    assert serial.startswith(first) and len(first) < len(serial)  # each source as one run of it writes it
    out = tmp_path / "batch.jsonl"
    cli("run", *paths, *kit.FAST, "--jobs", "2", "--out", out).check(0)
    assert out.read_bytes() == serial and leftovers(tmp_path) == []


def _one(path, tmp_path, cli) -> bytes:
    out = tmp_path / f"{path.stem}.jsonl"
    cli("run", path, *kit.FAST, "--out", out).check(0)
    return out.read_bytes()


def test_a_killed_run_batch_resumes_the_sources_not_finished(videos, tmp_path, cli):
    paths, serial = videos
    out = tmp_path / "batch.jsonl"
    p = kit.start("run", *paths, *kit.FAST, "--out", out)  # serial: one source after the other
    kit.wait_for_lines(tmp_path / "batch.jsonl.partial", 1, p)  # the first source is done
    p.kill()
    p.wait(timeout=30)
    assert not out.exists()
    r = cli("run", *paths, *kit.FAST, "--out", out, "--resume").check(0)
    assert "resuming: " in r.err and " of 3 sources already done" in r.err
    assert not r.err.count("resuming: 0 ")
    assert out.read_bytes() == serial and leftovers(tmp_path) == []


def test_batch_refusals(tmp_path, cli, videos, forty):
    paths, _ = videos
    r = cli("run", *paths, *kit.FAST, "--video-out", tmp_path / "v.mp4", "--out", tmp_path / "o.jsonl").check(2)
    assert "take one SOURCE at a time" in r.err
    r = cli("run", paths[0], "0", *kit.FAST, "--out", tmp_path / "o.jsonl").check(2)
    assert "0: a batch takes recorded sources" in r.err
    r = cli("estimate", forty[0], *kit.FAST, "--resume").check(2)
    assert "--resume" in r.err and "--out FILE" in r.err
    assert list(tmp_path.iterdir()) == []
