"""Shape and value contracts with readable errors (used by the core types' constructors)."""

from __future__ import annotations

import numpy as np

from photogrammetry.errors import InputError


def as_float_array(value, name: str, shape: tuple[int | None, ...], *, allow_nan: bool = False) -> np.ndarray:
    """Return ``value`` as a read-only float64 array of the given shape (None = any length).

    Raises InputError naming ``name``, the expected shape and what came, or when values are not finite
    (NaN allowed only with ``allow_nan``; inf never).
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: expected numbers of shape {_fmt(shape)}, got {type(value).__name__}") from exc
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise InputError(f"{name}: expected shape {_fmt(shape)}, got {arr.shape}")
    bad = np.isinf(arr) if allow_nan else ~np.isfinite(arr)
    if bad.any():
        what = "inf" if allow_nan else "NaN/inf"
        raise InputError(f"{name}: {int(bad.sum())} {what} value(s) at index {tuple(np.argwhere(bad)[0])}")
    arr.setflags(write=False)
    return arr


def as_int_array(value, name: str, length: int | None = None) -> np.ndarray:
    """Return a read-only 1-D int64 array; raises InputError on non-integers or a wrong length."""
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise InputError(f"{name}: expected a 1-D sequence of integers, got shape {arr.shape}")
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        as_float = arr.astype(np.float64)
        if not np.all(np.isfinite(as_float)) or np.any(as_float != np.round(as_float)):
            raise InputError(f"{name}: expected integers, got {arr.dtype} values")
    arr = arr.astype(np.int64)
    if length is not None and arr.shape[0] != length:
        raise InputError(f"{name}: expected {length} values, got {arr.shape[0]}")
    arr.setflags(write=False)
    return arr


def check_covariances(cov: np.ndarray, name: str) -> None:
    """Raise InputError unless every (..., k, k) matrix is symmetric positive semi-definite."""
    if not np.allclose(cov, np.swapaxes(cov, -1, -2), rtol=1e-6, atol=1e-12):
        raise InputError(f"{name}: covariance matrices must be symmetric")
    if cov.size and np.any(np.linalg.eigvalsh(cov) < -1e-9 * max(1.0, float(np.abs(cov).max()))):
        raise InputError(f"{name}: covariance matrices must be positive semi-definite")


def _fmt(shape: tuple[int | None, ...]) -> str:
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
