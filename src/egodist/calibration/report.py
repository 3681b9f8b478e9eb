"""Calibration report: one self-contained HTML page (figures as base64 PNG) and a Markdown twin.

Figures follow the paper: Figure 4 (single pixel vs 5x5 patch per key distance, colour = density),
Figure 5 (depth vs D_et and histogram with the fitted normal per key distance), Figure 7 (depth vs
D_et with the fitted Equation (1)). Output is deterministic: the same samples give byte-identical
files (Agg backend, fixed rcParams, no version/date metadata, no clock in the page).

Files in the output folder: egodist writes report.html, report.md and the figures, and removes a
figure of an earlier run that this report does not have (a laboratory figure when the new samples
have no true distance). It never deletes or overwrites a file it did not write: every file it
writes carries a mark (the PNGs a ``Software`` text chunk, the HTML a generator meta tag, the
Markdown a first-line comment); an existing file of one of those names without the mark is refused
before anything is written (``OutputError``), and a stale figure name without the mark is left alone.
The Markdown escapes every text that comes from outside (title, file names, column names, notes)
as the HTML does: Markdown's special characters get a backslash, ``&``, ``<`` and ``>`` become
entities, and line breaks become spaces.

SciPy (and Matplotlib) are imported where used: at module level they would add about a second to
the start of every egodist command.
"""

from __future__ import annotations

import base64
import html
import io
import os
import re
import stat
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from egodist.calibration.align import AlignmentFit, fit_alignment
from egodist.calibration.analyze import Analysis, analyze, key_groups, table_rows
from egodist.calibration.fit import FORMS, FitData, FitResult, TooFewSamples, fit_forms, format_p, prepare_for
from egodist.calibration.refusal import Refused
from egodist.calibration.samples import DEPTH_COLUMNS, SampleSet
from egodist.errors import OutputError
from egodist.safe_output import atomic_write_bytes, atomic_write_text, check_output, output_error

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# Fixed look, independent of the user's matplotlibrc.
RC: dict[Any, Any] = {
    "figure.dpi": 100, "savefig.dpi": 100, "font.family": "DejaVu Sans", "font.size": 9,
    "axes.grid": True, "grid.alpha": 0.3, "svg.hashsalt": "egodist", "path.simplify": False,
    "image.cmap": "viridis",
}
MARK = "egodist calibration report"  # no version: the same samples give the same bytes
PNG_METADATA = {"Software": MARK}
HTML_MARK = f'<meta name="generator" content="{MARK}">'
MD_MARK = f"<!-- {MARK} -->"
FIGURE_NAMES = ("fig7_depth_vs_det.png", "fig4_pixel_vs_patch.png", "fig5_normality.png")
PAGES = ("report.html", "report.md")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass
class Figure_:
    name: str  # file name in the Markdown twin
    caption: str
    png: bytes


@dataclass
class Report:
    title: str
    samples: SampleSet
    data: FitData | None
    fits: dict[str, FitResult] = field(default_factory=dict)
    refused: dict[str, str] = field(default_factory=dict)
    analysis: Analysis | None = None
    alignment: AlignmentFit | None = None
    notes: list[str] = field(default_factory=list)
    figures: list[Figure_] = field(default_factory=list)
    warnings: dict[str, list[str]] = field(default_factory=dict)


