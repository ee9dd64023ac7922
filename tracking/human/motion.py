"""Motion confirmation of foreground blobs: good features to track + pyramidal Lucas-Kanade, forward-backward.

For a blob of the current frame, corners inside its mask are tracked back to the previous frame and forward
again; points whose round trip misses by more than ``fb_max_px`` are dropped. The blob's image motion is the
median displacement of the survivors. The tracker accumulates these per track: a walking person moves
coherently (net displacement close to the path length), swaying vegetation or a flag oscillates (net
displacement small against the path), an illumination change or a flat shadow has no trackable corners.
Crops of the region only are processed, so the cost does not depend on the frame size.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracking.errors import InputError


@dataclass(frozen=True)
class MotionSettings:
    """Lucas-Kanade motion confirmation parameters.

    max_corners: corners per blob. quality_level, min_distance_px: goodFeaturesToTrack parameters.
    window_px: LK window side. pyramid_levels: LK pyramid levels. fb_max_px: forward-backward tolerance.
    search_margin_px: the crop extends this far beyond the blob (largest motion between frames).
    min_points: fewer surviving points than this = no motion measurement.
    """

    max_corners: int = 40
    quality_level: float = 0.01
    min_distance_px: float = 3.0
    window_px: int = 15
    pyramid_levels: int = 3
    fb_max_px: float = 1.0
    search_margin_px: int = 40
    min_points: int = 4

    def __post_init__(self) -> None:
        if self.max_corners < 1 or self.min_points < 1 or self.window_px < 3 or self.pyramid_levels < 0:
            raise InputError("MotionSettings: max_corners, min_points >= 1, window_px >= 3, pyramid_levels >= 0")


@dataclass(frozen=True)
class BlobMotion:
    """Image motion of a blob between the previous and the current frame.

    flow_px: (2,) median displacement previous -> current (u, v) in px; NaN when not measured.
    n_points: corners that survived the forward-backward check.
    spread_px: median absolute deviation of the surviving displacements (px; coherence of the motion).
    """

    flow_px: np.ndarray
    n_points: int
    spread_px: float

    @property
    def measured(self) -> bool:
        return bool(np.all(np.isfinite(self.flow_px)))


NO_MOTION = BlobMotion(np.full(2, np.nan), 0, np.nan)


def blob_motion(prev_gray: np.ndarray, gray: np.ndarray, mask: np.ndarray, x0: int, y0: int,
                settings: MotionSettings | None = None) -> BlobMotion:
    """Motion of the blob ``mask`` (uint8/bool crop whose top-left pixel is (x0, y0) in ``gray``).

    prev_gray, gray: (H, W) uint8 previous and current frames (same size). Returns ``NO_MOTION`` when the blob
    has too few trackable corners.
    """
    s = settings or MotionSettings()
    if prev_gray.shape != gray.shape or gray.ndim != 2:
        raise InputError(f"blob_motion: prev and current grey frames must match, got {prev_gray.shape}, {gray.shape}")
    H, W = gray.shape
    h, w = mask.shape
    m = s.search_margin_px
    xa, ya, xb, yb = max(0, x0 - m), max(0, y0 - m), min(W, x0 + w + m), min(H, y0 + h + m)
    cur = gray[ya:yb, xa:xb]
    prev = prev_gray[ya:yb, xa:xb]
    crop_mask = np.zeros(cur.shape, np.uint8)
    mx, my = x0 - xa, y0 - ya
    sub = (mask > 0).astype(np.uint8)[max(0, -my):, max(0, -mx):]
    crop_mask[max(0, my):max(0, my) + sub.shape[0], max(0, mx):max(0, mx) + sub.shape[1]] = \
        sub[:crop_mask.shape[0] - max(0, my), :crop_mask.shape[1] - max(0, mx)]
    pts = cv2.goodFeaturesToTrack(cur, s.max_corners, s.quality_level, s.min_distance_px, mask=crop_mask)
    if pts is None or len(pts) < s.min_points:
        return NO_MOTION
    lk = {"winSize": (s.window_px, s.window_px), "maxLevel": s.pyramid_levels,
          "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)}
    back, st1, _ = cv2.calcOpticalFlowPyrLK(cur, prev, pts, None, **lk)
    fwd, st2, _ = cv2.calcOpticalFlowPyrLK(prev, cur, back, None, **lk)
    ok = (st1.ravel() == 1) & (st2.ravel() == 1)
    fb = np.linalg.norm((fwd - pts).reshape(-1, 2), axis=1)
    ok &= fb <= s.fb_max_px
    if ok.sum() < s.min_points:
        return NO_MOTION
    disp = (pts - back).reshape(-1, 2)[ok]
    flow = np.median(disp, axis=0)
    spread = float(np.median(np.linalg.norm(disp - flow, axis=1)))
    return BlobMotion(flow.astype(np.float64), int(ok.sum()), spread)
