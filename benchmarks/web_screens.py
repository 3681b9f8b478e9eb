"""Screenshots of the live web view for docs/web.md and the README: ``egodist run VIDEO --web`` on a
video of two people made from the astronaut photo (tests/webkit.py), seen by Debian's headless Chromium
in a laptop-sized window (1280x800) and a phone (390x844 CSS pixels, 2x).

    python benchmarks/web_screens.py            # -> docs/web/laptop.png, docs/web/phone.png
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))  # webkit, streamkit: the browser test's own tools
sys.path.insert(0, str(REPO / "src"))

from webkit import LAPTOP, PHONE, READ_PAGE, WebRun, browser_missing, chrome, scene_video, wait_until  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "web", help="folder for the PNGs (default docs/web)")
    args = ap.parse_args()
    missing = browser_missing()
    if missing:
        print(f"web_screens: {missing}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        video = scene_video(Path(tmp) / "two.mp4", n=1500)
        run = WebRun(video, Path(tmp) / "log.jsonl")
        drivers = []
        try:
            for name, size, mobile in (("laptop", LAPTOP, False), ("phone", PHONE, True)):
                d = chrome(size, mobile=mobile)
                drivers.append(d)
                d.get(run.url)
                def ready(d=d):
                    p = d.execute_script(READ_PAGE)
                    return p["drawn"] and p["video"] and p["fps"] != "–" and all(r["track_id"] for r in p["people"])

                ok = wait_until(ready, timeout=30)
                if not ok:
                    print(f"web_screens: the {name} page showed nobody", file=sys.stderr)
                    return 1
                time.sleep(2.5)  # a group is held after its join delay; the rates settle
                path = args.out / f"{name}.png"
                if mobile:  # the whole page, as a phone scrolls it
                    height = d.execute_script("return document.documentElement.scrollHeight")
                    d.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
                        "width": size[0], "height": height, "deviceScaleFactor": 2, "mobile": True})
                    time.sleep(0.5)
                d.save_screenshot(str(path))
                print(f"web_screens: {path}")
        finally:
            for d in drivers:
                d.quit()
            run.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
