"""Vectorised ray-primitive intersections and shading for the demo scene's ray caster.

Rays are ``origin + t * dirs`` with unit ``dirs`` (N, 3) and ``t`` in metres; a miss is ``t = inf``.
``origin`` is (3,) (all rays from one camera centre) or (N, 3) (shadow rays). Frames as the caller's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.scene.spec import LampSpec

INF = np.inf


@dataclass(frozen=True)
class Lighting:
    """Sun, sky and lamps (site frame); irradiance factors are dimensionless (radiance = albedo x irradiance).

    Attributes:
        sun_dir: (3,) vector towards the sun (normalised by ``s``); sun: direct irradiance factor (0 = no
            direct sun, e.g. below the horizon); ambient: sky factor; tint: (3,) colour of sun and sky light;
        lamps: point lights (``photogrammetry.scene.lighting.lamp_irradiance`` gives their falloff).
    """

    sun_dir: tuple[float, float, float] = (0.42, -0.50, 0.76)
    sun: float = 0.80
    ambient: float = 0.32
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    lamps: tuple[LampSpec, ...] = ()

    @property
    def s(self) -> np.ndarray:
        v = np.asarray(self.sun_dir, dtype=float)
        return v / np.linalg.norm(v)

    @property
    def sun_up(self) -> bool:
        """Direct sunlight exists: a positive factor and the sun above the horizon."""
        return self.sun > 0.0 and float(self.s[2]) > 0.0

    def shade(self, normals: np.ndarray, lit: np.ndarray | float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(sun and sky irradiance (N, 3), sky irradiance alone (N, 3)) for (N, 3) unit normals, tinted;
        ``lit`` in 0..1 scales the direct term (0 = in a static shadow). Lamps are not included.

        The sky term is a hemisphere approximation: full on upward faces, 3/4 on walls, 1/2 facing down."""
        sky = self.ambient * (0.75 + 0.25 * normals[:, 2])
        tint = np.asarray(self.tint, dtype=float)
        if not self.sun_up:
            return sky[:, None] * tint, sky[:, None] * tint
        direct = self.sun * np.clip(normals @ self.s, 0.0, None)
        return (sky + direct * lit)[:, None] * tint, sky[:, None] * tint


