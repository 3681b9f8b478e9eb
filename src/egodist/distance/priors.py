"""Body-segment priors the cues use, and keypoint noise.

Segment lengths come from the ANSUR II population (egodist.distance.population: men and women in
equal parts, with the segments' real correlations); each ``SegmentPrior`` is a segment's median
length and spread over that mixture, and ``SIZE_SD`` the spread of overall body size, which every
cue shares, so no number of cues gets below it. The fused method's posterior uses the full
population (egodist.distance.posterior); these per-segment numbers serve the robust cue check,
the torso baseline's error bar and the documentation.

Body-point heights as ratios of stature (Winter, *Biomechanics and Motor Control of Human
Movement*, 4th ed. 2009, Fig. 4.1): where a segment's ends sit on the body, for geometry only.

Keypoint noise: COCO's per-keypoint sigmas (Ronchi & Perona 2017; cocoapi ``sigmas``), the RMS
annotator error as a fraction of the person's scale s = sqrt(segmented area). A person of
average build standing has s of about 0.77 m (area ~0.6 m^2), so sigma * 0.77 m is the noise of
that keypoint in metres at the person; models are noisier than annotators (``MODEL_NOISE_FACTOR``).
On top, a floor in pixels (the model's input resolution) makes short segments in pixels noisy.
"""

from __future__ import annotations

from dataclasses import dataclass

from egodist.distance.population import ADULTS, SEGMENTS
from egodist.pose.base import COCO_SIGMAS  # noqa: F401 - the keypoint-noise model's, as P.COCO_SIGMAS

STATURE_M = 1.692  # ANSUR II men and women, even mix
SIZE_SD = ADULTS.size_log_sd  # log-SD of body size shared by all segments (0.056 over both sexes)
# Ear-torso (tragion - acromion height). (camera.EAR_TORSO_LENGTH_M, the paper's k = fx L, keeps the
# sample-weighted 178.6 mm.)
EAR_TORSO_M = ADULTS.mean_length_m("ear_torso")
EAR_TORSO_SD_M = EAR_TORSO_M * ADULTS.log_sd("ear_torso")

# Winter's ratios of stature (heights above the floor).
WINTER = {"shoulder": 0.818, "hip": 0.530, "knee": 0.285, "ankle": 0.039}
# Tragion (ear) height: acromion + ANSUR II ear-torso length.
EAR_HEIGHT_RATIO = WINTER["shoulder"] + EAR_TORSO_M / STATURE_M
# Half the head breadth at the ears (ANSUR II bitragion breadth ~ 145 mm): the sideways offset
# of an ear from the neck axis in a frontal view.
EAR_LATERAL_OFFSET_M = 0.0725

# Legs as real scenes show them. ANSUR measures people standing straight; people in front of a robot
# or a car also walk, step and pedal, and then the thigh and shank seen in the image are shorter
# than their length (a stride swings them out of the image plane; a bent knee; a raised heel). On the
# real sets every leg cue reads far against the torso's (docs/accuracy.md "Where the far bias comes
# from": KITTI thigh +15%, shank +19%, standing height +9%; Human3.6M's shank +6.5%), the torso's
# cues do not. So each leg cue's prior length is taken LEG_ALLOWANCE_LOG shorter, with as much again
# as its own log-SD (a person may as well stand straight), times the share of the cue the legs are
# (LEG_SHARE). The value: the largest on a 0.02 grid that keeps two synthetic ANSUR II populations,
# standing as people do and walking (a gait cycle after Winter 2009, tests/postures.py), both with
# intervals within 3 points of nominal and bias within 3% (benchmarks/accuracy.py, section "Leg
# allowance": walkers read +1.8% far at 0, -0.6% at 0.04; standers -2.8% at 0.04, -4.0% at 0.06);
# leave-one-dataset-out on the real sets wants more on every set held out (0.08-0.16), so those bounds,
# not the real sets, set it.
LEG_ALLOWANCE_LOG = 0.04
# The legs' part of each leg cue: thigh and shank all, the standing height (tragion - lateral
# malleolus) its trochanterion - malleolus part, 0.82 m of 1.49 m in ANSUR II.
LEG_SHARE = {"hip_knee": 1.0, "knee_ankle": 1.0, "ear_ankle": 0.55}

# COCO-17 keypoint sigmas: egodist.pose.base.COCO_SIGMAS (imported above).
PERSON_SCALE_M = 0.77
# Annotators vs a small real-time model: a prior guess, not fitted to the benchmark (docs/accuracy.md).
MODEL_NOISE_FACTOR = 1.5
# Pixel floor per keypoint: ~1.5 px of a 384 px model input, expressed per 384 px of the image's long side.
PIXEL_FLOOR_INPUT_PX = 1.5
REFERENCE_INPUT_PX = 384


@dataclass(frozen=True)
class SegmentPrior:
    """Real length of a segment (metres): median and SD over adults, and how much is its own."""

    name: str
    length_m: float
    sd_m: float
    source: str

    @property
    def cv(self) -> float:
        return self.sd_m / self.length_m

    @property
    def own_log_sd(self) -> float:
        """Spread not explained by overall body size (never below 2%: proportions vary)."""
        return ADULTS.own_log_sd(self.name)


_LANDMARKS = {"ear_torso": "tragion - acromion", "shoulder_hip": "acromion - trochanterion",
              "ear_hip": "tragion - trochanterion", "hip_knee": "trochanterion - lateral femoral epicondyle",
              "knee_ankle": "lateral femoral epicondyle - lateral malleolus",
              "ear_ankle": "tragion - lateral malleolus"}

PRIORS: dict[str, SegmentPrior] = {
    name: SegmentPrior(name, ADULTS.mean_length_m(name), ADULTS.mean_length_m(name) * ADULTS.log_sd(name),
                       f"ANSUR II {_LANDMARKS[name]} height, men and women in equal parts")
    for name in SEGMENTS
}
