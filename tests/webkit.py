"""The live web view driven as a person would: ``egodist run VIDEO --web`` in a process of its own, and
Debian's headless Chromium (through Selenium and Debian's chromedriver: no browser download) on its page.
Used by tests/test_web_browser.py, benchmarks/web.py and benchmarks/web_screens.py."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import cv2
import numpy as np

import streamkit

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
# What works here: no sandbox (root in a container), no GPU, nothing fetched from outside.
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--disable-dev-shm-usage", "--hide-scrollbars"]
LAPTOP = (1280, 800)
PHONE = (390, 844)


def browser_missing() -> str | None:
    """Why the browser test cannot run here, or None."""
    for path, pkg in ((CHROMIUM, "chromium"), (CHROMEDRIVER, "chromium-driver")):
        if not os.path.exists(path):
            return f"{path} not found: apt-get install -y {pkg} (Debian's package; .ci/run installs it)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium not installed (the 'test' extra)"
    return None


def scene_video(path: Path, n: int = 600, size=(640, 480), fps: float = 30.0) -> Path:
    """Two people (the astronaut photo, one mirrored: turned towards each other) standing side by side
    and swaying, so that each frame differs and the scene holds a group."""
    a = streamkit.astronaut_bgr()
    b = cv2.flip(a, 1)
    k = np.arange(n)
    sway = np.round(6 * np.sin(2 * np.pi * k / 90)).astype(int)
    canvas = {int(s): streamkit.compose(size, [(a, 0.42, 120 + s), (b, 0.42, 300 - s)]) for s in set(sway)}
    streamkit.write_video(path, [canvas[int(s)] for s in sway], fps=fps)  # a dozen poses, composed once each
    return path


class WebRun:
    """``egodist run VIDEO --web 127.0.0.1:0 ...`` as a subprocess; ``url`` once it serves."""

    def __init__(self, video: Path, log: Path, *extra: str, web: bool = True, quiet: bool = True,
                 timeout: float = 60.0):
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), env.get("PYTHONPATH", "")])
        argv = [sys.executable, "-m", "egodist", "run", str(video), "--hfov", "60", "--camera-height", "1.2",
                "--out", str(log), *(["--quiet"] if quiet else []), *extra]
        if web:
            argv += ["--web", "127.0.0.1:0"]
        self.proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        self.stderr: list[str] = []
        self.url: str | None = None
        self._served = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()
        if web and not self._served.wait(timeout):
            self.stop()
            raise RuntimeError(f"no 'live view at' on stderr within {timeout} s: {''.join(self.stderr)}")

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.stderr.append(line)
            m = re.search(r"live view at (http://\S+)", line)
            if m:
                self.url = m.group(1)
                self._served.set()
        self._served.set()

    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 30.0) -> int:
        """Ctrl-C (SIGINT): every output finished; the exit status (130 when it was still running)."""
        import signal

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()

    def wait(self, timeout: float = 300.0) -> int:
        return self.proc.wait(timeout)

    def wait_cpu(self) -> tuple[int, float]:
        """Wait for the end: (exit status, CPU seconds the run used: user + system, all its threads)."""
        _, status, usage = os.wait4(self.proc.pid, 0)
        self.proc.returncode = os.waitstatus_to_exitcode(status)
        return self.proc.returncode, usage.ru_utime + usage.ru_stime


def chrome(size=LAPTOP, mobile: bool = False):
    """A headless Chromium of the given window size (``mobile``: a phone's touch and device pixel ratio)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in CHROMIUM_FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={tempfile.mkdtemp(prefix='egodist-chromium-')}")
    if mobile:
        opts.add_experimental_option("mobileEmulation", {
            "deviceMetrics": {"width": size[0], "height": size[1], "pixelRatio": 2.0, "touch": True},
            "userAgent": "Mozilla/5.0 (Linux; Android 14) AppleWebKit/537.36 (KHTML, like Gecko) "
                         "Chrome/120.0 Mobile Safari/537.36"})
    else:
        opts.add_argument(f"--window-size={size[0]},{size[1]}")
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(30)
    return driver


def wait_until(fn, timeout: float = 20.0, every: float = 0.1):
    """fn()'s first truthy value within ``timeout`` s, else None."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = fn()
        if v:
            return v
        time.sleep(every)
    return None


# One read of the page, in one script so that the table and its frame number belong together.
READ_PAGE = """
const rows = document.getElementById('people-rows');
const people = [...rows.querySelectorAll('tr')].map(tr => ({
  track_id: tr.dataset.trackId, cells: [...tr.querySelectorAll('td')].map(td => td.textContent)}));
const drawn = [...document.querySelectorAll('#birdseye g.person')].map(g => ({
  id: g.dataset.id, x: g.dataset.x, y: g.dataset.y}));
return {frame: rows.dataset.frame, people: people, drawn: drawn,
        status: document.getElementById('status').textContent,
        fps: document.getElementById('run-fps').textContent,
        camera: document.getElementById('run-camera').textContent,
        video: document.getElementById('video').naturalWidth};
"""
