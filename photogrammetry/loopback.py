"""What the local pages share (``stereotrack mark``, ``stereotrack live``): the loopback interface, the URL's
random token and how a request proves it, and a plain HTTP response."""

from __future__ import annotations

import hmac
import secrets
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler

LOOPBACK = "127.0.0.1"
FORBIDDEN = b"forbidden: this page needs the URL's token\n"


def new_token() -> str:
    """128 random bits, URL-safe: the token a page's URL carries (``?token=``)."""
    return secrets.token_urlsafe(16)


def authorised(token: str, query_token: str | None, header_token: str | None) -> bool:
    """Whether a request carries ``token`` (the ``X-Token`` header, else the ``token`` query), in constant time."""
    given = header_token or query_token or ""
    return hmac.compare_digest(given.encode(), token.encode())


def send(handler: BaseHTTPRequestHandler, status: HTTPStatus, body: bytes, kind: str) -> None:
    """One whole response: ``body`` of content type ``kind``, its length, never cached."""
    handler.send_response(status)
    handler.send_header("Content-Type", kind)
    handler.send_header("Content-Length", str(len(body)))
    handler.send_header("Cache-Control", "no-store")
    handler.end_headers()
    handler.wfile.write(body)
