"""``egodist analyze``: depth-sensor and natural noise of a laboratory set (paper Sec. 5.1-5.2)."""

from __future__ import annotations

import argparse

from egodist.calibration.analyze import analyze, format_text
from egodist.calibration.refusal import Refused
from egodist.cli import _calib
from egodist.cli._args import path_arg
from egodist.errors import EXIT_OK, EXIT_USAGE

EPILOG = """examples:
  egodist analyze lab.csv
      per key distance (each distinct true_distance_m): mean, SD and bias of the
      depth reading (Table 1), D'Agostino-Pearson normality p, pixel vs 5x5 patch
  egodist analyze still.csv moving.csv --depth pixel --json noise.json

Rows without true_distance_m are skipped and counted. A set that cannot be read, or
without 2 valid readings at any key distance, is refused before any work (exit status 2).
"""


def register(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("analyze", help="noise analysis of a laboratory set (people at known distances)",
                       description=__doc__.replace("``", ""), epilog=EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("samples", nargs="+", metavar="SAMPLES", type=path_arg,
                   help="samples CSV file(s) with true_distance_m")
    p.add_argument("--depth", choices=("patch", "pixel"), default="patch",
                   help="depth column whose natural noise is analysed (default patch)")
    p.add_argument("--json", type=path_arg, metavar="FILE", help="write the analysis as JSON")
    _calib.add_skip_limit(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    cmd = "analyze"
    if not _calib.check_outputs(cmd, [(args.json, "--json")], args.samples):
        return EXIT_USAGE
    samples = _calib.load(cmd, args.samples, args.show_skipped)
    if samples is None:
        return EXIT_USAGE
    try:
        an = analyze(samples, args.depth)
    except Refused as exc:
        return _calib.error(cmd, f"{', '.join(samples.files)}: refused: {exc.reason}; "
                                 f"{_calib.usable_rows(samples, args.depth)}; the analysis needs at least 2 rows "
                                 "with a valid depth and a true_distance_m at one key distance or more",
                            EXIT_USAGE)
    _calib.report_skips(cmd, an.skipped, args.show_skipped, "from the analysis")
    print(format_text(an))
    if args.json:
        _calib.write_json(args.json, {"files": samples.files, "rows_skipped_on_read": samples.skipped.to_dict(),
                                      **an.to_dict()})
    return EXIT_OK
