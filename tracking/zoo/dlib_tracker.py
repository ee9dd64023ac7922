"""dlib's correlation tracker (Danelljan et al. 2014; thesis "Correlation"), when dlib is installed.

dlib is an optional extra (``pip install stereotrack[dlib]`` installs the binary wheel ``dlib-bin``).
``dlib_availability()`` reports whether it imports; nothing here imports dlib at module import time.
"""

from __future__ import annotations

import importlib

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.zoo.base import SEQUENCE, BBox, as_bgr_image, check_bbox


def dlib_availability() -> str:
    """Empty string when ``import dlib`` works and has ``correlation_tracker``, else the reason."""
    try:
        dlib = importlib.import_module("dlib")
    except ImportError as exc:
        return f"dlib is not installed ({exc}); pip install dlib-bin"
    if not hasattr(dlib, "correlation_tracker"):
        return "this dlib build has no correlation_tracker"
    return ""


class DlibCorrelationTracker:
    """dlib ``correlation_tracker`` (scale-adaptive correlation filter).

    Args:
        min_psr: when set, an update whose peak-to-sidelobe ratio is below it is reported as lost;
            None (thesis) always reports the filter's position.
    """

    kind = SEQUENCE

    def __init__(self, min_psr: float | None = None) -> None:
        reason = dlib_availability()
        if reason:
            raise InputError(f"tracker 'dlib' is unavailable: {reason}")
        self._dlib = importlib.import_module("dlib")
        self.min_psr = min_psr
        self._tracker = None

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        img = as_bgr_image(image)
        x, y, w, h = check_bbox(bbox, img.shape)
        self._tracker = self._dlib.correlation_tracker()
        self._tracker.start_track(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), self._dlib.rectangle(x, y, x + w, y + h))
        return True

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        if self._tracker is None:
            return False, None
        psr = self._tracker.update(cv2.cvtColor(as_bgr_image(image), cv2.COLOR_BGR2RGB))
        if self.min_psr is not None and not psr >= self.min_psr:
            return False, None
        r = self._tracker.get_position()
        box = (float(r.left()), float(r.top()), float(r.width()), float(r.height()))
        if not np.isfinite(box).all():
            return False, None
        return True, box
