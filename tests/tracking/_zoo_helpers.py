"""Synthetic scenes for the tracker-zoo tests: a textured orange square gliding over a grey background."""

from __future__ import annotations

import cv2
import numpy as np

SIZE_PX = 32
"""Side of the square, px (OpenCV's MOSSE reports every update as lost for boxes under 32 px)."""


def background(height: int = 120, width: int = 160, seed: int = 0) -> np.ndarray:
    """(H, W, 3) uint8 BGR low-contrast grey noise (the empty scene)."""
    rng = np.random.default_rng(seed)
    return np.clip(110 + rng.normal(0, 4, (height, width, 3)), 0, 255).astype(np.uint8)


def object_patch(seed: int = 1) -> np.ndarray:
    """(SIZE_PX, SIZE_PX, 3) orange patch of 4x4 random-brightness blocks (trackable by every method).

    The texture matters: with a symmetric one (a cross) or a smooth one OpenCV's MOSSE reports every
    moving frame as lost.
    """
    rng = np.random.default_rng(seed)
    shade = cv2.resize(rng.uniform(0.4, 1.0, (4, 4)), (SIZE_PX, SIZE_PX), interpolation=cv2.INTER_NEAREST)
    patch = np.array((30.0, 130.0, 240.0))[None, None, :] * shade[:, :, None]  # BGR orange: hue ≈ 26°
    return np.clip(patch, 0, 255).astype(np.uint8)


def scene(n_frames: int = 30, step_px: float = 2.0, seed: int = 0, hidden: range | None = None):
    """Frames and true boxes of the square moving right and down by ``step_px`` per frame.

    Returns (frames: list of (120, 160, 3) uint8, boxes: (n, 4) float64 true (x, y, w, h) with NaN rows
    where the object is hidden (``hidden`` frame indices: it is simply not drawn), bg (120, 160, 3)).
    """
    bg = background(seed=seed)
    patch = object_patch(seed + 1)
    rng = np.random.default_rng(seed + 2)
    frames, boxes = [], np.full((n_frames, 4), np.nan)
    for k in range(n_frames):
        x, y = 20 + round(step_px * k), 30 + round(0.5 * step_px * k)
        img = bg.copy()
        if hidden is None or k not in hidden:
            img[y:y + SIZE_PX, x:x + SIZE_PX] = patch
            boxes[k] = (x, y, SIZE_PX, SIZE_PX)
        noise = rng.normal(0, 1.5, img.shape)
        frames.append(np.clip(img + noise, 0, 255).astype(np.uint8))
    return frames, boxes, bg
