"""Annotated images in the manner of the paper's Figure 1: skeleton, the ear-torso line, and above
each person a label: ``#0  depth 5.50 m (5.0-6.1)`` (the person's number, as in the records and the
bird's-eye plot, and the depth along the optical axis with its 68% interval) over ``col 208`` (the
torso point's image column). Labels are kept inside the image. A small line in the bottom-left
corner (bottom-right when a person stands there) says where the camera came from:
``camera: exif fx 2967 px``, ``camera: --hfov 60 fx 554 px``, ``camera: builtin:xtion-pro fx 570 px``."""

from __future__ import annotations

import os
from collections.abc import Sequence

import cv2
import numpy as np

from egodist.pose.base import SKELETON
from egodist.results import ImageResult, PersonDistance
from egodist.safe_output import atomic_write_bytes

PALETTE = [(255, 128, 0), (0, 200, 255), (80, 220, 60), (255, 0, 200), (0, 80, 255), (200, 200, 0)]


def _pt(xy) -> tuple[int, int]:
    return int(round(xy[0])), int(round(xy[1]))


def draw_person(img: np.ndarray, p: PersonDistance, min_score: float = 0.2, name: str | None = None) -> None:
    """Skeleton, ear-torso line and label of one person (``name``: the label's head, default ``#index``)."""
    color = PALETTE[p.index % len(PALETTE)]
    scale = max(img.shape[:2]) / 640
    thick = max(1, int(round(2 * scale)))
    if p.pose is not None:
        vis = p.pose.visible(min_score)
        for i, j in SKELETON:
            if vis[i] and vis[j]:
                cv2.line(img, _pt(p.pose.keypoints[i]), _pt(p.pose.keypoints[j]), color, thick, cv2.LINE_AA)
        for k in np.flatnonzero(vis):
            cv2.circle(img, _pt(p.pose.keypoints[k]), thick + 1, color, -1, cv2.LINE_AA)
    if p.ear_xy and p.torso_xy:
        cv2.line(img, _pt(p.ear_xy), _pt(p.torso_xy), (255, 255, 255), thick + 2, cv2.LINE_AA)
        cv2.line(img, _pt(p.ear_xy), _pt(p.torso_xy), (0, 0, 255), thick, cv2.LINE_AA)
        cv2.circle(img, _pt(p.torso_xy), thick + 3, (0, 0, 255), -1, cv2.LINE_AA)
    # Label above the person: who, the distance, the torso column (the paper's two numbers, named).
    if p.box is not None:
        x, y = p.box[0], p.box[1]
    elif p.torso_xy is not None:
        x, y = p.torso_xy
    else:
        return
    draw_label(img, person_label(p, name), x, y, scale, thick)


def person_label(p: PersonDistance, name: str | None = None) -> list[str]:
    """The lines above a person: ``#0  depth 5.50 m (5.0-6.1)`` and ``col 208``. Depth is along the
    optical axis (the bird's-eye plot shows the floor distance); col is the torso point's image column."""
    head = name if name is not None else f"#{p.index}"
    if p.depth_m is not None:
        dist = f"depth {p.depth_m:.2f} m"
        if p.interval68_m:
            dist += f" ({p.interval68_m[0]:.1f}-{p.interval68_m[1]:.1f})"
    else:
        dist = "no distance"
    lines = [f"{head}  {dist}"]
    if p.torso_column is not None:
        lines.append(f"col {p.torso_column}")
    return lines


def draw_label(img: np.ndarray, lines: list[str], x: float, y: float, scale: float, thick: int) -> None:
    """Lines of white-on-black text ending just above (x, y), moved inside the image where they would
    run over an edge."""
    fs = 0.55 * scale
    font = cv2.FONT_HERSHEY_SIMPLEX
    h_img, w_img = img.shape[:2]
    sizes = [cv2.getTextSize(t, font, fs, thick + 3) for t in lines]
    lh = max(int(22 * scale), max(sz[0][1] + sz[1] for sz in sizes) + 2)
    width = max(sz[0][0] for sz in sizes)
    x0 = int(min(max(int(x), 2), max(2, w_img - width - 2)))
    first = sizes[0][0][1] + 2  # the baseline of the first line, its top inside the image
    y0 = int(y) - lh * (len(lines) - 1) - 6
    y0 = min(max(y0, first), max(first, h_img - 4 - lh * (len(lines) - 1)))
    for k, text in enumerate(lines):
        org = (x0, y0 + k * lh)
        cv2.putText(img, text, org, font, fs, (0, 0, 0), thick + 3, cv2.LINE_AA)
        cv2.putText(img, text, org, font, fs, (255, 255, 255), thick, cv2.LINE_AA)


def annotate(image_bgr: np.ndarray, result: ImageResult, min_score: float = 0.2,
             names: list[str] | None = None) -> np.ndarray:
    """A copy of the image with every person drawn, labelled ``#index`` (or ``names``, one per person)
    as the records and the bird's-eye plot number them."""
    out = image_bgr.copy()
    for k, p in enumerate(result.people):
        draw_person(out, p, min_score, None if names is None else names[k])
    if result.camera is not None:
        draw_camera_line(out, result.camera, result.people)
    return out


def camera_line(camera) -> str:
    """The corner line saying where the camera came from: ``camera: exif fx 2967 px``."""
    where = camera.origin or camera.name
    if camera.fx is not None and not where.startswith("--fx"):
        return f"camera: {where} fx {camera.fx:.0f} px"
    return f"camera: {where}"


def draw_camera_line(img: np.ndarray, camera, people: Sequence[PersonDistance] = ()) -> None:
    """``camera_line`` small in the bottom-left corner, inside the image; in the bottom-right one when
    a person's box reaches into the bottom-left."""
    text = camera_line(camera)
    h, w = img.shape[:2]
    scale = max(h, w) / 640
    fs, thick = 0.4 * scale, max(1, int(round(scale)))
    font = cv2.FONT_HERSHEY_SIMPLEX
    (tw, th), base = cv2.getTextSize(text, font, fs, thick + 2)
    x, y = 4, h - 4 - base
    covers = lambda x0: any(  # noqa: E731
        p.box is not None and p.box[0] < x0 + tw and p.box[2] > x0 and p.box[3] > y - th for p in people)
    if covers(x) and not covers(max(4, w - tw - 4)):
        x = max(4, w - tw - 4)
    cv2.putText(img, text, (x, y), font, fs, (0, 0, 0), thick + 2, cv2.LINE_AA)
    cv2.putText(img, text, (x, y), font, fs, (255, 255, 255), thick, cv2.LINE_AA)


def write_image(path: str | os.PathLike, image_bgr: np.ndarray) -> None:
    """Encode by the file's suffix (PNG when none) and write atomically."""
    ext = os.path.splitext(str(path))[1].lower() or ".png"
    ok, buf = cv2.imencode(ext, image_bgr)
    if not ok:
        raise ValueError(f"{path}: OpenCV cannot encode '{ext}' images")
    atomic_write_bytes(path, buf.tobytes())
