"""The background model's start: the temporal median of frames sampled from the beginning of a video file.

A person who walks through the first frames is in few of them, so the median of frames spread over a span shows
the empty scene; Motion-JPEG files are sampled from undecoded packets (only the sampled frames decoded).
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from tracking.human.background import median_background
from tracking.video import VideoInfo, VideoReader


def bootstrap_background(path: str | os.PathLike, frames: int, span_s: float, *, start: int = 0,
                         stop: int | None = None, decoded: bool = False) -> np.ndarray:
    """Temporal median of ``frames`` frames spread over the first ``span_s`` seconds of a video (from ``start``,
    before ``stop``): ``HumanTrackerSettings.bootstrap_frames`` / ``bootstrap_span_s``.

    ``decoded``: the samples as the video decoder gives them, also for Motion-JPEG (whose fast path decodes its
    packets with OpenCV's own JPEG decoder, up to 32 grey levels apart from FFmpeg's in chroma): the same image
    whatever the container of the same frames, as live mode needs (its frames come decoded; its batch re-run
    reads a lossless recording of them)."""
    info = VideoReader(path)
    info.close()
    span = int(round(span_s * info.info.fps))
    last = start + span if info.info.frame_count < 0 else min(start + span, info.info.frame_count)
    if stop is not None:
        last = min(last, stop)
    step = max(1, (last - start) // max(frames, 1))
    stop = max(last, start + 1)
    fast = info.info.fourcc.upper() == "MJPG" and not decoded
    images = _mjpg_samples(path, info.info, start, stop, step) if fast else None
    if images is None:
        images = [f.image for f in VideoReader(path, start=start, stop=stop, step=step)]
    return median_background(images[: frames])


def _mjpg_samples(path: str | os.PathLike, info: VideoInfo, start: int, stop: int,
                  step: int) -> list[np.ndarray] | None:
    """Frames start, start + step, ... < stop of a Motion-JPEG video, decoding only those: the other packets are
    read undecoded (OpenCV's raw stream mode), which makes sampling a long video nearly free. None when the
    backend offers no raw mode or a packet does not decode to the video's size (the caller decodes instead)."""
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        if not cap.isOpened() or not cap.set(cv2.CAP_PROP_FORMAT, -1):
            return None
        images = []
        for index in range(stop):
            if not cap.grab():
                break
            if index >= start and (index - start) % step == 0:
                ok, packet = cap.retrieve()
                image = cv2.imdecode(packet, cv2.IMREAD_COLOR) if ok and packet is not None else None
                if image is None or image.shape != (info.height_px, info.width_px, 3):
                    return None
                images.append(image)
        return images or None
    finally:
        cap.release()
