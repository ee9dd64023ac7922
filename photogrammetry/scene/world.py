"""The static world: textured ground, walls, crates, poles and surveyed targets (site frame, metres).

Targets are flat plates whose centre is the surveyed point: a white square of side ``2 * half_m`` holding a
black disk of radius ``0.8 * half_m`` with two opposite white quadrants, so the centre is a saddle point
(an X corner) that a marker or ``cv2.cornerSubPix`` finds to a fraction of a pixel.

Shading is linear radiance = albedo x irradiance, the irradiance being the tinted sky, the direct sun
unless a box or pole hides it, and every lamp (``photogrammetry.scene.lighting.lamp_irradiance``) unless a
box or pole lies between the point and the lamp (hard shadows). The ground itself occludes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.errors import InputError
from photogrammetry.scene import raycast, textures
from photogrammetry.scene.lighting import lamp_irradiance
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.spec import GROUNDS, MATERIALS, BoxSpec, PoleSpec, TargetSpec, WorldSpec

WHITE, BLACK = 0.85, 0.035
KIND_SKY, KIND_GROUND, KIND_BOX, KIND_POLE = 0, 1, 2, 3
NOMINAL_AMBIENT = 0.32
"""Ambient factor under which the sky has the radiance ``textures.SKY``; the sky scales with the ambient."""
LIT_SUN = 1
"""Bit of ``StaticHits.lit``: direct sun reaches the point; bit ``1 << (1 + l)``: lamp l reaches it."""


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
        box_lo, box_hi: (M, 3) corners of axis-aligned boxes; box_material: (M,) index into
            ``spec.MATERIALS``; box_colour: (M, 3) paint albedo (used by ``metal``).
        pole_xy: (P, 2), pole_r: (P,), pole_top: (P,) vertical poles standing on the ground.
        targets: the surveyed plates. seed: texture seed.
        ground: ground texture (``spec.GROUNDS``); ground_tint: its albedo multiplier.
        photo: (H, W, 3) float32 albedo map of the ``photo`` ground and boxes (None without one);
        photo_m_per_px: its scale on a surface (m per image pixel).
    """

    box_lo: np.ndarray
    box_hi: np.ndarray
    box_material: np.ndarray
    box_colour: np.ndarray
    pole_xy: np.ndarray
    pole_r: np.ndarray
    pole_top: np.ndarray
    targets: tuple[Target, ...]
    seed: int
    ground: str = "paving"
    ground_tint: float = 1.0
    photo: np.ndarray | None = None
    photo_m_per_px: float = 0.01


def build_world(spec: WorldSpec, seed: int) -> StaticWorld:
    """The ``StaticWorld`` of ``spec`` with texture seed ``seed``; reads the photo texture if the ground or
    a box uses it. Raises InputError on an unknown ground or material, or a photo that is missing or unset."""
    if spec.ground not in GROUNDS:
        raise InputError(f"ground {spec.ground!r}: choose one of {', '.join(GROUNDS)}")
    for b in spec.boxes:
        if b.material not in MATERIALS:
            raise InputError(f"box material {b.material!r}: choose one of {', '.join(MATERIALS)}")
    wants_photo = spec.ground == "photo" or any(b.material == "photo" for b in spec.boxes)
    if wants_photo and not spec.photo:
        raise InputError("the world uses a photo texture but WorldSpec.photo is not set")
    photo = textures.load_photo(spec.photo) if spec.photo and wants_photo else None
    boxes = spec.boxes
    return StaticWorld(
        box_lo=np.array([b.lo_m for b in boxes], dtype=float).reshape(-1, 3),
        box_hi=np.array([b.hi_m for b in boxes], dtype=float).reshape(-1, 3),
        box_material=np.array([MATERIALS.index(b.material) for b in boxes], dtype=np.int64),
        box_colour=np.array([b.colour for b in boxes], dtype=float).reshape(-1, 3),
        pole_xy=np.array([p.xy_m for p in spec.poles], dtype=float).reshape(-1, 2),
        pole_r=np.array([p.radius_m for p in spec.poles], dtype=float),
        pole_top=np.array([p.top_m for p in spec.poles], dtype=float),
        targets=tuple(Target(t.id, t.centre_m, t.e1, t.e2, t.half_m, t.role) for t in spec.targets),
        seed=int(seed),
        ground=spec.ground,
        ground_tint=float(spec.ground_tint),
        photo=photo,
        photo_m_per_px=float(spec.photo_m_per_px),
    )


def _ground_target(tid: str, x: float, y: float, angle_deg: float, role: str) -> TargetSpec:
    # plates grow with range so that their foreshortened image stays >= ~12 px tall at 1024 x 768
    a = np.radians(angle_deg)
    half = 0.25 if y < 10.0 else 0.35
    return TargetSpec(tid, (x, y, 0.0), (float(np.cos(a)), float(np.sin(a)), 0.0),
                      (float(-np.sin(a)), float(np.cos(a)), 0.0), half, role)


