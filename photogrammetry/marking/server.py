"""The marking page's local web server: loopback only, every request carrying the session's random token.

Python's own ``http.server`` (threaded): a dozen JSON routes and three static files need no framework, and the
project adds no dependency a user must install to mark points; the page is plain JavaScript on a canvas (zoom,
pan, click and keys are a few hundred lines; a drawing library would not shorten them). The token (128 random
bits, ``secrets``) comes in the URL the command prints (``?token=``) and in the ``X-Token`` header of the page's
requests; a request without it gets 403 and nothing else. Errors the session raises (``InputError``: a pixel
outside the image, a path outside the project, an unknown id) come back as 400 with their one-line message.

Routes: ``GET /`` the page, ``/page.js``, ``/page.css``; ``GET /api/state``, ``/api/frame?camera=NAME`` (PNG),
``/api/review``; ``POST /api/refine`` {camera, u, v}, ``/api/predict`` {camera, marks}, ``/api/save`` {marks[,
path]}, ``/api/boxes`` {boxes} (box mode).
"""

from __future__ import annotations

import json
import logging
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlparse

from photogrammetry.errors import InputError
from photogrammetry.loopback import FORBIDDEN, LOOPBACK, authorised, new_token, send

log = logging.getLogger("stereotrack.mark")

MAX_BODY_BYTES = 4 * 1024 * 1024
_ASSETS = {"/": ("page.html", "text/html; charset=utf-8"), "/page.js": ("page.js", "text/javascript; charset=utf-8"),
           "/page.css": ("page.css", "text/css; charset=utf-8")}


def _asset(name: str) -> bytes:
    return resources.files("photogrammetry.marking").joinpath(name).read_bytes()


class MarkingServer:
    """Serve ``session`` (a ``MarkingSession`` or ``BoxSession``) on the loopback interface; ``url`` holds the token."""

    def __init__(self, session, port: int = 0, token: str | None = None):
        self.session = session
        self.token = token or new_token()
        self._lock = threading.Lock()
        handler = _handler(self)
        self.httpd = ThreadingHTTPServer((LOOPBACK, port), handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.url = f"http://{LOOPBACK}:{self.port}/?token={self.token}"
        self._thread: threading.Thread | None = None

    def start(self) -> MarkingServer:
        """Serve in a background thread (tests, notebooks); ``stop`` ends it."""
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self._thread.start()
        return self

    def serve_forever(self) -> None:
        self.httpd.serve_forever()

    def stop(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    def authorised(self, query_token: str | None, header_token: str | None) -> bool:
        return authorised(self.token, query_token, header_token)

    def get(self, path: str, query: dict) -> tuple[bytes, str]:
        if path in _ASSETS:
            name, kind = _ASSETS[path]
            return _asset(name).replace(b"__TOKEN__", self.token.encode()), kind
        if path == "/api/state":
            return _json(self.session.state())
        if path == "/api/frame":
            return self.session.view((query.get("camera") or [""])[0]).png, "image/png"
        return _json(self.session.review())  # /api/review

    def post(self, path: str, body: dict) -> tuple[bytes, str]:
        s = self.session
        verb = {"/api/refine": "refine", "/api/predict": "predict", "/api/save": "save", "/api/boxes": "save_boxes"}
        if not hasattr(s, verb[path]):
            raise InputError(f"{path} is not part of this page's mode")
        with self._lock:
            if path == "/api/refine":
                return _json(s.refine(str(body["camera"]), float(body["u"]), float(body["v"])))
            if path == "/api/predict":
                return _json(s.predict(str(body["camera"]), list(body.get("marks", []))))
            if path == "/api/save":
                written = s.save(list(body.get("marks", [])), body.get("path"))
                return _json({"written": str(written), "marks": len(body.get("marks", []))})
            written = s.save_boxes(list(body.get("boxes", [])))  # /api/boxes
            return _json({"written": str(written), "boxes": len(body.get("boxes", []))})


GET_ROUTES = frozenset(_ASSETS) | {"/api/state", "/api/frame", "/api/review"}
POST_ROUTES = frozenset({"/api/refine", "/api/predict", "/api/save", "/api/boxes"})


def _json(data) -> tuple[bytes, str]:
    return json.dumps(data).encode("utf-8"), "application/json"


def _handler(server: MarkingServer):
    class Handler(BaseHTTPRequestHandler):
        server_version = "stereotrack-mark"

        def log_message(self, fmt, *args):  # the command's log, not stderr per request
            log.debug("%s %s", self.address_string(), fmt % args)

        def _route(self, method: str) -> None:
            url = urlparse(self.path)
            query = parse_qs(url.query)
            if not server.authorised((query.get("token") or [None])[0], self.headers.get("X-Token")):
                return send(self, HTTPStatus.FORBIDDEN, FORBIDDEN, "text/plain")
            if url.path not in (GET_ROUTES if method == "GET" else POST_ROUTES):
                return send(self, HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
            try:
                if method == "GET":
                    body, kind = server.get(url.path, query)
                else:
                    length = int(self.headers.get("Content-Length") or 0)
                    if length > MAX_BODY_BYTES:
                        raise InputError(f"request of {length} bytes: too large")
                    data = json.loads(self.rfile.read(length) or b"{}")
                    if not isinstance(data, dict):
                        raise InputError("the request body must be a JSON object")
                    body, kind = server.post(url.path, data)
            except KeyError as exc:
                return send(self, HTTPStatus.BAD_REQUEST, _json({"error": f"missing field {exc}"})[0],
                            "application/json")
            except (InputError, ValueError, TypeError) as exc:
                return send(self, HTTPStatus.BAD_REQUEST, _json({"error": str(exc)})[0], "application/json")
            return send(self, HTTPStatus.OK, body, kind)

        def do_GET(self):  # noqa: N802 (http.server's names)
            self._route("GET")

        def do_POST(self):  # noqa: N802
            self._route("POST")

    return Handler
