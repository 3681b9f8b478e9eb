"""``egodist report``: HTML page and Markdown twin with the fit, noise tables and figures."""

from __future__ import annotations

import argparse
import sys

from egodist.calibration import report
from egodist.cli import _calib
from egodist.cli._args import path_arg
from egodist.errors import EXIT_OK, EXIT_USAGE, OutputError

EPILOG = """examples:
  egodist report corridor.csv lab.csv --out report/
      report/report.html (self-contained, figures embedded) and report/report.md with
      fig7_depth_vs_det.png, fig4_pixel_vs_patch.png, fig5_normality.png
  egodist report crowd.csv --robust soft_l1 --f-scale 2 --out crowd-report/

Sections that need true distances (noise tables, Figures 4 and 5, alignment) are
omitted with a note when no row has true_distance_m. The same samples give
byte-identical files. The fits are refused, and warned about, exactly as by egodist fit.

The folder's report.html, report.md and figures are egodist's: each carries a mark. A file
of one of those names that egodist did not write is never overwritten nor deleted: the
report is refused (exit status 2) before anything is written, as it is for samples that
cannot be read or have no usable row, and for an --out that is a file, a link or unwritable.
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("report", help="calibration report: HTML page and Markdown with figures",
                       description=__doc__.replace("``", ""), epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("samples", nargs="+", metavar="SAMPLES", type=path_arg, help="samples CSV file(s)")
    p.add_argument("--out", type=path_arg, required=True, metavar="DIR",
                   help="directory for report.html, report.md and figures")
    p.add_argument("--depth", choices=("patch", "pixel"), default="patch", help="depth column (default patch)")
    p.add_argument("--robust", choices=("soft_l1", "huber"), default=None, help="robust loss for the fit")
    p.add_argument("--f-scale", type=_calib.positive_px, default=1.0, metavar="PX",
                   help="robust loss scale in D_et pixels")
    p.add_argument("--title", default="egodist calibration report", help="page title")
    _calib.add_skip_limit(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    cmd = "report"
    if not _calib.check_outputs(cmd, [], args.samples, folders=[(args.out, "--out")]):
        return EXIT_USAGE
    samples = _calib.load(cmd, args.samples, args.show_skipped)
    if samples is None:
        return EXIT_USAGE
    rep = report.build(samples, depth=args.depth, loss=args.robust or "linear", f_scale=args.f_scale,
                       title=args.title)
    files = ", ".join(samples.files)
    if rep.data is None and rep.analysis is None and rep.alignment is None:
        return _calib.error(cmd, f"{files}: refused: nothing to report: {rep.refused.get('paper', '')}",
                            EXIT_USAGE)
    for form, why in rep.refused.items():
        print(f"egodist {cmd}: {form} form refused: {why}", file=sys.stderr)
    for form, warnings in rep.warnings.items():
        for w in warnings:
            print(f"egodist {cmd}: warning ({form} form): {w}", file=sys.stderr)
    try:
        paths = report.write(rep, args.out, inputs=args.samples)
    except OutputError as exc:
        return _calib.error(cmd, str(exc), EXIT_USAGE)
    for path in paths:
        print(path)
    return EXIT_OK
