"""Least-squares fit of Equation (1), D_et = a + k / (d - b), with the statistics the paper reports.

Pure functions on arrays (``fit_equation1``) plus ``prepare`` that turns a ``SampleSet`` into the
arrays (depth column choice, image-size harmonisation, counted skips), and ``profile_from_fit`` that
turns a fit into a camera profile. No I/O here (``resolve_camera`` may read a named profile file).

Residuals are in D_et pixels: the paper regresses the image measurement on the depth reading
(Sec. 4.4, Figure 7), and the pose detector's pixel noise is what the residual holds.

SciPy (and Matplotlib) are imported where used: at module level they would add about a second to
the start of every egodist command.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from egodist.calibration.refusal import Refused
from egodist.calibration.samples import DEPTH_COLUMNS, SampleSet, SkipReport
from egodist.camera import CameraModel
from egodist.distance.equation1 import Equation1
from egodist.distance.profiles import Profile, camera_part, resolve_camera
from egodist.output.writers import finite_or_none

FORMS = {"paper": ("k",), "full": ("a", "b", "k")}
LOSSES = ("linear", "soft_l1", "huber")
MIN_DEPTH_RANGE_M = 0.10  # depths spanning less than this are "one distance": k, a, b not separable
ASPECT_TOLERANCE = 0.02  # same as CameraModel.for_image: larger differences mean a cropped image


class FitRefused(Refused):
    """The data cannot give a trustworthy fit; ``reason`` says why (printed instead of numbers)."""


@dataclass(frozen=True)
class Parameter:
    """One fitted parameter with its standard error and two-sided t test against zero."""

    name: str
    value: float
    stderr: float
    tvalue: float
    pvalue: float

    def to_dict(self) -> dict[str, float | str]:
        return {"name": self.name, "value": self.value, "stderr": self.stderr,
                "tvalue": self.tvalue, "pvalue": self.pvalue}


@dataclass(frozen=True)
class FitResult:
    """Result of one fit of Equation (1), in the manner of SciPy's result objects.

    ``params`` holds the free parameters; a and b not in it are fixed at 0 (the paper's form).
    ``excluded`` are indices (into the arrays given) left out because D_et <= a: Equation (1) has no
    positive distance for them."""

    form: str
    params: dict[str, Parameter]
    n: int
    dof: int
    cov: np.ndarray
    r_squared: float
    rmse_px: float
    rmse_m: float
    rmse_pct: float
    median_abs_pct: float
    spearman_r: float
    spearman_p: float
    loss: str
    f_scale: float
    nfev: int
    message: str
    excluded: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    def value(self, name: str) -> float:
        p = self.params.get(name)
        return 0.0 if p is None else p.value

    @property
    def k(self) -> float:
        return self.value("k")

    @property
    def a(self) -> float:
        return self.value("a")

    @property
    def b(self) -> float:
        return self.value("b")

    def predict_d_et(self, depth: Any) -> np.ndarray:
        return self.a + self.k / (np.asarray(depth, dtype=float) - self.b)

    def to_dict(self) -> dict[str, Any]:
        return {
            "form": self.form, "params": {k: p.to_dict() for k, p in self.params.items()},
            "a": self.a, "b": self.b, "k": self.k, "n": self.n, "dof": self.dof,
            "cov": self.cov.tolist(), "r_squared": self.r_squared, "rmse_px": self.rmse_px,
            "rmse_m": self.rmse_m, "rmse_pct": self.rmse_pct, "median_abs_pct": self.median_abs_pct,
            "spearman_r": self.spearman_r, "spearman_p": self.spearman_p, "loss": self.loss,
            "f_scale": self.f_scale, "nfev": self.nfev, "message": self.message,
            "excluded_d_et_le_a": int(self.excluded.size),
        }


def _model(x: np.ndarray, depth: np.ndarray, form: str) -> np.ndarray:
    if form == "paper":
        return x[0] / depth
    a, b, k = x
    return a + k / (depth - b)


def fit_equation1(
    d_et: Any,
    depth: Any,
    *,
    form: str = "paper",
    loss: str = "linear",
    f_scale: float = 1.0,
    max_rounds: int = 5,
    max_nfev: int | None = None,
) -> FitResult:
    """Fit Equation (1) to pixel distances ``d_et`` at depths ``depth`` (metres).

    ``form="paper"``: a = b = 0, k free (the paper's best fit); ``"full"``: a, b and k free.
    ``loss`` other than ``"linear"`` is a robust fit (``scipy.optimize.least_squares``) whose
    residuals beyond ``f_scale`` pixels weigh less: for crowd data where the depth pixel sometimes
    lands on the wall behind the person. Standard errors then use the Gauss-Newton approximation
    with the loss-weighted Jacobian (as ``scipy.optimize.curve_fit`` does) and are approximate.

    Raises ``FitRefused`` instead of returning numbers that cannot be trusted."""
    from scipy import stats
    if form not in FORMS:
        raise ValueError(f"form must be one of {sorted(FORMS)}, got {form!r}")
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
    if not (math.isfinite(f_scale) and f_scale > 0):
        raise ValueError(f"f_scale must be > 0, got {f_scale!r}")
    d_et = np.asarray(d_et, dtype=float)
    depth = np.asarray(depth, dtype=float)
    if d_et.shape != depth.shape or d_et.ndim != 1:
        raise ValueError("d_et and depth must be 1-D arrays of the same length")
    if not (np.isfinite(d_et).all() and np.isfinite(depth).all() and (depth > 0).all()):
        raise ValueError("d_et and depth must be finite, depth > 0 (use prepare() to skip bad rows)")
    names = FORMS[form]
    p = len(names)

    keep = d_et > 0  # a starts at 0: D_et <= 0 has no distance in either form
    for _ in range(max_rounds):
        x, res = _solve(d_et[keep], depth[keep], form, loss, f_scale, max_nfev)
        if not x[-1] > 0:  # before dropping rows by a: with k <= 0 the curve rises and a is meaningless
            raise FitRefused(f"absurd fit: k = {x[-1]:.4g} <= 0 (D_et should fall with distance)")
        if form == "paper":
            break
        newly = keep & (d_et <= x[0])
        if not newly.any():
            break
        keep &= ~newly
    else:
        raise FitRefused(f"the fitted a keeps rising above more D_et values after {max_rounds} rounds")
    n = int(keep.sum())
    excluded = np.flatnonzero(~keep)
    if excluded.size > 0.5 * d_et.size:
        a_now = x[0] if form == "full" else 0.0
        raise FitRefused(f"{excluded.size} of {d_et.size} samples have D_et <= a = {a_now:.3g} px: "
                         "Equation (1) gives them no distance")
    y, d = d_et[keep], depth[keep]

    # Covariance as scipy.optimize.curve_fit computes it, refusing where it is singular.
    _, s, vt = np.linalg.svd(res.jac, full_matrices=False)
    tiny = np.finfo(float).eps * max(res.jac.shape) * (s[0] if s.size else 0.0)
    if s.size < p or s[-1] <= tiny:
        raise FitRefused("singular covariance: the data cannot separate " + ", ".join(names)
                         + " (too little spread in depth?)")
    if s[0] / s[-1] > 1 / math.sqrt(np.finfo(float).eps):
        raise FitRefused(f"nearly singular covariance (condition number {s[0] / s[-1]:.2g}): the data cannot "
                         "separate " + ", ".join(names))
    dof = n - p
    cov = (vt.T / s**2) @ vt * (2 * res.cost / dof)
    se = np.sqrt(np.diag(cov))
    if not np.isfinite(se).all():
        raise FitRefused("the covariance of the parameters is not finite")

    fitted = dict(zip(names, x))
    if form == "full" and res.active_mask[1] != 0:
        raise FitRefused(f"absurd fit: b = {fitted['b']:.4g} m ran into the nearest depth "
                         f"({d.min():.3g} m): Equation (1) would have its pole inside the data")

    rho = stats.spearmanr(d, y)
    if not rho.statistic < 0:
        raise FitRefused(f"D_et does not fall with distance (Spearman r_s = {rho.statistic:.3f}): these samples "
                         "do not follow Equation (1) (ear and torso columns swapped? wrong depth column?)")

    with np.errstate(divide="ignore", invalid="ignore"):  # se = 0 for an exact fit: t = inf, p = 0
        tvals = x / se
    pvals = 2 * stats.t.sf(np.abs(tvals), dof)
    params = {nm: Parameter(nm, float(v), float(e), float(t), float(pv))
              for nm, v, e, t, pv in zip(names, x, se, tvals, pvals)}
    r = y - _model(x, d, form)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    a, b, k = fitted.get("a", 0.0), fitted.get("b", 0.0), fitted["k"]
    d_hat = b + k / (y - a)  # every kept row has D_et > a
    rel = (d_hat - d) / d
    return FitResult(
        form=form, params=params, n=n, dof=dof, cov=cov,
        r_squared=float(1 - np.sum(r**2) / ss_tot) if ss_tot > 0 else math.nan,
        rmse_px=float(np.sqrt(np.mean(r**2))),
        rmse_m=float(np.sqrt(np.mean((d_hat - d) ** 2))),
        rmse_pct=float(100 * np.sqrt(np.mean(rel**2))),
        median_abs_pct=float(100 * np.median(np.abs(rel))),
        spearman_r=float(rho.statistic), spearman_p=float(rho.pvalue),
        loss=loss, f_scale=float(f_scale), nfev=int(res.nfev), message=str(res.message),
        excluded=excluded,
    )


def _solve(y: np.ndarray, d: np.ndarray, form: str, loss: str, f_scale: float, max_nfev: int | None):
    from scipy import optimize
    p = len(FORMS[form])
    n = y.size
    if n <= p:
        raise FitRefused(f"{n} usable sample(s) for {p} parameter(s): need at least {p + 1} "
                         "to estimate the parameters and their errors")
    if np.ptp(d) < MIN_DEPTH_RANGE_M:
        raise FitRefused(f"every sample is at one distance (depths span {np.ptp(d):.3g} m, from "
                         f"{d.min():.3g} to {d.max():.3g} m): need people at several distances")
    k0 = float(np.median(y * d))
    bounds: tuple[float, float] | tuple[list[float], list[float]]
    if form == "paper":
        x0, bounds = [k0], (-np.inf, np.inf)
    else:
        # b must stay below the nearest depth, else the curve's pole lies inside the data.
        x0, bounds = [0.0, 0.0, k0], ([-np.inf, -np.inf, -np.inf], [np.inf, float(d.min()) * (1 - 1e-6), np.inf])
    try:
        with np.errstate(all="ignore"):
            res = optimize.least_squares(lambda x: _model(x, d, form) - y, x0, bounds=bounds, method="trf",
                                         loss=loss, f_scale=f_scale, x_scale="jac", max_nfev=max_nfev)
    except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:  # e.g. residuals not finite at x0
        raise FitRefused(f"the fit failed ({exc})") from None
    if not res.success or res.status <= 0:
        raise FitRefused(f"the fit did not converge ({res.message})")
    if not np.isfinite(res.x).all():
        raise FitRefused("the fit diverged (non-finite parameters)")
    return res.x, res


def format_p(p: float) -> str:
    """'= 0.0123' or '< 1e-300' (a tail probability that underflowed is not an exact zero)."""
    return "< 1e-300" if p == 0 else f"= {p:.3g}"


# --- from samples to arrays ---------------------------------------------------------------------
@dataclass
class FitData:
    """The arrays a fit uses, with where each came from and what was left out."""

    d_et: np.ndarray
    depth: np.ndarray
    index: np.ndarray  # row index into the SampleSet
    image_size: tuple[int, int]
    depth_kind: str
    rescaled: int  # rows whose D_et was rescaled from another image size
    sizes: dict[str, int]
    skipped: SkipReport

    def to_dict(self) -> dict[str, Any]:
        return {"samples": int(self.d_et.size), "image_size": list(self.image_size), "depth": self.depth_kind,
                "rescaled_rows": self.rescaled, "image_sizes": self.sizes, "skipped": self.skipped.to_dict()}


def prepare(samples: SampleSet, depth: str = "patch") -> FitData:
    """Select the depth column and bring every D_et to one image size.

    Mixed image sizes: D_et scales with the image width for the same lens, so rows at another size
    are rescaled to the most common size (ties: the larger). Sizes with another aspect ratio are
    refused: a cropped image is not the same lens mapping."""
    if len(samples) == 0:
        raise FitRefused("no samples: the files have no data rows, or every row was skipped")
    ok, skipped = samples.depth(depth)
    if samples.has_true_distance:
        t = samples.true_distance_m[ok]
        t = t[np.isfinite(t)]
        if t.size == ok.sum() and t.size > 0 and np.unique(np.round(t, 6)).size == 1:
            raise FitRefused(f"every sample is at one distance (true_distance_m = {t[0]:g} m): "
                             "a fit needs people at several distances")
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        raise FitRefused(f"no usable samples (no row has a valid {DEPTH_COLUMNS[depth]})")
    w, h = samples.image_width[idx], samples.image_height[idx]
    counts = Counter(zip(w.tolist(), h.tolist()))
    target = max(counts, key=lambda s: (counts[s], s[0] * s[1]))
    tw, th = target
    for sw, sh in counts:
        if abs(sw / sh - tw / th) > ASPECT_TOLERANCE * (tw / th):
            raise FitRefused(f"image sizes {sw}x{sh} and {tw}x{th} have different aspect ratios (cropped?): "
                             "D_et cannot be rescaled between them; fit each size separately")
    scale = tw / w
    d_et = samples.d_et_px[idx] * scale
    return FitData(d_et=d_et, depth=getattr(samples, DEPTH_COLUMNS[depth])[idx], index=idx,
                   image_size=(int(tw), int(th)), depth_kind=depth, rescaled=int(np.sum(scale != 1)),
                   sizes={f"{a}x{b}": n for (a, b), n in sorted(counts.items())}, skipped=skipped)


class TooFewSamples(FitRefused):
    """Too few usable rows, or one distance only, for a fit: refused before any fitting."""


def _counts(samples: SampleSet, depth: str, data: FitData | None) -> str:
    col = DEPTH_COLUMNS[depth]
    usable = 0 if data is None else int(np.sum(data.d_et > 0))
    total = len(samples) + len(samples.skipped)
    no_depth = len(samples) if data is None else len(data.skipped)
    text = (f"{usable} usable row(s) of {total} ({len(samples.skipped)} skipped as malformed, "
            f"{no_depth} without a valid {col}")
    if data is not None and usable < data.d_et.size:
        text += f", {data.d_et.size - usable} with D_et <= 0"
    return text + ")"


def needs(form: str) -> str:
    return (f"the {form} form needs at least {len(FORMS[form]) + 1} rows at 2 or more distances "
            f"(depths spanning {MIN_DEPTH_RANGE_M:g} m or more)")


def prepare_for(samples: SampleSet, depth: str = "patch", form: str = "paper") -> FitData:
    """``prepare`` plus the check, before any fitting, that there are enough rows at enough distances
    for ``form``. ``egodist fit`` and ``egodist report`` both use it (and ``fit_forms``), so they
    refuse the same data with the same words. Raises ``TooFewSamples``."""
    try:
        data = prepare(samples, depth)
    except FitRefused as exc:
        raise TooFewSamples(f"{exc.reason}; {_counts(samples, depth, None)}; {needs(form)}") from None
    check_enough(samples, data, form)
    return data


def check_enough(samples: SampleSet, data: FitData, form: str) -> None:
    keep = data.d_et > 0
    n, d = int(keep.sum()), data.depth[keep]
    if n < len(FORMS[form]) + 1:
        raise TooFewSamples(f"too few samples: {_counts(samples, data.depth_kind, data)}; {needs(form)}")
    if np.ptp(d) < MIN_DEPTH_RANGE_M:
        raise TooFewSamples(f"every sample is at one distance (depths span {np.ptp(d):.3g} m, from {d.min():.3g} "
                            f"to {d.max():.3g} m): {_counts(samples, data.depth_kind, data)}; {needs(form)}")


SIGNIFICANCE = 0.05


def fit_forms(samples: SampleSet, data: FitData, *, loss: str = "linear", f_scale: float = 1.0
              ) -> tuple[dict[str, FitResult], dict[str, str], dict[str, list[str]]]:
    """Both forms fitted with the same refusals for every command: (results, refusal reasons,
    warnings per form). A warning marks a fitted parameter not significantly different from 0
    (p >= 0.05): numbers the data do not support, shown with the fit rather than hidden."""
    results: dict[str, FitResult] = {}
    refused: dict[str, str] = {}
    warnings: dict[str, list[str]] = {}
    for form in FORMS:
        try:
            check_enough(samples, data, form)
            results[form] = r = fit_equation1(data.d_et, data.depth, form=form, loss=loss, f_scale=f_scale)
        except FitRefused as exc:
            refused[form] = exc.reason
            continue
        weak = [p for p in r.params.values() if not p.pvalue < SIGNIFICANCE]
        if weak:
            what = ("the data do not support the full form over the paper form" if form == "full"
                    and all(p.name != "k" for p in weak) else "the data do not support this fit")
            warnings[form] = [f"{', '.join(p.name for p in weak)} not significantly different from 0 "
                              f"({', '.join(f'p({p.name}) {format_p(p.pvalue)}' for p in weak)}; n = {r.n}): {what}"]
    return results, refused, warnings


def excluded_report(samples: SampleSet, data: FitData, result: FitResult) -> SkipReport:
    """The rows a fit left out for D_et <= a, by file and line."""
    rep = SkipReport()
    for j in result.excluded:
        rep.add(*samples.where(data.index[j]), f"D_et <= a: {data.d_et[j]:.4g} px <= {result.a:.4g} px")
    return rep


def intrinsics_for(camera: str | CameraModel, image_size: tuple[int, int]) -> dict[str, Any]:
    """fx, fy, cx, cy and the distortion of a camera (a CameraModel, a built-in name or a profile),
    scaled to the samples' image size (for ``profile_from_fit``). CameraError or ValueError when
    ``camera`` cannot be used."""
    base = (camera if isinstance(camera, CameraModel) else camera_part(resolve_camera(camera))).for_image(*image_size)
    return {n: getattr(base, n) for n in ("fx", "fy", "cx", "cy", "distortion")}


def profile_from_fit(result: FitResult, data: FitData, samples: SampleSet, *, name: str, depth: str, date: str,
                     intrinsics: str | None = None, intrinsic_values: dict[str, Any] | None = None,
                     warnings: Sequence[str] = ()) -> Profile:
    """The camera profile of a fit: its k, a, b at the samples' image size, ``intrinsic_values``
    (``intrinsics_for(intrinsics, ...)``) when given, and a ``source`` record of how it was made."""
    source = {
        "method": f"egodist fit: Equation (1), {result.form} form", "date": date,
        "files": samples.files, "samples": result.n, "depth": depth,
        "image_sizes": data.sizes, "rescaled_rows": data.rescaled,
        "skipped_rows": len(samples.skipped) + len(data.skipped) + int(result.excluded.size),
        "intrinsics": intrinsics, "fit": result.to_dict(), "warnings": list(warnings)}
    intr = intrinsic_values or {}
    camera = CameraModel(image_size=data.image_size, name=name,
                         fx=intr.get("fx"), fy=intr.get("fy"), cx=intr.get("cx"), cy=intr.get("cy"),
                         distortion=intr.get("distortion"), source=finite_or_none(source))
    return Profile(camera, Equation1(k=result.k, a=result.a, b=result.b, image_size=data.image_size))
