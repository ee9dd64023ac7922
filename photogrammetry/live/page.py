"""The live page's local web server: a plan view of the site with each person's recent trajectory, updated as the
estimator publishes epochs; loopback only, every request carrying the run's random token.

Python's own ``http.server`` (threaded), as the marking page: three static files, two JSON routes and one stream
need no framework. The token (128 random bits, ``secrets``) comes in the URL the command prints (``?token=``);
requests carry it in the query or the ``X-Token`` header, and one without it gets 403 and nothing else.

Updates travel as Server-Sent Events (``GET /api/events``, ``text/event-stream``) rather than a WebSocket: they
go one way only, server to page; the browser's ``EventSource`` reconnects by itself and sends the last event id it
saw (``Last-Event-ID``), which is all a replay needs; and the standard library has no WebSocket server, so SSE
adds no dependency. Each update is one event, ``id: <seq>`` then ``data: <json>``; a comment line every
``keepalive_s`` keeps proxies and the browser from timing the stream out, and ``retry: 1000`` asks the browser to
reconnect after one second. Every stream opens with an ``event: hello`` naming this server's stream (a random id)
and its latest seq, so a page reconnecting to a restarted server (same port and token) can tell and start over.

Replay: the server keeps the last ``history`` updates in a ring. A connection that names a seq (``Last-Event-ID``
header, which EventSource sends on its reconnects, else ``?last=N``) first receives the ring's updates after it;
``?last=0`` asks for the whole ring (the page does, to draw the trails of a run it opens late); one naming no seq
starts with the next update. A seq beyond this server's latest comes from another stream: it gets the whole ring.

Publishing never blocks the producer: ``publish`` serialises the update once and appends it to each client's
queue under a lock; each client's own thread writes its queue to the socket. A client whose queue grows past
``history // 2`` updates (its socket is full: a stalled tab, a slow link) is dropped, its socket shut down so a
blocked write ends; it reconnects with ``Last-Event-ID`` and the ring, still holding what it missed, replays it.
(Dropping at half the ring rather than at the ring's length is what leaves the replay complete.)

Routes: ``GET /`` the page, ``/live.js``, ``/live.css``, ``/api/scene`` (the scene dict), ``/api/events`` (the
stream), ``/api/overlay?camera=NAME`` (the camera's latest overlay JPEG; 404 before the first).
"""

from __future__ import annotations

import collections
import json
import logging
import math
import secrets
import select
import socket
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlparse

from photogrammetry.loopback import FORBIDDEN, LOOPBACK, authorised, new_token, send

log = logging.getLogger("stereotrack.live")

RETRY_MS = 1000  # the browser's reconnection delay (the stream's ``retry:`` field)
POLL_S = 0.5  # how often an idle stream's thread looks whether its client went away
_ASSETS = {"/": ("live.html", "text/html; charset=utf-8"), "/live.js": ("live.js", "text/javascript; charset=utf-8"),
           "/live.css": ("live.css", "text/css; charset=utf-8")}


def _asset(name: str) -> bytes:
    return resources.files("photogrammetry.live").joinpath(name).read_bytes()


