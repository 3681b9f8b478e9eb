"""Fused distance: every body segment's depth, combined robustly, with a calibrated interval."""

from egodist.fusion.estimator import combine, fuse, fused_distance, measure_cues, torso_distance

__all__ = ["combine", "fuse", "fused_distance", "measure_cues", "torso_distance"]
