"""HSV tracker (thesis 4.1.2): the largest region whose hue matches the object's mean hue.

The object's colour is the *circular* mean of the hues inside the initial box (hue is an angle: warm red
at 15° and cool red at 345° average to 0°, not 180°). Each image is masked by hue within ±tolerance of it
(and by minimum saturation and value), and the bounding box of the largest blob is the object.
"""

from __future__ import annotations

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.zoo._blobs import largest_blob_bbox
from tracking.zoo.base import DETECTION, BBox, as_bgr_image, check_bbox

OPENCV_HUE_DEG_PER_UNIT = 2.0
"""OpenCV stores 8-bit hue as degrees / 2 (0..179)."""


def circular_mean_hue_deg(hues_deg: np.ndarray) -> float:
    """Circular mean of hue angles (degrees, any shape), in [0, 360).

    Each hue is a unit vector; the mean is atan2 of the summed sines and cosines. Raises InputError
    when the hues cancel out (no defined mean) or the input is empty.
    """
    rad = np.radians(np.asarray(hues_deg, dtype=np.float64).ravel())
    if rad.size == 0:
        raise InputError("hsv: no pixels to average the hue over")
    x, y = np.cos(rad).sum(), np.sin(rad).sum()
    if np.hypot(x, y) < 1e-9 * rad.size:
        raise InputError("hsv: the hues in the box cancel out; choose a box of one colour")
    return float(np.degrees(np.arctan2(y, x)) % 360.0)


class HSVTracker:
    """Colour tracker.

    Args:
        tolerance_deg: accepted hue distance from the object's mean hue, degrees (thesis: 10 OpenCV units
            = 20°).
        min_saturation, min_value: 8-bit lower bounds on S and V of accepted pixels (thesis: 50, 50).
        min_area_px: blobs smaller than this (px²) are ignored (thesis: 1000; use less for small patches).
    """

    kind = DETECTION

    def __init__(self, tolerance_deg: float = 20.0, min_saturation: int = 50, min_value: int = 50,
                 min_area_px: float = 1000.0) -> None:
        if not 0 < tolerance_deg < 180:
            raise InputError(f"hsv: tolerance_deg must be in (0, 180), got {tolerance_deg}")
        if not (0 <= min_saturation <= 255 and 0 <= min_value <= 255):
            raise InputError("hsv: min_saturation and min_value must be in 0..255")
        if min_area_px < 0:
            raise InputError(f"hsv: min_area_px must be >= 0, got {min_area_px}")
        self.tolerance_deg = float(tolerance_deg)
        self.min_saturation = int(min_saturation)
        self.min_value = int(min_value)
        self.min_area_px = float(min_area_px)
        self.hue_deg: float | None = None

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        img = as_bgr_image(image)
        x, y, w, h = check_bbox(bbox, img.shape)
        patch = cv2.cvtColor(img[y:y + h, x:x + w], cv2.COLOR_BGR2HSV)
        self.hue_deg = circular_mean_hue_deg(patch[:, :, 0].astype(np.float64) * OPENCV_HUE_DEG_PER_UNIT)
        # 256-entry table: 255 where an 8-bit OpenCV hue lies within the tolerance of the mean (circularly).
        hue_deg = np.arange(256) * OPENCV_HUE_DEG_PER_UNIT
        distance = np.abs((hue_deg - self.hue_deg + 180.0) % 360.0 - 180.0)
        self._hue_lut = np.where(distance <= self.tolerance_deg, 255, 0).astype(np.uint8)
        return True

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        if self.hue_deg is None:
            raise InputError("hsv: call init() before update()")
        hsv = cv2.cvtColor(as_bgr_image(image), cv2.COLOR_BGR2HSV)
        mask = self.mask(hsv)
        bbox = largest_blob_bbox(mask, self.min_area_px)
        return (bbox is not None), bbox

    def mask(self, hsv: np.ndarray) -> np.ndarray:
        """(H, W) uint8 mask (255 = object colour) of an (H, W, 3) 8-bit OpenCV HSV image."""
        hue_ok = cv2.LUT(np.ascontiguousarray(hsv[:, :, 0]), self._hue_lut)
        sv_ok = cv2.inRange(hsv, (0, self.min_saturation, self.min_value), (255, 255, 255))
        return cv2.bitwise_and(hue_ok, sv_ok)
