"""``egodist collect``: calibration samples (D_et and the depth at the torso point) from RGB-D
recordings and cameras. See docs/collect.md."""

from egodist.collect.frames import FrameError, FrameRef, Intrinsics, RGBDFrame, Skip, SourceError, depth_at
from egodist.collect.run import CollectOptions, CollectStats, OutputError, collect, resume_point
from egodist.collect.sources import open_source

__all__ = [
    "CollectOptions", "CollectStats", "FrameError", "FrameRef", "Intrinsics", "OutputError", "RGBDFrame",
    "Skip", "SourceError", "collect", "depth_at", "open_source", "resume_point",
]
