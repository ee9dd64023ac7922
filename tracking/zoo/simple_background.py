"""Simple background tracker (thesis 4.1.1): the largest region that differs from a background image.

Per pixel, the sum over B, G, R of |image - background| is thresholded, box-blurred and thresholded
again; the bounding box of the largest remaining contour is the object. Detection-based: it needs an
image of the empty scene and follows whatever moves (it cannot tell two objects apart).
"""

from __future__ import annotations

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.zoo._blobs import largest_blob_bbox
from tracking.zoo.base import DETECTION, BBox, as_bgr_image, check_bbox

_SUM_BGR = np.ones((1, 3), np.float32)


class SimpleBackgroundTracker:
    """Background-difference tracker.

    Args:
        background: (H, W, 3) uint8 BGR image of the empty scene. When None, the image given to the
            first ``init`` becomes the background (so initialise on an empty frame).
        threshold: threshold on the summed absolute B+G+R difference (0..765), applied before and after
            blurring the binary mask (thesis: 100).
        blur_px: side of the box blur that removes speckle noise, px (thesis: 10).
        min_area_px: contours smaller than this (px²) are ignored (thesis: 1000).
        open_px: side of a morphological opening applied to the first mask, px; removes thin edges
            (e.g. a painted line that moved by a pixel since the background was taken) that would
            otherwise merge with the object. 0 (thesis) disables it.
    """

    kind = DETECTION

    def __init__(self, background: np.ndarray | None = None, threshold: float = 100.0, blur_px: int = 10,
                 min_area_px: float = 1000.0, open_px: int = 0) -> None:
        if not 0 < threshold < 765:
            raise InputError(f"simple_background: threshold must be in (0, 765), got {threshold}")
        if int(blur_px) < 1:
            raise InputError(f"simple_background: blur_px must be >= 1, got {blur_px}")
        if min_area_px < 0:
            raise InputError(f"simple_background: min_area_px must be >= 0, got {min_area_px}")
        if int(open_px) < 0:
            raise InputError(f"simple_background: open_px must be >= 0, got {open_px}")
        self.open_px = int(open_px)
        self._background = None if background is None else as_bgr_image(background, "background")
        self.threshold = float(threshold)
        self.blur_px = int(blur_px)
        self.min_area_px = float(min_area_px)

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        """Take ``image`` as the background unless one was given; ``bbox`` is only validated."""
        img = as_bgr_image(image)
        check_bbox(bbox, img.shape)
        if self._background is None:
            self._background = img
        elif self._background.shape != img.shape:
            raise InputError(f"simple_background: background is {self._background.shape[1]}x"
                             f"{self._background.shape[0]} px but the video is {img.shape[1]}x{img.shape[0]} px")
        return True

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        if self._background is None:
            raise InputError("simple_background: call init() before update()")
        img = as_bgr_image(image)
        diff = cv2.transform(cv2.absdiff(img, self._background), _SUM_BGR)  # (H, W) float32, B+G+R
        mask = cv2.threshold(diff, self.threshold, 255, cv2.THRESH_BINARY)[1].astype(np.uint8)
        if self.open_px:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((self.open_px, self.open_px), np.uint8))
        mask = cv2.blur(mask, (self.blur_px, self.blur_px))
        mask = cv2.threshold(mask, self.threshold, 255, cv2.THRESH_BINARY)[1]
        bbox = largest_blob_bbox(mask, self.min_area_px)
        return (bbox is not None), bbox
