"""The live web view's server and publisher over real HTTP on loopback (no browser: tests/test_web_browser.py),
and ``--web`` refusals of the command line."""

from __future__ import annotations

import http.client
import json
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("aiohttp", reason="the web view needs the 'web' extra")

from egodist.cli.main import main  # noqa: E402
from egodist.web.address import parse_address  # noqa: E402
from egodist.web.publisher import WebPublisher  # noqa: E402
from egodist.web.server import ROUTES, WebError, bind, serve  # noqa: E402


@pytest.fixture
def served():
    pub = WebPublisher("run", "test.mp4")
    server = serve(pub, bind("127.0.0.1", 0))
    yield pub, server
    pub.close()
    server.close()


def get(port, path, host=None, method="GET", timeout=5.0):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    c.putrequest(method, path, skip_host=host is not None)
    if host is not None:
        c.putheader("Host", host)
    c.endheaders()
    r = c.getresponse()
    return r.status, dict(r.getheaders()), r.read()


def record(frame, depth=2.5):
    return {"frame": frame, "people": [{"track_id": 1, "depth_m": depth, "smoothed": {"depth_m": depth}}],
            "dropped": 0}


def frame_image(k):
    img = np.zeros((48, 64, 3), np.uint8)
    img[:, : (k % 60) + 1] = 200
    return img


@pytest.mark.parametrize("text, want", [("8080", ("127.0.0.1", 8080)), (":0", ("127.0.0.1", 0)),
                                        ("0.0.0.0:9000", ("0.0.0.0", 9000)), ("[::1]:8081", ("::1", 8081)),
                                        ("localhost:80", ("localhost", 80))])
def test_addresses(text, want):
    assert parse_address(text) == want


@pytest.mark.parametrize("text", ["", "http", "host:", "65536", "::1:8080", "1.2.3.4:-1", "8080x"])
def test_bad_addresses_say_the_form(text):
    with pytest.raises(ValueError, match=r"\[HOST:\]PORT|IPv6 host in brackets"):
        parse_address(text)


def test_page_and_api_on_fixed_routes_only(served):
    pub, server = served
    port = server.port
    status, headers, body = get(port, "/")
    assert status == 200 and b'<script src="/app.js">' in body
    assert "script-src 'self'" in headers["Content-Security-Policy"] and headers["X-Content-Type-Options"] == "nosniff"
    for route, kind in (("/app.js", "text/javascript"), ("/app.css", "text/css"), ("/favicon.svg", "image/svg+xml")):
        status, headers, body = get(port, route)
        assert status == 200 and headers["Content-Type"].startswith(kind) and body
    assert get(port, "/api/state")[2] == b"null"  # before the first frame
    pub.publish(record(7))
    status, headers, body = get(port, "/api/state")
    assert status == 200 and headers["Content-Type"].startswith("application/json") and json.loads(body) == record(7)
    assert "Access-Control-Allow-Origin" not in headers  # other sites' scripts cannot read it
    run = json.loads(get(port, "/api/run")[2])
    assert run["command"] == "run" and run["source"] == "test.mp4" and run["view"]["zones"][0] == ["intimate", 0.45]
    # Nothing outside the fixed routes, however the path is written; nothing but GET.
    for path in ("/nope", "/index.html", "/static/app.js", "/../pyproject.toml", "/%2e%2e/%2e%2e/etc/passwd",
                 "/app.js/../../server.py", "/api", "/api/state/x", "//etc/passwd", "/api/video.mjpg.jpg"):
        assert get(port, path)[0] == 404, path
    assert get(port, "/api/state", method="POST")[0] == 405
    assert get(port, "/api/state", method="DELETE")[0] == 405
    assert set(ROUTES) == {"/", "/app.js", "/app.css", "/favicon.svg", "/api/state", "/api/run", "/api/stream",
                           "/api/video.mjpg"}


def test_loopback_answers_only_to_loopback_names(served):
    # A page elsewhere that rebinds its own name to 127.0.0.1 sends its name as Host: refused.
    _, server = served
    port = server.port
    assert get(port, "/api/state", host=f"evil.example:{port}")[0] == 403
    assert get(port, "/api/state", host="evil.example")[0] == 403
    for host in (f"127.0.0.1:{port}", f"localhost:{port}"):
        assert get(port, "/api/state", host=host)[0] == 200


def test_port_in_use_is_refused_by_name():
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    port = holder.getsockname()[1]
    try:
        with pytest.raises(WebError, match=f"port {port} is already in use"):
            bind("127.0.0.1", port)
    finally:
        holder.close()


