"""The adult population the fused estimator assumes: ANSUR II men and women as a Gaussian mixture.

A robot does not know whom it sees, so the prior over a person's segment lengths is an equal
mixture of ANSUR II's men and women (egodist.distance.ansur, computed from the public data by
benchmarks/ansur_priors.py), each a multivariate normal over the log lengths of the six segments
the cues measure, with their real correlations (thigh with shank 0.5-0.6, each leg part with
standing height 0.7-0.8, ear-torso with shoulder-hip about 0). The population is U.S. soldiers
aged 17-58: children, the elderly and wheelchair users are outside it (docs/accuracy.md).

Landmarks vs keypoints. ANSUR measures tragion, acromion, trochanterion, the lateral femoral
epicondyle and the lateral malleolus; a pose model marks COCO's ear, shoulder, hip, knee and ankle.
COCO annotates joints, so the keypoints are taken at the joint centres of Winter's segment model
(Winter, Biomechanics and Motor Control of Human Movement, 2009, Fig. 4.1: shoulder 0.818 H, hip
0.530 H, knee 0.285 H, ankle 0.039 H); ANSUR II's landmarks sit at 0.820, 0.516, 0.283 and 0.040 of
each person's stature H (both sexes), so the offsets are the differences: the hip keypoint 24 mm
above the trochanterion, the others within 4 mm. The ear keypoint is taken at the tragion: the
paper's fitted k = 102.94 px m at the Xtion's fx = 570.3 px is an effective ear-to-neck length of
0.1805 m, which with the ear's 7 cm sideways offset in frontal views leaves 0.165-0.18 m vertical,
the ANSUR tragion-acromion 0.175 m. A pose model does not put its keypoints exactly at the joint
centres either: against Human3.6M's motion-capture joints (benchmarks/placement.py, 4 people,
MoveNet) its ankle keypoint sits 2.7 cm above the ankle joint centre (SE 0.8 cm; every person above;
``KEYPOINT_PLACEMENT_M``), so a standing person's shank is seen about 6% shorter than joint to joint;
the other keypoints sit within their SE of the joint centres. The keypoints are taken where the model puts them:
the landmark offsets are the joint centre's (Winter) plus the model's placement. Each landmark gets an
SD for what is still not known (``LANDMARK_SD_M``; the hip, COCO's least certain keypoint, the
widest; each at least the placement's SE). The convention is the same for every person and frame, so
it is systematic: shared by the cues that end at the landmark (with opposite signs at a segment's two
ends) and never averaged out along a track.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from egodist.distance import ansur

SEGMENTS: tuple[str, ...] = ansur.SEGMENTS
# Upper and lower landmark of each segment.
ENDS = {"ear_torso": ("ear", "shoulder"), "shoulder_hip": ("shoulder", "hip"), "ear_hip": ("ear", "hip"),
        "hip_knee": ("hip", "knee"), "knee_ankle": ("knee", "ankle"), "ear_ankle": ("ear", "ankle")}
# ANSUR II landmark -> joint centre (m, up positive): Winter's joint heights less ANSUR's landmark
# heights, times stature (module doc). The ear keypoint is taken at the tragion.
JOINT_CENTRE_OFFSET_M = {"ear": 0.0, "shoulder": -0.004, "hip": 0.024, "knee": 0.004, "ankle": -0.002}
# Joint centre -> the pose model's keypoint (m, up positive), from benchmarks/placement.py on
# Human3.6M's 4 people (MoveNet + tiles, 2026-12-20). Only the ankle's is taken: +2.7 cm, SE 0.8, every
# person above. The others' means are within 1.1 SE of zero (shoulder -0.9 cm SE 1.0, hip -1.1 SE
# 1.7, knee +0.2 SE 1.6) and stay 0, inside LANDMARK_SD_M; the ear is not measured (no mocap ear).
KEYPOINT_PLACEMENT_M = {"ear": 0.0, "shoulder": 0.0, "hip": 0.0, "knee": 0.0, "ankle": 0.027}
# Landmark -> keypoint: mean offset (m, up positive) and its SD.
LANDMARK_OFFSET_M = {m: round(JOINT_CENTRE_OFFSET_M[m] + KEYPOINT_PLACEMENT_M[m], 4) for m in JOINT_CENTRE_OFFSET_M}
LANDMARK_SD_M = {"ear": 0.010, "shoulder": 0.015, "hip": 0.025, "knee": 0.016, "ankle": 0.010}  # knee: its SE
# The segments whose mean log length measures overall body size (ear-hip repeats two of them).
SIZE_SEGMENTS = ("ear_torso", "shoulder_hip", "hip_knee", "knee_ankle", "ear_ankle")


@dataclass(frozen=True)
class Component:
    """One normal of the mixture: weight, mean and covariance of the log segment lengths (SEGMENTS order)."""

    name: str
    weight: float
    log_mean: np.ndarray
    log_cov: np.ndarray
    n: int


class SegmentBlocks(NamedTuple):
    """A population's numbers for a list of segments: the landmark offsets' shift of each log length, the
    convention covariance, and each component's mean (rows) and covariance (first axis)."""

    offset_log: np.ndarray
    convention_cov: np.ndarray
    log_means: np.ndarray
    log_covs: np.ndarray