def _plain(value):
    """``value`` with non-finite floats as None (JSON has no NaN) and numpy scalars / arrays as Python values."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):  # numpy scalar or array
        return _plain(value.tolist())
    return value


def _dumps(data) -> bytes:
    try:
        return json.dumps(data, allow_nan=False, separators=(",", ":")).encode("utf-8")
    except (TypeError, ValueError):  # a NaN, an infinity or a numpy value somewhere: the slower, careful path
        return json.dumps(_plain(data), allow_nan=False, separators=(",", ":")).encode("utf-8")


class _Client:
    """One connected event stream: its queue of encoded events, filled by ``publish`` and written by its thread."""

    def __init__(self, sock: socket.socket, lock: threading.Lock):
        self.sock = sock
        self.queue: collections.deque[bytes] = collections.deque()
        self.cond = threading.Condition(lock)
        self.dropped = False

    def drop(self) -> None:
        """End the stream (called with the lock held): the thread leaves its loop, a blocked write fails."""
        self.dropped = True
        self.queue.clear()
        self.cond.notify()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:  # already closed
            pass


class LivePage:
    """Serve the live page of ``scene`` on the loopback interface; ``publish`` each epoch's update; ``url`` holds
    the token. ``history``: updates kept for replay (and the drop threshold's double)."""

    def __init__(self, scene: dict, *, port: int = 0, token: str | None = None, history: int = 2000,
                 keepalive_s: float = 10.0):
        if history < 2:
            raise ValueError(f"history={history}: the replay ring needs at least 2 updates")
        self.scene_json = _dumps(scene)
        self.token = token or new_token()
        self.history = int(history)
        self.keepalive_s = float(keepalive_s)
        self.stream_id = secrets.token_hex(8)
        self._lock = threading.Lock()
        self._ring: collections.deque[tuple[int, bytes]] = collections.deque(maxlen=self.history)
        self._clients: set[_Client] = set()
        self._overlays: dict[str, bytes] = {}
        self._seq = 0
        self._closed = False
        self.dropped = 0  # clients dropped for falling behind (a counter for the command's status)
        self.httpd = ThreadingHTTPServer((LOOPBACK, port), _handler(self))
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.url = f"http://{LOOPBACK}:{self.port}/?token={self.token}"
        self._thread: threading.Thread | None = None

    # ---- the producer's side ------------------------------------------------------------------------------------
    def start(self) -> LivePage:
        """Serve in a daemon thread; ``stop`` ends it."""
        self._thread = threading.Thread(target=self.httpd.serve_forever, args=(0.1,), name="live-page", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """End every stream and the server."""
        with self._lock:
            self._closed = True
            for client in self._clients:
                client.drop()
        if self._thread is not None:  # shutdown() waits for serve_forever: only when it runs
            self.httpd.shutdown()
            self._thread = None
        self.httpd.server_close()

    def publish(self, update: dict) -> int:
        """Give ``update`` the next seq (set in the dict and returned) and queue it for every client; never blocks
        on a client. A client more than ``history // 2`` updates behind is dropped (it reconnects and replays)."""
        with self._lock:
            self._seq += 1
            seq = update["seq"] = self._seq
            event = b"id: %d\ndata: %s\n\n" % (seq, _dumps(update))
            self._ring.append((seq, event))
            for client in self._clients:
                if client.dropped:
                    continue
                client.queue.append(event)
                if len(client.queue) > self.history // 2:
                    log.info("live page: a client %d updates behind dropped (it reconnects)", len(client.queue))
                    self.dropped += 1
                    client.drop()
                else:
                    client.cond.notify()
        return seq

    def set_overlay(self, camera: str, jpeg: bytes) -> None:
        """The latest overlay image of ``camera`` (JPEG bytes), served at ``/api/overlay?camera=``."""
        with self._lock:
            self._overlays[str(camera)] = bytes(jpeg)

    def drop_clients(self) -> int:
        """Close every event stream now (the pages reconnect and replay what they missed); the number closed."""
        with self._lock:
            live = [c for c in self._clients if not c.dropped]
            for client in live:
                client.drop()
        return len(live)

    @property
    def clients(self) -> int:
        """Connected event streams."""
        with self._lock:
            return sum(not c.dropped for c in self._clients)

    @property
    def seq(self) -> int:
        """The latest published seq (0 before the first)."""
        return self._seq

    # ---- the server's side --------------------------------------------------------------------------------------
    def authorised(self, query_token: str | None, header_token: str | None) -> bool:
        return authorised(self.token, query_token, header_token)

    def overlay(self, camera: str) -> bytes | None:
        with self._lock:
            return self._overlays.get(camera)

    def connect(self, sock: socket.socket, last: int | None) -> tuple[_Client | None, bytes]:
        """Register a stream and return it with its opening (``retry``, hello, the replay); None once stopped."""
        with self._lock:
            if self._closed:
                return None, b""
            hello = _dumps({"stream": self.stream_id, "seq": self._seq, "history": self.history})
            opening = [b"retry: %d\n\n" % RETRY_MS, b"event: hello\ndata: %s\n\n" % hello]
            if last is not None:
                after = -1 if last > self._seq else last  # a seq from another stream: replay the whole ring
                opening += [event for seq, event in self._ring if seq > after]
            client = _Client(sock, self._lock)
            self._clients.add(client)
        return client, b"".join(opening)

    def stream(self, client: _Client, opening: bytes, write) -> None:
        """Write ``client``'s events until it goes away, is dropped or the server stops (the client's thread)."""
        try:
            write(opening)
            last_write = time.monotonic()
            while True:
                with client.cond:
                    if not client.queue and not client.dropped:
                        client.cond.wait(min(POLL_S, self.keepalive_s))
                    if client.dropped:
                        return
                    chunk = b"".join(client.queue)
                    client.queue.clear()
                if chunk:
                    write(chunk)
                    last_write = time.monotonic()
                elif time.monotonic() - last_write >= self.keepalive_s:
                    write(b": keep-alive\n\n")
                    last_write = time.monotonic()
                elif _peer_closed(client.sock):
                    return
        except OSError:  # the client went away mid-write, or was dropped while its socket was full
            return
        finally:
            with self._lock:
                self._clients.discard(client)


def _peer_closed(sock: socket.socket) -> bool:
    """Whether the other end closed an idle stream's socket (readable, and reading would give end of file)."""
    try:
        readable, _, _ = select.select([sock], [], [], 0)
        return bool(readable) and sock.recv(1, socket.MSG_PEEK) == b""
    except (OSError, ValueError):
        return True


def _last_seq(header: str | None, query: dict) -> int | None:
    """The seq a connection resumes after: the ``Last-Event-ID`` header (EventSource's reconnects), else ``last=``."""
    for given in (header, (query.get("last") or [None])[0]):
        if given is not None and given.strip():
            try:
                return max(0, int(given.strip()))
            except ValueError:
                continue
    return None


def _handler(page: LivePage):
    class Handler(BaseHTTPRequestHandler):
        server_version = "stereotrack-live"

        def log_message(self, fmt, *args):  # the command's log, not stderr per request
            log.debug("%s %s", self.address_string(), fmt % args)

        def do_GET(self):  # noqa: N802 (http.server's names)
            url = urlparse(self.path)
            query = parse_qs(url.query)
            if not page.authorised((query.get("token") or [None])[0], self.headers.get("X-Token")):
                return send(self, HTTPStatus.FORBIDDEN, FORBIDDEN, "text/plain")
            if url.path in _ASSETS:
                name, kind = _ASSETS[url.path]
                return send(self, HTTPStatus.OK, _asset(name).replace(b"__TOKEN__", page.token.encode()), kind)
            if url.path == "/api/scene":
                return send(self, HTTPStatus.OK, page.scene_json, "application/json")
            if url.path == "/api/overlay":
                jpeg = page.overlay((query.get("camera") or [""])[0])
                if jpeg is None:
                    return send(self, HTTPStatus.NOT_FOUND, b"no overlay of this camera yet\n", "text/plain")
                return send(self, HTTPStatus.OK, jpeg, "image/jpeg")
            if url.path == "/api/events":
                return self._events(_last_seq(self.headers.get("Last-Event-ID"), query))
            return send(self, HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")

        def _events(self, last: int | None) -> None:
            client, opening = page.connect(self.connection, last)
            if client is None:
                return send(self, HTTPStatus.SERVICE_UNAVAILABLE, b"the live run has stopped\n", "text/plain")
            try:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", "text/event-stream; charset=utf-8")
                self.send_header("Cache-Control", "no-store")
                self.send_header("X-Accel-Buffering", "no")
                self.end_headers()
            except OSError:
                with page._lock:
                    page._clients.discard(client)
                return
            self.close_connection = True
            page.stream(client, opening, self.wfile.write)

    return Handler
