"""Posed 3D skeletons and pitched cameras (test and benchmark helper), from tests/skeletons.py's
ANSUR II bodies: each segment turned forward from the vertical about the joint below it, so a
seated, squatting or bent person has the same segment lengths as standing, and nothing comes from
the estimator's priors. ``pitched`` turns a level camera's points into those of a camera at the
same place pitched down (egodist.camera.frames, REP 103: down positive)."""

from __future__ import annotations

import math

import numpy as np

from egodist.camera.frames import floor_to_camera, optical_to_rep
from egodist.pose.base import KP
from skeletons import MEAN_BODY, Body, standing


def pitched(points_level: np.ndarray, pitch_deg: float) -> np.ndarray:
    """Camera-frame points of a camera at the same place pitched down by ``pitch_deg``."""
    return floor_to_camera(optical_to_rep(points_level), None, pitch_deg)


def folded(body: Body = MEAN_BODY, shank_deg: float = 0.0, thigh_deg: float = 0.0, torso_deg: float = 0.0,
           seat: float | None = None) -> np.ndarray:
    """(17, 3) body-frame points (x left, y up, z forward) with each segment turned forward from the
    vertical by its angle, about the joint below it: shank about the ankle, thigh about the knee,
    the upper body (a rigid copy of the standing one) about the hips. All zero: ``standing``.
    ``seat``: the hips put at that height (the feet then need not touch the floor)."""
    p = standing(body)
    rot = lambda deg: np.array([0.0, math.cos(math.radians(deg)), math.sin(math.radians(deg))])  # noqa: E731
    hips0 = p[[KP["left_hip"], KP["right_hip"]]].mean(axis=0)
    upper = [KP[n] for n in KP if not n.endswith(("hip", "knee", "ankle"))]
    t = math.radians(torso_deg)
    r = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    out = p.copy()
    for side in ("left", "right"):
        a, k, h = (KP[f"{side}_{n}"] for n in ("ankle", "knee", "hip"))
        out[k] = out[a] + body.shank * rot(shank_deg)
        out[h] = out[k] + body.thigh * rot(thigh_deg)
    hips = out[[KP["left_hip"], KP["right_hip"]]].mean(axis=0)
    if seat is not None:
        out[:, 1] += seat - hips[1]
        hips = out[[KP["left_hip"], KP["right_hip"]]].mean(axis=0)
    out[upper] = (p[upper] - hips0) @ r.T + hips
    return out


# Walking: the thigh's angle from the vertical (hip flexion, + forward) and the knee's flexion over one gait
# cycle (percent from heel strike), degrees, the mean curves of normal walking read at 10% steps (after
# Winter 2009, Biomechanics and Motor Control of Human Movement, 4th ed., normal cadence; approximate, to
# within about 5 degrees: loading-response knee ~18 at 15-20%, hip extension ~-10 at 50%, swing knee ~60 at
# 70%, hip flexion ~28 late in swing). The legs are half a cycle apart.
GAIT_CYCLE = np.array([
    [0, 25, 5], [10, 22, 15], [20, 15, 18], [30, 7, 10], [40, -2, 5], [50, -10, 8],
    [60, -5, 35], [70, 10, 60], [80, 22, 55], [90, 28, 25], [100, 25, 5]], dtype=float)


def walking(body: Body = MEAN_BODY, phase: float = 0.0) -> np.ndarray:
    """(17, 3) body-frame points of a person walking (forward is +z) at ``phase`` of the gait cycle (0 =
    the left heel strikes): each leg hangs from its hip by GAIT_CYCLE's angles, the upper body (upright,
    rigid) comes down with the pelvis until the lower ankle is at its standing height (the foot flat on
    the floor: the stance heel's lift late in stance is left out, so the legs are if anything a little
    less shortened than in real walking)."""
    p = standing(body)
    out = p.copy()
    lowest = math.inf
    for side, ph in (("left", phase), ("right", phase + 0.5)):
        pct = 100.0 * (ph % 1.0)
        thigh = math.radians(float(np.interp(pct, GAIT_CYCLE[:, 0], GAIT_CYCLE[:, 1])))
        shank = thigh - math.radians(float(np.interp(pct, GAIT_CYCLE[:, 0], GAIT_CYCLE[:, 2])))
        hip = p[KP[f"{side}_hip"]]
        knee = hip + body.thigh * np.array([0.0, -math.cos(thigh), math.sin(thigh)])
        out[KP[f"{side}_knee"]] = knee
        out[KP[f"{side}_ankle"]] = knee + body.shank * np.array([0.0, -math.cos(shank), math.sin(shank)])
        lowest = min(lowest, float(out[KP[f"{side}_ankle"], 1]))
    out[:, 1] -= lowest - body.ankle
    return out


# Random posture makers: (rng, body) -> body-frame points.
POSTURE_MAKERS = {
    "standing": lambda rng, b: folded(b, shank_deg=rng.uniform(-15, 15), thigh_deg=rng.uniform(-20, 20)),
    "seated": lambda rng, b: folded(b, shank_deg=rng.uniform(-10, 20), thigh_deg=rng.uniform(-100, -75), seat=0.45),
    "crouching": lambda rng, b: folded(b, shank_deg=rng.uniform(35, 60), thigh_deg=rng.uniform(-115, -95),
                                       torso_deg=rng.uniform(10, 40)),
    "bending": lambda rng, b: folded(b, torso_deg=rng.uniform(40, 80)),
}
# Walking and riding a bicycle are not postures the estimator reads (it reads both as standing, mostly):
# populations of their own. A rider sits 0.9 m up, thighs 30-80 degrees forward of the vertical through the
# pedal stroke, shanks -25..15, leaning over the bars 20-45 degrees (a city or touring bike; judgement).
walking_at_random = lambda rng, b: walking(b, phase=rng.uniform(0, 1))  # noqa: E731
riding_at_random = lambda rng, b: folded(b, shank_deg=rng.uniform(-25, 15), thigh_deg=rng.uniform(-80, -30),  # noqa: E731
                                         torso_deg=rng.uniform(20, 45), seat=0.9)