def build(samples: SampleSet, *, depth: str = "patch", loss: str = "linear", f_scale: float = 1.0,
          title: str = "egodist calibration report") -> Report:
    """Run fit, analysis and alignment on the samples and draw the figures (no files written)."""
    import matplotlib
    rep = Report(title=title, samples=samples, data=None)
    # The same checks and fits as ``egodist fit`` (fit.prepare_for, fit.fit_forms): the same data are
    # refused, or warned about, with the same words.
    try:
        rep.data = prepare_for(samples, depth, "paper")
    except TooFewSamples as exc:
        rep.refused = {f: exc.reason for f in FORMS}
    if rep.data is not None:
        rep.fits, rep.refused, rep.warnings = fit_forms(samples, rep.data, loss=loss, f_scale=f_scale)
    if samples.has_true_distance:
        try:
            rep.analysis = analyze(samples, depth)
        except Refused as exc:
            rep.notes.append(f"noise analysis refused: {exc.reason}")
        ok, _ = samples.depth(depth)
        try:
            rep.alignment = fit_alignment(np.where(ok, getattr(samples, DEPTH_COLUMNS[depth]), np.nan),
                                          samples.true_distance_m, "means")
        except Refused as exc:
            rep.notes.append(f"alignment refused: {exc.reason}")
    else:
        rep.notes.append("the samples have no true_distance_m: the noise analysis (Table 1, Figures 4 and 5) "
                         "and the alignment need a laboratory set and are omitted")
    with matplotlib.rc_context(RC):
        if rep.data is not None:
            rep.figures.append(_figure7(rep))
        if rep.analysis is not None:
            rep.figures.append(_figure4(samples))
            rep.figures.append(_figure5(samples, depth))
    return rep


def is_own(path: str | os.PathLike) -> bool:
    """True when ``path`` is a regular file egodist's report wrote (it carries the mark)."""
    p = Path(path)
    try:
        if not stat.S_ISREG(os.lstat(p).st_mode):
            return False
        with open(p, "rb") as fh:
            head = fh.read(1 << 20)
    except OSError:
        return False
    if p.suffix == ".png":
        return _png_text(head).get("Software") == MARK
    if p.suffix == ".html":
        return HTML_MARK.encode() in head[:4096]
    if p.suffix == ".md":
        return head.startswith(MD_MARK.encode())
    return False


def _png_text(data: bytes) -> dict[str, str]:
    """The tEXt chunks of a PNG (empty for anything else)."""
    out: dict[str, str] = {}
    if not data.startswith(PNG_SIGNATURE):
        return out
    pos = len(PNG_SIGNATURE)
    while pos + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"tEXt" and b"\0" in body:
            key, value = body.split(b"\0", 1)
            out[key.decode("latin-1")] = value.decode("latin-1")
        if kind in (b"IDAT", b"IEND"):  # matplotlib writes its text chunks before the image data
            break
        pos += 12 + length
    return out


def check_targets(rep: Report, out_dir: str | Path, inputs=()) -> None:
    """OutputError unless every file ``write`` would write in ``out_dir`` may be written: not an
    input, a link, a folder or a device, and not a file of those names that egodist did not write."""
    out = Path(out_dir)
    for name in (*PAGES, *(f.name for f in rep.figures)):
        target = out / name
        check_output(target, "--out", inputs=inputs)
        if os.path.lexists(target) and not is_own(target):
            raise OutputError(f"--out {out}: {target} exists and was not written by egodist report; "
                              "not overwritten (move it away, or give another --out folder)")


def write(rep: Report, out_dir: str | Path, inputs=()) -> list[Path]:
    """Write report.html (self-contained), report.md and the Markdown's PNG files into ``out_dir``.

    Checks every target first (``check_targets``): on refusal nothing is written. A stale figure
    of an earlier report is removed only when it carries egodist's mark."""
    out = Path(out_dir)
    check_targets(rep, out, inputs)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise output_error(out, exc) from None
    written = []
    for name in sorted(set(FIGURE_NAMES) - {f.name for f in rep.figures}):
        if is_own(out / name):  # a figure of an earlier run would not match this report
            (out / name).unlink(missing_ok=True)
    for f in rep.figures:
        atomic_write_bytes(out / f.name, f.png)
        written.append(out / f.name)
    atomic_write_text(out / "report.html", render_html(rep))
    atomic_write_text(out / "report.md", render_markdown(rep))
    return [out / "report.html", out / "report.md", *written]


