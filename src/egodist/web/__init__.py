"""The live web view (``--web [HOST:]PORT`` on ``egodist run`` and ``egodist ros``; docs/web.md).

Three parts, one job each:

- :mod:`egodist.web.publisher`: the hand-over from the pipeline. The run's sink gives it each frame's
  record (and a way to draw the annotated frame); it keeps the newest only and never makes the
  pipeline wait. It computes nothing of the record: what the page shows is what the log says.
- :mod:`egodist.web.server`: the HTTP server (aiohttp, on its own thread and event loop): the page,
  ``/api/state``, ``/api/run``, the Server-Sent Events stream and the MJPEG video, fixed routes only.
- ``egodist/web/static/``: the page itself (HTML, CSS, JavaScript), package data: no CDN.

Only the command line imports this package (tests/test_layout.py).
"""
