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


# Random posture makers: (rng, body) -> body-frame points.
POSTURE_MAKERS = {
    "standing": lambda rng, b: folded(b, shank_deg=rng.uniform(-15, 15), thigh_deg=rng.uniform(-20, 20)),
    "seated": lambda rng, b: folded(b, shank_deg=rng.uniform(-10, 20), thigh_deg=rng.uniform(-100, -75), seat=0.45),
    "crouching": lambda rng, b: folded(b, shank_deg=rng.uniform(35, 60), thigh_deg=rng.uniform(-115, -95),
                                       torso_deg=rng.uniform(10, 40)),
    "bending": lambda rng, b: folded(b, torso_deg=rng.uniform(40, 80)),
}