# --- content as (heading, table) blocks shared by both renderings ---------------------------------
def _blocks(rep: Report) -> list[tuple[str, list[str], list[list[str]], list[str]]]:
    """(heading, table header, table rows, paragraphs after the table) in page order."""
    s = rep.samples
    blocks = []
    rows = [["files", ", ".join(s.files)], ["rows read", str(len(s) + len(s.skipped))],
            ["rows skipped on reading", str(len(s.skipped))]]
    rows += [[f"  skipped: {k}", str(n)] for k, n in s.skipped.counts.items()]
    if rep.data is not None:
        d = rep.data
        rows += [["depth column", DEPTH_COLUMNS[d.depth_kind]], ["rows without a valid depth", str(len(d.skipped))],
                 ["usable for the fit", str(d.d_et.size)], ["image size", f"{d.image_size[0]}x{d.image_size[1]}"],
                 ["image sizes in the data", ", ".join(f"{k} ({n})" for k, n in d.sizes.items())],
                 ["D_et rescaled to the image size", str(d.rescaled)]]
    blocks.append(("Samples", ["", ""], rows, [*s.notes]))

    for form, label in (("paper", "Fit of Equation (1), paper form: D_et = k / d"),
                        ("full", "Fit of Equation (1), full form: D_et = a + k / (d - b)")):
        if form not in rep.fits:
            blocks.append((label, [], [], [f"Refused: {rep.refused.get(form, 'not fitted')}"]))
            continue
        r = rep.fits[form]
        head = ["parameter", "value", "std. error", "t", "p"]
        prow = [[p.name, f"{p.value:.4f}", f"{p.stderr:.4f}", f"{p.tvalue:.1f}", format_p(p.pvalue).lstrip("= ")]
                for p in r.params.values()]
        paras = [f"n = {r.n} (dof {r.dof}); loss {r.loss}"
                 + (f", f_scale {r.f_scale:g} px" if r.loss != "linear" else ""),
                 f"R² = {r.r_squared:.4f}; RMSE of D_et = {r.rmse_px:.3f} px",
                 f"Distance from D_et vs depth reading: RMSE {r.rmse_m:.3f} m ({r.rmse_pct:.2f}% of distance; "
                 f"median |error| {r.median_abs_pct:.2f}%)",
                 f"Spearman r_s = {r.spearman_r:.4f} (p {format_p(r.spearman_p)}); "
                 f"paper: r_s = -0.9264, k = 102.94 (σ 0.43)"]
        if r.excluded.size:
            paras.append(f"{r.excluded.size} sample(s) left out because D_et <= a.")
        paras += [f"Warning: {w}" for w in rep.warnings.get(form, [])]
        blocks.append((label, head, prow, paras))

    if rep.analysis is not None:
        an = rep.analysis
        head, rows = table_rows(an)
        paras = [f"Relative bias of the reading, pooled (sum of means / sum of true distances - 1): "
                 f"{100 * an.pooled_rel_bias:+.2f}%; mean over key distances: {100 * an.mean_rel_bias:+.2f}%. "
                 "Paper (Table 1): 1.53 / 3.12 / 4.67 m, σ 0.12 / 0.14 / 0.13 m, +3.5% on average; "
                 "normality p = 0.32 / 0.55 / 0.19; pixel vs patch within 2.5%.",
                 *[f"Note: {n}" for n in an.notes]]
        if len(an.skipped):
            paras.append(f"{len(an.skipped)} row(s) left out of the analysis: "
                         + ", ".join(f"{k} ({n})" for k, n in an.skipped.counts.items()))
        blocks.append(("Noise at the key distances (laboratory set)", head, rows, paras))
    if rep.alignment is not None:
        a = rep.alignment
        se = lambda v: "-" if v is None else f"{v:.4f}"  # noqa: E731
        blocks.append(("Distance alignment: true = scale × depth + offset",
                       ["", "value", "std. error"],
                       [["scale", f"{a.scale:.5f}", se(a.scale_se)],
                        ["offset, m", f"{a.offset:+.5f}", se(a.offset_se)]],
                       [f"Line through the mean reading at {a.points} key distances "
                        f"({', '.join(f'{k:g}' for k in a.key_distances)} m) from {a.n_samples} samples; "
                        f"r = {a.r_value:.5f}, residual RMSE {a.rmse_m:.4f} m."]))
    if rep.notes:
        blocks.append(("Notes", [], [], list(rep.notes)))
    return blocks


