"""Procedural and photographic albedo textures of the static world (linear RGB albedo in 0..1).

Every texture is a pure function of surface coordinates in metres and a seed, so a world looks the same
wherever and however often it is sampled. Ground textures take site (x, y); wall textures take the face's
in-plane coordinates (s, t) (s horizontal along the face, t up, or the second horizontal axis on a top face).
Scales follow the real material (slab, brick, pebble, blade sizes) so that their image contrast and spatial
frequency at a camera's ground sampling distance is what a tracker meets outdoors.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene.raycast import fractal_noise, hash01, value_noise

SKY = np.array([0.55, 0.66, 0.82])
"""Linear radiance of the clear sky under the nominal ambient factor (0.32)."""


def paving(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Concrete paving slabs (0.6 m x 0.4 m, running bond) with grout, per-slab tint and fine grain."""
    row = np.floor(y / 0.4)
    xs = x + 0.3 * (row % 2)
    col = np.floor(xs / 0.6)
    fu, fv = xs / 0.6 - col, y / 0.4 - row
    grout = (np.minimum(fu, 1 - fu) * 0.6 < 0.008) | (np.minimum(fv, 1 - fv) * 0.4 < 0.008)
    tint = 0.8 + 0.35 * hash01(col, row, seed + 11)
    grain = fractal_noise(x, y, 0.06, 3, seed + 13)
    stains = fractal_noise(x, y, 2.5, 2, seed + 17)
    lum = tint * (0.72 + 0.5 * grain) * (0.8 + 0.35 * stains)
    lum = np.where(grout, 0.35 + 0.2 * grain, lum)
    base = np.array([0.40, 0.38, 0.34])
    warm = 0.03 * (hash01(col, row, seed + 19) - 0.5)
    return lum[:, None] * (base + np.array([warm, 0 * warm, -warm]).T)


