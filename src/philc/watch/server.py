"""The ``philc watch`` server: Bokeh's server (Tornado) with the pages and ``GET /api/summary``.

Security: it binds 127.0.0.1 unless told otherwise; the only routes are the page (``/``, with
``?point=KEY`` for a sweep's point, KEY checked against ``sweep.json`` and its directory kept
inside the sweep's), ``/api/summary`` and Bokeh's own static files from its wheel; every route
is read-only (other methods get 405) and errors are one line of JSON, never a traceback.
"""

from __future__ import annotations

import errno
import html
import json
import logging
import math
import socket
import threading
import time
from pathlib import Path
from typing import Any

from ..errors import InvalidArgumentError, PhilcError
from .feed import NotWatchableError, RunFeed, SweepFeed, open_feed

__all__ = ["WatchServer", "WatchError", "free_port"]


class WatchError(PhilcError, RuntimeError):
    """The server cannot start (port in use, missing extra)."""


def free_port(host: str = "127.0.0.1") -> int:
    """A port the OS says is free on ``host`` now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _clean(x: Any) -> Any:
    """JSON-safe: non-finite floats become null, arrays lists."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if hasattr(x, "tolist"):
        return _clean(x.tolist())
    return x


class WatchServer:
    """Serve the live view of ``path`` (a run or a sweep directory).

    Parameters
    ----------
    path : str or Path
    port : int
        0 picks a free port.
    host : str
        The address to bind; 127.0.0.1 (the default) serves this machine only.
    wait_for : float
        Seconds to wait for ``path`` to become a run or sweep (``--watch`` starts the view
        before the run has written its first file).
    """

    def __init__(
        self, path: str | Path, port: int = 5006, host: str = "127.0.0.1", wait_for: float = 0.0
    ) -> None:
        try:
            from bokeh.application import Application
            from bokeh.application.handlers.function import FunctionHandler
            from bokeh.server.server import Server
        except ImportError:
            raise WatchError("philc watch needs Bokeh: pip install 'philc[watch]'") from None
        self.path = Path(path)
        self.feed = self._open(wait_for)
        self.host = host
        self.port = free_port(host) if port == 0 else int(port)
        self._points: dict[str, RunFeed] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        logging.getLogger("bokeh").setLevel(logging.WARNING)
        logging.getLogger("tornado").setLevel(logging.ERROR)
        origins = [f"{h}:{self.port}" for h in {host, "127.0.0.1", "localhost"}]
        try:
            self.server = Server(
                {"/": Application(FunctionHandler(self._page))},
                address=host,
                port=self.port,
                allow_websocket_origin=origins,
                extra_patterns=[(r"/api/summary", _summary_handler(), {"watch": self})],
                num_procs=1,
            )
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise WatchError(
                    f"port {self.port} on {host} is in use; choose another with --port"
                ) from None
            raise WatchError(f"cannot serve on {host}:{self.port}: {exc.strerror}") from None
        self._poller = threading.Thread(target=self._poll, name="philc-watch-poll", daemon=True)

    def _open(self, wait_for: float) -> RunFeed | SweepFeed:
        end = time.monotonic() + wait_for
        while True:
            try:
                return open_feed(self.path)
            except NotWatchableError:
                if time.monotonic() >= end:
                    raise
                time.sleep(0.2)

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}/"

    def point_feed(self, key: str) -> RunFeed:
        """The run feed of a sweep's point (opened on first use)."""
        if not isinstance(self.feed, SweepFeed):
            raise InvalidArgumentError("`point` is only for a sweep directory")
        with self._lock:
            if key not in self._points:
                self._points[key] = RunFeed(self.feed.point_dir(key))
            return self._points[key]

    def feed_for(self, point: str | None) -> RunFeed | SweepFeed:
        return self.feed if point is None else self.point_feed(point)

    def _poll(self) -> None:
        from .pages import REFRESH_MS

        every = REFRESH_MS / 1000 if isinstance(self.feed, RunFeed) else 1.0
        while not self._stop.wait(every):
            for feed in [self.feed, *list(self._points.values())]:
                try:
                    feed.poll()
                except (PhilcError, OSError):
                    pass  # a directory being written: read again next time

    def _page(self, doc) -> None:  # noqa: ANN001 - a bokeh Document
        from bokeh.models import Div

        from .pages import run_page, sweep_page

        args = doc.session_context.request.arguments if doc.session_context else {}
        point = args.get("point", [None])[0]
        point = point.decode() if isinstance(point, bytes) else point
        try:
            feed = self.feed_for(point)
        except PhilcError as exc:
            doc.add_root(Div(text=f"<b>philc watch</b>: {html.escape(str(exc))}", name="error"))
            return
        if isinstance(feed, RunFeed):
            run_page(feed, doc)
        else:
            sweep_page(feed, doc)

    def start(self) -> None:
        """Start serving (returns; the Tornado loop runs in :meth:`run_forever`)."""
        self.server.start()
        self._poller.start()

    def run_forever(self) -> None:
        """Serve until interrupted."""
        self.start()
        try:
            self.server.io_loop.start()
        finally:
            self.stop()

    def stop(self) -> None:
        self._stop.set()
        try:
            self.server.stop()
        except Exception:  # noqa: BLE001 - stopping twice
            pass


def _summary_handler():  # noqa: ANN202 - a tornado RequestHandler class
    from tornado.web import RequestHandler

    class SummaryHandler(RequestHandler):
        """``GET /api/summary[?point=KEY]``: the live summary as JSON."""

        def initialize(self, watch: WatchServer) -> None:
            self.watch = watch

        def get(self) -> None:
            self.set_header("Content-Type", "application/json")
            self.set_header("Cache-Control", "no-store")
            try:
                feed = self.watch.feed_for(self.get_argument("point", None))
                body = feed.summary()
            except PhilcError as exc:
                self.set_status(404)
                body = {"error": str(exc)}
            except Exception:  # noqa: BLE001 - no traceback leaves the server
                self.set_status(500)
                body = {"error": "internal error reading the directory"}
            self.finish(json.dumps(_clean(body)))

        def write_error(self, status_code: int, **kwargs: Any) -> None:
            self.set_header("Content-Type", "application/json")
            self.finish(json.dumps({"error": self._reason}))

    return SummaryHandler
