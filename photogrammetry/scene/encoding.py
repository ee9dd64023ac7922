"""Video files of a rendered scene: MJPG and FFV1 through OpenCV, H.264 through PyAV (libx264).

Every encoder is configured for reproducible output: the same frames give the same bytes (OpenCV's own
MJPEG writer; FFV1; x264 on one thread with a fixed preset). ``VideoSpec.quality`` is the JPEG quality
(1–100) for MJPG and the constant rate factor (0–51) for H.264; FFV1 is lossless.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.spec import VideoSpec

EXTENSIONS = {"mjpg": ".avi", "ffv1": ".avi", "h264": ".mp4"}
QUALITY_RANGE = {"mjpg": (1, 100), "h264": (0, 51)}
DEFAULT_QUALITY = {"mjpg": 95, "ffv1": 95, "h264": 18}
"""Quality of a preset's videos: JPEG 95 (OpenCV's default), CRF 18 (visually lossless); ffv1 ignores it."""
X264_PRESET = "medium"
"""Fixed x264 speed/efficiency preset: part of what makes an H.264 file reproducible."""
X264_PARAMS = "mbtree=0"
"""Macroblock-tree rate control off: with it, libx264 (PyAV 18) read uninitialised memory — the same frames
gave different files from run to run and under ``MALLOC_PERTURB_`` (measured); without it they never did."""


class VideoSink(Protocol):
    """Writes RGB uint8 frames (H, W, 3) to one video file; ``close`` finishes the file."""

    def write(self, rgb: np.ndarray) -> None: ...

    def close(self) -> None: ...


class _OpenCvSink:
    def __init__(self, path: Path, video: VideoSpec, size: tuple[int, int]):
        if video.codec == "mjpg":  # OpenCV's own MJPEG writer honours the quality property (FFmpeg's does not)
            self._w = cv2.VideoWriter(str(path), cv2.CAP_OPENCV_MJPEG, cv2.VideoWriter_fourcc(*"MJPG"), video.fps,
                                      size)
            if self._w.isOpened() and not self._w.set(cv2.VIDEOWRITER_PROP_QUALITY, float(video.quality)):
                raise InputError(f"MJPG quality {video.quality} was refused by OpenCV's MJPEG writer")
        else:
            self._w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), video.fps, size)
        if not self._w.isOpened():
            raise InputError(f"codec {video.codec!r} is not available in this OpenCV build; use codec mjpg")

    def write(self, rgb: np.ndarray) -> None:
        self._w.write(np.ascontiguousarray(rgb[..., ::-1]))

    def close(self) -> None:
        self._w.release()


class _PyAvSink:
    def __init__(self, path: Path, video: VideoSpec, size: tuple[int, int]):
        try:
            import av
        except ImportError:
            raise InputError("codec h264 needs PyAV: `pip install av` (or choose codec mjpg)") from None
        if size[0] % 2 or size[1] % 2:
            raise InputError(f"codec h264 (yuv420p) needs an even image size, got {size[0]}x{size[1]}")
        self._av = av
        self._box = av.open(str(path), "w", format="mp4")
        rate = Fraction(video.fps).limit_denominator(1001)
        self._stream = self._box.add_stream("libx264", rate=rate)
        self._stream.width, self._stream.height = size
        self._stream.pix_fmt = "yuv420p"
        self._stream.options = {"crf": str(int(video.quality)), "preset": X264_PRESET, "x264-params": X264_PARAMS}
        self._stream.codec_context.thread_count = 1
        self._n = 0

    def write(self, rgb: np.ndarray) -> None:
        frame = self._av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        frame.pts = self._n
        self._n += 1
        for packet in self._stream.encode(frame):
            self._box.mux(packet)

    def close(self) -> None:
        for packet in self._stream.encode():
            self._box.mux(packet)
        self._box.close()


def check_video(video: VideoSpec) -> None:
    """Raise InputError unless ``video`` names a known codec, a quality in its range and fps > 0."""
    if video.codec not in EXTENSIONS:
        raise InputError(f"codec {video.codec!r}: choose one of {', '.join(EXTENSIONS)}")
    lo, hi = QUALITY_RANGE.get(video.codec, (-np.inf, np.inf))
    if not lo <= video.quality <= hi:
        raise InputError(f"codec {video.codec}: quality {video.quality!r} must be in {lo}..{hi}")
    if not (0 < float(video.fps) <= 240):
        raise InputError(f"fps must be in (0, 240], got {video.fps!r}")


def open_video(stem: Path, video: VideoSpec, size: tuple[int, int]) -> tuple[Path, VideoSink]:
    """(path, sink) of a new video ``stem`` + the codec's extension, ``size`` (W, H) px at ``video.fps``."""
    check_video(video)
    path = stem.with_suffix(EXTENSIONS[video.codec])
    sink = _PyAvSink(path, video, size) if video.codec == "h264" else _OpenCvSink(path, video, size)
    return path, sink
