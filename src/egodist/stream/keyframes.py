"""When the pose model runs: key frames, and the frames between them carried by optical flow.

The pose model is most of a frame's cost. With a budget the pipeline runs it on key frames only and
carries each person's keypoints to the frames between (egodist.stream.flow). A frame is a key frame:

- on a schedule: ``pose_rate_hz`` (``--pose-rate``), or the rate a CPU budget allows (``cpu_fraction``
  of one core, ``--cpu``: the model's measured CPU time per call against what the carried frames leave),
  or, with ``auto`` (live sources by default), as often as the model keeps up with the camera;
- when the flow fails: a tracked person kept fewer than ``MIN_KEPT`` of their points;
- when the carried uncertainty grows past ``MAX_CARRIED_SD`` of the person's height (the model's own
  keypoint noise is about 3% of it: COCO's sigmas x 1.5 over the person's scale, priors.py), or the
  person moved more than ``MAX_MOTION`` of their height in one frame (beyond what LK follows well).

A person who walks in is found at the next scheduled key frame: within one key-frame interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from egodist.stream.flow import Carried

MIN_KEPT = 0.5  # share of a person's points the flow must keep
MAX_CARRIED_SD = 0.02  # carried keypoint SD (median over the points), as a share of the box height
MAX_MOTION = 0.10  # median motion in one frame, as a share of the box height
AUTO_SHARE = 0.5  # auto: the model's share of the time at most, the rest for flow, decoding and outputs
EMA = 0.2  # weight of the newest timing in the running means


@dataclass
class KeyFrames:
    """The key-frame policy and its running timings. All None/False: every frame is a key frame."""

    pose_rate_hz: float | None = None
    cpu_fraction: float | None = None
    auto: bool = False
    last_key_s: float | None = None
    model_wall_s: float | None = None  # running mean of one model call (wall)
    model_cpu_s: float | None = None  # ... its CPU time (all threads)
    carry_cpu_s: float | None = None  # running mean CPU time of a carried frame (flow + distances)
    frame_interval_s: float | None = None  # the source's running frame interval
    _last_t: float | None = field(default=None, repr=False)

    @property
    def active(self) -> bool:
        return self.pose_rate_hz is not None or self.cpu_fraction is not None or self.auto

    def interval_s(self) -> float:
        """The scheduled time between key frames (0: every frame)."""
        out = 0.0
        if self.pose_rate_hz is not None:
            out = max(out, 1.0 / self.pose_rate_hz)
        if self.cpu_fraction is not None and self.model_cpu_s:
            fps = 1.0 / self.frame_interval_s if self.frame_interval_s else 0.0
            left = self.cpu_fraction - fps * (self.carry_cpu_s or 0.0)  # CPU s per s left for the model
            out = max(out, self.model_cpu_s / max(left, 1e-3))
        if self.auto and self.model_wall_s and self.frame_interval_s \
                and self.model_wall_s > AUTO_SHARE * self.frame_interval_s:
            out = max(out, self.model_wall_s / AUTO_SHARE)
        return out

    def observe_frame(self, t: float) -> None:
        if self._last_t is not None and t > self._last_t:
            dt = t - self._last_t
            self.frame_interval_s = dt if self.frame_interval_s is None else \
                (1 - EMA) * self.frame_interval_s + EMA * dt
        self._last_t = t

    def is_key(self, t: float, carried: list[Carried] | None) -> tuple[bool, str]:
        """(key frame?, why) for the frame at time ``t``; ``carried``: its people carried from the
        previous frame (None: nothing to carry from)."""
        if not self.active:
            return True, "every frame"
        if self.last_key_s is None:
            return True, "first"
        if t - self.last_key_s >= self.interval_s() - 1e-6:
            return True, "schedule"
        if carried is None:
            return True, "no flow"  # nothing to carry from (the image size changed)
        for c in carried:
            box = c.pose.box
            h = (box[3] - box[1]) if box is not None else 0.0
            if c.kept < MIN_KEPT:
                return True, "flow lost"
            if h > 0 and c.motion_px > MAX_MOTION * h:
                return True, "motion"
            sd = c.pose.carried_sd_px
            if h > 0 and sd is not None:
                seen = sd[c.pose.scores > 0]
                if len(seen) and float(sorted(seen)[len(seen) // 2]) > MAX_CARRIED_SD * h:
                    return True, "uncertain"
        return False, "carried"

    def timed_model(self, wall_s: float, cpu_s: float) -> None:
        self.model_wall_s = _mean(self.model_wall_s, wall_s)
        self.model_cpu_s = _mean(self.model_cpu_s, cpu_s)

    def timed_carry(self, cpu_s: float) -> None:
        self.carry_cpu_s = _mean(self.carry_cpu_s, cpu_s)


def _mean(old: float | None, new: float) -> float:
    return new if old is None or not math.isfinite(old) else (1 - EMA) * old + EMA * new
