"""Where the pose model puts its keypoints on a body, against Human3.6M's motion-capture joint centres.

    python benchmarks/placement.py [--data ../shared/data]

egodist.distance.population.KEYPOINT_PLACEMENT_M is this benchmark's mean per landmark (MoveNet, the
default backend, with tiles as shipped): how far above the joint centre the keypoint sits, along the
world's up axis (egodist.eval.placement). It is chosen on Human3.6M's people only, so the distance
figures it changes are held out on KITTI and nuScenes (docs/accuracy.md, "Keypoint placement").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))


def measure(data: Path):
    from egodist.eval import read_h36m
    from egodist.eval.placement import measure_placement
    from egodist.pose.movenet import MoveNet
    from egodist.pose.tiles import Tiled
    from egodist.sources.images import read_image

    backend = Tiled(MoveNet(num_threads=2), mode="auto", tile_px=384)  # as shipped (BackendSpec's default)
    return measure_placement(read_h36m(data / "h36m"), backend, read_image)


def main(argv=None) -> int:
    from egodist.distance.population import KEYPOINT_PLACEMENT_M
    from egodist.eval import data_root

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=data_root(), help="folder with h36m/ (default: ../shared/data)")
    args = ap.parse_args(argv)
    if not (args.data / "h36m" / "test_h36m_body3d.npz").exists():
        print(f"placement: no Human3.6M joints under {args.data / 'h36m'}", file=sys.stderr)
        return 2
    found = measure(args.data)
    n = len(found.people)
    print(f"## Keypoint placement against Human3.6M's joint centres (MoveNet + tiles, {n} people)\n")
    print("Offset of the keypoint above the joint centre along the world's up axis, cm, both sides averaged.\n")
    subjects = " | ".join(p.split("_")[0] for p in found.people)
    print(f"| landmark | {subjects} | mean | SE | shipped (KEYPOINT_PLACEMENT_M) |")
    print("|---|" + "---|" * (n + 3))
    for m, v in found.offsets_m.items():
        cells = " | ".join(f"{x * 100:+.1f}" for x in v)
        print(f"| {m} | {cells} | {found.mean_m(m) * 100:+.1f} | {found.se_m(m) * 100:.1f} | "
              f"{KEYPOINT_PLACEMENT_M[m] * 100:+.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
