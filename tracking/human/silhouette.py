"""One person's silhouette from the foreground fragments selected in a region, and the pyramid level it is cut on.

The region's soft foreground weight comes from ``background.fine_foreground`` at full resolution or on a pyramid
level (``pyramid_level``: people much taller than the fine level's settings were measured on are segmented on a
coarser level, which costs in proportion to their pixels and loses nothing the silhouette's averages use).
``silhouette_from_fragments`` fills the small holes of the selected fragments, estimates the boundary's coverage
from the rim's alpha (``coverage.rim_coverage``) and returns the coverage crop at full resolution.
"""

from __future__ import annotations

import cv2
import numpy as np

from tracking.human.coverage import rim_coverage
from tracking.human.detections import BlobMask


def pyramid_level(height_px: float, min_height_px: float, coarse_scale: int, size_wh: tuple[int, int]) -> int:
    """The coarsest pyramid level (factor 2**level) at which ``height_px`` (full-resolution px) is still
    ``min_height_px`` tall, at most the coarse model's (``coarse_scale`` and the image size ``size_wh`` multiples
    of the level's factor); 0 (full resolution) when ``min_height_px`` is 0."""
    level = 0
    if min_height_px > 0:
        while True:
            f = 2 << level
            if height_px / f < min_height_px or coarse_scale % f or size_wh[0] % f or size_wh[1] % f:
                break
            level += 1
    return level


def silhouette_from_fragments(sel: np.ndarray, weight: np.ndarray, fine, roi: tuple[int, int, int, int], f: int,
                              size_wh: tuple[int, int], max_hole_fraction: float, rim_window_px: int,
                              rim_min_contrast: float) -> tuple[BlobMask, float, tuple[bool, bool, bool, bool]]:
    """One silhouette from its selected fragments ``sel`` (uint8 in the region ``roi``, full-resolution x, y, w, h,
    held at the level of factor ``f``; ``weight`` and ``fine`` (``background.FineForeground``) at that level): holes
    up to ``max_hole_fraction`` of its area filled (clothing that matches the background; larger ones, the gap
    between the legs, kept), boundary coverage from the rim's alpha estimate (``rim_window_px`` window, contrast at
    least ``rim_min_contrast`` grey levels), upsampled to full resolution; its mean foreground weight as its score,
    and whether it touches the image border (left, top, right, bottom) of the full-resolution ``size_wh``."""
    W, H = size_wh
    x0, y0 = roi[0], roi[1]
    contours, _ = cv2.findContours(sel, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    outline = np.zeros_like(sel)
    cv2.drawContours(outline, contours, -1, 1, thickness=cv2.FILLED)
    hole = outline & (1 - sel)
    if cv2.countNonZero(hole) == 0:
        filled = sel
    else:
        hx, hy, hw, hh = cv2.boundingRect(hole)  # label only the holes' box (same components, less work)
        nh, holes, hstats, _ = cv2.connectedComponentsWithStats(hole[hy:hy + hh, hx:hx + hw], connectivity=4)
        keep = (hstats[:, cv2.CC_STAT_AREA] <= max_hole_fraction * float(cv2.countNonZero(sel))).astype(np.uint8)
        keep[0] = 0
        filled = sel.copy()
        filled[hy:hy + hh, hx:hx + hw] |= keep[holes]
    bx0, by0, bw, bh = cv2.boundingRect(filled)
    bx1, by1 = bx0 + bw, by0 + bh
    pad = 2 + rim_window_px // 2  # the rim and the interior pixels its alpha estimate averages
    cx0, cy0 = max(0, bx0 - pad), max(0, by0 - pad)
    box = np.s_[cy0:by1 + pad, cx0:bx1 + pad]
    core = cv2.erode(filled[box], np.ones((3, 3), np.uint8))
    rim = cv2.dilate(filled[box], np.ones((3, 3), np.uint8)) & (1 - core) & cv2.compare(weight[box], 0.0, cv2.CMP_GT)
    crop = rim_coverage(fine.image[box], fine.background[box], core, rim, weight[box], rim_min_contrast,
                        rim_window_px)
    score = float(weight[filled > 0].mean())
    clips = (x0 + f * bx0 == 0, y0 + f * by0 == 0, x0 + f * bx1 == W, y0 + f * by1 == H)
    if f > 1:
        crop = cv2.resize(crop, (crop.shape[1] * f, crop.shape[0] * f), interpolation=cv2.INTER_LINEAR)
    return BlobMask(np.ascontiguousarray(crop), int(x0 + f * cx0), int(y0 + f * cy0)), score, clips
