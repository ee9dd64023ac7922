"""Sub-pixel position of a control-point target under a click (pixels of the shown frame, distorted).

A checkered target (two black and two white quadrants, the survey marks the demo scene and most sites use) has
its centre where its two edges cross: a saddle of the image intensity. ``cv2.cornerSubPix`` brings a click within
a few pixels of it to the point where the window's gradients are orthogonal to the lines from it; the saddle point
of a quadratic fitted to the slightly blurred intensity of a small window about that point (where the fitted
gradient vanishes) then polishes it — a small window because far targets are foreshortened to a few pixels and a
larger one reaches their outer border. The result is a target centre only if a ring about it crosses the two
edges: around the ring the intensity is dark, bright, dark, bright (four changes about the ring's mid level), the
opposite points of the ring agree (an X, not a T or a blob) and the contrast is above the noise. Anywhere else
(a painted spot, a building corner) the click is kept as the mark (manual), and the reason is said.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

WINDOW_PX = 4  # half-size of cornerSubPix's window (px): a click within ~4 px of the centre converges
SADDLE_RADIUS_PX = 2  # half-size of the quadratic's window (px)
SADDLE_BLUR_PX = 1.0  # σ of the blur before the quadratic fit (px): the fit needs a smooth saddle, not pixel steps
RING_RADIUS_PX = 2.5  # radius of the ring that must cross the target's two edges (px)
RING_SAMPLES = 16
MIN_RING_AGREEMENT = 14  # of the ring's samples, how many must match their opposite's dark / bright class
MIN_CONTRAST_DN = 40.0  # dark-to-bright difference on the ring (8-bit grey levels) below which it is no target
_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-3)


@dataclass(frozen=True)
class Refinement:
    """The mark (px) a click becomes, its shift from the click (px), whether a target centre was found, and why."""

    u_px: float
    v_px: float
    shift_px: float
    target: bool
    reason: str

    def to_dict(self) -> dict:
        return {"u": self.u_px, "v": self.v_px, "shift_px": self.shift_px, "target": self.target,
                "reason": self.reason}


def refine_click(gray: np.ndarray, u_px: float, v_px: float) -> Refinement:
    """Refine a click at (``u_px``, ``v_px``) on the (H, W) uint8 grey image ``gray`` (module docstring)."""
    h, w = gray.shape
    margin = WINDOW_PX + SADDLE_RADIUS_PX + 2
    if not (margin <= u_px < w - margin and margin <= v_px < h - margin):
        return Refinement(u_px, v_px, 0.0, False, "too near the image border to refine: kept as clicked")
    corner = np.array([[[u_px, v_px]]], np.float32)
    cv2.cornerSubPix(gray, corner, (WINDOW_PX, WINDOW_PX), (-1, -1), _CRITERIA)
    u, v = _saddle_point(gray, float(corner[0, 0, 0]), float(corner[0, 0, 1]))
    shift = float(np.hypot(u - u_px, v - v_px))
    if not shift <= WINDOW_PX + 1:
        return Refinement(u_px, v_px, 0.0, False, "no target centre within the window: kept as clicked")
    why = _not_a_cross(gray, u, v)
    if why:
        return Refinement(u_px, v_px, 0.0, False, f"{why}: kept as clicked")
    return Refinement(u, v, shift, True, f"target centre, moved {shift:.2f} px")


def _saddle_point(gray: np.ndarray, u: float, v: float, iterations: int = 10) -> tuple[float, float]:
    """Where the gradient of a quadratic fitted to the blurred window about (u, v) vanishes, iterated (NaN where
    a step leaves the window or the quadratic has no stationary point)."""
    r = SADDLE_RADIUS_PX
    blur = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), SADDLE_BLUR_PX)
    y, x = (a.ravel() for a in np.mgrid[-r:r + 1, -r:r + 1].astype(float))
    A = np.column_stack([np.ones(x.size), x, y, x * x, x * y, y * y])
    for _ in range(iterations):
        patch = cv2.getRectSubPix(blur, (2 * r + 1, 2 * r + 1), (u, v)).astype(float).ravel()
        c = np.linalg.lstsq(A, patch, rcond=None)[0]
        hess = np.array([[2 * c[3], c[4]], [c[4], 2 * c[5]]])
        if abs(np.linalg.det(hess)) < 1e-12:
            return float("nan"), float("nan")
        step = -np.linalg.solve(hess, c[1:3])
        if not np.hypot(*step) <= r:
            return float("nan"), float("nan")
        u, v = u + float(step[0]), v + float(step[1])
        if np.hypot(*step) < 1e-3:
            break
    return u, v


def _not_a_cross(gray: np.ndarray, u: float, v: float) -> str:
    """Why (u, v) is not the centre of a checkered target (module docstring's ring test), or '' when it is."""
    angle = 2 * np.pi * np.arange(RING_SAMPLES) / RING_SAMPLES
    map_x = (u + RING_RADIUS_PX * np.cos(angle)).astype(np.float32)[None, :]
    map_y = (v + RING_RADIUS_PX * np.sin(angle)).astype(np.float32)[None, :]
    ring = cv2.remap(gray.astype(np.float32), map_x, map_y, cv2.INTER_LINEAR).ravel()
    contrast = float(ring.max() - ring.min())
    if contrast < MIN_CONTRAST_DN:
        return f"contrast {contrast:.0f} grey levels about it, no target"
    bright = ring > 0.5 * (ring.max() + ring.min())
    changes = int(np.sum(bright != np.roll(bright, 1)))
    agree = int(np.sum(bright == np.roll(bright, RING_SAMPLES // 2)))
    if changes != 4 or agree < MIN_RING_AGREEMENT:
        return "no checkered target centre here"
    return ""