def sse_events(port, n, timeout=10.0):
    """The first ``n`` events of /api/stream as (name, data)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.sendall(f"GET /api/stream HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
    buf, events = b"", []
    deadline = time.monotonic() + timeout
    while len(events) < n and time.monotonic() < deadline:
        chunk = s.recv(65536)
        if not chunk:  # the server ended the stream
            break
        buf += chunk
        while b"\n\n" in buf:
            block, buf = buf.split(b"\n\n", 1)
            lines = dict(line.split(b": ", 1) for line in block.split(b"\n") if b": " in line)
            if b"event" in lines:
                events.append((lines[b"event"].decode(), json.loads(lines[b"data"])))
    s.close()
    return events


def test_the_stream_gives_the_newest_record_and_the_end(served):
    pub, server = served
    for k in range(50):
        pub.publish(record(k))
    got = sse_events(server.port, 2)
    names = [e[0] for e in got]
    assert set(names) == {"state", "run"}
    state = next(d for e, d in got if e == "state")
    assert state["frame"] == 49  # the newest, not the first of a backlog

    def later():
        time.sleep(0.3)
        pub.publish(record(50))
        time.sleep(0.3)
        pub.close()

    threading.Thread(target=later).start()
    got = sse_events(server.port, 10)
    assert ("state", record(50)) in got and got[-1][0] == "end"


def test_nothing_is_drawn_or_encoded_without_a_browser_on_the_video(served):
    pub, server = served
    calls = []

    def draw():
        calls.append(1)
        return frame_image(len(calls))

    for k in range(20):
        pub.publish(record(k), draw)
    assert calls == [] and pub.latest_jpeg() == (0, None)  # a state reader does not count: only the video
    pub.viewers(stream=1)
    pub.publish(record(20), draw)
    assert calls == []
    pub.viewers(stream=-1)


def test_mjpeg_gives_jpegs_while_watched_and_a_stuck_browser_costs_no_queue(served):
    pub, server = served
    port = server.port
    drawn = []

    def draw():
        drawn.append(1)
        return frame_image(len(drawn))

    s = socket.create_connection(("127.0.0.1", port), timeout=5)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall(f"GET /api/video.mjpg HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n".encode())
    deadline = time.monotonic() + 5
    while pub.video_viewers == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert pub.video_viewers == 1
    head = b""
    k = 0
    while head.count(b"\xff\xd8") < 2 and time.monotonic() < deadline:  # two JPEGs arrive
        pub.publish(record(k), draw)
        k += 1
        s.settimeout(0.05)
        try:
            head += s.recv(65536)
        except TimeoutError:
            pass
    assert b"multipart/x-mixed-replace; boundary=" in head and head.count(b"Content-Type: image/jpeg") >= 2
    # Now the browser stops reading. The pipeline goes on at full speed: publish never waits for it.
    t0 = time.perf_counter()
    for j in range(2000):
        pub.publish(record(k + j), draw)
    per_frame = (time.perf_counter() - t0) / 2000
    assert per_frame < 0.005
    assert len(drawn) < 2000  # frames were skipped while the encoder or the browser was behind, not queued
    s.close()
    deadline = time.monotonic() + 15
    while pub.video_viewers and time.monotonic() < deadline:
        pub.publish(record(0), draw)  # the server notices the gone browser at its next write
        time.sleep(0.05)
    assert pub.video_viewers == 0


def test_run_state_counts_frames_drops_and_rates():
    pub = WebPublisher("run", "cam")
    for k in range(10):
        rec = record(k)
        rec["dropped"] = 1 if k % 2 else 0
        pub.publish(rec, latency_s=0.04)
    st = pub.run_state()
    assert st["frames"] == 10 and st["dropped"] == 5 and st["latency_ms"] == 40.0
    assert st["fps_in"] == pytest.approx(st["fps_processed"] * 1.5, rel=0.01)
    assert st["ended"] is False
    pub.close()
    assert pub.run_state()["ended"] is True


def test_cli_port_in_use_is_exit_2_before_any_work(tmp_path, capsys):
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    port = holder.getsockname()[1]
    out = tmp_path / "log.jsonl"
    try:
        # The video does not exist either: the port is said first, and nothing is written.
        assert main(["run", str(tmp_path / "none.mp4"), "--hfov", "60", "--web", f"127.0.0.1:{port}",
                     "--out", str(out)]) == 2
    finally:
        holder.close()
    err = capsys.readouterr().err
    assert f"egodist run: --web 127.0.0.1:{port}: port {port} is already in use" in err
    assert "none.mp4" not in err and not out.exists()


def test_cli_bad_address_and_batches_are_refused(tmp_path, capsys):
    assert main(["run", "a.mp4", "--hfov", "60", "--web", "localhost:99999"]) == 2
    assert "argument --web: 'localhost:99999': must be [HOST:]PORT" in capsys.readouterr().err
    assert main(["run", "a.mp4", "b.mp4", "--hfov", "60", "--web", "0"]) == 2
    assert "--web shows one SOURCE" in capsys.readouterr().err


def test_ros_port_in_use_is_exit_2(capsys):
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen(1)
    port = holder.getsockname()[1]
    try:
        assert main(["ros", "--image-topic", "/camera/image_raw", "--hfov", "60", "--web", str(port)]) == 2
    finally:
        holder.close()
    assert f"egodist ros: --web 127.0.0.1:{port}: port {port} is already in use" in capsys.readouterr().err


def test_a_frame_that_cannot_be_drawn_costs_that_frame_only(served):
    pub, server = served
    pub.max_video_fps = None
    pub.viewers(video=1)

    def bad():
        raise ValueError("no image")

    pub.publish(record(0), bad)
    assert wait_for(lambda: pub.video_error == "ValueError: no image")
    # the next frame the encoder takes is drawn as usual
    assert wait_for(lambda: pub.publish(record(1), lambda: frame_image(1)) or pub.latest_jpeg()[1] is not None)
    assert pub.latest_jpeg()[1].startswith(b"\xff\xd8")
    pub.viewers(video=-1)


def wait_for(fn, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if fn():
            return True
        time.sleep(0.01)
    return False


def test_the_video_is_drawn_at_most_max_video_fps_however_fast_the_frames_come():
    pub = WebPublisher("run", "x", max_video_fps=10)
    pub.viewers(video=1)
    drawn = []

    def draw():
        drawn.append(1)
        return frame_image(len(drawn))

    t0 = time.monotonic()
    n = 0
    while time.monotonic() - t0 < 0.5:  # ~250 frames a second for half a second
        pub.publish(record(n), draw)
        n += 1
        time.sleep(0.004)
    pub.close()
    assert n > 50 and 1 <= len(drawn) <= 6
