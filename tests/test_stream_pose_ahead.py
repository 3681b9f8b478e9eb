"""With the pose model on every frame, egodist.stream.runner.run_stream runs the model ahead in its own
threads, one per instance in ``Pipeline.models`` (``_PosesAhead``): the records are those of processing the
frames one after another, the model's and the source's errors come out in order after the frames before
them, and a stop leaves no thread behind. A file's run with the model on every frame gets the model's
threads as one-thread instances (egodist.batch.one_source.build_pipeline)."""

import threading

import pytest

import streamkit as kit
from egodist.estimator import Estimator
from egodist.output.writers import json_line
from egodist.sources.base import Frame, SourceError
from egodist.stream.keyframes import KeyFrames
from egodist.stream.process import Pipeline
from egodist.stream.runner import run_stream

pytest.importorskip("trackers", reason="tracking needs the 'track' extra")
from egodist.stream.track import PersonTracker  # noqa: E402


class Recording:
    """The session's model, noting the thread of each call; ``fail_at``: raise on that call instead;
    ``fail_on``: raise on that image."""

    def __init__(self, backend, fail_at: int | None = None, fail_on=None):
        self.backend, self.name, self.fail_at, self.fail_on = backend, backend.name, fail_at, fail_on
        self.threads: list[int] = []

    def __call__(self, image):
        self.threads.append(threading.get_ident())
        if self.fail_at is not None and len(self.threads) > self.fail_at:
            raise RuntimeError(f"model failed on call {len(self.threads)}")
        if image is self.fail_on:
            raise RuntimeError("model failed on this image")
        return self.backend(image)


def _pose_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("egodist-pose")]


def _frames(n: int) -> list[Frame]:
    images, _ = kit.walk_frames(n)
    return [Frame(i, i / 10, img) for i, img in enumerate(images)]


def _pipeline(backend, **kw) -> Pipeline:
    return Pipeline(Estimator("xtion-pro", backend), PersonTracker(frame_rate=10), **kw)


def test_the_model_runs_ahead_in_its_own_thread_and_the_records_are_those_of_one_frame_after_another(movenet):
    frames = _frames(12)
    proc = _pipeline(movenet)
    serial = [json_line(proc.process(f).record()) for f in frames]
    model = Recording(movenet)
    got: list[str] = []
    stats = run_stream(frames, _pipeline(model), [lambda fr: got.append(json_line(fr.record()))],
                       report=lambda m: None)
    assert stats.frames == 12 and got == serial
    assert threading.get_ident() not in model.threads and len(model.threads) == 12
    assert not _pose_threads()  # joined at the end
    assert 0 < stats.pose_s < stats.wall_s


def test_with_key_frames_the_model_runs_in_the_loops_thread(movenet):
    model = Recording(movenet)
    run_stream(_frames(4), _pipeline(model, keyframes=KeyFrames(pose_rate_hz=10.0)), [], report=lambda m: None)
    assert model.threads and set(model.threads) == {threading.get_ident()}
    with pytest.raises(ValueError, match="key frames"):
        _pipeline(model, keyframes=KeyFrames(pose_rate_hz=10.0)).detect(_frames(1)[0])


def test_a_model_error_comes_after_the_frames_before_it(movenet):
    got: list[int] = []
    with pytest.raises(RuntimeError, match="call 6"):
        run_stream(_frames(10), _pipeline(Recording(movenet, fail_at=5)), [lambda fr: got.append(fr.frame.index)],
                   report=lambda m: None)
    assert got == [0, 1, 2, 3, 4]
    assert not _pose_threads()


def test_a_source_error_ends_the_run_after_the_frames_it_gave(movenet):
    def source():
        yield from _frames(3)
        raise SourceError("camera unplugged")

    got: list[int] = []
    said: list[str] = []
    stats = run_stream(source(), _pipeline(movenet), [lambda fr: got.append(fr.frame.index)], report=said.append)
    assert got == [0, 1, 2] and stats.error == "camera unplugged" and said == ["egodist run: camera unplugged"]


def test_a_sink_that_stops_the_run_and_max_frames_leave_no_thread_behind(movenet):
    stats = run_stream(_frames(10), _pipeline(movenet), [lambda fr: fr.frame.index < 3], report=lambda m: None)
    assert stats.frames == 4
    stats = run_stream(_frames(10), _pipeline(movenet), [], report=lambda m: None, max_frames=2)
    assert stats.frames == 2
    assert not _pose_threads()


def test_two_instances_of_the_model_share_the_frames_and_the_records_are_those_of_one_frame_after_another(movenet):
    from egodist.pose.spec import shared_model

    frames = _frames(12)
    proc = _pipeline(movenet)
    serial = [json_line(proc.process(f).record()) for f in frames]
    models = [Recording(shared_model(threads=1, copy=i)) for i in range(2)]
    assert models[0].backend is not models[1].backend
    got: list[str] = []
    stats = run_stream(frames, _pipeline(models[0], models=models), [lambda fr: got.append(json_line(fr.record()))],
                       report=lambda m: None)
    assert stats.frames == 12 and got == serial
    assert all(m.threads for m in models) and sum(len(m.threads) for m in models) == 12
    assert len({t for m in models for t in m.threads}) == 2 and threading.get_ident() not in models[0].threads
    assert not _pose_threads()


def test_with_two_instances_a_model_error_comes_after_the_frames_before_it(movenet):
    from egodist.pose.spec import shared_model

    frames = _frames(10)
    models = [Recording(shared_model(threads=1, copy=i), fail_on=frames[6].image_bgr) for i in range(2)]
    got: list[int] = []
    with pytest.raises(RuntimeError, match="this image"):
        run_stream(frames, _pipeline(models[0], models=models), [lambda fr: got.append(fr.frame.index)],
                   report=lambda m: None)
    assert got == [0, 1, 2, 3, 4, 5]
    assert not _pose_threads()


def test_a_files_pipeline_gets_the_models_threads_as_one_thread_instances_and_a_live_one_the_model_alone():
    from egodist.batch.one_source import build_pipeline
    from egodist.batch.settings import PipelineSettings
    from egodist.camera import HfovCamera
    from egodist.pose.spec import BackendSpec

    settings = PipelineSettings(HfovCamera(60), BackendSpec(tiles="off", threads=2))

    class File:
        live = False

    class Camera:
        live = True

    on_file = build_pipeline(settings, File())
    assert len(on_file.models) == 2 and on_file.models[0] is on_file.estimator.backend
    assert [m.num_threads for m in on_file.models] == [1, 1] and on_file.models[0] is not on_file.models[1]
    live = build_pipeline(settings, Camera())
    assert live.models == (live.estimator.backend,) and live.estimator.backend.num_threads == 2
