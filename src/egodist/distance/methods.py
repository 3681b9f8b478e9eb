"""The method registry: a method name -> the function that turns one pose into a DistanceEstimate."""

from __future__ import annotations

from typing import Literal, Protocol, get_args

from egodist.camera import CameraModel
from egodist.distance import priors
from egodist.distance.equation1 import Equation1
from egodist.distance.estimate import DistanceEstimate
from egodist.distance.fused import fused_distance
from egodist.distance.intervals import log_sd_of_cv
from egodist.distance.paper import PAPER_SYSTEMATIC_LOG_SD, paper_distance
from egodist.distance.torso import torso_distance
from egodist.pose.base import Pose

Method = Literal["fused", "paper", "torso"]


class MethodFn(Protocol):
    """A method: (pose, camera, min_score, equation1=...) -> DistanceEstimate. ``equation1``: the
    profile's Equation (1) at the camera's size (None: k = fx * L from the camera)."""

    def __call__(self, pose: Pose, camera: CameraModel, min_score: float = ..., *,
                 equation1: Equation1 | None = None) -> DistanceEstimate: ...


METHODS: dict[Method, MethodFn] = {"paper": paper_distance, "fused": fused_distance, "torso": torso_distance}
METHOD_NAMES: tuple[Method, ...] = get_args(Method)
DEFAULT_METHOD: Method = "fused"

# The part of each method's spread that is the same in every frame of one person (body size and
# proportions), as a log-SD: a stream's smoother must not average it away. Each estimate carries
# its own (``systematic_log_sd``); these are the smoother's fall-backs for estimates without one.
SYSTEMATIC_LOG_SD: dict[Method, float] = {
    "paper": PAPER_SYSTEMATIC_LOG_SD,
    "fused": priors.SIZE_SD,
    "torso": log_sd_of_cv(priors.PRIORS["shoulder_hip"].cv),
}


def check_method(method: str) -> Method:
    """``method`` as a Method; ValueError naming the choices otherwise."""
    for name in METHOD_NAMES:
        if method == name:
            return name
    raise ValueError(f"unknown method {method!r}; choose from {sorted(METHODS)}")
