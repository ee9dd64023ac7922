"""A loopback MJPEG-over-HTTP camera for the live-stream tests, with a scripted outage.

``MjpegServer`` serves ``http://127.0.0.1:PORT/stream.mjpg`` as ``multipart/x-mixed-replace`` JPEG frames at
``fps``, as IP cameras do. Frame ``k`` is due at ``t0 + k / fps`` (``t0``: time.monotonic() of the first request)
and carries ``k`` drawn into its top-left corner as 12 black/white 16x16 px blocks (``decode_index`` reads it back),
so a client can tell exactly which frame it got. With ``drop_after=N`` the server closes the connection right after
frame N and answers every request with 503 for ``outage_s`` seconds; the next connection starts with the frame due
at that moment, so the frames due during the outage are lost, as in a real outage. With ``resize_at=K`` frames from
K on are twice as large (a camera whose resolution changes). With ``frames`` (a sequence of BGR images) frame ``k`` is
``frames[k % len(frames)]`` instead of the pattern: a recorded video played as a live camera, looping.

What OpenCV's FFmpeg backend (its ``mpjpeg`` demuxer) needs, found by trying variants: each part must start with a
``--BOUNDARY`` line and carry a ``Content-Type`` header (without it the capture opens but every read fails with
"Expected boundary '--' not found"); a ``Content-Length`` is optional, but without it a frame is handed over only
when the next part's boundary arrives (one frame of latency). FFmpeg finds the demuxer from the response's content
type or by probing the body (which starts with ``--``); the ``boundary=`` parameter is not checked (its
``strict_mime_boundary`` is off by default), but we send it right. The probe reads 2 KB, so a first frame smaller
than that is held back until the next one arrives (the reader under test copes with that).
"""

from __future__ import annotations

import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np

BOUNDARY = "stereotrackframe"
BITS = 12  # the index pattern: 12 blocks of BLOCK x BLOCK px in a 4 x 3 grid, most significant bit first
BLOCK = 16
GRID_COLS = 4


def draw_index(index: int, width: int = 160, height: int = 120) -> np.ndarray:
    """A (height, width, 3) uint8 BGR frame showing ``index`` (0..4095) as the block pattern on grey."""
    image = np.full((height, width, 3), 96, np.uint8)
    image[:, :, 2] = (index * 7) % 256  # a colour that changes, so that frames differ beyond the pattern
    for bit in range(BITS):
        row, col = divmod(bit, GRID_COLS)
        image[row * BLOCK:(row + 1) * BLOCK, col * BLOCK:(col + 1) * BLOCK] = 255 * ((index >> (BITS - 1 - bit)) & 1)
    return image


def decode_index(image: np.ndarray) -> int:
    """The index drawn by ``draw_index``, from the centre 8x8 px of each block (survives JPEG)."""
    index = 0
    for bit in range(BITS):
        row, col = divmod(bit, GRID_COLS)
        y, x = row * BLOCK + BLOCK // 2, col * BLOCK + BLOCK // 2
        index = (index << 1) | int(image[y - 4:y + 4, x - 4:x + 4].mean() > 127)
    return index


class MjpegServer:
    """``with MjpegServer(fps=10) as cam: cam.url`` (see the module docstring); ``sent``: (index, time.monotonic())."""

    def __init__(self, fps: float = 10.0, size: tuple[int, int] = (160, 120), *, drop_after: int | None = None,
                 outage_s: float = 0.0, resize_at: int | None = None, frames=None):
        self.fps, self.size, self.resize_at, self.frames = float(fps), size, resize_at, frames
        self.drop_after, self.outage_s = drop_after, outage_s
        self.sent: list[tuple[int, float]] = []
        self.refused = 0  # requests answered 503 in the outage
        self._t0: float | None = None
        self._outage_until = 0.0
        self._next = 0  # the next frame to send, at least
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._handlers: list[threading.Thread] = []
        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), self._handler_class())
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True, name="mjpeg-server")

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._httpd.server_address[1]}/stream.mjpg"

    @property
    def skipped(self) -> list[int]:
        """Frame indices never sent between the first and the last frame sent (those lost in the outage)."""
        indices = sorted({k for k, _ in self.sent})
        return sorted(set(range(indices[0], indices[-1] + 1)) - set(indices)) if indices else []

    def __enter__(self) -> MjpegServer:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop serving and wait for the connections' threads (none may be left in OpenCV code at exit)."""
        self._stop.set()
        self._httpd.shutdown()
        self._httpd.server_close()
        for thread in [self._thread, *self._handlers]:
            thread.join(5.0)

    def _first_frame(self) -> int | None:
        """The frame a new connection starts with, or None in the outage (then the request gets 503)."""
        with self._lock:
            now = time.monotonic()
            if now < self._outage_until:
                self.refused += 1
                return None
            if self._t0 is None:
                self._t0 = now
            return max(self._next, int((now - self._t0) * self.fps))

    def _stream(self, k: int, write) -> None:
        while not self._stop.is_set():
            delay = self._t0 + k / self.fps - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            width, height = self.size
            if self.resize_at is not None and k >= self.resize_at:
                width, height = 2 * width, 2 * height
            image = draw_index(k, width, height) if self.frames is None else self.frames[k % len(self.frames)]
            ok, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
            part = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode()
            write(part + jpeg.tobytes() + b"\r\n")
            with self._lock:
                self.sent.append((k, time.monotonic()))
                self._next = k + 1
                if k == self.drop_after:
                    self._outage_until = time.monotonic() + self.outage_s
                    self.drop_after = None
                    return  # the handler returns: the connection closes mid-stream
            k += 1

    def _handler_class(self):
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):
                server._handlers.append(threading.current_thread())
                if self.path.split("?")[0] != "/stream.mjpg":
                    self.send_error(404)
                    return
                first = server._first_frame()
                if first is None:
                    self.send_error(503, "camera offline")
                    return
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.send_header("Connection", "close")
                self.end_headers()
                try:
                    server._stream(first, self._write)
                except (BrokenPipeError, ConnectionResetError):
                    pass  # the client went away

            def _write(self, data: bytes) -> None:
                self.wfile.write(data)
                self.wfile.flush()

            def log_message(self, *args):  # keep the test output quiet
                pass

        return Handler
