"""Validation of the optional per-row measurement arrays the tracker's tables carry (NaN where not measured)."""

from __future__ import annotations

import numpy as np

from tracking.errors import InputError


def optional_rows(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``value`` as a float64 array of ``shape``, or all NaN when None (nothing measured); InputError naming
    ``name`` when its shape is wrong. NaN entries are allowed: they mark rows without the measurement."""
    out = np.full(shape, np.nan) if value is None else np.asarray(value, dtype=np.float64)
    if out.shape != shape:
        raise InputError(f"{name} must have shape {shape}, got {out.shape}")
    return out