def asphalt(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Worn asphalt: dark binder (albedo ~0.09) with 1 cm aggregate grain, sparse light chippings, metre-scale
    wear patches and a few dark tar-sealed cracks (a noise contour, kept only in sparse patches)."""
    grain = fractal_noise(x, y, 0.012, 2, seed + 43)
    chip = hash01(np.floor(x / 0.008), np.floor(y / 0.008), seed + 47) > 0.965
    wear = fractal_noise(x, y, 1.8, 3, seed + 53)
    crack_field = fractal_noise(x, y, 0.9, 2, seed + 59)
    crack = (np.abs(crack_field - 0.5) < 0.004) & (value_noise(x, y, 2.5, seed + 61) > 0.72)
    lum = (0.075 + 0.05 * grain) * (0.8 + 0.45 * wear) + 0.10 * chip
    lum = np.where(crack, 0.035, lum)
    return lum[:, None] * np.array([1.0, 1.0, 1.04])


def gravel(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Loose gravel: pebbles of ~3 cm (a jittered-grid Voronoi partition) with per-pebble tint 0.18–0.50,
    shaded darker towards their rims, dark soil in the gaps between them."""
    cell = 0.03
    gx, gy = x / cell, y / cell
    ix, iy = np.floor(gx), np.floor(gy)
    f1 = np.full(x.shape, np.inf)
    f2 = np.full(x.shape, np.inf)
    own = np.zeros(x.shape)
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            cx, cy = ix + dx, iy + dy
            px = cx + 0.15 + 0.7 * hash01(cx, cy, seed + 61)
            py = cy + 0.15 + 0.7 * hash01(cx, cy, seed + 67)
            d = np.hypot(gx - px, gy - py)
            tint = hash01(cx, cy, seed + 71)
            closer = d < f1
            f2 = np.where(closer, f1, np.minimum(f2, d))
            own = np.where(closer, tint, own)
            f1 = np.where(closer, d, f1)
    edge = np.clip((f2 - f1) / 0.25, 0.0, 1.0)
    stone = (0.18 + 0.32 * own) * (0.55 + 0.45 * edge)
    lum = np.where(f2 - f1 < 0.06, 0.07, stone)
    warm = 0.04 * (own - 0.5)
    return lum[:, None] * (np.array([0.95, 0.92, 0.85]) + np.stack([warm, 0 * warm, -warm], axis=1))


def grass(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Lawn: green blades (anisotropic noise at a few mm), darker clumps at 10 cm and dry yellowish patches
    at a few metres; albedo ~0.05–0.15 in green."""
    blades = value_noise(x * 3.0, y, 0.01, seed + 73)
    clumps = fractal_noise(x, y, 0.12, 2, seed + 79)
    dry = np.clip((fractal_noise(x, y, 3.0, 2, seed + 83) - 0.45) * 2.5, 0.0, 1.0)
    lum = (0.55 + 0.7 * blades) * (0.65 + 0.6 * clumps)
    green = np.array([0.055, 0.115, 0.035])
    straw = np.array([0.16, 0.14, 0.07])
    base = green[None, :] * (1 - dry[:, None]) + straw[None, :] * dry[:, None]
    return lum[:, None] * base


def brick(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    """Red bricks (0.25 m x 0.075 m, running bond) with per-brick tint and light mortar joints."""
    row = np.floor(z / 0.075)
    ss = s + 0.125 * (row % 2)
    col = np.floor(ss / 0.25)
    mortar = ((z / 0.075 - row) < 0.14) | ((ss / 0.25 - col) < 0.045)
    tint = 0.75 + 0.5 * hash01(col, row, seed + 23)
    grain = value_noise(s, z, 0.02, seed + 29)
    bricks = (tint * (0.85 + 0.3 * grain))[:, None] * np.array([0.42, 0.20, 0.13])
    mortar_col = (0.45 + 0.1 * grain)[:, None] * np.array([0.85, 0.82, 0.76])
    return np.where(mortar[:, None], mortar_col, bricks)


def wood(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    """Horizontal planks (0.15 m) with dark gaps, per-plank tint and grain along the plank."""
    plank = np.floor(z / 0.15)
    gap = (z / 0.15 - plank) < 0.06
    grain = value_noise(s * 0.15, z * 6.0, 0.02, seed + 31)
    tint = 0.8 + 0.4 * hash01(plank, np.floor(s), seed + 37)
    lum = np.where(gap, 0.25, tint * (0.75 + 0.4 * grain))
    return lum[:, None] * np.array([0.50, 0.35, 0.20])


def concrete(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    """Cast concrete: grey with blotchy fractal variation."""
    lum = 0.45 + 0.3 * fractal_noise(s, z, 0.08, 3, seed + 41)
    return lum[:, None] * np.array([0.60, 0.60, 0.58])


def plaster(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    """Off-white rendered wall (albedo ~0.55): faint trowel mottling and rain streaks darkening downwards."""
    mottle = fractal_noise(s, z, 0.25, 3, seed + 89)
    streak = value_noise(s * 8.0, z * 0.5, 0.5, seed + 97)
    lum = (0.50 + 0.10 * mottle) * (1.0 - 0.10 * streak * np.clip(1.5 - z / 2.0, 0.0, 1.0))
    return lum[:, None] * np.array([0.98, 0.95, 0.88])


def metal(s: np.ndarray, z: np.ndarray, seed: int, colour: np.ndarray) -> np.ndarray:
    """Painted corrugated sheet: ``colour`` (N, 3) with 7.6 cm vertical ribs (±8 % shading) and light grime."""
    rib = np.cos(2 * np.pi * s / 0.076)
    grime = fractal_noise(s, z, 0.4, 2, seed + 101)
    lum = (0.94 + 0.08 * rib) * (0.9 + 0.15 * grime)
    return lum[:, None] * colour


def glass(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    """Window glass: dark (albedo ~0.05) with a slight sky tint (a diffuse stand-in for the reflected sky)
    and faint smooth reflections."""
    refl = fractal_noise(s, z, 0.6, 2, seed + 103)
    return (0.03 + 0.03 * refl)[:, None] + (0.04 + 0.03 * refl)[:, None] * SKY[None, :]


SHARED_DATA_ENV = "STEREOTRACK_SHARED_DATA"


def shared_data_dir() -> Path:
    """The real-data folder: ``$STEREOTRACK_SHARED_DATA`` if set, else ``../shared/data`` beside the
    repository (where the development workspace keeps the MEVA frames)."""
    env = os.environ.get(SHARED_DATA_ENV)
    return Path(env) if env else Path(__file__).resolve().parents[2].parent / "shared" / "data"


def photo_path(path: str) -> Path:
    """The file of a ``WorldSpec.photo``: an absolute path as it is, a relative one inside
    ``shared_data_dir()`` (so a spec names the same photo on every machine)."""
    p = Path(path)
    return p if p.is_absolute() else shared_data_dir() / p


def load_photo(path: str) -> np.ndarray:
    """An RGB image file (PNG, JPEG, ...; see ``photo_path``) as a (H, W, 3) float32 albedo map: sRGB
    decoded to linear and mapped affinely to 0.03..0.65 (a photograph's white is sky or paint, not a
    perfect reflector). Raises InputError naming the file when it is missing or unreadable."""
    import cv2

    path = photo_path(path)
    if not Path(path).is_file():
        raise InputError(f"photo texture {path}: no such file (a relative photo lives in the real-data folder: "
                         f"set {SHARED_DATA_ENV} or keep ../shared/data beside the repository)")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"photo texture {path}: not a readable image")
    v = img[..., ::-1].astype(np.float32) / 255.0
    linear = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return (0.03 + 0.62 * linear).astype(np.float32)


def photo(image: np.ndarray, u: np.ndarray, v: np.ndarray, m_per_px: float) -> np.ndarray:
    """Albedo (N, 3) of ``image`` (H, W, 3) mapped onto a plane: surface coordinates ``u``, ``v`` (m) land at
    pixel (u, v) / ``m_per_px``; the image repeats mirrored (no seams), bilinear interpolation."""
    h, w = image.shape[:2]
    px, py = u / m_per_px - 0.5, -v / m_per_px - 0.5
    x0, y0 = np.floor(px), np.floor(py)
    fx, fy = (px - x0)[:, None], (py - y0)[:, None]

    def mirror(i: np.ndarray, n: int) -> np.ndarray:
        i = np.mod(i.astype(np.int64), 2 * n)
        return np.where(i < n, i, 2 * n - 1 - i)

    xa, xb = mirror(x0, w), mirror(x0 + 1, w)
    ya, yb = mirror(y0, h), mirror(y0 + 1, h)
    top = image[ya, xa] * (1 - fx) + image[ya, xb] * fx
    bottom = image[yb, xa] * (1 - fx) + image[yb, xb] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float64)


GROUND_TEXTURES = {"paving": paving, "asphalt": asphalt, "gravel": gravel, "grass": grass}
WALL_TEXTURES = {"brick": brick, "wood": wood, "concrete": concrete, "plaster": plaster, "glass": glass}
