"""``egodist run``'s flags (and ``egodist ros``'s) as the settings egodist.batch and the pipeline take:
one SOURCE's (``source_settings_from_args``), the per-frame pipeline's (``pipeline_settings_from_args``)
and the scene's; shared by ``run``, its batch of sources and ``ros``."""

from __future__ import annotations

import argparse

from egodist.batch.settings import PipelineSettings, SourceSettings
from egodist.camera import CameraError
from egodist.cli._args import backend_spec, camera_from_args, check_scene_arguments


def source_settings_from_args(args: argparse.Namespace, *, sharing: int = 1) -> SourceSettings:
    """How one SOURCE is run, from the flags (``sharing``: the workers that share this machine's cores,
    for the pose model's default threads). Camera flags that do not resolve are the settings' refusal:
    every source is refused with it, as each one's run would be."""
    camera = refusal = None
    try:
        camera = camera_from_args(args)
        if args.scene or getattr(args, "bag_out", None):
            check_scene_arguments(args, camera)
    except CameraError as exc:
        refusal = str(exc)
    pipeline = pipeline_settings_from_args(args, camera, scene=scene_settings_from_args(args), sharing=sharing)
    return SourceSettings(pipeline, refusal, sample_fps=args.fps, folder_fps=args.folder_fps,
                          open_timeout_s=args.open_timeout, read_timeout_s=args.read_timeout,
                          give_up_s=args.give_up_after or None, base_frame=args.base_frame, queue=args.queue,
                          max_frames=args.max_frames, verbose=args.verbose)


def pipeline_settings_from_args(args: argparse.Namespace, camera, *, scene=None, sharing: int = 1) -> PipelineSettings:
    """The per-frame pipeline's settings from the flags (``egodist run``, ``egodist ros``)."""
    return PipelineSettings(camera, backend_spec(args, sharing), method=args.method, min_score=args.min_score,
                            pitch_deg=getattr(args, "pitch", None), track=not args.no_track, lost_s=args.lost_s,
                            pose_rate_hz=getattr(args, "pose_rate", None), cpu_fraction=getattr(args, "cpu", None),
                            every_frame=getattr(args, "every_frame", False), scene=scene)


def scene_settings_from_args(args: argparse.Namespace, *, messages: bool = False):
    """The pipeline's scene settings: a scene for --scene (into the record) and for ROS messages
    (--bag-out; ``messages`` for the node), which need one for positions and groups; None otherwise."""
    from egodist.stream.process import SceneSettings

    in_record = bool(getattr(args, "scene", False))
    if not (in_record or messages or getattr(args, "bag_out", None)):
        return None
    return SceneSettings(camera_height_m=args.camera_height, pitch_deg=getattr(args, "pitch", None),
                         min_score=args.min_score, in_record=in_record)
