"""Camera stream readers for the live mode: one daemon thread per camera, every frame through one queue.

Threads, because OpenCV releases the GIL while it waits on the network and decodes: N threads keep N cameras flowing
while the consumer (tracking) runs, and no frame is copied between processes. Readers put ``StreamFrame`` items on
one unbounded queue in arrival order, and a ``StreamEnd`` when a stream ends; no frame is dropped and nothing polls.

Two clocks. *Stream time* ``t_s`` (s) places a frame in its camera's stream: for a file ``index / fps``, for a URL
its arrival in seconds since ``start()`` on ``time.monotonic()``, one origin for every URL so that their times are
one clock, since MJPEG over HTTP carries no timestamps (FFmpeg's ``mpjpeg`` demuxer makes up 25 fps): arrival is
the only clock there is. ``arrived_s`` is
``time.monotonic()`` when a frame became available. Files play in real time from ``start()`` (frame i due at start
+ i/fps; the reader decodes ahead and sleeps until then), in step as cameras would; ``realtime=False``: no waiting.

A URL whose read fails (connection dropped, or ``min(give_up_s, 10 s)`` without data) is reopened every
``reconnect_wait_s`` until a frame comes or ``give_up_s`` passes without one. The frames lost are counted from the
gap's duration and the frame rate, and the indices after it continue at the expected position. The first frames
after a reconnect come back to back (OpenCV buffered them while reopening): the first one whose read had to wait
dates the gap, those before it are dated back a frame time each.
"""

from __future__ import annotations

import logging
import os
import queue
import re
import statistics
import threading
import time
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.errors import InputError

log = logging.getLogger("stereotrack.live")

MAX_IO_TIMEOUT_S = 10.0  # longest an OpenCV open or read of a URL may block (OpenCV's default: 30 s)
MIN_INTERVALS = 4  # inter-arrival intervals before the measured rate of a URL counts
MAX_BURST = 50  # most frames held after a reconnect while OpenCV hands over what it buffered
STOP_POLL_S = 0.2  # longest wait (s) for a frame between two looks at items()' stop request


@dataclass(frozen=True)
class StreamFrame:
    """A decoded frame: ``index`` 0-based counting frames lost in gaps, ``t_s`` stream time (s), ``image`` (H, W, 3)
    uint8 BGR, ``arrived_s`` time.monotonic() (s) when it became available."""
    camera: str
    index: int
    t_s: float
    image: np.ndarray = field(repr=False)
    arrived_s: float


@dataclass(frozen=True)
class StreamGap:
    """A dropped connection: ``lost_frames`` (>= 0) were due between ``start_s`` and ``end_s``, the stream times (s)
    of the last frame before (index ``after_index``) and of the first frame after."""
    camera: str
    after_index: int
    lost_frames: int
    start_s: float
    end_s: float


@dataclass(frozen=True)
class StreamEnd:
    """Queued once per camera when its stream ends: ``reason`` "end of file", "stopped" or a one-line error."""
    camera: str
    reason: str
    frames: int
    error: bool


def redact(url: str) -> str:  # for messages: rtsp://user:pass@host -> rtsp://user:***@host
    return re.sub(r"(://[^:/@]+):[^@/]*@", r"\1:***@", url)


@dataclass
class _Camera:  # a reader's state: written by its thread, read by summary() under the set's lock
    name: str
    source: str
    url: bool
    cap: cv2.VideoCapture | None = None
    first: np.ndarray | None = None  # a file's first frame, read by start() to prove that the file decodes
    fps: float | None = None  # frames/s
    fps_source: str = "unknown"
    cap_fps: float = 0.0  # what CAP_PROP_FPS says
    size: tuple[int, int] | None = None  # (width, height) px
    frames: int = 0  # delivered
    ended: StreamEnd | None = None
    intervals: deque = field(default_factory=lambda: deque(maxlen=200))  # a URL's inter-arrival times (s)


