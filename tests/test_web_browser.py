"""The live web view in a real browser: ``egodist run VIDEO --web`` with the real pose model on a video
made from a real photo, and Debian's headless Chromium on its page, two of them at once (a laptop-sized
window and a phone). What the page shows is checked against the run's own JSON Lines log."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from webkit import LAPTOP, PHONE, READ_PAGE, WebRun, browser_missing, chrome, scene_video, wait_until

pytest.importorskip("aiohttp", reason="the web view needs the 'web' extra")
pytest.importorskip("trackers", reason="track ids need the 'track' extra")
_missing = browser_missing()
pytestmark = pytest.mark.skipif(_missing is not None, reason=f"no browser for the web view test: {_missing}")


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    return scene_video(tmp_path_factory.mktemp("web") / "two.mp4", n=1500)  # ~40 s of run: the checks take ~15


def logged(path) -> dict[int, dict]:
    """The log's whole lines by frame (the run is still writing it)."""
    data = path.read_bytes()
    lines = data.split(b"\n")[:-1]  # a last line without its newline is still being written
    return {r["frame"]: r for r in map(json.loads, lines)}


def read(driver, want_people: bool = True):
    """The page's table, bird's-eye people and frame, once it shows tracked people."""
    def ready():
        page = driver.execute_script(READ_PAGE)
        rows = page["people"]
        ok = page["frame"] and (not want_people or (rows and all(r["track_id"] for r in rows) and page["drawn"]))
        return page if ok else None

    page = wait_until(ready, timeout=30)
    assert page is not None, "the page showed no tracked people within 30 s"
    return page


def check_against_log(page, log):
    rec = logged(log)[int(page["frame"])]  # published after the log has it
    by_id = {p["track_id"]: p for p in rec["people"]}
    assert {int(r["track_id"]) for r in page["people"]} == {t for t in by_id if t is not None}
    for row in page["people"]:
        p = by_id[int(row["track_id"])]
        assert row["cells"][0] == f"#{p['track_id']}"
        shown = float(row["cells"][1].removesuffix(" m"))
        assert abs(shown - p["smoothed"]["depth_m"]) <= 0.005 + 1e-9, (row, p["smoothed"])  # shown to 2 decimals
        lo, hi = (float(v) for v in row["cells"][2].removesuffix(" m").split(" – "))
        assert abs(lo - p["smoothed"]["interval68_m"][0]) <= 0.005 + 1e-9
        assert abs(hi - p["smoothed"]["interval68_m"][1]) <= 0.005 + 1e-9
        assert row["cells"][5] == (p["posture"] or "–")
        assert row["cells"][7].endswith(" s") and abs(float(row["cells"][7][:-2]) - p["tracked_s"]) <= 0.05 + 1e-9
    # The bird's-eye view draws everyone the record's scene places, where it places them.
    placed = {str(sp["id"]): sp["position_m"] for sp in rec["scene"]["people"]}
    assert placed and {d["id"] for d in page["drawn"]} == set(placed)
    for d in page["drawn"]:
        assert float(d["x"]) == pytest.approx(placed[d["id"]][0]) and float(d["y"]) == pytest.approx(placed[d["id"]][1])
    return rec


def video_png(driver) -> np.ndarray:
    el = driver.find_element("id", "video")
    assert wait_until(lambda: driver.execute_script("return document.getElementById('video').naturalWidth") > 0), \
        "no video frame arrived"
    return cv2.imdecode(np.frombuffer(el.screenshot_as_png, np.uint8), cv2.IMREAD_COLOR)


def test_the_live_page_in_two_browsers_shows_what_the_log_says(video, tmp_path):
    log = tmp_path / "log.jsonl"
    run = WebRun(video, log)
    laptop = phone = None
    try:
        laptop = chrome(LAPTOP)
        laptop.get(run.url)
        assert laptop.title == "egodist live view"
        page = read(laptop)
        rec = check_against_log(page, log)
        assert page["status"] == "live" and page["camera"].startswith("--hfov 60")
        assert len(rec["scene"]["people"]) == 2

        # The JSON API of the same run: /api/state is the log's line for its frame; other paths are 404.
        with urllib.request.urlopen(run.url + "api/state", timeout=5) as r:
            state = json.loads(r.read())
        assert state == logged(log)[state["frame"]]
        for path in ("etc/passwd", "../pyproject.toml", "api/state.json"):
            with pytest.raises(urllib.error.HTTPError) as err:
                urllib.request.urlopen(run.url + path, timeout=5)
            assert err.value.code == 404

        # The video: a real picture, and a new one a moment later.
        first = video_png(laptop)
        assert first.std() > 10  # not a blank box
        def changed():
            img = video_png(laptop)
            return img.shape != first.shape or float(np.abs(img.astype(int) - first).mean()) > 0.5

        assert wait_until(changed, timeout=10), "the video frame did not change"

        # A second browser at the same time: a phone. Both follow the run.
        phone = chrome(PHONE, mobile=True)
        phone.get(run.url)
        check_against_log(read(phone), log)
        assert video_png(phone).std() > 10
        before = int(read(laptop)["frame"])
        assert wait_until(lambda: int(read(laptop)["frame"]) > before, timeout=10), "the first browser stopped"
        check_against_log(read(laptop), log)
        # The phone's layout fits its width (one column, nothing sideways but the table's own scroller).
        assert phone.execute_script("return document.documentElement.scrollWidth <= window.innerWidth")
        columns = phone.execute_script("return getComputedStyle(document.querySelector('main'))"
                                       ".gridTemplateColumns.split(' ').length")
        assert columns == 1
        assert laptop.execute_script("return getComputedStyle(document.querySelector('main'))"
                                     ".gridTemplateColumns.split(' ').length") == 2

        for name, driver in (("laptop", laptop), ("phone", phone)):
            driver.save_screenshot(str(tmp_path / f"{name}.png"))
            assert cv2.imread(str(tmp_path / f"{name}.png")) is not None
        assert run.running(), "the run ended before the checks were done: make the video longer"

        # Ctrl-C: the run finishes its outputs, and the pages say it ended.
        code = run.stop()
        assert code == 130, "".join(run.stderr)
        for driver in (laptop, phone):
            assert wait_until(lambda d=driver: d.execute_script(
                "return document.getElementById('status').textContent") == "run ended", timeout=10)
    finally:
        for d in (laptop, phone):
            if d is not None:
                d.quit()
        run.stop()
    assert logged(log)  # every line whole
    assert not [m for m in run.stderr if "Traceback" in m], "".join(run.stderr)


def test_every_string_is_text_not_markup(video, tmp_path):
    """A source named like markup is shown as those characters; nothing of it runs."""
    import shutil

    odd = tmp_path / "<img src=x onerror=alert(1)>.mp4"
    shutil.copy(video, odd)
    run = WebRun(odd, tmp_path / "log.jsonl", "--max-frames", "400")
    driver = None
    try:
        driver = chrome(LAPTOP)
        driver.get(run.url)
        shown = wait_until(lambda: driver.execute_script(
            "const t = document.getElementById('run-source').textContent; return t.includes('.mp4') && t"))
        assert shown and "<img src=x onerror=alert(1)>.mp4" in shown
        assert driver.execute_script("return document.querySelectorAll('header img, #run img').length") == 0
        from selenium.common.exceptions import NoAlertPresentException

        with pytest.raises(NoAlertPresentException):  # the name's onerror never ran
            _ = driver.switch_to.alert
    finally:
        if driver is not None:
            driver.quit()
        run.stop()
