"""A minimal Matroska writer for tests: MJPEG frames at the presentation times given.

OpenCV's video writer numbers frames at a constant rate (its PTS property is ignored by the FFmpeg backend
here), so a file whose timestamps carry a variable rate or a recorder's dropped frames is written by hand: an
EBML header, one segment with Info (1 ms timecode scale), one video track (V_MJPEG) and one cluster of
SimpleBlocks, each a JPEG at its own timecode.
"""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np


def _size(n: int) -> bytes:
    for length in range(1, 9):
        if n < (1 << (7 * length)) - 1:
            return ((1 << (7 * length)) | n).to_bytes(length, "big")
    raise ValueError(f"element too large: {n} bytes")


def _element(element_id: bytes, data: bytes | int | str) -> bytes:
    if isinstance(data, int):
        data = data.to_bytes(max(1, (data.bit_length() + 7) // 8), "big")
    elif isinstance(data, str):
        data = data.encode()
    return element_id + _size(len(data)) + data


def write_matroska(path: Path, frames_bgr: list[np.ndarray], times_ms: list[int], fps: float) -> Path:
    """Write ``frames_bgr`` shown at ``times_ms`` (within ±32 s of the first), nominal rate ``fps``."""
    h, w = frames_bgr[0].shape[:2]
    header = _element(b"\x1a\x45\xdf\xa3", _element(b"\x42\x86", 1) + _element(b"\x42\xf7", 1)
                      + _element(b"\x42\xf2", 4) + _element(b"\x42\xf3", 8) + _element(b"\x42\x82", "matroska")
                      + _element(b"\x42\x87", 4) + _element(b"\x42\x85", 2))
    info = _element(b"\x15\x49\xa9\x66", _element(b"\x2a\xd7\xb1", 1_000_000) + _element(b"\x4d\x80", "tests")
                    + _element(b"\x57\x41", "tests"))
    track = _element(b"\xae", _element(b"\xd7", 1) + _element(b"\x73\xc5", 1) + _element(b"\x83", 1)
                     + _element(b"\x86", "V_MJPEG") + _element(b"\x23\xe3\x83", int(round(1e9 / fps)))
                     + _element(b"\xe0", _element(b"\xb0", w) + _element(b"\xba", h)))
    blocks = b"".join(_element(b"\xa3", b"\x81" + struct.pack(">h", int(t)) + b"\x80"
                               + cv2.imencode(".jpg", img)[1].tobytes()) for img, t in zip(frames_bgr, times_ms))
    segment = _element(b"\x18\x53\x80\x67", info + _element(b"\x16\x54\xae\x6b", track)
                       + _element(b"\x1f\x43\xb6\x75", _element(b"\xe7", 0) + blocks))
    Path(path).write_bytes(header + segment)
    return Path(path)