class StreamSet:
    """Read ``sources`` (camera name -> video file or URL) concurrently (see the module docstring). ``fps``: frame
    rate (frames/s) per camera, over what the stream says; ``reconnect_wait_s``: pause (s) between attempts to reopen
    a URL; ``give_up_s``: a URL that delivers no frame for this long (s) ends with an error."""

    def __init__(self, sources: Mapping[str, str | os.PathLike], *, realtime: bool = True,
                 fps: Mapping[str, float] | None = None, reconnect_wait_s: float = 0.25, give_up_s: float = 30.0):
        self.realtime, self.reconnect_wait_s, self.give_up_s = realtime, reconnect_wait_s, give_up_s
        fps = fps or {}
        if any(not rate > 0 for rate in fps.values()):
            raise InputError(f"fps must be > 0 frames/s, got {dict(fps)}")
        self._cams = {name: _Camera(name, str(src), "://" in str(src), fps=float(fps[name]) if name in fps else None,
                                    fps_source="given" if name in fps else "unknown") for name, src in sources.items()}
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._gaps: list[StreamGap] = []
        self._t0: float | None = None  # time.monotonic() of start(): files' frame 0 is due then
        self._threads: list[threading.Thread] = []
        self._pending = set(self._cams)  # cameras whose StreamEnd items() has not yielded yet

    @property
    def gaps(self) -> list[StreamGap]:
        """All gaps so far, oldest first (a copy)."""
        with self._lock:
            return list(self._gaps)

    def start(self) -> StreamSet:
        """Open every file (``InputError`` naming one that does not open or decode) and start all readers."""
        if self._t0 is not None:
            raise RuntimeError("StreamSet.start() called twice")
        try:
            for cam in (c for c in self._cams.values() if not c.url):
                self._open_file(cam)
        except InputError:
            for cam in (c for c in self._cams.values() if c.cap is not None):
                cam.cap.release()
            raise
        self._t0 = time.monotonic()
        self._threads = [threading.Thread(target=self._read_url if c.url else self._read_file, args=(c,), daemon=True,
                                          name=f"stream-{c.name}") for c in self._cams.values()]
        for thread in self._threads:
            thread.start()
        return self

    def items(self, timeout_s: float | None = None,
              stop_when: threading.Event | None = None) -> Iterator[StreamFrame | StreamEnd]:
        """Frames and ends of all cameras in arrival order until every camera has ended (``stop()`` ends them all);
        ``timeout_s``: the longest wait (s) for the next item, past it ``TimeoutError`` (None: no limit);
        ``stop_when``: once it is set, ``stop()`` (checked every ``STOP_POLL_S`` while waiting), and the frames
        already read still come, then the ends."""
        while self._pending:
            item = self._next(timeout_s, stop_when)
            if isinstance(item, StreamEnd):
                self._pending.discard(item.camera)
            yield item

    def _next(self, timeout_s: float | None, stop_when: threading.Event | None) -> StreamFrame | StreamEnd:
        """The next queued item, as ``items`` waits for it: in slices of ``STOP_POLL_S`` while ``stop_when`` is
        given, calling ``stop()`` once it is set."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if stop_when is not None and stop_when.is_set() and not self._stop.is_set():
                self.stop()
            left = None if deadline is None else max(deadline - time.monotonic(), 0.0)
            wait = left if stop_when is None else STOP_POLL_S if left is None else min(STOP_POLL_S, left)
            try:
                return self._queue.get(timeout=wait)
            except queue.Empty:
                if deadline is not None and time.monotonic() >= deadline:
                    raise TimeoutError(f"nothing from cameras {sorted(self._pending)} for {timeout_s:g} s") from None

    def stop(self) -> None:
        """End every reader now: each camera not yet ended gets ``StreamEnd("stopped")``, and nothing after it."""
        self._stop.set()
        for cam in self._cams.values():
            self._end(cam, "stopped", error=False)
        for thread in (t for t in self._threads if t is not threading.current_thread()):
            thread.join(0.5)  # a URL reader blocked in OpenCV releases its capture when the call returns

    def summary(self) -> dict:
        """Per camera (JSON-able): frames delivered, gaps, lost frames, fps (frames/s) and its source, size [w, h] px,
        the end reason (None while running)."""
        with self._lock:
            gaps = {c: [g.lost_frames for g in self._gaps if g.camera == c] for c in self._cams}
            return {c.name: {"source": redact(c.source), "kind": "url" if c.url else "file", "frames": c.frames,
                             "gaps": len(gaps[c.name]), "lost_frames": sum(gaps[c.name]), "fps": c.fps,
                             "fps_source": c.fps_source, "size": list(c.size) if c.size else None,
                             "ended": c.ended and c.ended.reason, "error": bool(c.ended and c.ended.error)}
                    for c in self._cams.values()}

    def _open_file(self, cam: _Camera) -> None:
        path = Path(cam.source)
        if not path.is_file():
            raise InputError(f"camera {cam.name}: video file {path} not found "
                             "(fix: correct the path, or give an http:// or rtsp:// URL)")
        cap = cv2.VideoCapture(str(path))
        ok, first = cap.read() if cap.isOpened() else (False, None)
        cam.cap, cam.first, cam.cap_fps = cap, first, cap.get(cv2.CAP_PROP_FPS)
        if not ok:
            raise InputError(f"camera {cam.name}: OpenCV cannot read a frame from {path} "
                             "(fix: convert it, e.g. ffmpeg -i IN -c:v mjpeg OUT.avi)")
        self._pick_fps(cam)
        if cam.fps is None:
            raise InputError(f"camera {cam.name}: {path} has no usable frame rate ({cam.cap_fps:g} frames/s) "
                             f"(fix: give fps for camera {cam.name})")

    def _read_file(self, cam: _Camera) -> None:
        index, image, cam.first = 0, cam.first, None
        try:
            while image is not None:
                decoded = time.monotonic()
                due = self._t0 + index / cam.fps if self.realtime else decoded
                if due > decoded and self._stop.wait(due - decoded):
                    return
                if not self._deliver(cam, index, index / cam.fps, image, max(due, decoded)):
                    return
                ok, image = cam.cap.read()
                index, image = index + 1, image if ok else None
            self._end(cam, "end of file", error=False)
        finally:
            cam.cap.release()

    def _read_url(self, cam: _Camera) -> None:
        url, io_ms = redact(cam.source), int(1000 * min(self.give_up_s, MAX_IO_TIMEOUT_S))
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, io_ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, io_ms]
        cap, index, first_at, last_at, lost_at = None, -1, self._t0, time.monotonic(), None  # lost_at: when it dropped
        burst: list[tuple[np.ndarray, float]] = []  # (frame, read at) since a reconnect, until one comes live
        try:
            while not self._stop.is_set():
                cap = cap if cap is not None else cv2.VideoCapture(cam.source, cv2.CAP_ANY, params)
                cam.cap_fps = cam.cap_fps or cap.get(cv2.CAP_PROP_FPS)  # 0 until one opens
                read_from = time.monotonic()
                ok, image = cap.read()  # (False, None) at once when it did not open
                now = time.monotonic()
                if ok and lost_at is not None:
                    burst.append((image, now))
                    if cam.fps and now - read_from < 0.5 / cam.fps and len(burst) < MAX_BURST:
                        continue  # OpenCV had it buffered: read on until a frame comes live
                if burst:  # a frame came live (or the read failed) after a reconnect: date the gap, deliver
                    index = self._resume(cam, index, burst, last_at - first_at, first_at, now - lost_at)
                    if index is None:
                        return
                    last_at, lost_at, burst = burst[-1][1], None, []
                    if ok:
                        continue
                if not ok:
                    cap = cap.release()
                    if lost_at is None and index >= 0:
                        lost_at = now
                        log.warning("camera %s: stream %s dropped after frame %d; reconnecting", cam.name, url, index)
                    if now - last_at > self.give_up_s:
                        why = "cannot reconnect to" if index >= 0 else "no frame from"
                        self._end(cam, f"{why} {url} for {self.give_up_s:g} s", error=True)
                        return
                    self._stop.wait(self.reconnect_wait_s)
                    continue
                if index >= 0:
                    cam.intervals.append(now - last_at)
                index, last_at = index + 1, now
                if not self._deliver(cam, index, now - first_at, image, now):
                    return
        finally:
            if cap is not None:
                cap.release()

    def _resume(self, cam: _Camera, after: int, burst: list, start_s: float, first_at: float,
                offline_s: float) -> int | None:
        """Record the gap after frame ``after`` (stream time ``start_s``, s), deliver ``burst`` (frames read since the
        reconnect; the last came live, the others OpenCV had buffered: FFmpeg probes 2 KB of MJPEG, more of RTSP)
        and return the last index (None: the camera ended)."""
        n, fps, t_live = len(burst), cam.fps, burst[-1][1] - first_at
        lost = max(0, round((t_live - start_s) * fps) - n) if fps else 0
        step = min(1.0 / fps, (t_live - start_s) / n) if fps else 0.0  # never back before the frame before the gap
        t_s = [t_live - (n - 1 - j) * step for j in range(n)]
        with self._lock:
            self._gaps.append(StreamGap(cam.name, after, lost, start_s, t_s[0]))
        log.log(logging.WARNING if lost else logging.INFO, "camera %s: reconnected after %.1f s offline, %d frames "
                "lost (at %.3g frames/s, %s)", cam.name, offline_s, lost, fps or 0.0, cam.fps_source)
        ok = all(self._deliver(cam, after + lost + 1 + j, t_s[j], image, at) for j, (image, at) in enumerate(burst))
        return after + lost + n if ok else None

    def _pick_fps(self, cam: _Camera) -> None:
        """fps (frames/s): given, else CAP_PROP_FPS if sane (for a URL: and within 25 % of the measured arrival
        rate), else the median inter-arrival time of a URL's frames so far; None while nothing is known."""
        if cam.fps_source == "given":
            return
        median = statistics.median(cam.intervals) if len(cam.intervals) >= MIN_INTERVALS else 0.0
        measured = 1.0 / median if median > 0 else None
        if 1.0 <= cam.cap_fps <= 240.0 and (measured is None or abs(cam.cap_fps / measured - 1) < 0.25):
            cam.fps, cam.fps_source = float(cam.cap_fps), "CAP_PROP_FPS"
        elif measured is not None:
            cam.fps, cam.fps_source = measured, "arrival"

    def _deliver(self, cam: _Camera, index: int, t_s: float, image: np.ndarray, arrived_s: float) -> bool:
        """Queue a frame (False: the camera has ended, its reader stops); a frame of another size ends the camera
        (after a reconnect: within a connection OpenCV's FFmpeg backend scales frames to the first one's size)."""
        size = (image.shape[1], image.shape[0])
        if cam.size is not None and size != cam.size:
            self._end(cam, f"frame {index} is {size[0]}x{size[1]} px, the frames before {cam.size[0]}x{cam.size[1]} "
                           "px (a camera's frames must keep one size)", error=True)
            return False
        with self._lock:
            if cam.ended is not None:
                return False
            cam.size, cam.frames = size, cam.frames + 1
            if cam.url:
                self._pick_fps(cam)  # so the rate before a gap dates it
            self._queue.put(StreamFrame(cam.name, index, t_s, image, arrived_s))
        return True

    def _end(self, cam: _Camera, reason: str, *, error: bool) -> None:
        """Queue the camera's StreamEnd unless it has one."""
        with self._lock:
            if cam.ended is None:
                cam.ended = StreamEnd(cam.name, reason, cam.frames, error)
                self._queue.put(cam.ended)
                (log.error if error else log.info)("camera %s: %s after %d frames", cam.name, reason, cam.frames)