def _front_target(tid: str, x: float, y: float, z: float, half: float, role: str) -> TargetSpec:
    # on a face with outward normal -y (facing the cameras): e1 = +x, e2 = +z gives normal e1 x e2 = -y
    return TargetSpec(tid, (x, y, z), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0), half, role)


def courtyard_spec() -> WorldSpec:
    """The demo courtyard in front of the rig (cameras at y = 0 looking towards +y): brick walls, crates,
    a planter and a bench block, three poles, thirteen targets on the paving and on faces."""
    boxes = (
        BoxSpec((-14.0, 21.0, 0.0), (14.0, 21.5, 3.2), "brick"),  # back wall
        BoxSpec((-8.0, 4.0, 0.0), (-7.5, 21.5, 3.6), "brick"),  # left wall
        BoxSpec((7.0, 4.0, 0.0), (7.5, 21.5, 3.0), "brick"),  # right wall
        BoxSpec((-2.5, 14.0, 0.0), (-1.7, 14.8, 0.9), "wood"),  # crate A
        BoxSpec((2.6, 15.0, 0.0), (3.4, 15.6, 1.0), "wood"),  # crate B
        BoxSpec((-5.5, 10.5, 0.0), (-4.6, 11.3, 0.7), "wood"),  # crate C
        BoxSpec((-2.9, 7.9, 0.0), (-1.9, 8.5, 0.5), "concrete"),  # planter in front of track 1
        BoxSpec((4.0, 8.5, 0.0), (5.6, 8.9, 0.45), "concrete"),  # bench block
    )
    poles = (PoleSpec((1.5, 8.2), 0.06, 4.0), PoleSpec((-4.0, 17.5), 0.08, 4.5), PoleSpec((5.2, 12.5), 0.05, 3.2))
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
    return WorldSpec(ground="paving", boxes=boxes, poles=poles, targets=targets)


def courtyard(seed: int = 0) -> StaticWorld:
    """The demo courtyard (``courtyard_spec``) with texture seed ``seed``."""
    return build_world(courtyard_spec(), seed)


@dataclass(frozen=True)
class StaticHits:
    """The static scene seen along a set of rays.

    Attributes:
        t: (N,) distance to the first static surface (inf = sky), m.
        rgb: (N, 3) linear radiance (albedo x irradiance), float32.
        albedo: (N, 3) albedo of the surface hit (0 for the sky), float32.
        sun_rgb: (N, 3) the part of ``rgb`` due to direct sunlight, float32.
        lit: (N,) uint16 bits: ``LIT_SUN`` and ``1 << (1 + l)`` for each light source reaching the point.
        kind: (N,) KIND_* of the surface hit.
    """

    t: np.ndarray
    rgb: np.ndarray
    albedo: np.ndarray
    sun_rgb: np.ndarray
    lit: np.ndarray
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


def occluded(world: StaticWorld, points: np.ndarray, dirs: np.ndarray, max_t: np.ndarray | float = np.inf
             ) -> np.ndarray:
    """(N,) True where a box or pole lies along the shadow ray from ``points`` (N, 3) along unit ``dirs``
    ((N, 3) or (3,)) closer than ``max_t`` (m; inf for the sun, the distance to a lamp)."""
    dirs = np.broadcast_to(dirs, points.shape)
    start = points + 1e-4 * dirs
    tb, _ = raycast.boxes(start, dirs, world.box_lo, world.box_hi)
    tp, _ = raycast.vertical_cylinders(start, dirs, world.pole_xy, world.pole_r, world.pole_top)
    return (tb < max_t) | (tp < max_t)


