"""Small image helpers shared by the human tracker's modules: connected components, pyramid downscaling, the largest
channel and medians of samples."""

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


def channel_max(image: np.ndarray) -> np.ndarray:
    """(h, w) largest channel of an (h, w, 3) image (same values as ``image.max(axis=2)``, several times faster)."""
    return np.maximum(np.maximum(image[..., 0], image[..., 1]), image[..., 2])


def median(values: np.ndarray) -> float:
    """Median of a non-empty 1-D sample without NaN, the same number as ``np.median`` (the mean of the two middle
    values of an even count, in the sample's dtype) by a partial sort only: np.median's overhead is most of its cost
    on the few thousand values of a region."""
    n = len(values)
    k = n // 2
    if n % 2:
        return float(np.partition(values, k)[k])
    part = np.partition(values, (k - 1, k))
    return float((part[k - 1] + part[k]) / 2)


def nanmedian_rows(values: np.ndarray) -> np.ndarray:
    """Median of each row's non-NaN values of an (n, m) float array, every row holding at least one: the same numbers
    as ``np.nanmedian(values, axis=1)`` (in the array's dtype) by one sort, without its masked-array path."""
    ordered = np.sort(values, axis=1)  # NaN last
    count = np.count_nonzero(~np.isnan(values), axis=1)
    rows = np.arange(len(values))
    return (ordered[rows, (count - 1) // 2] + ordered[rows, count // 2]) / 2
