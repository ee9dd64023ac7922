"""Binary morphology of masks with square all-ones kernels on the torch path (kornia.morphology), the same
results as OpenCV's ``cv2.dilate`` / ``cv2.erode`` / ``cv2.morphologyEx(MORPH_CLOSE)`` with their default
border (pixels outside the image are ignored: kornia's "geodesic" border), including at the image border.

Masks are (N, H, W) or (H, W) uint8 tensors of any values (0/1, 0/255); the results are uint8 of the same
shape. Kernels are ``size`` x ``size`` pixels of the mask's own grid, ``size`` odd (the anchor is the centre,
as OpenCV's default anchor for odd sizes; even sizes, where OpenCV's anchor is off-centre, are refused).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tracking.errors import InputError


def _run(op: str, mask: Any, size: int) -> Any:
    import torch
    from kornia import morphology

    if size < 1 or size % 2 == 0:
        raise InputError(f"morphology kernel size must be odd and >= 1, got {size}")
    if mask.dtype != torch.uint8 or mask.dim() not in (2, 3):
        raise InputError(f"morphology needs an (N, H, W) or (H, W) uint8 mask, got {tuple(mask.shape)} {mask.dtype}")
    x = mask.reshape(-1, 1, *mask.shape[-2:]).to(torch.float32)  # (N, 1, H, W): kornia's layout
    kernel = torch.ones((size, size), dtype=torch.float32, device=mask.device)
    out = getattr(morphology, op)(x, kernel, engine="shift")  # shifted max/min: the fastest engine, exact
    return out.to(torch.uint8).reshape(mask.shape)


def dilate(mask: Any, size: int = 3) -> Any:
    """Dilation (largest value in the ``size`` x ``size`` neighbourhood), as ``cv2.dilate``."""
    return _run("dilation", mask, size)


def erode(mask: Any, size: int = 3) -> Any:
    """Erosion (smallest value in the neighbourhood), as ``cv2.erode``."""
    return _run("erosion", mask, size)


def close(mask: Any, size: int = 3) -> Any:
    """Closing (dilation, then erosion), as ``cv2.morphologyEx(mask, cv2.MORPH_CLOSE, ones((size, size)))``."""
    return _run("closing", mask, size)


def close_numpy(mask: np.ndarray, size: int, device: Any) -> np.ndarray:
    """:func:`close` of an (H, W) uint8 numpy mask on ``device`` (a ``torch.device``), back as numpy."""
    import torch

    return close(torch.from_numpy(np.ascontiguousarray(mask)).to(device), size).cpu().numpy()
