"""Pattern-matching tracker (thesis 4.1.3): the grey template with the least sum of squared differences.

The template is the grey initial box; in each image ``cv2.matchTemplate(TM_SQDIFF)`` scores every
position and the minimum wins. It never reports a loss unless ``max_mean_sqdiff`` is set.
"""

from __future__ import annotations

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.zoo.base import DETECTION, BBox, as_bgr_image, check_bbox


class PatternTracker:
    """SQDIFF template matcher.

    Args:
        max_mean_sqdiff: when set, a best match whose mean squared grey difference per template pixel
            (grey levels²) exceeds it is reported as lost; None (thesis) always reports the best match.
    """

    kind = DETECTION

    def __init__(self, max_mean_sqdiff: float | None = None) -> None:
        if max_mean_sqdiff is not None and not max_mean_sqdiff > 0:
            raise InputError(f"pattern: max_mean_sqdiff must be > 0, got {max_mean_sqdiff}")
        self.max_mean_sqdiff = max_mean_sqdiff
        self._template: np.ndarray | None = None

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        img = as_bgr_image(image)
        x, y, w, h = check_bbox(bbox, img.shape)
        self._template = cv2.cvtColor(img[y:y + h, x:x + w], cv2.COLOR_BGR2GRAY)
        return True

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        if self._template is None:
            raise InputError("pattern: call init() before update()")
        grey = cv2.cvtColor(as_bgr_image(image), cv2.COLOR_BGR2GRAY)
        h, w = self._template.shape
        if grey.shape[0] < h or grey.shape[1] < w:
            return False, None
        scores = cv2.matchTemplate(grey, self._template, cv2.TM_SQDIFF)
        min_val, _, min_loc, _ = cv2.minMaxLoc(scores)
        if self.max_mean_sqdiff is not None and min_val / (w * h) > self.max_mean_sqdiff:
            return False, None
        return True, (float(min_loc[0]), float(min_loc[1]), float(w), float(h))