def plane_z(origin: np.ndarray, dirs: np.ndarray, z0: float = 0.0) -> np.ndarray:
    """(N,) distance to the horizontal plane z = z0 (front side only, t > 1e-9)."""
    oz = origin[..., 2] if origin.ndim > 1 else origin[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (z0 - oz) / dirs[:, 2]
    return np.where(t > 1e-9, t, INF)


def plane(origin: np.ndarray, dirs: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(N,) distance to the plane through ``point`` (3,) with ``normal`` (3,) (either side)."""
    denom = dirs @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((point - origin) @ normal) / denom if origin.ndim == 1 else np.einsum(
            "ij,j->i", point - origin, normal) / denom
    return np.where(np.isfinite(t) & (t > 1e-9), t, INF)


def boxes(origin: np.ndarray, dirs: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned boxes (slab method): (t (N,), index of the box hit (N,) or -1). ``lo``, ``hi``: (M, 3)."""
    n = dirs.shape[0]
    best = np.full(n, INF)
    idx = np.full(n, -1, dtype=np.int64)
    o = [origin[..., k] if origin.ndim > 1 else origin[k] for k in range(3)]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = [1.0 / np.ascontiguousarray(dirs[:, k]) for k in range(3)]
        for m in range(lo.shape[0]):
            tmin = np.full(n, -INF)
            tmax = np.full(n, INF)
            for k in range(3):
                t1 = (lo[m, k] - o[k]) * inv[k]
                t2 = (hi[m, k] - o[k]) * inv[k]
                np.fmax(tmin, np.fmin(t1, t2), out=tmin)
                np.fmin(tmax, np.fmax(t1, t2), out=tmax)
            hit = (tmax >= tmin) & (tmin > 1e-6) & (tmin < best)
            best[hit] = tmin[hit]
            idx[hit] = m
    return best, idx


def box_normals(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N, 3) outward normals of the box faces nearest to ``points`` (N, 3) (lo, hi: (N, 3))."""
    d = np.concatenate([np.abs(points - lo), np.abs(points - hi)], axis=1)
    face = np.argmin(d, axis=1)
    n = np.zeros_like(points)
    axis = face % 3
    n[np.arange(points.shape[0]), axis] = np.where(face < 3, -1.0, 1.0)
    return n


def vertical_cylinders(origin: np.ndarray, dirs: np.ndarray, xy: np.ndarray, radius: np.ndarray,
                       z_top: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertical cylinders standing on z = 0 (side surface; tops ignored, they are thin poles).
    ``xy`` (M, 2), ``radius`` (M,), ``z_top`` (M,). Returns (t (N,), index (N,) or -1)."""
    n = dirs.shape[0]
    best = np.full(n, INF)
    idx = np.full(n, -1, dtype=np.int64)
    dx, dy = dirs[:, 0], dirs[:, 1]
    a = dx * dx + dy * dy
    for m in range(xy.shape[0]):
        ox = origin[..., 0] - xy[m, 0]
        oy = origin[..., 1] - xy[m, 1]
        b = ox * dx + oy * dy
        c = ox * ox + oy * oy - radius[m] ** 2
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(disc)) / a
        z = (origin[..., 2] if origin.ndim > 1 else origin[2]) + t * dirs[:, 2]
        hit = (disc > 0) & (t > 1e-6) & (z >= 0) & (z <= z_top[m]) & (t < best)
        best = np.where(hit, t, best)
        idx = np.where(hit, m, idx)
    return best, idx


def capsules(origin: np.ndarray, dirs: np.ndarray, a: np.ndarray, b: np.ndarray, r: np.ndarray,
             subsets: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Nearest capsule hit: (t (N,), index (N,) or -1). ``a``, ``b``: (M, 3) segment ends, ``r``: (M,).

    ``subsets[m]`` (optional) lists the ray indices that can possibly hit capsule m (screen-space culling).
    """
    n = dirs.shape[0]
    best = np.full(n, INF)
    idx = np.full(n, -1, dtype=np.int64)
    cols = [np.ascontiguousarray(dirs[:, k]) for k in range(3)]
    ocols = [np.ascontiguousarray(origin[:, k]) for k in range(3)] if origin.ndim > 1 else list(origin)
    for m in range(a.shape[0]):
        sel = subsets[m] if subsets is not None else np.arange(n)
        if sel.size == 0:
            continue
        d = [c[sel] for c in cols]
        o = [c[sel] for c in ocols] if origin.ndim > 1 else ocols
        t = capsule_distance(o, d, a[m], b[m], float(r[m]))
        cur = best[sel]
        better = t < cur
        best[sel] = np.where(better, t, cur)
        idx[sel] = np.where(better, m, idx[sel])
    return best, idx


def capsule_distance(o, d, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Distance along unit rays to one capsule (segment a-b, radius r), inf on a miss; shaped as ``d[0]``.

    ``o``: ray origins as three scalars or three arrays (x, y, z); ``d``: directions as three arrays, all of
    one shape (any).
    """
    dx, dy, dz = d
    bax, bay, baz = (float(v) for v in (b - a))
    oax, oay, oaz = o[0] - a[0], o[1] - a[1], o[2] - a[2]
    baba = bax * bax + bay * bay + baz * baz
    bard = dx * bax + dy * bay + dz * baz
    baoa = oax * bax + oay * bay + oaz * baz
    rdoa = dx * oax + dy * oay + dz * oaz
    oaoa = oax * oax + oay * oay + oaz * oaz
    n = dx.shape
    t = np.full(n, INF)
    if baba > 1e-12:
        A = baba - bard * bard
        B = baba * rdoa - baoa * bard
        C = baba * oaoa - baoa * baoa - r * r * baba
        h = B * B - A * C
        with np.errstate(invalid="ignore", divide="ignore"):
            tb = (-B - np.sqrt(h)) / A
        y = baoa + tb * bard
        body = (h >= 0) & (A > 1e-12) & (y > 0) & (y < baba) & (tb > 1e-6)
        t = np.where(body, tb, t)
        use_b = y >= baba
    else:
        body = np.zeros(n, dtype=bool)
        use_b = np.zeros(n, dtype=bool)
    # end caps: the sphere at a (y <= 0) or at b (y >= baba); for a at b, (o - b) = oa - ba
    ocx = np.where(use_b, oax - bax, oax)
    ocy = np.where(use_b, oay - bay, oay)
    ocz = np.where(use_b, oaz - baz, oaz)
    Bc = dx * ocx + dy * ocy + dz * ocz
    hc = Bc * Bc - (ocx * ocx + ocy * ocy + ocz * ocz - r * r)
    with np.errstate(invalid="ignore"):
        tc = -Bc - np.sqrt(hc)
    cap = ~body & (hc >= 0) & (tc > 1e-6)
    return np.where(cap, tc, t)


def capsule_normals(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 3) unit outward normals at surface ``points`` (N, 3) of capsules with ends ``a``, ``b`` (N, 3)."""
    ba = b - a
    pa = points - a
    baba = (ba * ba).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        h = np.clip(np.where(baba > 0, (pa * ba).sum(axis=1) / baba, 0.0), 0.0, 1.0)
    n = pa - h[:, None] * ba
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def hash01(ix: np.ndarray, iy: np.ndarray, seed: int) -> np.ndarray:
    """Deterministic pseudo-random values in [0, 1) for integer lattice points (same shape as ix)."""
    h = (ix.astype(np.int64) * 374761393 + iy.astype(np.int64) * 668265263 + seed * 1442695041) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF).astype(np.float64) / float(0x1000000)


def value_noise(x: np.ndarray, y: np.ndarray, cell_m: float, seed: int) -> np.ndarray:
    """Smooth value noise in [0, 1) with lattice spacing ``cell_m`` (same shape as x)."""
    gx, gy = x / cell_m, y / cell_m
    ix, iy = np.floor(gx), np.floor(gy)
    fx, fy = gx - ix, gy - iy
    fx = fx * fx * (3 - 2 * fx)
    fy = fy * fy * (3 - 2 * fy)
    v00 = hash01(ix, iy, seed)
    v10 = hash01(ix + 1, iy, seed)
    v01 = hash01(ix, iy + 1, seed)
    v11 = hash01(ix + 1, iy + 1, seed)
    return (v00 * (1 - fx) + v10 * fx) * (1 - fy) + (v01 * (1 - fx) + v11 * fx) * fy


def fractal_noise(x: np.ndarray, y: np.ndarray, cell_m: float, octaves: int, seed: int) -> np.ndarray:
    """Sum of ``octaves`` value-noise layers (halving cell size, halving amplitude), in [0, 1)."""
    total = np.zeros_like(x, dtype=np.float64)
    amp, norm = 1.0, 0.0
    for k in range(octaves):
        total += amp * value_noise(x, y, cell_m / 2**k, seed + 7919 * k)
        norm += amp
        amp *= 0.5
    return total / norm
