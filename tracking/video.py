"""Streaming video input: one decoded frame at a time, damage reported instead of crashing.

``iter_frames(path)`` yields :class:`Frame` values (index, time, BGR uint8 image) and keeps memory flat in
the video length. :class:`VideoReader` is the same stream with its state visible: after iteration
``reader.truncated`` tells whether the decoder stopped before the frame count the container announced
(a cut or corrupt file: the frames before the damage were yielded, a warning was logged).
``probe_video(path)`` reads the container header and the first frame (size, fps, frame count, colour).
After iteration ``reader.container_times_s()`` gives each decoded frame's presentation time as the container
states it (PTS, seconds from the first frame) where that differs from ``index / fps``: a variable frame rate, or
a recorder that dropped frames and left the gap in its timestamps.

Grayscale videos are delivered as 3-channel BGR (the channels are equal) and flagged ``is_color=False``
so a caller can warn about a grayscale/colour mismatch between cameras; ``require_color=True`` turns a
grayscale video into an ``InputError``.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tracking.errors import InputError

log = logging.getLogger(__name__)

CONTAINER_TIME_TOLERANCE = 0.25  # container times off index / fps by more than this share of a frame are kept


@dataclass(frozen=True)
class Frame:
    """One decoded video frame.

    index: 0-based frame number in the file (skipped frames keep their file numbering).
    t_s: frame epoch in seconds from the first frame, ``index / fps``.
    image: (H, W, 3) uint8 BGR image (grayscale sources have three equal channels).
    """

    index: int
    t_s: float
    image: np.ndarray

    def __post_init__(self) -> None:
        img = self.image
        if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            got = getattr(img, "shape", type(img).__name__), getattr(img, "dtype", None)
            raise InputError(f"Frame.image must be an (H, W, 3) uint8 BGR array, got shape/dtype {got}")
        if self.index < 0 or not math.isfinite(self.t_s):
            raise InputError(f"Frame index must be >= 0 and t_s finite, got {self.index}, {self.t_s}")

    @property
    def gray(self) -> np.ndarray:
        """(H, W) uint8 luminance of the image."""
        return cv2.cvtColor(self.image, cv2.COLOR_BGR2GRAY)


@dataclass(frozen=True)
class VideoInfo:
    """What the container and the first frame say about a video.

    frame_count: frames announced by the container (-1 when it does not say).
    fps: frames per second used for ``t_s`` (the container's, or the caller's override).
    width_px, height_px: decoded frame size.
    is_color: False when the first frame's three channels are equal (a grayscale recording).
    fourcc: the four-character codec code as text ('' when unknown).
    """

    path: str
    frame_count: int
    fps: float
    width_px: int
    height_px: int
    is_color: bool
    fourcc: str


def _fourcc_text(value: float) -> str:
    code = int(value) if math.isfinite(value) and value > 0 else 0
    text = "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4))
    return text if text.isprintable() and code else ""


def _as_bgr(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if image.shape[2] == 1:
        return cv2.cvtColor(image[:, :, 0], cv2.COLOR_GRAY2BGR)
    return image


def _is_color(image_bgr: np.ndarray) -> bool:
    b, g, r = image_bgr[::4, ::4, 0], image_bgr[::4, ::4, 1], image_bgr[::4, ::4, 2]
    return bool(np.any(b != g) or np.any(g != r))


class VideoReader:
    """A one-pass frame stream over a video file with its damage state visible.

    Parameters
    ----------
    path: video file (anything OpenCV's FFmpeg backend opens) or an image-sequence pattern
        such as ``frames/img_%04d.png``.
    start: first frame index to yield (earlier frames are decoded and dropped: exact for every codec).
    stop: index one past the last frame to yield (None: to the end).
    step: yield every ``step``-th frame from ``start``.
    fps: override for the frame rate (needed when the container has none, e.g. image sequences).
    require_color: raise ``InputError`` when the video is grayscale.

    Raises ``InputError`` naming the file when it is missing, empty, not a video, or has no decodable
    frame, or when the parameters are invalid. After iteration, ``frames_read`` counts decoded frames and
    ``truncated``/``damage`` say whether decoding stopped before the announced frame count.
    """

    def __init__(self, path: str | os.PathLike, *, start: int = 0, stop: int | None = None, step: int = 1,
                 fps: float | None = None, require_color: bool = False) -> None:
        self.path = str(path)
        if start < 0 or step < 1 or (stop is not None and stop < start):
            raise InputError(f"{self.path}: need 0 <= start <= stop and step >= 1, got start={start}, "
                             f"stop={stop}, step={step}")
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            raise InputError(f"{self.path}: fps override must be a positive number, got {fps}")
        self._start, self._stop, self._step = int(start), stop, int(step)
        self._cap, first = self._open(fps)
        self._pending: np.ndarray | None = first
        self._pts_s: list[float] = [self._position_s()]  # the first frame's, read by _open
        self.frames_read = 0
        self.truncated = False
        self.damage: str | None = None
        if require_color and not self.info.is_color:
            self.close()
            raise InputError(f"{self.path}: the video is grayscale but a colour video is required "
                             "(record in colour or set require_color=False)")

    def _open(self, fps_override: float | None) -> tuple[cv2.VideoCapture, np.ndarray]:
        p = Path(self.path)
        is_pattern = "%" in p.name
        if not is_pattern:
            if not p.exists():
                raise InputError(f"{self.path}: video file not found (check the path)")
            if p.is_dir():
                raise InputError(f"{self.path}: is a folder, expected a video file")
            if p.stat().st_size == 0:
                raise InputError(f"{self.path}: zero-length file (the recording is empty; re-export it)")
        cap = cv2.VideoCapture(self.path)
        if not cap.isOpened():
            cap.release()
            raise InputError(f"{self.path}: OpenCV cannot open this file as a video (unknown format or "
                             "damaged header; re-encode it, e.g. ffmpeg -i IN -c:v mjpeg OUT.avi)")
        ok, first = cap.read()
        if not ok or first is None or first.size == 0:
            cap.release()
            raise InputError(f"{self.path}: the video has no decodable frame (zero-length or corrupt)")
        first = _as_bgr(first)
        fps = fps_override if fps_override is not None else cap.get(cv2.CAP_PROP_FPS)
        if not (math.isfinite(fps) and fps > 0):
            cap.release()
            raise InputError(f"{self.path}: the container gives no frame rate; pass fps explicitly")
        count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
        count = int(count) if math.isfinite(count) and count > 0 else -1
        self.info = VideoInfo(path=self.path, frame_count=count, fps=float(fps), width_px=int(first.shape[1]),
                              height_px=int(first.shape[0]), is_color=_is_color(first),
                              fourcc=_fourcc_text(cap.get(cv2.CAP_PROP_FOURCC)))
        return cap, first

    def _read(self, wanted: bool = True) -> np.ndarray | bool | None:
        """The next frame (BGR), True for a frame that was only grabbed (not wanted), None at the end."""
        if self._pending is not None:
            img, self._pending = self._pending, None
            return img
        if self._cap is None:
            return None
        if not wanted:
            if not self._cap.grab():
                return None
            self._pts_s.append(self._position_s())
            return True
        ok, img = self._cap.read()
        if not ok or img is None:
            return None
        self._pts_s.append(self._position_s())
        img = _as_bgr(img)
        if img.shape[:2] != (self.info.height_px, self.info.width_px):
            self._report(f"frame size changed to {img.shape[1]}x{img.shape[0]} at frame {self.frames_read}")
            return None
        return img

    def _position_s(self) -> float:
        """The container's presentation time (s) of the frame just decoded (NaN where it gives none)."""
        ms = self._cap.get(cv2.CAP_PROP_POS_MSEC) if self._cap is not None else float("nan")
        return ms / 1000.0 if math.isfinite(ms) else float("nan")

    def container_times_s(self, tolerance: float = CONTAINER_TIME_TOLERANCE) -> np.ndarray | None:
        """(frames_read,) each decoded frame's presentation time from the container, seconds from the first
        frame, when the container states times that increase strictly and differ from ``index / fps`` somewhere
        by more than ``tolerance`` of a frame interval (variable rate, dropped frames); None otherwise (no times,
        or the constant rate ``t_s`` already is)."""
        t = np.asarray(self._pts_s[:self.frames_read], float)
        if len(t) < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
            return None
        t = t - t[0]
        nominal = np.arange(len(t)) / self.info.fps
        return t if np.max(np.abs(t - nominal)) > tolerance / self.info.fps else None

    def _report(self, what: str) -> None:
        self.truncated = True
        self.damage = what
        log.warning("%s: %s; keeping the %d frames before it", self.path, what, self.frames_read)

    def __iter__(self) -> Iterator[Frame]:
        fps = self.info.fps
        try:
            while self._stop is None or self.frames_read < self._stop:
                index = self.frames_read
                wanted = index >= self._start and (index - self._start) % self._step == 0
                img = self._read(wanted)
                if img is None:
                    break
                self.frames_read += 1
                if wanted:
                    yield Frame(index=index, t_s=index / fps, image=img)
            else:
                return
            n = self.info.frame_count
            if n > 0 and self.frames_read < n:
                self._report(f"decoding stopped at frame {self.frames_read} of {n} announced "
                             "(truncated or corrupt video)")
        finally:
            self.close()

    def close(self) -> None:
        """Release the decoder (idempotent)."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        self._pending = None

    def __enter__(self) -> VideoReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def iter_frames(path: str | os.PathLike, *, start: int = 0, stop: int | None = None, step: int = 1,
                fps: float | None = None, require_color: bool = False) -> Iterator[Frame]:
    """Yield the frames of a video one at a time (see :class:`VideoReader` for parameters and errors).

    A truncated or corrupt video yields the frames before the damage and logs a warning; use a
    ``VideoReader`` directly to read the ``truncated`` flag afterwards.
    """
    yield from VideoReader(path, start=start, stop=stop, step=step, fps=fps, require_color=require_color)


def probe_video(path: str | os.PathLike, *, fps: float | None = None) -> VideoInfo:
    """Container facts and first-frame size/colour of a video, without decoding the rest.

    Raises ``InputError`` like :class:`VideoReader`.
    """
    reader = VideoReader(path, fps=fps)
    reader.close()
    return reader.info


def count_frames(path: str | os.PathLike) -> int:
    """Number of frames that actually decode (grab only; slower than ``probe_video`` but exact)."""
    reader = VideoReader(path)
    cap = reader._cap
    n = 1
    while cap is not None and cap.grab():
        n += 1
    reader.close()
    return n
