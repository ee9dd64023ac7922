"""Largest blob of a binary mask: the last step of the thesis's detection-based trackers (4.1.1, 4.1.2)."""

from __future__ import annotations

import cv2
import numpy as np

from tracking.zoo.base import BBox


def largest_blob_bbox(mask: np.ndarray, min_area_px: float) -> BBox | None:
    """Bounding box of the largest outer contour of a (H, W) uint8 mask, or None.

    Contours whose area (``cv2.contourArea``, px²) is below ``min_area_px`` are ignored as noise.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    best, best_area = None, float(min_area_px)
    for contour in contours:
        area = cv2.contourArea(contour)
        if area >= best_area:
            best, best_area = contour, area
    if best is None:
        return None
    x, y, w, h = cv2.boundingRect(best)
    return float(x), float(y), float(w), float(h)
