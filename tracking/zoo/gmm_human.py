"""The GMM human tracker (``tracking.human``) as a detection-based tracker of the zoo.

``tracking.human.HumanTracker`` finds every moving silhouette in each frame (a saliency-selected GMM
background model, Kalman + Hungarian association). This adapter follows one of them: on ``init`` it
locks onto the silhouette nearest the given box, then keeps that track id; when the track has no
measurement in a frame (coasting, lost) it reports a loss. ``robot=True`` uses the module's settings for
small wide objects (the thesis's robot clips) instead of the upright-person shape constraints.
"""

from __future__ import annotations

import dataclasses
import importlib

import numpy as np

from tracking.errors import InputError
from tracking.zoo.base import DETECTION, BBox, as_bgr_image, bbox_centre, check_bbox

_MEASURED = ("tentative", "confirmed")


def gmm_human_availability() -> str:
    """Empty string when ``tracking.human`` imports, else the reason."""
    try:
        importlib.import_module("tracking.human.tracker")
    except ImportError as exc:
        return f"tracking.human is not importable ({exc})"
    return ""


class GMMHumanTracker:
    """Follow one silhouette of the human tracker.

    Args:
        background: (H, W, 3) uint8 BGR image of the empty scene to prime the background model; None:
            the model starts from the ``init`` image (the object must then move to be seen).
        robot: use ``tracking.human.tracker.robot_settings()`` (small wide objects) instead of the defaults.
        fps: frame rate used to time-stamp the frames for the motion model, frames/s.
        gate: a silhouette farther than ``gate`` × the last box diagonal from the last centre is not taken
            as the object when its track id is unknown.
    """

    kind = DETECTION

    def __init__(self, background: np.ndarray | None = None, robot: bool = False, fps: float = 30.0,
                 gate: float = 1.0) -> None:
        reason = gmm_human_availability()
        if reason:
            raise InputError(f"tracker 'gmm_human' is unavailable: {reason}")
        if not fps > 0 or not gate > 0:
            raise InputError(f"gmm_human: fps and gate must be > 0, got {fps}, {gate}")
        self._human = importlib.import_module("tracking.human.tracker")
        self._video = importlib.import_module("tracking.video")
        self._background = None if background is None else as_bgr_image(background, "background")
        settings = self._human.robot_settings() if robot else self._human.HumanTrackerSettings()
        self._settings = dataclasses.replace(settings, emit_tentative=True)
        self.fps = float(fps)
        self.gate = float(gate)
        self._tracker = None

    def init(self, image: np.ndarray, bbox: BBox) -> bool:
        img = as_bgr_image(image)
        box = check_bbox(bbox, img.shape)
        if self._background is not None and self._background.shape != img.shape:
            raise InputError(f"gmm_human: background is {self._background.shape[1]}x{self._background.shape[0]} "
                             f"px but the video is {img.shape[1]}x{img.shape[0]} px")
        prime = self._background if self._background is not None else img
        self._tracker = self._human.HumanTracker(img.shape[1], img.shape[0], self._settings, prime)
        self._count = 0
        self._track_id = -1
        self._last = tuple(float(v) for v in box)
        self._tracker.process(self._video.Frame(0, 0.0, img))
        return True

    def update(self, image: np.ndarray) -> tuple[bool, BBox | None]:
        if self._tracker is None:
            raise InputError("gmm_human: call init() before update()")
        self._count += 1
        result = self._tracker.process(self._video.Frame(self._count, self._count / self.fps, as_bgr_image(image)))
        row = self._pick([r for r in result.rows if r.state in _MEASURED])
        if row is None:
            return False, None
        box = tuple(float(v) for v in row.bbox_xywh_px)
        self._last = box
        if row.track_id >= 0:
            self._track_id = int(row.track_id)
        return True, box

    def _pick(self, rows: list) -> object | None:
        """The row (``tracking.human.tracks_io.TrackRow``) of the followed identity, else the nearest one."""
        if self._track_id >= 0:
            mine = [r for r in rows if r.track_id == self._track_id]
            if mine:
                return mine[0]
        if not rows:
            return None
        centre = np.array(bbox_centre(self._last))
        dist = [float(np.hypot(*(np.array(bbox_centre(r.bbox_xywh_px)) - centre))) for r in rows]
        best = int(np.argmin(dist))
        return rows[best] if dist[best] <= self.gate * float(np.hypot(self._last[2], self._last[3])) else None
