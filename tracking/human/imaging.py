"""Small image helpers shared by the human tracker's modules: connected components and pyramid downscaling."""

from __future__ import annotations

import cv2
import numpy as np


def components8(mask: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """8-connected components of a uint8 mask: count (with the background label 0), (h, w) int32 labels and
    (n, 5) stats, as ``cv2.connectedComponentsWithStats``. Grana's algorithm gives the same labels and stats as
    OpenCV's default here and is about 3 times faster on these small images."""
    n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, cv2.CCL_GRANA)
    return n, labels, stats


def downscale(image: np.ndarray, scale: int) -> np.ndarray:
    """Area-averaged downscale by a power of two (repeated halving, exact pixel area)."""
    out = image
    while scale > 1:
        out = cv2.resize(out, (out.shape[1] // 2, out.shape[0] // 2), interpolation=cv2.INTER_AREA)
        scale //= 2
    return out
