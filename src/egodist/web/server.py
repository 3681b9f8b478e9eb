"""The web view's HTTP server: aiohttp on its own thread and event loop, beside the pipeline.

Why aiohttp (docs/web.md): one well-kept package (aio-libs) with a production server of its own, not
a development server; long-lived responses (the MJPEG video, the Server-Sent Events stream) are
coroutines on one event loop, so ten browsers cost ten small tasks, not ten threads; and it runs on a
thread of ours with no signal handlers of its own, so Ctrl-C stays the run's.

Fixed routes only (``ROUTES``), all GET (HEAD too): nothing changes anything, nothing reads a file
named by the request (the page's four files are read from the package once, at start). Bound to
loopback by default; then the Host header must name loopback too, so a web page elsewhere cannot
reach the camera through DNS rebinding. No CORS header: other sites' scripts cannot read the API.
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
from importlib import resources

from egodist.errors import EgodistError
from egodist.web.address import hostport, is_loopback
from egodist.web.publisher import WebPublisher

BOUNDARY = "egodistframe"
WRITE_TIMEOUT_S = 10.0  # a browser that takes no bytes for this long is let go
TICK_S = 1.0  # the run state's period
# State events to one client, at most (a second): each is the newest record. A person reads a table no
# faster, and at a camera's 30 fps each event costs the server's thread as much again (benchmarks/web.py).
MAX_STATE_HZ = 15.0
STATIC = {  # route -> (package file, content type): the page's every asset
    "/": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/app.css": ("app.css", "text/css; charset=utf-8"),
    "/favicon.svg": ("favicon.svg", "image/svg+xml"),
}
ROUTES = (*STATIC, "/api/state", "/api/run", "/api/stream", "/api/video.mjpg")
HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
}
PAGE_CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self'; connect-src 'self'; "
            "base-uri 'none'; form-action 'none'; frame-ancestors 'none'")


def view() -> dict:
    """What the page draws the bird's-eye view with, as the PNG plot does: Hall's zones and the group colours."""
    import math

    from egodist.output.birdseye import COLOURS
    from egodist.scene.proxemics import ZONES

    return {"zones": [[name, upper] for name, upper in ZONES if math.isfinite(upper)], "palette": list(COLOURS)}


class WebError(EgodistError):
    """--web cannot serve (bad address, port in use, aiohttp missing): a usage error, before any work."""


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on (host, port), or WebError naming the address and why. Done before any
    work, so a port in use costs nothing; the server takes the socket over later."""
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        raise WebError("--web needs aiohttp: pip install 'egodist[web]'") from None
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise WebError(f"--web {host}:{port}: unknown host ({exc.strerror})") from None
    family, kind, proto, _, addr = infos[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # a port in TIME_WAIT, not one in use
        sock.bind(addr)
        sock.listen(128)
    except OSError as exc:
        sock.close()
        import errno

        if exc.errno == errno.EADDRINUSE:
            raise WebError(f"--web {hostport(host, port)}: port {port} is already in use (another egodist "
                           f"--web?); give another, e.g. --web {hostport(host, port + 1)}") from None
        if exc.errno == errno.EACCES:
            raise WebError(f"--web {hostport(host, port)}: no permission to listen on port {port} "
                           "(ports below 1024 need root); give one above 1024") from None
        raise WebError(f"--web {hostport(host, port)}: cannot listen there ({exc.strerror})") from None
    sock.setblocking(False)
    return sock


class WebServer:
    """Serves ``publisher`` on the listening ``sock`` from a thread of its own (``start``/``close``)."""

    def __init__(self, publisher: WebPublisher, sock: socket.socket):
        self.publisher, self.sock = publisher, sock
        self.host, self.port = sock.getsockname()[:2]
        self.loopback = is_loopback(self.host)
        names = ("127.0.0.1", "localhost", "[::1]")
        self.allowed_hosts = {f"{h}:{self.port}" for h in names} | {hostport(self.host, self.port)} | \
            (set(names) if self.port == 80 else set())  # a browser leaves out port 80
        self.pages = {route: resources.files("egodist.web").joinpath("static", name).read_bytes()
                      for route, (name, _) in STATIC.items()}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._changed: dict[str, asyncio.Future] = {}  # "state", "video": one future per generation
        self._run_json = b"null"
        self._run_seq = 0
        self._state_cache: tuple[int, bytes] = (0, b"null")

    @property
    def url(self) -> str:
        """What to open: the host as bound, or this machine's name when bound to every interface."""
        host = socket.gethostname() if self.host in ("0.0.0.0", "::") else self.host
        return f"http://{hostport(host, self.port)}/"

    # -- life
    def start(self) -> None:
        self._thread = threading.Thread(target=self._serve, name="egodist-web", daemon=True)
        self._thread.start()
        self._ready.wait(10)
        if self._error is not None:
            raise WebError(f"--web {hostport(self.host, self.port)}: the server did not start ({self._error})")

    def close(self) -> None:
        """Tell the browsers the run ended, then stop (each stream ends within a second)."""
        loop = self._loop
        if loop is None or self._thread is None:
            self.sock.close()
            return
        with contextlib.suppress(RuntimeError, TimeoutError):  # the loop already gone, or slow to stop: a daemon
            asyncio.run_coroutine_threadsafe(self._stop(), loop).result(timeout=5)
        self._thread.join(timeout=5)

    def _serve(self) -> None:
        from aiohttp import web

        loop = self._loop = asyncio.new_event_loop()
        asyncio.set_event_loop(loop)
        self._changed = {"state": loop.create_future(), "video": loop.create_future()}
        app = web.Application(middlewares=[self._make_guard()])
        for route in STATIC:
            app.router.add_get(route, self._static)
        app.router.add_get("/api/state", self._state)
        app.router.add_get("/api/run", self._run)
        app.router.add_get("/api/stream", self._stream)
        app.router.add_get("/api/video.mjpg", self._video)
        self._runner = web.AppRunner(app, access_log=None, shutdown_timeout=1.0)
        try:
            loop.run_until_complete(self._runner.setup())
            loop.run_until_complete(web.SockSite(self._runner, self.sock).start())
            self._tick_once()
            self._ticker = loop.create_task(self._tick())
        except Exception as exc:  # noqa: BLE001 - said by start()
            self._error = exc
            self._ready.set()
            return
        self.publisher.on_change = self._wake_threadsafe
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            self.publisher.on_change = None
            loop.close()

    async def _stop(self) -> None:
        self._bump("all")  # the streams see publisher.ended and say "end"
        await asyncio.sleep(0.05)
        self._ticker.cancel()
        await self._runner.cleanup()
        assert self._loop is not None
        self._loop.call_soon(self._loop.stop)

    # -- wake-ups: one future per generation; every waiting client wakes and takes the newest
    def _wake_threadsafe(self, what: str) -> None:
        loop = self._loop
        if loop is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._bump, what)

    def _bump(self, what: str) -> None:
        """Wake every client waiting for ``what`` ("state", "video"; "all": both)."""
        loop = asyncio.get_running_loop()
        for kind in (("state", "video") if what == "all" else (what,)):
            fut, self._changed[kind] = self._changed[kind], loop.create_future()
            if not fut.done():
                fut.set_result(None)

    async def _changed_or(self, what: str, timeout: float) -> None:
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(asyncio.shield(self._changed[what]), timeout)

    def _tick_once(self) -> None:
        from egodist.output.writers import json_line

        self._run_json = json_line({**self.publisher.run_state(), "view": view()}).encode()
        self._run_seq += 1

    async def _tick(self) -> None:
        while True:
            await asyncio.sleep(TICK_S)
            self._tick_once()
            self._bump("state")  # the SSE clients send the run state

    def _state_json(self) -> tuple[int, bytes]:
        """The newest record as JSON, serialised once however many clients ask."""
        from egodist.output.writers import json_line

        seq, rec = self.publisher.latest()
        if seq != self._state_cache[0]:
            self._state_cache = (seq, b"null" if rec is None else json_line(rec).encode())
        return self._state_cache

    # -- handlers
    def _middleware_headers(self, resp) -> None:
        for k, v in HEADERS.items():
            resp.headers.setdefault(k, v)

    def _make_guard(self):
        from aiohttp import web

        @web.middleware
        async def guard(request, handler):
            if self.loopback and request.host not in self.allowed_hosts:
                # bound to loopback: a request naming another host came through DNS rebinding or a proxy
                return web.Response(status=403, text="this egodist web view answers only to its loopback address\n",
                                    headers=HEADERS)
            try:
                resp = await handler(request)
            except web.HTTPException as exc:  # 404, 405: plain, with the same headers
                return web.Response(status=exc.status, text=f"{exc.status} {exc.reason}\n", headers=HEADERS)
            if not resp.prepared:
                self._middleware_headers(resp)
            return resp

        return guard

    async def _static(self, request):
        from aiohttp import web

        route = request.match_info.route.resource.canonical
        headers = dict(HEADERS)
        if route == "/":
            headers["Content-Security-Policy"] = PAGE_CSP
        return web.Response(body=self.pages[route], headers={**headers, "Content-Type": STATIC[route][1]})

    async def _state(self, request):
        from aiohttp import web

        return web.Response(body=self._state_json()[1], content_type="application/json")

    async def _run(self, request):
        from aiohttp import web

        return web.Response(body=self._run_json, content_type="application/json")

    async def _write(self, resp, data: bytes) -> None:
        await asyncio.wait_for(resp.write(data), WRITE_TIMEOUT_S)

    async def _stream(self, request):
        """Server-Sent Events: ``state`` (the newest record, as /api/state; at most MAX_STATE_HZ a second),
        ``run`` (as /api/run, each second), ``end`` (the run is over). A client that is behind gets the
        newest, never a backlog."""
        from aiohttp import web

        resp = web.StreamResponse(headers={**HEADERS, "Content-Type": "text/event-stream",
                                           "X-Accel-Buffering": "no"})
        resp.force_close()  # the stream's end is the connection's
        await resp.prepare(request)
        self.publisher.viewers(stream=1)
        sent_state = sent_run = -1
        try:
            await self._write(resp, b"retry: 2000\n\n")
            while True:
                seq, body = self._state_json()
                if seq != sent_state and seq > 0:
                    await self._write(resp, b"event: state\ndata: " + body + b"\n\n")
                    sent_state = seq
                    await asyncio.sleep(1.0 / MAX_STATE_HZ)  # then the newest again, whatever came meanwhile
                if self._run_seq != sent_run:
                    await self._write(resp, b"event: run\ndata: " + self._run_json + b"\n\n")
                    sent_run = self._run_seq
                if self.publisher.ended:
                    await self._write(resp, b"event: end\ndata: {}\n\n")
                    break
                await self._changed_or("state", TICK_S)
        except (ConnectionError, TimeoutError):
            pass  # gone, or stuck
        finally:
            self.publisher.viewers(stream=-1)
        return resp

    async def _video(self, request):
        """MJPEG (multipart/x-mixed-replace, what an <img> plays): the newest annotated frame each time the
        client has taken the last one. Frames are drawn and encoded only while such a client is here."""
        from aiohttp import web

        resp = web.StreamResponse(headers={**HEADERS,
                                           "Content-Type": f"multipart/x-mixed-replace; boundary={BOUNDARY}"})
        resp.force_close()
        await resp.prepare(request)
        self.publisher.viewers(video=1)
        sent = -1
        try:
            while not self.publisher.ended:
                seq, jpeg = self.publisher.latest_jpeg()
                if jpeg is not None and seq != sent:
                    head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode()
                    await self._write(resp, head + jpeg + b"\r\n")
                    sent = seq
                await self._changed_or("video", TICK_S)
        except (ConnectionError, TimeoutError):
            pass
        finally:
            self.publisher.viewers(video=-1)
        return resp


def serve(publisher: WebPublisher, sock: socket.socket) -> WebServer:
    """Start serving ``publisher`` on ``sock`` (from :func:`bind`); ``close()`` the result at the end."""
    server = WebServer(publisher, sock)
    server.start()
    return server


__all__ = ["ROUTES", "WebError", "WebServer", "bind", "serve"]
