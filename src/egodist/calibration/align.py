"""Distance alignment (paper Sec. 4.5, 5.4): true = scale * depth + offset, from a laboratory set.

``method="means"`` (default, the paper's way): a line through the (mean reading, true distance)
points of the key distances. Averaging first removes the people's natural motion, which would
otherwise sit in the regressor and flatten the slope (regression dilution). ``method="samples"``:
ordinary least squares over every sample, for sets without repeated key distances.

SciPy (and Matplotlib) are imported where used: at module level they would add about a second to
the start of every egodist command.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from egodist.calibration.analyze import key_groups
from egodist.calibration.refusal import Refused
from egodist.calibration.samples import DEPTH_COLUMNS, SampleSet, SkipReport
from egodist.distance.equation1 import Alignment
from egodist.distance.profiles import Profile
from egodist.output.writers import finite_or_none

METHODS = ("means", "samples")


@dataclass(frozen=True)
class AlignmentFit:
    scale: float
    offset: float
    scale_se: float | None  # None with no degrees of freedom (two key distances)
    offset_se: float | None
    r_value: float
    rmse_m: float  # residual of true distance on the points fitted
    method: str
    points: int  # key distances (means) or samples
    n_samples: int
    key_distances: list[float]

    @property
    def alignment(self) -> Alignment:
        return Alignment(scale=self.scale, offset=self.offset)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def fit_alignment(measured: Any, true: Any, method: str = "means") -> AlignmentFit:
    """Fit true = scale * measured + offset; ``measured`` is the depth reading (or estimate) per sample."""
    from scipy import stats
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    x = np.asarray(measured, dtype=float)
    y = np.asarray(true, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    groups = key_groups(y)
    keys = [t for t, _ in groups]
    if method == "means":
        px = np.array([x[rows].mean() for _, rows in groups])
        py = np.array(keys)
        if px.size < 2:
            raise Refused(f"{px.size} key distance(s) in the data: aligning scale and offset needs at least 2 "
                          "(the paper used 1.5, 3.0 and 4.5 m)")
    else:
        px, py = x, y
        if px.size < 3 or np.ptp(py) == 0:
            raise Refused("aligning over samples needs at least 3 samples at 2 or more true distances")
    if np.ptp(px) == 0:
        raise Refused("every measured distance is the same: no line can be fitted")
    lr = stats.linregress(px, py)
    dof = px.size - 2
    resid = py - (lr.slope * px + lr.intercept)
    if not (math.isfinite(lr.slope) and lr.slope > 0):
        raise Refused(f"absurd alignment: scale = {lr.slope:.4g} (true distance should grow with the reading)")
    return AlignmentFit(
        scale=float(lr.slope), offset=float(lr.intercept),
        scale_se=float(lr.stderr) if dof > 0 else None,
        offset_se=float(lr.intercept_stderr) if dof > 0 else None,
        r_value=float(lr.rvalue), rmse_m=float(np.sqrt(np.mean(resid**2))), method=method,
        points=int(px.size), n_samples=int(x.size), key_distances=keys,
    )


AGAINST = ("sensor", "estimate")
NEEDS = {"means": (2, 2), "samples": (3, 2)}  # (rows, key distances) each method needs at least


def measured_distances(profile: Profile, samples: SampleSet, against: str = "sensor",
                       depth: str = "patch") -> tuple[np.ndarray, SkipReport]:
    """What is aligned, one value per row (NaN where there is none), and a counted reason for each
    row left out: the depth reading (``against="sensor"``) or the profile's own unaligned distance
    from D_et at the row's image size (``"estimate"``; CameraError or ValueError when the profile
    cannot give one)."""
    if against == "sensor":
        ok, skipped = samples.depth(depth)
        measured = np.where(ok, getattr(samples, DEPTH_COLUMNS[depth]), np.nan)
    elif against == "estimate":
        raw = replace(profile.equation1, alignment=Alignment())
        measured = np.full(len(samples), np.nan)
        sizes = set(zip(samples.image_width.tolist(), samples.image_height.tolist(), strict=True))
        for w, h in sorted(sizes):
            rows = (samples.image_width == w) & (samples.image_height == h)
            measured[rows] = raw.for_image(w, h).depth(samples.d_et_px[rows])
        skipped = SkipReport()
        for i in np.flatnonzero(~np.isfinite(measured)):
            skipped.add(*samples.where(i), f"D_et <= a: {samples.d_et_px[i]:.4g} px has no distance in the profile")
    else:
        raise ValueError(f"against must be one of {AGAINST}, got {against!r}")
    for i in np.flatnonzero(np.isfinite(measured) & ~np.isfinite(samples.true_distance_m)):
        skipped.add(*samples.where(i), "true_distance_m empty")
    return measured, skipped


def shortfall(measured: np.ndarray, true: np.ndarray, method: str) -> tuple[str, str] | None:
    """None when there are enough usable rows and key distances for ``method``; else what there is
    and what the method needs (two phrases of the refusal)."""
    usable = np.isfinite(measured) & np.isfinite(true)
    keys = {round(float(t), 3) for t in true[usable]}
    rows, distances = NEEDS[method]
    if usable.sum() >= rows and len(keys) >= distances:
        return None
    return (f"{int(usable.sum())} usable row(s) at {len(keys)} key distance(s)",
            f"--method {method} needs at least {rows} rows at {distances} or more key distances")


def aligned_profile(profile: Profile, fit: AlignmentFit, *, against: str, depth: str, files: list[str],
                    date: str) -> Profile:
    """``profile`` with the fitted alignment, its camera's ``source`` recording how it was made."""
    source = finite_or_none({**profile.camera.source, "alignment": {
        **fit.to_dict(), "against": against, "depth": depth, "files": files, "date": date}})
    return Profile(replace(profile.camera, source=source), replace(profile.equation1, alignment=fit.alignment))
