import csv

import pytest

from egodist.calibration.samples import COLUMNS


@pytest.fixture
def write_csv(tmp_path):
    """write_csv(name, rows, header=COLUMNS) -> path; rows are lists of cells (or dicts by column)."""

    def write(name, rows, header=COLUMNS):
        path = tmp_path / name
        with open(path, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(header)
            for r in rows:
                w.writerow([r.get(c, "") for c in header] if isinstance(r, dict) else r)
        return path

    return write


def row(**over):
    """One valid samples row as a dict, with fields overridden."""
    base = {"timestamp": "0", "source": "t", "frame": "0", "person": "0", "ear_side": "left", "d_et_px": "51.47",
            "image_width": "640", "image_height": "480", "depth_pixel_m": "2.01", "depth_patch_m": "2.0",
            "true_distance_m": ""}
    base.update({k: str(v) for k, v in over.items()})
    return base
