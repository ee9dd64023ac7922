"""The one tracker interface of stereotrack (thesis appendix B.4) and the bounding-box helpers it needs.

A tracker follows one object in one camera view. Images are (H, W, 3) uint8 BGR arrays (OpenCV order) or
(H, W) uint8 grey; a bounding box is ``(x_px, y_px, w_px, h_px)``: the top-left corner and the size, in
pixels. ``init`` may be called again at any time to re-initialise the tracker on a new image and box.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from tracking.errors import InputError

BBox = tuple[float, float, float, float]
"""(x_px, y_px, w_px, h_px): top-left corner and size of an axis-aligned box, in pixels."""

DETECTION = "detection"
"""A tracker that finds the object in each image on its own (thesis 4.1)."""
SEQUENCE = "sequence"
"""A tracker that carries state from image to image (thesis 4.2)."""


@runtime_checkable
class Tracker(Protocol):
    """What every tracker in the zoo (built-in or plug-in) provides."""

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        """Start (or restart) tracking the object inside ``bbox`` of ``image``; False when that failed."""

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        """Locate the object in the next image: ``(True, bbox)`` or ``(False, None)`` when it is lost."""


def as_bgr_image(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return ``image`` as a C-contiguous (H, W, 3) uint8 BGR array (grey (H, W) is expanded).

    Raises InputError for anything else (wrong dtype, rank or channel count, empty).
    """
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        raise InputError(f"{name}: expected a uint8 image, got dtype {arr.dtype}")
    if arr.ndim == 2:
        arr = np.repeat(arr[:, :, None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InputError(f"{name}: expected an (H, W, 3) BGR or (H, W) grey image, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


def parse_bbox(text: str) -> BBox:
    """Parse ``"x,y,w,h"`` (pixels) into a BBox; raises InputError naming the expected form."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise InputError(f"bounding box {text!r}: expected four numbers x,y,w,h in pixels, e.g. 239,202,147,139")
    return values  # type: ignore[return-value]


def check_bbox(bbox: Sequence[float], image_shape: Sequence[int], name: str = "bbox") -> tuple[int, int, int, int]:
    """Validate a box against an image of shape (H, W[, C]) and return it as integer pixels.

    The box must have a positive width and height and lie entirely inside the image. Raises InputError
    that states the box, the image size and the fix.
    """
    values = tuple(float(v) for v in bbox)
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise InputError(f"{name} {bbox!r}: expected four finite numbers x,y,w,h in pixels")
    x, y, w, h = values
    if w < 1 or h < 1:
        raise InputError(f"{name} {_fmt(values)} has zero size: width and height must be at least 1 px")
    height, width = int(image_shape[0]), int(image_shape[1])
    if x < 0 or y < 0 or x + w > width or y + h > height:
        raise InputError(
            f"{name} {_fmt(values)} is outside the {width}x{height} image: "
            f"need 0 <= x, x+w <= {width}, 0 <= y, y+h <= {height}"
        )
    return round(x), round(y), max(1, round(w)), max(1, round(h))


def bbox_centre(bbox: Sequence[float]) -> tuple[float, float]:
    """Centre (u_px, v_px) of a BBox."""
    x, y, w, h = (float(v) for v in bbox)
    return x + w / 2.0, y + h / 2.0


def _fmt(values: Sequence[float]) -> str:
    return ",".join(f"{v:g}" for v in values)
