"""OpenCV's sequence-based trackers (thesis 4.2) behind the zoo interface, probed at run time.

Each tracker is looked up by factory name, first in ``cv2`` (the maintained API) and then in
``cv2.legacy`` (OpenCV >= 4.5 moved Boosting, TLD, MedianFlow and MOSSE there). A tracker that neither
module provides, or whose factory fails, is unavailable: ``opencv_availability`` says why, never raises.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.zoo.base import SEQUENCE, BBox, as_bgr_image, check_bbox

OPENCV_FACTORIES: dict[str, str] = {
    "boosting": "TrackerBoosting_create",
    "mil": "TrackerMIL_create",
    "kcf": "TrackerKCF_create",
    "csrt": "TrackerCSRT_create",
    "tld": "TrackerTLD_create",
    "medianflow": "TrackerMedianFlow_create",
    "mosse": "TrackerMOSSE_create",
}
"""Zoo name -> OpenCV factory function name."""


@dataclass(frozen=True)
class OpenCVProbe:
    """Where an OpenCV tracker was found: ``module`` is "cv2", "cv2.legacy" or None (then ``reason``)."""

    name: str
    module: str | None
    reason: str = ""


def probe_opencv(name: str) -> OpenCVProbe:
    """Find the factory of zoo tracker ``name`` in the installed OpenCV (constructs one to be sure)."""
    factory_name = OPENCV_FACTORIES.get(name)
    if factory_name is None:
        return OpenCVProbe(name, None, f"{name} is not an OpenCV tracker")
    errors = []
    for module_name, module in (("cv2", cv2), ("cv2.legacy", getattr(cv2, "legacy", None))):
        factory = getattr(module, factory_name, None) if module is not None else None
        if factory is None:
            continue
        try:
            factory()
        except (cv2.error, AttributeError, TypeError) as exc:  # a stub or a build without the algorithm
            errors.append(f"{module_name}.{factory_name}() failed: {' '.join(str(exc).split())[:120]}")
            continue
        return OpenCVProbe(name, module_name)
    reason = "; ".join(errors) or f"OpenCV {cv2.__version__} has no {factory_name} in cv2 or cv2.legacy " \
                                   "(install opencv-contrib-python)"
    return OpenCVProbe(name, None, reason)


def _factory(probe: OpenCVProbe) -> Callable[[], object]:
    module = cv2 if probe.module == "cv2" else cv2.legacy
    return getattr(module, OPENCV_FACTORIES[probe.name])


class OpenCVTracker:
    """One OpenCV tracker; every ``init`` builds a fresh OpenCV object (their own re-init is unreliable).

    Raises InputError when the installed OpenCV lacks the tracker (the message says which module was
    searched and what to install).
    """

    kind = SEQUENCE

    def __init__(self, name: str) -> None:
        probe = probe_opencv(name)
        if probe.module is None:
            raise InputError(f"tracker {name!r} is unavailable: {probe.reason}")
        self.name = name
        self.module = probe.module
        self._create = _factory(probe)
        self._tracker = None

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        img = as_bgr_image(image)
        rect = check_bbox(bbox, img.shape)
        self._tracker = self._create()
        try:
            result = self._tracker.init(img, rect)
        except cv2.error:
            self._tracker = None
            return False
        return result is None or bool(result)  # cv2.Tracker.init returns None, cv2.legacy's a bool

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        if self._tracker is None:
            return False, None
        try:
            ok, rect = self._tracker.update(as_bgr_image(image))
        except cv2.error:  # some trackers throw when the box leaves the image
            return False, None
        if not ok:
            return False, None
        x, y, w, h = (float(v) for v in rect)
        if not (w > 0 and h > 0 and np.isfinite([x, y, w, h]).all()):
            return False, None
        return True, (x, y, w, h)
