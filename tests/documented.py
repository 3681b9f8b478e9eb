"""Figures the README and docs/ state, for the tests that check the code still gives them.

Each is named after where it is written; a test that changes one of these must change the document.
"""

from __future__ import annotations

import math

# `make run` (the README's first command): the astronaut photo at --hfov 60 puts her at 0.599 m
# (the default configuration: MoveNet + tiles, fused).
ASTRONAUT_HFOV_DEG = 60.0
ASTRONAUT_DEPTH_M = 0.599


def astronaut_depth_m(hfov_deg: float) -> float:
    """Her depth at another horizontal field of view: fx, and so the depth, goes as 1 / tan(hfov / 2)."""
    return ASTRONAUT_DEPTH_M * math.tan(math.radians(ASTRONAUT_HFOV_DEG / 2)) / math.tan(math.radians(hfov_deg / 2))


# README "Conversational groups" / docs/scene.md: F-formation F1 at T = 2/3 (benchmarks/groups.py).
# docs/scene.md benchmark tables (benchmarks/groups.py, 2026-12-20; positions read in metres,
# timestamps in seconds). GROUPS_F1: the old single GCFF setting (stride 0.6 m, MDL 0.6 m^2) and
# the 0.9 m distance-only baseline. GROUPS_DEFAULT_F1: the shipped detector frame by frame
# (`egodist scene`) and with the temporal state fed the real timestamps (`run --scene`).
GROUPS_F1 = {"CoffeeBreak/Seq1": (0.813, 0.425), "CoffeeBreak/Seq2": (0.904, 0.863), "GDet/S1": (0.827, 0.604),
             "GDet/S2": (0.865, 0.702), "SALSA/PosterSession": (0.810, 0.390),
             "ConfLab_cam6_sample": (0.899, 0.839), "Synth": (0.854, None)}
# The flicker table: group-membership changes per person-minute of real time (timestamps in
# seconds) of the ground truth, the shipped detector frame by frame and with the temporal state.
GROUPS_FLICKER = {"CoffeeBreak/Seq1": (2.73, 20.43, 20.43), "CoffeeBreak/Seq2": (0.28, 4.95, 4.95),
                  "GDet/S1": (5.18, 25.45, 25.45), "GDet/S2": (2.55, 13.31, 13.31),
                  "SALSA/PosterSession": (1.06, 4.22, 4.22), "ConfLab_cam6_sample": (0.10, 2.37, 2.37)}
GROUPS_DEFAULT_F1 = {"CoffeeBreak/Seq1": (0.813, 0.813), "CoffeeBreak/Seq2": (0.904, 0.904),
                     "GDet/S1": (0.827, 0.827), "GDet/S2": (0.865, 0.865),
                     "SALSA/PosterSession": (0.810, 0.810), "ConfLab_cam6_sample": (0.899, 0.899)}

# docs/calibration.md "Trying it on synthetic data" (the README's calibration line quotes it):
# corridor(2120, px_sd=5.0, seed=1) fits k = 102.81 (SE 0.27), r_s = -0.9264; laboratory(seed=3)
# analyses to these means and SDs per key distance and a pooled bias of +3.56%, and aligns as
# true = 0.9567 * depth + 0.028 m.
CALIBRATION_FIT = {"k": 102.81, "k_se": 0.27, "spearman_r": -0.9264}
CALIBRATION_ANALYZE = {"means_m": (1.533, 3.119, 4.669), "sds_m": (0.120, 0.144, 0.135), "pooled_rel_bias": 0.0356}
CALIBRATION_ALIGN = {"scale": 0.9567, "offset_m": 0.028}

# docs/accuracy.md "Small people: the shrink benchmark" (benchmarks/shrink.py, 2026-12-20): the standing
# Human3.6M person (S1 Directions) shrunk by s in a frame of the usual size, the fused depth's signed
# error at s = 1, 0.241 and 0.176 (89 and 65 px tall) with the default tiles; before the crops around
# small people it read +4.6%, +16.7%, -28.0%; with the crops and before the leg allowance
# (priors.LEG_ALLOWANCE_LOG) +4.6%, +5.5%, +5.0%; before the ankle's placement
# (population.KEYPOINT_PLACEMENT_M) +2.4%, +3.3%, +2.7%.
SHRINK_STANDING_ERRORS = {1.0: 0.009, 0.241: 0.007, 0.176: 0.0125}
SHRINK_STANDING_BEFORE = {1.0: 0.046, 0.241: 0.167, 0.176: -0.280}