def irradiance(world: StaticWorld, lighting: Lighting, points: np.ndarray, normals: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Light at surface ``points`` (N, 3) with unit ``normals`` (N, 3), the static world casting hard shadows:
    (total irradiance (N, 3), its direct-sun part (N, 3), ``lit`` bits (N,) uint16, see ``LIT_SUN``)."""
    n = points.shape[0]
    lit = np.zeros(n, dtype=np.uint16)
    if lighting.sun_up:
        sun_vis = ~occluded(world, points, lighting.s)
        lit[sun_vis] |= LIT_SUN
        total, sky = lighting.shade(normals, sun_vis.astype(np.float64))
    else:
        total, sky = lighting.shade(normals)
    sun = total - sky
    for li, lamp in enumerate(lighting.lamps):
        e = lamp_irradiance(lamp, points, normals)
        cand = np.nonzero(e > 0)[0]
        if cand.size == 0:
            continue
        to_lamp = np.asarray(lamp.position_m, dtype=float) - points[cand]
        dist = np.linalg.norm(to_lamp, axis=1)
        vis = ~occluded(world, points[cand], to_lamp / dist[:, None], dist)
        hit = cand[vis]
        total[hit] += e[hit, None] * np.asarray(lamp.colour, dtype=float)
        lit[hit] |= np.uint16(1 << (1 + li))
    return total, sun, lit


def sky_radiance(lighting: Lighting) -> np.ndarray:
    """(3,) linear radiance of the sky: ``textures.SKY`` scaled by the ambient factor and tinted."""
    return textures.SKY * (lighting.ambient / NOMINAL_AMBIENT) * np.asarray(lighting.tint, dtype=float)


def render_static(world: StaticWorld, lighting: Lighting, origin: np.ndarray, dirs: np.ndarray,
                  chunk: int = 262144) -> StaticHits:
    """Shade the static scene along unit rays ``dirs`` (N, 3) from ``origin`` (3,), in chunks."""
    n = dirs.shape[0]
    t_all = np.empty(n)
    rgb_all = np.empty((n, 3), dtype=np.float32)
    alb_all = np.zeros((n, 3), dtype=np.float32)
    sun_all = np.zeros((n, 3), dtype=np.float32)
    lit_all = np.zeros(n, dtype=np.uint16)
    kind_all = np.empty(n, dtype=np.int8)
    sky = sky_radiance(lighting)
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        d = dirs[s:e].astype(np.float64)
        t, kind, index = intersect_static(world, origin, d)
        rgb = np.tile(sky, (d.shape[0], 1))
        hit = np.isfinite(t)
        p = origin + t[hit, None] * d[hit]
        k, ix = kind[hit], index[hit]
        normals = surface_normals(world, p, k, ix)
        albedo = _albedo(world, p, k, ix, normals)
        total, sun, lit = irradiance(world, lighting, p, normals)
        rgb[hit] = albedo * total
        hs = np.nonzero(hit)[0] + s
        alb_all[hs], sun_all[hs], lit_all[hs] = albedo, albedo * sun, lit
        t_all[s:e], rgb_all[s:e], kind_all[s:e] = t, rgb, kind
    return StaticHits(t_all, rgb_all, alb_all, sun_all, lit_all, kind_all)


def surface_normals(world: StaticWorld, p: np.ndarray, kind: np.ndarray, index: np.ndarray) -> np.ndarray:
    """(N, 3) outward unit normals at static surface points ``p`` (N, 3) of KIND_* ``kind``, box/pole ``index``."""
    normals = np.zeros_like(p)
    normals[kind == KIND_GROUND] = (0.0, 0.0, 1.0)
    isbox = kind == KIND_BOX
    normals[isbox] = raycast.box_normals(p[isbox], world.box_lo[index[isbox]], world.box_hi[index[isbox]])
    ispole = kind == KIND_POLE
    radial = p[ispole, :2] - world.pole_xy[index[ispole]]
    normals[ispole, :2] = radial / np.linalg.norm(radial, axis=1, keepdims=True)
    return normals


def _albedo(world: StaticWorld, p: np.ndarray, kind: np.ndarray, index: np.ndarray,
            normals: np.ndarray) -> np.ndarray:
    """(N, 3) albedo of static surface points ``p`` (N, 3): the ground texture, each box's material on
    face coordinates, dark galvanised poles, then the targets painted over."""
    seed = world.seed
    out = np.zeros_like(p)
    g = kind == KIND_GROUND
    if g.any():
        if world.ground == "photo":
            out[g] = textures.photo(world.photo, p[g, 0], p[g, 1], world.photo_m_per_px)
        else:
            out[g] = textures.GROUND_TEXTURES[world.ground](p[g, 0], p[g, 1], seed)
        out[g] *= world.ground_tint
    b = kind == KIND_BOX
    if b.any():
        pb, nb, ib = p[b], normals[b], index[b]
        mat = world.box_material[ib]
        s_coord = np.where(np.abs(nb[:, 0]) > 0.5, pb[:, 1], pb[:, 0])
        t_coord = np.where(np.abs(nb[:, 2]) > 0.5, pb[:, 1], pb[:, 2])
        col = np.empty_like(pb)
        for m in np.unique(mat):
            sel = mat == m
            name = MATERIALS[m]
            if name == "metal":
                col[sel] = textures.metal(s_coord[sel], t_coord[sel], seed, world.box_colour[ib[sel]])
            elif name == "photo":
                col[sel] = textures.photo(world.photo, s_coord[sel] + 3.7 * ib[sel], t_coord[sel],
                                          world.photo_m_per_px)
            else:
                col[sel] = textures.WALL_TEXTURES[name](s_coord[sel], t_coord[sel], seed)
        out[b] = col
    pl = kind == KIND_POLE
    if pl.any():
        shade = 0.18 + 0.05 * raycast.value_noise(p[pl, 2] * 3, index[pl].astype(float) * 10, 0.3, seed + 5)
        out[pl] = np.stack([shade, shade, shade * 1.05], axis=1)
    for target in world.targets:
        _paint_target(target, p, out)
    return out


def _paint_target(target: Target, p: np.ndarray, out: np.ndarray) -> None:
    """Paint ``target``'s pattern into ``out`` (N, 3) at the points ``p`` (N, 3) lying on its plate (2 mm)."""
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