@dataclass(frozen=True)
class Population:
    """A Gaussian mixture over log segment lengths plus the keypoint-convention covariance."""

    components: tuple[Component, ...]
    landmark_offset_m: dict[str, float]
    landmark_sd_m: dict[str, float]

    def index(self, names) -> list[int]:
        return [SEGMENTS.index(n) for n in names]

    def blocks(self, names: tuple[str, ...]) -> SegmentBlocks:
        """The population's numbers for these segments, in this order (kept: a pose's cues come in a few
        combinations, and the posterior takes them for every person and frame)."""
        cache = self._blocks
        got = cache.get(names)
        if got is None:
            if len(cache) >= 256:  # any order of any subset is allowed: bounded all the same
                cache.clear()
            idx = self.index(names)
            ix = np.ix_(idx, idx)
            got = SegmentBlocks(self.offset_log[idx], self.convention_cov[ix],
                                np.stack([c.log_mean[idx] for c in self.components]),
                                np.stack([c.log_cov[ix] for c in self.components]))
            for a in got:
                a.setflags(write=False)  # shared by every caller
            cache[names] = got
        return got

    @cached_property
    def _blocks(self) -> dict[tuple[str, ...], SegmentBlocks]:
        return {}

    @cached_property
    def _moments(self) -> tuple[np.ndarray, np.ndarray]:
        w = np.array([c.weight for c in self.components])
        means = np.stack([c.log_mean for c in self.components])
        mean = w @ means
        cov = sum(c.weight * (c.log_cov + np.outer(c.log_mean - mean, c.log_mean - mean)) for c in self.components)
        return mean, np.asarray(cov)

    @property
    def log_mean(self) -> np.ndarray:
        """Mixture mean of the log lengths, with the landmark offsets applied."""
        return self._moments[0] + self.offset_log

    @property
    def log_cov(self) -> np.ndarray:
        """Mixture covariance of the log lengths (people only; the convention part is ``convention_cov``)."""
        return self._moments[1]

    @cached_property
    def offset_log(self) -> np.ndarray:
        """The landmark offsets as a shift of each segment's log length."""
        m = self._moments[0]
        return np.array([math.log1p((self.landmark_offset_m[a] - self.landmark_offset_m[b]) / math.exp(m[i]))
                         for i, (a, b) in enumerate(ENDS[s] for s in SEGMENTS)])

    @cached_property
    def convention_cov(self) -> np.ndarray:
        """Covariance of the log lengths from where the keypoints sit on the landmarks (systematic)."""
        lengths = np.exp(self._moments[0])
        marks = list(self.landmark_sd_m)
        jac = np.zeros((len(SEGMENTS), len(marks)))
        for i, s in enumerate(SEGMENTS):
            top, bottom = ENDS[s]
            jac[i, marks.index(top)] += 1.0 / lengths[i]
            jac[i, marks.index(bottom)] -= 1.0 / lengths[i]
        sd = np.array([self.landmark_sd_m[m] for m in marks])
        return (jac * sd ** 2) @ jac.T

    def mean_length_m(self, segment: str) -> float:
        """Median length of a segment over the mixture (exp of the mean log length)."""
        return math.exp(float(self.log_mean[SEGMENTS.index(segment)]))

    def log_sd(self, segment: str) -> float:
        """Spread of a segment's log length over people (mixture, both sexes)."""
        i = SEGMENTS.index(segment)
        return math.sqrt(float(self.log_cov[i, i]))

    @cached_property
    def size_log_sd(self) -> float:
        """Log-SD of overall body size: the spread of the mean log length of SIZE_SEGMENTS."""
        idx = self.index(SIZE_SEGMENTS)
        a = np.full(len(idx), 1.0 / len(idx))
        return math.sqrt(float(a @ self.log_cov[np.ix_(idx, idx)] @ a))

    def own_log_sd(self, segment: str) -> float:
        """A segment's spread beyond overall body size (its proportion); never below 2%."""
        return math.sqrt(max(self.log_sd(segment) ** 2 - self.size_log_sd ** 2, 0.02 ** 2))


def _component(name: str, mean, cov, n: int) -> Component:
    return Component(name, 0.5, np.asarray(mean, float), np.asarray(cov, float), n)


ADULTS = Population(
    (_component("men", ansur.MEN_LOG_MEAN, ansur.MEN_LOG_COV, ansur.MEN_N),
     _component("women", ansur.WOMEN_LOG_MEAN, ansur.WOMEN_LOG_COV, ansur.WOMEN_N)),
    LANDMARK_OFFSET_M, LANDMARK_SD_M,
)
"""ANSUR II adults, men and women in equal parts."""
