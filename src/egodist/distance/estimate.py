"""What every distance method returns: one frozen, typed estimate for one pose."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from egodist.distance.intervals import Interval
from egodist.distance.measure import EarTorso, TorsoPoint


@dataclass(frozen=True)
class DistanceEstimate:
    """One person's depth from one method, on the depth sensor's scale (before any alignment).

    ``depth_m`` is None when the method cannot measure this pose, and ``reason`` says why. The
    measurement fields (ear, torso point, D_et) are reported whether or not a depth follows.
    ``cues`` holds the per-segment details of the fused and torso methods (JSON-ready dicts);
    ``posture`` the fused method's reading of the pose (egodist.distance.posture), with its evidence."""

    depth_m: float | None = None
    depth_sd_m: float | None = None
    interval68_m: Interval | None = None
    interval95_m: Interval | None = None
    reason: str | None = None
    ear_side: str | None = None
    ear_xy: tuple[float, float] | None = None
    torso_xy: tuple[float, float] | None = None
    torso_source: str | None = None
    d_et_px: float | None = None
    cues: tuple[dict[str, Any], ...] = ()
    posture: str | None = None
    posture_evidence: dict[str, Any] | None = None
    # The part of the spread (log-SD) that is the same in every frame of this person (body size and
    # proportions, the keypoint convention): what a track's smoother must not average away.
    systematic_log_sd: float | None = None

    @classmethod
    def measured(cls, ear_torso: EarTorso | None = None, torso: TorsoPoint | None = None) -> DistanceEstimate:
        """No depth yet, the measurement filled in: the paper's (ear, torso point, D_et) when there is
        one, else just the torso point."""
        if ear_torso is not None:
            return cls(ear_side=ear_torso.ear_side, ear_xy=ear_torso.ear_xy, torso_xy=ear_torso.torso_xy,
                       torso_source=ear_torso.torso_source, d_et_px=ear_torso.d_et_px)
        if torso is not None:
            return cls(torso_xy=torso.xy, torso_source=torso.source)
        return cls()

    def with_depth(self, depth_m: float, depth_sd_m: float, interval68_m: Interval, interval95_m: Interval,
                   cues: tuple[dict[str, Any], ...] | None = None, *,
                   systematic_log_sd: float | None = None) -> DistanceEstimate:
        return replace(self, depth_m=depth_m, depth_sd_m=depth_sd_m, interval68_m=interval68_m,
                       interval95_m=interval95_m, cues=self.cues if cues is None else cues,
                       systematic_log_sd=systematic_log_sd)

    def refused(self, reason: str) -> DistanceEstimate:
        return replace(self, reason=reason)
