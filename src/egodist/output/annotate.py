"""Annotated images in the manner of the paper's Figure 1: skeleton, the ear-torso line, and above
each person the torso's image column and the distance."""

from __future__ import annotations

import os

import cv2
import numpy as np

from egodist.atomic import atomic_write_bytes
from egodist.pose.base import SKELETON
from egodist.results import ImageResult, PersonDistance

PALETTE = [(255, 128, 0), (0, 200, 255), (80, 220, 60), (255, 0, 200), (0, 80, 255), (200, 200, 0)]


def _pt(xy) -> tuple[int, int]:
    return int(round(xy[0])), int(round(xy[1]))


def draw_person(img: np.ndarray, p: PersonDistance, min_score: float = 0.2) -> None:
    color = PALETTE[p.index % len(PALETTE)]
    scale = max(img.shape[:2]) / 640
    thick = max(1, int(round(2 * scale)))
    if p.pose is not None:
        vis = p.pose.visible(min_score)
        for i, j in SKELETON:
            if vis[i] and vis[j]:
                cv2.line(img, _pt(p.pose.keypoints[i]), _pt(p.pose.keypoints[j]), color, thick, cv2.LINE_AA)
        for i in np.flatnonzero(vis):
            cv2.circle(img, _pt(p.pose.keypoints[i]), thick + 1, color, -1, cv2.LINE_AA)
    if p.ear_xy and p.torso_xy:
        cv2.line(img, _pt(p.ear_xy), _pt(p.torso_xy), (255, 255, 255), thick + 2, cv2.LINE_AA)
        cv2.line(img, _pt(p.ear_xy), _pt(p.torso_xy), (0, 0, 255), thick, cv2.LINE_AA)
        cv2.circle(img, _pt(p.torso_xy), thick + 3, (0, 0, 255), -1, cv2.LINE_AA)
    # Label above the person: torso column, then distance (the paper's two numbers).
    if p.box is not None:
        x, y = p.box[0], p.box[1]
    elif p.torso_xy is not None:
        x, y = p.torso_xy
    else:
        return
    col = "" if p.torso_column is None else f"{p.torso_column}"
    if p.depth_m is not None:
        dist = f"{p.depth_m:.2f} m"
        if p.interval68_m:
            dist += f" ({p.interval68_m[0]:.1f}-{p.interval68_m[1]:.1f})"
    else:
        dist = "no distance"
    fs = 0.55 * scale
    lines = [t for t in (col, dist) if t]
    lh = int(22 * scale)
    y0 = max(int(y) - lh * len(lines) - 4, lh)
    for k, text in enumerate(lines):
        org = (max(int(x), 2), y0 + k * lh)
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (0, 0, 0), thick + 3, cv2.LINE_AA)
        cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, fs, (255, 255, 255), thick, cv2.LINE_AA)


def annotate(image_bgr: np.ndarray, result: ImageResult, min_score: float = 0.2) -> np.ndarray:
    """A copy of the image with every person drawn."""
    out = image_bgr.copy()
    for p in result.people:
        draw_person(out, p, min_score)
    return out


def write_image(path: str | os.PathLike, image_bgr: np.ndarray) -> None:
    """Encode by the file's suffix (PNG when none) and write atomically."""
    ext = os.path.splitext(str(path))[1].lower() or ".png"
    ok, buf = cv2.imencode(ext, image_bgr)
    if not ok:
        raise ValueError(f"{path}: OpenCV cannot encode '{ext}' images")
    atomic_write_bytes(path, buf.tobytes())
