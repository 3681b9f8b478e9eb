"""The batch package is driven by a list of inputs and its typed settings (egodist.batch.settings),
without the command line: settings made by hand give the bytes the command writes with the same
flags, bad files named; the settings a worker receives survive pickling (the pool and Ray send them)."""

from __future__ import annotations

import pickle

from egodist.batch.images import run_image_batch
from egodist.batch.settings import ImageBatchSettings, PipelineSettings, SourceBatchSettings, SourceSettings
from egodist.batch.source_batch import run_source_batch
from egodist.batch.work import ImageSettings
from egodist.camera import HfovCamera
from egodist.pose.spec import BackendSpec, default_threads
from egodist.stream.process import SceneSettings
from fuzzkit import leftovers

# what kit.FAST (--hfov 60 --input-size 192 --quiet) asks for, one worker
FAST_MODEL = BackendSpec("movenet", None, 192, "auto", 384, default_threads(1), True)


def test_an_image_batch_from_settings_writes_what_the_command_writes(forty, tmp_path, capsys):
    folder, serial, serial_csv = forty
    out, table = tmp_path / "o.jsonl", tmp_path / "o.csv"
    work = ImageSettings(HfovCamera(60), FAST_MODEL, "fused", 0.2, summaries=False)
    settings = ImageBatchSettings("estimate", work, out=str(out), csv=str(table))
    assert run_image_batch([str(folder)], settings) == 1  # three bad files
    assert out.read_bytes() == serial and table.read_bytes() == serial_csv
    err = capsys.readouterr().err
    for name in ("bad_empty.jpg", "bad_text.png", "bad_truncated.jpg"):
        assert f"egodist estimate: {folder / name}: " in err
    assert "3 of 40 inputs could not be processed" in err and leftovers(tmp_path) == []


def test_a_source_batch_from_settings_writes_what_the_command_writes(videos, tmp_path):
    paths, serial = videos
    out = tmp_path / "batch.jsonl"
    source = SourceSettings(PipelineSettings(HfovCamera(60), FAST_MODEL))
    settings = SourceBatchSettings(source, str(out), quiet=True)
    assert run_source_batch([str(p) for p in paths], settings) == 0
    assert out.read_bytes() == serial and leftovers(tmp_path) == []


def test_a_refusal_in_the_settings_is_said_for_every_source(videos, tmp_path, capsys):
    """Camera flags that do not resolve refuse each source as its own run would (exit 2 each), and
    the batch says how many could not be processed."""
    paths, _ = videos
    source = SourceSettings(PipelineSettings(None, FAST_MODEL), refusal="no.json: camera profile not found")
    settings = SourceBatchSettings(source, str(tmp_path / "o.jsonl"), quiet=True)
    assert run_source_batch([str(p) for p in paths[:2]], settings) == 1
    err = capsys.readouterr().err
    assert err.count("egodist run: no.json: camera profile not found") == 2
    assert f"egodist run: {paths[0]}: ended with status 2 after 0 frames" in err


def test_the_workers_settings_survive_pickling():
    scene = SceneSettings(camera_height_m=1.2, pitch_deg=5.0, min_score=0.3)
    for settings in (ImageSettings(HfovCamera(60), FAST_MODEL, "paper", 0.3, (640, 480), scene=True, pitch=5.0),
                     SourceSettings(PipelineSettings(HfovCamera(60), FAST_MODEL, "torso", 0.3, 5.0, False, 2.0,
                                                     pose_rate_hz=5.0, scene=scene), max_frames=9)):
        back = pickle.loads(pickle.dumps(settings))
        assert type(back) is type(settings) and repr(back) == repr(settings)
