"""Axis-aligned image boxes ``(x, y, w, h)`` in pixels: the few operations the tracker and its background model
share."""

from __future__ import annotations


def grow(b, frac: float) -> tuple[float, float, float, float]:
    """Box ``b`` grown by ``frac`` of its width and height on every side."""
    x, y, w, h = b
    return (x - frac * w, y - frac * h, w * (1 + 2 * frac), h * (1 + 2 * frac))


def overlaps(a, b) -> bool:
    """Whether boxes ``a`` and ``b`` overlap."""
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def inside_fraction(a, zone) -> float:
    """Fraction of box ``a``'s area inside box ``zone``."""
    ix = max(0.0, min(a[0] + a[2], zone[0] + zone[2]) - max(a[0], zone[0]))
    iy = max(0.0, min(a[1] + a[3], zone[1] + zone[3]) - max(a[1], zone[1]))
    return ix * iy / max(a[2] * a[3], 1e-9)


def gap(a, b) -> float:
    """Largest axis gap (px) between boxes ``a`` and ``b``; 0 when they touch or overlap."""
    gx = max(0.0, max(a[0], b[0]) - min(a[0] + a[2], b[0] + b[2]))
    gy = max(0.0, max(a[1], b[1]) - min(a[1] + a[3], b[1] + b[3]))
    return max(gx, gy)
