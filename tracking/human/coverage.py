"""Sub-pixel silhouette coverage at the boundary: per-pixel alpha against the local interior colour.

A boundary pixel that the person covers by a fraction α has the colour ``I = α·F + (1 - α)·B`` (F: the person's
colour there, B: the background's). With B from the background model and F estimated as the mean colour of the
silhouette's interior pixels within a small window, the least-squares α is

    α = ((I - B) · (F - B)) / |F - B|²      (clipped to [0, 1]),

which is an unbiased coverage estimate wherever the person contrasts with the background (|F - B| well above the
noise). The coverage-weighted centroid of (interior = 1, boundary = α) then estimates the true antialiased
silhouette centroid without the outward bias of a thresholded or ramped weight (which counts any boundary pixel
above the threshold as fully covered). Where the contrast is low the caller's own weight is kept.
"""

from __future__ import annotations

import cv2
import numpy as np

from tracking.errors import InputError


def rim_coverage(image: np.ndarray, background: np.ndarray, inside: np.ndarray, rim: np.ndarray,
                 fallback: np.ndarray, min_contrast: float, window_px: int = 5) -> np.ndarray:
    """Coverage weights of a silhouette crop: 1 inside, α on the rim (see the module docstring), 0 elsewhere.

    image, background: (h, w, 3) float32 colours of the crop (background already gain-corrected to the frame).
    inside: (h, w) uint8, nonzero where the person surely covers the pixel (interior).
    rim: (h, w) uint8, nonzero at the boundary pixels to estimate (disjoint from ``inside``).
    fallback: (h, w) float32 weight in [0, 1] used on rim pixels whose local contrast |F - B| is below
        ``min_contrast`` (grey levels, Euclidean over the channels) or that have no interior pixel within the window.
    window_px: odd side of the window over which the interior colour F is averaged.
    Returns (h, w) float32 in [0, 1].
    """
    h, w = inside.shape
    if image.shape != (h, w, 3) or background.shape != (h, w, 3) or rim.shape != (h, w) or fallback.shape != (h, w):
        raise InputError("rim_coverage: image/background (h, w, 3), inside/rim/fallback (h, w) must match")
    if window_px < 3 or window_px % 2 == 0:
        raise InputError(f"rim_coverage: window_px must be odd and >= 3, got {window_px}")
    out = (inside > 0).astype(np.float32)
    ys, xs = np.nonzero(rim)
    if not len(ys):
        return out
    k = (window_px, window_px)
    den = cv2.blur(out, k)[ys, xs]
    masked = cv2.copyTo(image, (inside > 0).view(np.uint8))  # image × out, without a broadcast product
    F = cv2.blur(masked, k)[ys, xs] / np.maximum(den, 1e-6)[:, None]
    B = background[ys, xs]
    FB = F - B
    n2 = (FB * FB).sum(axis=1)
    alpha = np.clip(((image[ys, xs] - B) * FB).sum(axis=1) / np.maximum(n2, 1e-6), 0.0, 1.0)
    ok = (den > 0) & (n2 >= min_contrast**2)
    out[ys, xs] = np.where(ok, alpha, fallback[ys, xs])
    return out