def render_html(rep: Report) -> str:
    e = html.escape
    parts = ["<!DOCTYPE html>", f'<html lang="en"><head><meta charset="utf-8">{HTML_MARK}',
             f"<title>{e(rep.title)}</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:.2em .6em;"
             "text-align:right}td:first-child,th:first-child{text-align:left}img{max-width:100%}"
             "figcaption{font-size:.9em;color:#444}</style></head><body>", f"<h1>{e(rep.title)}</h1>"]
    for heading, head, rows, paras in _blocks(rep):
        parts.append(f"<h2>{e(heading)}</h2>")
        if rows:
            parts.append("<table>")
            if any(head):
                parts.append("<tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows]
            parts.append("</table>")
        parts += [f"<p>{e(p)}</p>" for p in paras]
    if rep.figures:
        parts.append("<h2>Figures</h2>")
    for f in rep.figures:
        b64 = base64.b64encode(f.png).decode("ascii")
        parts.append(f'<figure><img alt="{e(f.caption)}" src="data:image/png;base64,{b64}">'
                     f"<figcaption>{e(f.caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


_MD_SPECIAL = re.compile(r"[\\`*\[\]|~#]|(?<![^\W_])_|_(?![^\W_])")  # intraword _ is never emphasis
_MD_LINE_START = re.compile(r"^(\s*)([#>+=-]|\d+[.)])")


def md_escape(text: str, *, line_start: bool = True) -> str:
    """``text`` shown as itself in Markdown, as ``html.escape`` does for the HTML: Markdown's special
    characters backslash-escaped (``_`` inside a word is left, it cannot emphasise), ``&``, ``<`` and
    ``>`` as entities (no raw HTML), line breaks as spaces (no new block), and a leading ``#``,
    ``>``, ``-``, ``+``, ``=`` or ``1.`` escaped (no heading, quote or list; not needed in a table cell)."""
    text = " ".join(str(text).splitlines())
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    text = _MD_SPECIAL.sub(lambda m: "\\" + m.group(0), text)
    if not line_start:
        return text
    return _MD_LINE_START.sub(lambda m: m.group(1) + m.group(2)[:-1] + "\\" + m.group(2)[-1], text)


def render_markdown(rep: Report) -> str:
    def cell(c: str) -> str:
        return md_escape(c, line_start=False)

    para = md_escape
    parts = [MD_MARK, f"# {cell(rep.title)}", ""]
    for heading, head, rows, paras in _blocks(rep):
        parts += [f"## {cell(heading)}", ""]
        if rows:
            hdr = head if any(head) else [""] * len(rows[0])
            parts.append("| " + " | ".join(cell(h) for h in hdr) + " |")
            parts.append("|" + "|".join(["---"] + ["---:"] * (len(hdr) - 1)) + "|")
            parts += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
            parts.append("")
        for p in paras:
            parts += [para(p), ""]
    if rep.figures:
        parts += ["## Figures", ""]
    for f in rep.figures:
        parts += [f"![{cell(f.caption)}]({f.name})", "", f"*{cell(f.caption)}*", ""]
    return "\n".join(parts)


# --- figures ----------------------------------------------------------------------------------------
def _png(fig: Figure) -> bytes:
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # each figure gets its own Agg canvas: no pyplot state
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata=PNG_METADATA)
    return buf.getvalue()


def _figure7(rep: Report) -> Figure_:
    from matplotlib.figure import Figure
    d = rep.data
    assert d is not None, "figure 7 is drawn only for samples that were fitted"
    fig = Figure(figsize=(6.4, 4.4))
    ax = fig.add_subplot()
    ax.scatter(d.depth, d.d_et, s=4, alpha=0.4, color="0.35", linewidths=0, label="samples")
    xs = np.linspace(max(d.depth.min(), 1e-3), d.depth.max(), 300)
    styles = {"paper": ("tab:blue", "-"), "full": ("tab:orange", "--")}
    for form, r in rep.fits.items():
        c, ls = styles[form]
        lab = (f"k / d, k = {r.k:.2f}" if form == "paper"
               else f"a + k / (d - b): a = {r.a:.2f}, b = {r.b:.3f}, k = {r.k:.2f}")
        ax.plot(xs, r.predict_d_et(xs), color=c, ls=ls, lw=1.6, label=lab)
    ax.set_xlabel(f"depth ({DEPTH_COLUMNS[d.depth_kind]}), m")
    ax.set_ylabel("D_et (ear-torso), px")
    ax.set_title(f"Depth vs ear-torso pixel distance (n = {d.d_et.size})")
    ax.legend(loc="upper right")
    fig.tight_layout()
    return Figure_("fig7_depth_vs_det.png",
                   "Figure 7 (as in the paper): depth reading vs D_et with the fitted Equation (1).", _png(fig))


def _figure4(s: SampleSet) -> Figure_:
    from matplotlib.figure import Figure
    groups = key_groups(s.true_distance_m)
    fig = Figure(figsize=(3.2 * len(groups), 3.4))
    both = np.isfinite(s.depth_pixel_m) & np.isfinite(s.depth_patch_m) & (s.depth_pixel_m > 0) & (s.depth_patch_m > 0)
    for i, (t, rows) in enumerate(groups):
        ax = fig.add_subplot(1, len(groups), i + 1)
        r = rows[both[rows]]
        x, y = s.depth_pixel_m[r], s.depth_patch_m[r]
        if r.size:
            # Density = count in the point's cell of a 20x20 grid; dense points drawn last (on top).
            lo, hi = float(min(x.min(), y.min())), float(max(x.max(), y.max()))
            hi = hi if hi > lo else lo + 1e-3
            h, ex, ey = np.histogram2d(x, y, bins=20, range=[[lo, hi], [lo, hi]])
            ix = np.clip(np.searchsorted(ex, x, side="right") - 1, 0, 19)
            iy = np.clip(np.searchsorted(ey, y, side="right") - 1, 0, 19)
            dens = h[ix, iy]
            order = np.argsort(dens, kind="stable")
            ax.scatter(x[order], y[order], c=dens[order], cmap="Blues", vmin=0, s=8, linewidths=0)
            ax.plot([lo, hi], [lo, hi], "k--", lw=1)
        ax.set_title(f"{t:g} m (n = {r.size})")
        ax.set_xlabel("single pixel depth, m")
        if i == 0:
            ax.set_ylabel("5x5 patch mean depth, m")
    fig.tight_layout()
    return Figure_("fig4_pixel_vs_patch.png",
                   "Figure 4 (as in the paper): single-pixel vs 5x5-patch depth at each key distance; dashed: "
                   "identity; darker: denser.", _png(fig))


def _figure5(s: SampleSet, depth: str) -> Figure_:
    from matplotlib.figure import Figure
    from scipy import stats
    groups = key_groups(s.true_distance_m)
    col = getattr(s, DEPTH_COLUMNS[depth])
    valid = np.isfinite(col) & (col > 0)
    fig = Figure(figsize=(3.2 * len(groups), 6.0))
    for i, (t, rows) in enumerate(groups):
        r = rows[valid[rows]]
        x, y = col[r], s.d_et_px[r]
        top = fig.add_subplot(2, len(groups), i + 1)
        bot = fig.add_subplot(2, len(groups), len(groups) + i + 1)
        top.scatter(x, y, s=5, alpha=0.5, color="tab:blue", linewidths=0)
        top.set_title(f"{t:g} m (n = {r.size})")
        top.set_xlabel("depth, m")
        if i == 0:
            top.set_ylabel("D_et, px")
            bot.set_ylabel("frequency")
        if r.size >= 2:
            mu, sd = float(x.mean()), float(x.std(ddof=1))
            counts, edges, _ = bot.hist(x, bins=20, color="0.7", edgecolor="0.4")
            xs = np.linspace(edges[0], edges[-1], 200)
            bot.plot(xs, stats.norm.pdf(xs, mu, sd) * r.size * (edges[1] - edges[0]), color="red", lw=1.5)
            bot.set_title(f"μ = {mu:.3f} m, σ = {sd:.3f} m", fontsize=8)
        bot.set_xlabel("depth, m")
    fig.tight_layout()
    return Figure_("fig5_normality.png",
                   "Figure 5 (as in the paper): depth vs D_et (top) and histogram of the depth reading with the "
                   "normal curve of its μ and σ (red) at each key distance.", _png(fig))
