"""The static courtyard: textured ground, walls, crates, poles and surveyed targets (site frame, metres).

Targets are flat plates whose centre is the surveyed point: a white square of side ``2 * half_m`` holding a
black disk of radius ``0.8 * half_m`` with two opposite white quadrants, so the centre is a saddle point
(an X corner) that a marker or ``cv2.cornerSubPix`` finds to a fraction of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.scene import raycast
from photogrammetry.scene.raycast import Lighting

SKY = np.array([0.55, 0.66, 0.82])
WHITE, BLACK = 0.85, 0.035
BRICK, WOOD, CONCRETE = 0, 1, 2
KIND_SKY, KIND_GROUND, KIND_BOX, KIND_POLE = 0, 1, 2, 3


@dataclass(frozen=True)
class Target:
    """A surveyed plate: ``centre`` (3,), in-plane axes ``e1``, ``e2`` (3,) (normal = e1 x e2 faces the
    cameras), half side ``half_m``, role ``control`` or ``check``."""

    id: str
    centre: tuple[float, float, float]
    e1: tuple[float, float, float]
    e2: tuple[float, float, float]
    half_m: float
    role: str

    @property
    def normal(self) -> np.ndarray:
        return np.cross(self.e1, self.e2)


@dataclass(frozen=True)
class StaticWorld:
    """Everything that does not move.

    Attributes:
        box_lo, box_hi: (M, 3) corners of axis-aligned boxes; box_material: (M,) BRICK/WOOD/CONCRETE.
        pole_xy: (P, 2), pole_r: (P,), pole_top: (P,) vertical poles standing on the ground.
        targets: the surveyed plates. seed: texture seed.
    """

    box_lo: np.ndarray
    box_hi: np.ndarray
    box_material: np.ndarray
    pole_xy: np.ndarray
    pole_r: np.ndarray
    pole_top: np.ndarray
    targets: tuple[Target, ...]
    seed: int


def _ground_target(tid: str, x: float, y: float, angle_deg: float, role: str) -> Target:
    # plates grow with range so that their foreshortened image stays >= ~12 px tall at 1024 x 768
    a = np.radians(angle_deg)
    half = 0.25 if y < 10.0 else 0.35
    return Target(tid, (x, y, 0.0), (np.cos(a), np.sin(a), 0.0), (-np.sin(a), np.cos(a), 0.0), half, role)


def _front_target(tid: str, x: float, y: float, z: float, half: float, role: str) -> Target:
    # on a face with outward normal -y (facing the cameras): e1 = +x, e2 = +z gives normal e1 x e2 = -y
    return Target(tid, (x, y, z), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), half, role)


def courtyard(seed: int = 0) -> StaticWorld:
    """The demo courtyard in front of the rig (cameras at y = 0 looking towards +y)."""
    boxes = [
        ((-14.0, 21.0, 0.0), (14.0, 21.5, 3.2), BRICK),  # back wall
        ((-8.0, 4.0, 0.0), (-7.5, 21.5, 3.6), BRICK),  # left wall
        ((7.0, 4.0, 0.0), (7.5, 21.5, 3.0), BRICK),  # right wall
        ((-2.5, 14.0, 0.0), (-1.7, 14.8, 0.9), WOOD),  # crate A
        ((2.6, 15.0, 0.0), (3.4, 15.6, 1.0), WOOD),  # crate B
        ((-5.5, 10.5, 0.0), (-4.6, 11.3, 0.7), WOOD),  # crate C
        ((-2.9, 7.9, 0.0), (-1.9, 8.5, 0.5), CONCRETE),  # planter in front of track 1
        ((4.0, 8.5, 0.0), (5.6, 8.9, 0.45), CONCRETE),  # bench block
    ]
    targets = (
        _ground_target("T01", -2.0, 7.2, 10.0, "control"),
        _ground_target("T02", 2.2, 7.6, -15.0, "control"),
        _ground_target("T03", -0.3, 8.8, 30.0, "check"),
        _ground_target("T04", -3.2, 12.6, 0.0, "control"),
        _ground_target("T05", 3.1, 12.2, 20.0, "control"),
        _ground_target("T06", 0.5, 13.6, -25.0, "control"),
        _ground_target("T07", -1.6, 16.4, 5.0, "check"),
        _ground_target("T08", 1.9, 17.2, -10.0, "control"),
        _front_target("T09", -2.1, 14.0, 0.5, 0.15, "control"),
        _front_target("T10", 3.0, 15.0, 0.55, 0.15, "check"),
        _front_target("T11", -3.0, 21.0, 0.75, 0.2, "control"),
        _front_target("T12", 0.8, 21.0, 0.95, 0.2, "check"),
        _front_target("T13", 3.6, 21.0, 0.6, 0.2, "control"),
    )
    return StaticWorld(
        box_lo=np.array([b[0] for b in boxes]),
        box_hi=np.array([b[1] for b in boxes]),
        box_material=np.array([b[2] for b in boxes]),
        pole_xy=np.array([[1.5, 8.2], [-4.0, 17.5], [5.2, 12.5]]),
        pole_r=np.array([0.06, 0.08, 0.05]),
        pole_top=np.array([4.0, 4.5, 3.2]),
        targets=targets,
        seed=int(seed),
    )


@dataclass(frozen=True)
class StaticHits:
    """The static scene seen along a set of rays.

    Attributes:
        t: (N,) distance to the first static surface (inf = sky), m.
        rgb: (N, 3) linear radiance (albedo x irradiance), float32.
        shadow_factor: (N,) factor that turns the radiance into its value in a shadow (sky light only).
        kind: (N,) KIND_* of the surface hit.
    """

    t: np.ndarray
    rgb: np.ndarray
    shadow_factor: np.ndarray
    kind: np.ndarray


def intersect_static(world: StaticWorld, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                        np.ndarray]:
    """(t (N,), kind (N,), index of the box or pole (N,)) of the first static surface along each ray."""
    tg = raycast.plane_z(origin, dirs, 0.0)
    tb, ib = raycast.boxes(origin, dirs, world.box_lo, world.box_hi)
    tp, ip = raycast.vertical_cylinders(origin, dirs, world.pole_xy, world.pole_r, world.pole_top)
    t = np.minimum(np.minimum(tg, tb), tp)
    kind = np.full(t.shape, KIND_SKY, dtype=np.int8)
    kind[np.isfinite(tg) & (tg <= t)] = KIND_GROUND
    kind[np.isfinite(tb) & (tb <= t)] = KIND_BOX
    kind[np.isfinite(tp) & (tp <= t)] = KIND_POLE
    index = np.where(kind == KIND_BOX, ib, np.where(kind == KIND_POLE, ip, -1))
    return t, kind, index


def in_static_shadow(world: StaticWorld, points: np.ndarray, sun: np.ndarray) -> np.ndarray:
    """(N,) True where the sun is hidden from ``points`` (N, 3) by a box or a pole."""
    dirs = np.broadcast_to(sun, points.shape)
    start = points + 1e-4 * sun
    tb, _ = raycast.boxes(start, dirs, world.box_lo, world.box_hi)
    tp, _ = raycast.vertical_cylinders(start, dirs, world.pole_xy, world.pole_r, world.pole_top)
    return np.isfinite(tb) | np.isfinite(tp)


def render_static(world: StaticWorld, lighting: Lighting, origin: np.ndarray, dirs: np.ndarray,
                  chunk: int = 262144) -> StaticHits:
    """Shade the static scene along unit rays ``dirs`` (N, 3) from ``origin`` (3,), in chunks."""
    n = dirs.shape[0]
    t_all = np.empty(n)
    rgb_all = np.empty((n, 3), dtype=np.float32)
    fac_all = np.empty(n, dtype=np.float32)
    kind_all = np.empty(n, dtype=np.int8)
    for s in range(0, n, chunk):
        d = dirs[s:s + chunk].astype(np.float64)
        t, kind, index = intersect_static(world, origin, d)
        rgb = np.tile(SKY, (d.shape[0], 1))
        fac = np.ones(d.shape[0])
        hit = np.isfinite(t)
        p = origin + t[hit, None] * d[hit]
        k, ix = kind[hit], index[hit]
        normals = np.zeros_like(p)
        normals[k == KIND_GROUND] = (0.0, 0.0, 1.0)
        isbox = k == KIND_BOX
        normals[isbox] = raycast.box_normals(p[isbox], world.box_lo[ix[isbox]], world.box_hi[ix[isbox]])
        ispole = k == KIND_POLE
        radial = p[ispole, :2] - world.pole_xy[ix[ispole]]
        normals[ispole, :2] = radial / np.linalg.norm(radial, axis=1, keepdims=True)
        albedo = _albedo(world, p, k, ix, normals)
        lit = (~in_static_shadow(world, p, lighting.s)).astype(np.float64)
        irr, sky = lighting.shade(normals, lit)
        rgb[hit] = albedo * irr[:, None]
        fac[hit] = sky / np.maximum(irr, 1e-9)
        t_all[s:s + chunk], rgb_all[s:s + chunk], fac_all[s:s + chunk], kind_all[s:s + chunk] = t, rgb, fac, kind
    return StaticHits(t_all, rgb_all, fac_all, kind_all)


def _albedo(world: StaticWorld, p: np.ndarray, kind: np.ndarray, index: np.ndarray,
            normals: np.ndarray) -> np.ndarray:
    """(N, 3) albedo of static surface points ``p`` (N, 3)."""
    seed = world.seed
    out = np.zeros_like(p)
    g = kind == KIND_GROUND
    out[g] = _paving(p[g, 0], p[g, 1], seed)
    b = kind == KIND_BOX
    if b.any():
        pb, nb, mat = p[b], normals[b], world.box_material[index[b]]
        s_coord = np.where(np.abs(nb[:, 0]) > 0.5, pb[:, 1], pb[:, 0])
        t_coord = np.where(np.abs(nb[:, 2]) > 0.5, pb[:, 1], pb[:, 2])
        col = np.empty_like(pb)
        for m, fn in ((BRICK, _brick), (WOOD, _wood), (CONCRETE, _concrete)):
            sel = mat == m
            col[sel] = fn(s_coord[sel], t_coord[sel], seed)
        out[b] = col
    pl = kind == KIND_POLE
    if pl.any():
        shade = 0.18 + 0.05 * raycast.value_noise(p[pl, 2] * 3, index[pl].astype(float) * 10, 0.3, seed + 5)
        out[pl] = np.stack([shade, shade, shade * 1.05], axis=1)
    for target in world.targets:
        _paint_target(target, p, out)
    return out


def _paint_target(target: Target, p: np.ndarray, out: np.ndarray) -> None:
    c = np.asarray(target.centre)
    reach = 1.5 * target.half_m
    near = np.ones(p.shape[0], dtype=bool)
    for k in range(3):
        near &= np.abs(p[:, k] - c[k]) < reach
    sel = np.nonzero(near)[0]
    q = p[sel] - c
    u, v = q @ np.asarray(target.e1), q @ np.asarray(target.e2)
    inside = (np.abs(q @ target.normal) < 2e-3) & (np.abs(u) <= target.half_m) & (np.abs(v) <= target.half_m)
    disk = u * u + v * v <= (0.8 * target.half_m) ** 2
    value = np.where(disk & (u * v > 0), BLACK, WHITE)
    out[sel[inside]] = value[inside, None]


def _paving(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """Concrete paving slabs (0.6 m x 0.4 m, running bond) with grout, per-slab tint and fine grain."""
    row = np.floor(y / 0.4)
    xs = x + 0.3 * (row % 2)
    col = np.floor(xs / 0.6)
    fu, fv = xs / 0.6 - col, y / 0.4 - row
    grout = (np.minimum(fu, 1 - fu) * 0.6 < 0.008) | (np.minimum(fv, 1 - fv) * 0.4 < 0.008)
    tint = 0.8 + 0.35 * raycast.hash01(col, row, seed + 11)
    grain = raycast.fractal_noise(x, y, 0.06, 3, seed + 13)
    stains = raycast.fractal_noise(x, y, 2.5, 2, seed + 17)
    lum = tint * (0.72 + 0.5 * grain) * (0.8 + 0.35 * stains)
    lum = np.where(grout, 0.35 + 0.2 * grain, lum)
    base = np.array([0.40, 0.38, 0.34])
    warm = 0.03 * (raycast.hash01(col, row, seed + 19) - 0.5)
    return lum[:, None] * (base + np.array([warm, 0 * warm, -warm]).T)


def _brick(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    row = np.floor(z / 0.075)
    ss = s + 0.125 * (row % 2)
    col = np.floor(ss / 0.25)
    mortar = ((z / 0.075 - row) < 0.14) | ((ss / 0.25 - col) < 0.045)
    tint = 0.75 + 0.5 * raycast.hash01(col, row, seed + 23)
    grain = raycast.value_noise(s, z, 0.02, seed + 29)
    brick = (tint * (0.85 + 0.3 * grain))[:, None] * np.array([0.42, 0.20, 0.13])
    mortar_col = (0.45 + 0.1 * grain)[:, None] * np.array([0.85, 0.82, 0.76])
    return np.where(mortar[:, None], mortar_col, brick)


def _wood(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    plank = np.floor(z / 0.15)
    gap = (z / 0.15 - plank) < 0.06
    grain = raycast.value_noise(s * 0.15, z * 6.0, 0.02, seed + 31)
    tint = 0.8 + 0.4 * raycast.hash01(plank, np.floor(s), seed + 37)
    lum = np.where(gap, 0.25, tint * (0.75 + 0.4 * grain))
    return lum[:, None] * np.array([0.50, 0.35, 0.20])


def _concrete(s: np.ndarray, z: np.ndarray, seed: int) -> np.ndarray:
    lum = 0.45 + 0.3 * raycast.fractal_noise(s, z, 0.08, 3, seed + 41)
    return lum[:, None] * np.array([0.60, 0.60, 0.58])
