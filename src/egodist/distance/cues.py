"""Body-segment cues: every segment a pose shows, its length in pixels and direction, its prior
length, and the keypoint noise of its log-length (the fused and torso methods' measurements).

For a segment of real length L seen at normalised image length l (pixels / focal length), a
pinhole camera gives depth z = L / l when the segment is roughly parallel to the image plane.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from egodist.camera import EAR_TORSO_LENGTH_M, CameraError, CameraModel
from egodist.distance import priors as P
from egodist.distance.equation1 import Equation1
from egodist.distance.measure import DEFAULT_MIN_SCORE, best_ear
from egodist.distance.posture import LEG_CUES, TORSO_CUES, PostureResult
from egodist.pose.base import KP, Pose

# Straight-line / path length from head to ankles needed to call a body "standing straight".
STRAIGHTNESS = 0.9
# ... and thigh and shank at least this fraction of the length the torso's scale predicts.
LEG_RATIO_MIN = 0.7


@dataclass
class Cue:
    """One segment measurement. ``a``/``b``: keypoint indices averaged into each endpoint."""

    name: str
    a: tuple[int, ...]
    b: tuple[int, ...]
    prior: P.SegmentPrior
    length_px: float
    direction: np.ndarray  # unit vector (pixels) along which the length is measured
    length_m: float  # prior length used (may differ from prior.length_m: view correction)
    extra_log_sd: float = 0.0
    note: str = ""
    refused: str = ""  # why the posture rules this cue out (it is reported, not combined)
    depth_offset_m: float = 0.0  # how far in depth the segment may lie from the torso point (a seated person's legs)
    depth_shift_m: float = 0.0  # how much deeper the torso point is than the segment (a seated person's shank)


def focal_lengths(camera: CameraModel, equation1: Equation1 | None = None) -> tuple[float, float]:
    """Focal lengths; a fitted profile without intrinsics gets fx = k / L from its ``equation1`` (the
    paper's pinhole relation)."""
    if camera.fx is not None:
        fx = camera.fx
    elif equation1 is not None:
        fx = equation1.k / EAR_TORSO_LENGTH_M
    else:
        raise CameraError(f"camera '{camera.name}' has no focal length (fx) and no Equation (1) k")
    fy = camera.fy if camera.fy is not None else fx
    return float(fx), float(fy)


class PosePoints:
    """A pose's keypoints as Python floats: a cue's ends and lengths are a few operations on 2-vectors,
    where numpy's per-call cost would be most of the time. measure_cues runs several times per person
    and frame (egodist.distance.fused): one PosePoints passed to each call on the same pose computes
    each end once."""

    def __init__(self, pose: Pose, min_score: float):
        self.pose, self.min_score = pose, min_score
        self.xy: list[list[float]] = np.asarray(pose.keypoints, dtype=float).tolist()
        self.ok: list[bool] = pose.visible(min_score).tolist()
        self._mids: dict[tuple[int, ...], tuple[float, float]] = {}

    def has(self, *names: str) -> bool:
        return all(self.ok[KP[n]] for n in names)

    def mid(self, idx: tuple[int, ...]) -> tuple[float, float]:
        """The mean of the points ``idx``, each set computed once per pose (asked ~25 times): sum / n,
        added in order, as numpy's mean of so few points does."""
        m = self._mids.get(idx)
        if m is None:
            if len(idx) == 1:
                x, y = self.xy[idx[0]]
                m = (x, y)
            elif len(idx) == 2:
                (x1, y1), (x2, y2) = self.xy[idx[0]], self.xy[idx[1]]
                m = ((x1 + x2) / 2, (y1 + y2) / 2)
            else:
                pts = [self.xy[i] for i in idx]
                m = (sum(p[0] for p in pts) / len(idx), sum(p[1] for p in pts) / len(idx))
            self._mids[idx] = m
        return m

    def span(self, a: tuple[int, ...], b: tuple[int, ...]) -> tuple[float, float]:
        """The vector from end ``b`` to end ``a``."""
        (ax, ay), (bx, by) = self.mid(a), self.mid(b)
        return ax - bx, ay - by

    def pair(self, left: str, right: str) -> tuple[int, ...] | None:
        """Both sides when both are seen, else the one seen."""
        got = tuple(KP[n] for n in (left, right) if self.ok[KP[n]])
        return got or None


def measure_cues(pose: Pose, min_score: float = DEFAULT_MIN_SCORE, posture: PostureResult | None = None,
                 noise_px: np.ndarray | None = None, leg_allowance: float = P.LEG_ALLOWANCE_LOG,
                 points: PosePoints | None = None) -> list[Cue]:
    """Every segment cue this pose allows (pixels of the original image, or of its level view).
    With a ``posture`` (egodist.distance.posture) the cues are gated by it (``apply_posture``).
    ``noise_px``: the keypoints' expected noise (per axis, pixels; ``keypoint_sd_px``): a thigh or
    shank seen on both sides then uses both where they agree within it (see below). ``leg_allowance``:
    how much shorter (log) the leg cues' prior lengths are taken, with as much again as their own
    log-SD (priors.LEG_ALLOWANCE_LOG; 0: the standing ANSUR lengths). ``points``: this pose's
    PosePoints from an earlier call (the ends computed once)."""
    if points is not None and (points.pose is not pose or points.min_score != min_score):
        raise ValueError("measure_cues: points of another pose or score threshold")
    pts = points if points is not None else PosePoints(pose, min_score)
    cues: list[Cue] = []

    def add(name, a, b, length_m=None, direction=None, extra=0.0, note=""):
        if a is None or b is None:
            return
        vx, vy = pts.span(a, b)
        full = math.hypot(vx, vy)
        if full < 1.0:
            return
        if direction is None:
            direction = (vx / full, vy / full)
            length = full
        else:
            length = abs(vx * direction[0] + vy * direction[1])
            if length < 1.0:
                return
        prior = P.PRIORS[name]
        length_m = length_m or prior.length_m
        share = P.LEG_SHARE.get(name, 0.0)
        if share and leg_allowance:  # legs as real scenes show them (priors.LEG_ALLOWANCE_LOG)
            length_m *= math.exp(-share * leg_allowance)
            extra = math.hypot(extra, share * leg_allowance)
        cues.append(Cue(name, a, b, prior, length, np.array(direction), length_m, extra, note))

    shoulders = pts.pair("left_shoulder", "right_shoulder")
    hips = pts.pair("left_hip", "right_hip")
    # Torso axis (hips -> shoulders) when both ends are seen: ear-torso is measured along it, which
    # removes the view dependence (in a frontal view the ear sits ~7 cm beside the neck axis, in
    # profile on it), so the prior is the vertical ANSUR length whatever the person's yaw.
    axis = None
    if shoulders and hips:
        vx, vy = pts.span(shoulders, hips)
        n = math.hypot(vx, vy)
        if n >= 1.0:
            axis = (vx / n, vy / n)
    ear = best_ear(pose, min_score, pts.ok)
    if ear is not None and shoulders:
        # One shoulder seen means a profile view, where both shoulders project to about one place.
        one = "" if len(shoulders) == 2 else ", one shoulder"
        if axis is not None:
            add("ear_torso", (ear,), shoulders, direction=axis, note="along torso axis" + one)
        else:
            # No axis: the full 2D length includes an unknown part of the ear's sideways offset.
            half = 0.5 * P.EAR_LATERAL_OFFSET_M
            add("ear_torso", (ear,), shoulders, length_m=math.hypot(P.EAR_TORSO_M, half),
                extra=half / P.EAR_TORSO_M, note="2D length, view unknown" + one)
    if shoulders and hips:
        if len(shoulders) == 2 and len(hips) == 2:
            add("shoulder_hip", hips, shoulders)
        else:  # one side seen (profile): that side's shoulder and hip
            for side in ("left", "right"):
                if pts.has(f"{side}_shoulder", f"{side}_hip"):
                    add("shoulder_hip", (KP[f"{side}_hip"],), (KP[f"{side}_shoulder"],), note=f"{side} side")
                    break
    # Ear-hip repeats ear-torso + shoulder-hip (same keypoints): only when one of those is missing.
    if ear is not None and hips and not ({"ear_torso", "shoulder_hip"} <= {c.name for c in cues}):
        add("ear_hip", (ear,), hips)
    # Thigh and shank: of the two sides, the longer (foreshortening only shortens), unless the two
    # agree within the keypoints' noise: the longer of two noisy lengths is biased long (by ~0.56
    # of their difference's SD), so then both sides are used together.
    for name, top, bottom in (("hip_knee", "hip", "knee"), ("knee_ankle", "knee", "ankle")):
        sides = []
        for side in ("left", "right"):
            if pts.has(f"{side}_{top}", f"{side}_{bottom}"):
                a, b = (KP[f"{side}_{top}"],), (KP[f"{side}_{bottom}"],)
                sides.append((math.hypot(*pts.span(a, b)), a, b))
        if not sides:
            continue
        best = max(sides, key=lambda v: v[0])
        if len(sides) == 2 and noise_px is not None:
            (l1, a1, b1), (l2, a2, b2) = sides
            var = lambda a, b: float(noise_px[a[0]] ** 2 + noise_px[b[0]] ** 2)  # noqa: E731
            if abs(l1 - l2) <= 2.0 * math.sqrt(var(a1, b1) + var(a2, b2)):
                add(name, a1 + a2, b1 + b2, note="both sides")
                continue
        add(name, best[1], best[2], note="longer side")
    # Whole standing height: head (ears, else nose) to ankles.
    ankles = pts.pair("left_ankle", "right_ankle")
    head = pts.pair("left_ear", "right_ear")
    extra = 0.0
    if head is None and pts.has("nose"):
        head, extra = (KP["nose"],), 0.015  # nose tip ~ ear height, less surely
    if head and ankles and shoulders and hips:  # the body in view between them
        # Standing height only for a body straight in the image: the head-shoulder-hip-knee-ankle
        # path must be nearly as short as the straight line (a seated or bent person fails).
        knees = pts.pair("left_knee", "right_knee")
        if knees:
            chain = [head, shoulders, hips, knees, ankles]
            path = sum(math.hypot(*pts.span(p, q)) for p, q in itertools.pairwise(chain))
            straight = math.hypot(*pts.span(chain[0], chain[-1]))
            # ... and legs not foreshortened against the torso (a seated person facing the camera
            # has a straight image path, but thighs that all but vanish).
            # With the keypoints' noise known, "shorter" must be shorter beyond it: a shoulder-hip that
            # noise made long would otherwise refuse the height exactly when the torso reads near, a
            # selection that biased the estimates of those people near by ~10%.
            by_name = {c.name: c for c in cues}
            legs_ok = "shoulder_hip" in by_name and all(
                n in by_name and _leg_ratio_ok(by_name[n], by_name["shoulder_hip"], noise_px)
                for n in ("hip_knee", "knee_ankle"))
            if path > 0 and straight / path >= STRAIGHTNESS and legs_ok:
                add("ear_ankle", head, ankles, extra=extra, note=f"straightness {straight / path:.2f}")
    return cues if posture is None else apply_posture(cues, posture)


def _leg_ratio_ok(leg: Cue, torso: Cue, noise_px: np.ndarray | None) -> bool:
    """A leg not foreshortened against the torso: its scale (px per metre) at least LEG_RATIO_MIN
    of the torso's, less two SDs of their log-ratio from the keypoints' noise when it is known."""
    ratio = (leg.length_px / leg.length_m) / (torso.length_px / torso.length_m)
    if noise_px is None:
        return ratio >= LEG_RATIO_MIN

    def mean_sq(idx: tuple[int, ...]) -> float:  # as np.mean(noise_px[idx] ** 2), on floats
        return sum(float(noise_px[i]) * float(noise_px[i]) for i in idx) / len(idx)

    def rel(c: Cue) -> float:  # the segment length's relative SD: each end the mean of its keypoints
        return math.sqrt(mean_sq(c.a) / len(c.a) + mean_sq(c.b) / len(c.b)) / c.length_px
    return math.log(max(ratio, 1e-9)) >= math.log(LEG_RATIO_MIN) - 2.0 * math.hypot(rel(leg), rel(torso))


def apply_posture(cues: list[Cue], posture: PostureResult) -> list[Cue]:
    """The cues with the posture's verdicts (docs/accuracy.md#posture).

    Seated, crouching or bending: the standing height is refused. Seated or crouching: so is a thigh
    or shank shorter than LEG_RATIO_MIN of its length at the torso's scale (turned toward the camera,
    or folded); a leg seen at full length still measures its length, but not at the torso point's
    depth. A seated person's level thigh runs in depth by what its image length does not show, so
    the shank is moved back to the hips' depth (``depth_shift_m``) with half of that as its SD
    (``depth_offset_m``); a crouching person's legs may lie a thigh length either way. Bending: the
    torso cues get the posture's extra log-SD, and a torso bent toward (face seen) or away from the
    camera puts the torso point that much nearer or farther than the legs."""
    if not posture.folded:
        return cues
    # The torso's scale (pixels per metre): shoulder-hip, the longest and surest torso segment, else the others.
    by_name = {c.name: c for c in cues}
    ref = next((by_name[n] for n in ("shoulder_hip", "ear_hip", "ear_torso") if n in by_name), None)
    scale = None if ref is None else ref.length_px / ref.length_m
    # A seated person's thigh lies level: the part of it not seen across the image runs in depth, so
    # the knees (and shanks) are that much nearer than the hips when the person faces the camera,
    # farther when not. Its length in the image at the torso's scale gives that part.
    thigh = by_name.get("hip_knee")
    thigh_m = P.PRIORS["hip_knee"].length_m
    reach = None
    if posture.posture == "seated" and thigh is not None and scale is not None:
        r = min(thigh.length_px / thigh.length_m / scale, 1.0)
        reach = thigh_m * math.sqrt(1.0 - r * r)
    # A torso bent out of the image plane (shortened against straight legs, by ratio = cos of the
    # bend) moves the torso point off the legs in depth by the torso's length times its sine.
    lean = None
    ratio = posture.evidence.get("torso_leg_ratio")
    if posture.posture == "bending" and ratio is not None:
        lean = P.PRIORS["shoulder_hip"].length_m * math.sqrt(1.0 - min(float(ratio), 1.0) ** 2)
    out = []
    for c in cues:
        if c.name == "ear_ankle":  # a body folded or bent is not its standing height
            c.refused = f"refused: {posture.posture}, not a standing height"
        elif c.name in LEG_CUES and not posture.upright_legs:
            if scale is None:
                c.refused = f"refused: {posture.posture}, leg direction unknown (no torso to compare)"
            elif (r := c.length_px / c.length_m / scale) < LEG_RATIO_MIN:
                c.refused = f"refused: {posture.posture}, {r:.2f} of its length at the torso's scale (foreshortened)"
            elif reach is not None:
                # The shank hangs from the knee (all of the reach); the thigh's middle is half-way.
                part = reach if c.name == "knee_ankle" else 0.5 * reach
                c.depth_shift_m = part if posture.facing_camera else -part
                c.depth_offset_m = 0.5 * part + 0.05  # the reach's own uncertainty, and the hips' depth
                c.note = (c.note + "; " if c.note else "") + (
                    f"seated: {part:.2f} m {'nearer' if posture.facing_camera else 'farther'} than the hips")
            else:
                c.depth_offset_m = thigh_m
                c.note = (c.note + "; " if c.note else "") + f"{posture.posture}: may lie a thigh nearer or farther"
        elif c.name in ("hip_knee", "knee_ankle") and lean:
            c.depth_shift_m = -lean if posture.facing_camera else lean
            c.depth_offset_m = 0.5 * lean + 0.05
            c.note = (c.note + "; " if c.note else "") + (
                f"bent torso: {lean:.2f} m {'nearer' if posture.facing_camera else 'farther'} than the legs")
        if c.name in TORSO_CUES and posture.bend_log_sd > 0:
            c.extra_log_sd = math.hypot(c.extra_log_sd, posture.bend_log_sd)
            c.note = (c.note + "; " if c.note else "") + f"bent torso: +{posture.bend_log_sd:.2f} log-SD"
        out.append(c)
    return out


def cue_covariance(cues: list[Cue], keypoint_sd_px: np.ndarray) -> np.ndarray:
    """Covariance of the cues' log-lengths from keypoint noise (per-axis SD per keypoint, pixels).

    d log l / d p = +u / (l |A|) for each keypoint p averaged into endpoint A, -u / (l |B|) for B."""
    jac = np.zeros((len(cues), 17, 2))
    for i, c in enumerate(cues):
        for k in c.a:
            jac[i, k] += c.direction / (c.length_px * len(c.a))
        for k in c.b:
            jac[i, k] -= c.direction / (c.length_px * len(c.b))
    J = jac.reshape(len(cues), 34)
    var = np.repeat(np.asarray(keypoint_sd_px, float) ** 2, 2)
    return (J * var) @ J.T


def keypoint_sd_px(depth_m: float, fx: float, image_size: tuple[int, int] | None) -> np.ndarray:
    """Per-axis keypoint noise in pixels for a person at this depth (COCO sigmas + pixel floor)."""
    scale_px = P.PERSON_SCALE_M * fx / depth_m
    model = P.MODEL_NOISE_FACTOR * np.asarray(P.COCO_SIGMAS) * scale_px / math.sqrt(2)
    side = max(image_size) if image_size else P.REFERENCE_INPUT_PX
    floor = P.PIXEL_FLOOR_INPUT_PX * side / P.REFERENCE_INPUT_PX
    return np.hypot(model, floor)


def pose_noise_px(pose: Pose, depth_m: float, fx: float, image_size: tuple[int, int] | None) -> np.ndarray:
    """The pose's per-axis keypoint noise (px): the model's (``keypoint_sd_px``) and, for keypoints
    carried from a key frame by optical flow, what the flow added (``Pose.carried_sd_px``)."""
    sd = keypoint_sd_px(depth_m, fx, image_size)
    return sd if pose.carried_sd_px is None else np.hypot(sd, pose.carried_sd_px)


def focal_along(u: np.ndarray, fx: float, fy: float) -> float:
    """Focal length (px per unit normalised length) along pixel direction u."""
    return 1.0 / math.hypot(u[0] / fx, u[1] / fy)
