"""Per-camera frame renderer: a static background cast once, moving capsules re-cast per frame.

Each camera's supersampled rays are intersected once with the static world; per frame only the screen
regions that can hold a moving object or its shadow are re-cast. Radiance is linear; ``encode`` turns it
into 8-bit sRGB-like values (gamma 2.2) with sensor noise.

Truth coverage: for moving object j, the coverage of output pixel (u, v) is the fraction of its K x K
supersamples whose first hit is j (in front of the static scene and of every other object). The truth
mask centroid is the coverage-weighted mean pixel position (distorted image, OpenCV pixel centres), the
bbox spans the pixels with coverage > 0, and ``visible_fraction`` is the visible coverage divided by the
coverage the object would have with nothing in front of it (inside the image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.scene import raycast, world
from photogrammetry.scene.body import Capsules
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import ray_grid

GAMMA = 2.2
_LUT_BITS = 12


@dataclass(frozen=True)
class Coverage:
    """Truth of one moving object in one frame of one camera (see the module docstring).

    Attributes:
        x0, y0: top-left pixel of ``mask``; mask: (h, w) float32 coverage in 0..1 (empty when unseen);
        area_px: sum of coverage; full_area_px: coverage with nothing in front; clipped: the object's
        projected extent crosses the image border.
    """

    x0: int
    y0: int
    mask: np.ndarray
    area_px: float
    full_area_px: float
    clipped: bool

    @property
    def visible_fraction(self) -> float:
        return float(self.area_px / self.full_area_px) if self.full_area_px > 0 else 0.0

    def centroid(self) -> tuple[float, float]:
        """Coverage-weighted (u, v) in px; NaN when not visible."""
        if self.area_px <= 0:
            return float("nan"), float("nan")
        vv, uu = np.mgrid[0:self.mask.shape[0], 0:self.mask.shape[1]]
        return (float((self.mask * uu).sum() / self.area_px + self.x0),
                float((self.mask * vv).sum() / self.area_px + self.y0))

    def bbox(self) -> tuple[int, int, int, int]:
        """(x, y, w, h) in px of the pixels with coverage > 0; zeros when not visible."""
        rows = np.nonzero(self.mask.any(axis=1))[0]
        cols = np.nonzero(self.mask.any(axis=0))[0]
        if rows.size == 0:
            return 0, 0, 0, 0
        return (int(cols[0] + self.x0), int(rows[0] + self.y0), int(cols[-1] - cols[0] + 1),
                int(rows[-1] - rows[0] + 1))


class CameraRenderer:
    """Renders frames of one camera (site frame ``T_cam_site``) with ``supersample`` K."""

    def __init__(self, camera: CameraModel, T_cam_site: np.ndarray, supersample: int, scene: world.StaticWorld,
                 lighting: Lighting):
        self.camera = camera
        self.T_cam_site = np.asarray(T_cam_site, dtype=float)
        self.k = int(supersample)
        self.world = scene
        self.lighting = lighting
        self.grid = ray_grid(camera, supersample)
        self.origin, dirs = self.grid.in_frame(self.T_cam_site)
        self.dirs = dirs  # (H*K, W*K, 3) float32
        hk, wk = dirs.shape[:2]
        hits = world.render_static(scene, lighting, self.origin, dirs.reshape(-1, 3))
        self.t_static = hits.t.reshape(hk, wk).astype(np.float32)
        self.rgb_static = hits.rgb.reshape(hk, wk, 3)
        self.fac_static = hits.shadow_factor.reshape(hk, wk)
        self.static_linear = self._down(self.rgb_static)
        self.static_encoded = encode_float(self.static_linear)
        pts = self.origin + np.where(np.isfinite(self.t_static), self.t_static, 0.0)[..., None] * dirs
        self.ground_xy = self._down(pts[..., :2])
        self.static_fac = self._down(self.fac_static[..., None])[..., 0]

    def _down(self, a: np.ndarray) -> np.ndarray:
        k = self.k
        h, w = a.shape[0] // k, a.shape[1] // k
        return a.reshape(h, k, w, k, *a.shape[2:]).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)

    def _project_rect(self, pts_site: np.ndarray) -> tuple[np.ndarray, bool]:
        """Pixel bbox [u0, v0, u1, v1] of points (N, 3) (unclamped) and whether any lies behind the camera."""
        pc = pts_site @ self.T_cam_site[:3, :3].T + self.T_cam_site[:3, 3]
        behind = bool(np.any(pc[:, 2] <= 0.05))
        pc = pc[pc[:, 2] > 0.05]
        if pc.shape[0] == 0:
            return np.array([np.inf, np.inf, -np.inf, -np.inf]), behind
        xy = pc[:, :2] / pc[:, 2:3]
        r = np.linalg.norm(xy, axis=1, keepdims=True)
        xy = np.where(r > 1.0, xy / np.maximum(r, 1e-12) * 1.0, xy)  # far outside: keep the direction only
        uv = self.camera.project(np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1))
        return np.array([uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max()]), behind

    def _capsule_rects(self, caps: Capsules) -> np.ndarray:
        """(M, 4) pixel rects [u0, v0, u1, v1] (unclamped, 2 px margin) of each capsule's bounding box."""
        rects = np.empty((caps.a.shape[0], 4))
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        for m in range(caps.a.shape[0]):
            lo = np.minimum(caps.a[m], caps.b[m]) - caps.r[m]
            hi = np.maximum(caps.a[m], caps.b[m]) + caps.r[m]
            corners = (lo + hi) / 2 + signs * (hi - lo) / 2
            rects[m], _ = self._project_rect(corners)
        rects[:, :2] -= 2.0
        rects[:, 2:] += 2.0
        return rects

    def _shadow_rects(self, caps: Capsules) -> np.ndarray:
        """(M, 4) pixel rects of each capsule's shadow footprint on the ground, and the ground xy boxes."""
        s = self.lighting.s
        rects = np.empty((caps.a.shape[0], 4))
        for m in range(caps.a.shape[0]):
            lo, hi = _shadow_box(caps, m, s)
            corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [lo[0], hi[1], 0], [hi[0], hi[1], 0]], float)
            rects[m], _ = self._project_rect(corners)
        return rects + np.array([-2.0, -2.0, 2.0, 2.0])

    def render(self, objects: list[Capsules]) -> tuple[np.ndarray, list[Coverage], list[tuple[int, int, int, int]]]:
        """Linear radiance (H, W, 3) float32 of one frame, per-object coverage truth, re-cast regions."""
        cam = self.camera
        W, H = cam.width_px, cam.height_px
        out = self.static_linear.copy()
        if not objects:
            return out, [], []
        rects = [self._capsule_rects(c) for c in objects]
        shadow_rects = [self._shadow_rects(c) for c in objects]
        extents = [np.array([r[:, 0].min(), r[:, 1].min(), r[:, 2].max(), r[:, 3].max()]) for r in rects]
        clipped = [bool(e[0] < 0 or e[1] < 0 or e[2] > W - 1 or e[3] > H - 1) for e in extents]
        boxes = []
        for r, sr in zip(rects, shadow_rects):
            allr = np.concatenate([r, sr])
            boxes.append([allr[:, 0].min(), allr[:, 1].min(), allr[:, 2].max(), allr[:, 3].max()])
        regions = _merge_rects([_clamp_rect(b, W, H) for b in boxes])
        caps_all = Capsules.concat(objects)
        owner = np.concatenate([np.full(c.a.shape[0], j) for j, c in enumerate(objects)])
        rects_all = np.concatenate(rects)
        shadow_all = np.concatenate(shadow_rects)
        full = [np.zeros((H, W), np.float32) for _ in objects]
        vis = [np.zeros((H, W), np.float32) for _ in objects]
        for (u0, v0, u1, v1) in regions:
            self._render_region(out, caps_all, owner, rects_all, shadow_all, (u0, v0, u1, v1), full, vis)
        coverages = []
        for j in range(len(objects)):
            e = _clamp_rect(extents[j], W, H)
            if e is None:
                coverages.append(Coverage(0, 0, np.zeros((0, 0), np.float32), 0.0, 0.0, clipped[j]))
                continue
            u0, v0, u1, v1 = e
            mask = vis[j][v0:v1, u0:u1]
            coverages.append(Coverage(u0, v0, mask.copy(), float(mask.sum()), float(full[j][v0:v1, u0:u1].sum()),
                                      clipped[j]))
        return out, coverages, regions

    def _render_region(self, out, caps: Capsules, owner, rects, shadow_rects, region, full, vis) -> None:
        k = self.k
        u0, v0, u1, v1 = region
        d = self.dirs[v0 * k:v1 * k, u0 * k:u1 * k].reshape(-1, 3).astype(np.float64)
        hk, wk = (v1 - v0) * k, (u1 - u0) * k
        t_static = self.t_static[v0 * k:v1 * k, u0 * k:u1 * k].reshape(-1).astype(np.float64)
        rgb = self.rgb_static[v0 * k:v1 * k, u0 * k:u1 * k].reshape(-1, 3).astype(np.float64)
        fac = self.fac_static[v0 * k:v1 * k, u0 * k:u1 * k].reshape(-1)
        cols = np.arange(wk)
        rows = np.arange(hk)

        def subset(rect) -> np.ndarray:
            a0 = int(np.clip(np.floor((rect[0] - u0 + 0.5) * k), 0, wk))
            a1 = int(np.clip(np.ceil((rect[2] - u0 + 0.5) * k), 0, wk))
            b0 = int(np.clip(np.floor((rect[1] - v0 + 0.5) * k), 0, hk))
            b1 = int(np.clip(np.ceil((rect[3] - v0 + 0.5) * k), 0, hk))
            if a1 <= a0 or b1 <= b0:
                return np.zeros(0, dtype=np.int64)
            return (rows[b0:b1, None] * wk + cols[None, a0:a1]).ravel()

        n_obj = len(full)
        t_obj = np.full((n_obj, d.shape[0]), np.inf)
        i_obj = np.full((n_obj, d.shape[0]), -1, dtype=np.int64)
        for j in range(n_obj):
            members = np.nonzero(owner == j)[0]
            subsets = [subset(rects[m]) for m in members]
            t, i = raycast.capsules(self.origin, d, caps.a[members], caps.b[members], caps.r[members], subsets)
            t_obj[j], i_obj[j] = t, np.where(i >= 0, members[np.maximum(i, 0)], -1)
        first = np.argmin(t_obj, axis=0)
        t_dyn = t_obj[first, np.arange(d.shape[0])]
        person = t_dyn < t_static
        # shadows of the moving objects on the static surfaces
        ground = ~person & np.isfinite(t_static)
        gi = np.nonzero(ground)[0]
        if gi.size:
            p = self.origin + t_static[gi, None] * d[gi]
            s = self.lighting.s
            gxy = p[:, :2] - (p[:, 2:3] / s[2]) * s[None, :2]
            shadowed = np.zeros(gi.size, dtype=bool)
            for m in range(caps.a.shape[0]):
                lo, hi = _shadow_box(caps, m, s)
                near = np.nonzero(~shadowed & (gxy[:, 0] >= lo[0]) & (gxy[:, 0] <= hi[0]) & (gxy[:, 1] >= lo[1])
                                  & (gxy[:, 1] <= hi[1]))[0]
                if near.size == 0:
                    continue
                ts = raycast.capsule_distance(p[near] + 1e-4 * s, np.broadcast_to(s, (near.size, 3)), caps.a[m],
                                              caps.b[m], float(caps.r[m]))
                shadowed[near[np.isfinite(ts)]] = True
            rgb[gi[shadowed]] *= fac[gi[shadowed], None]
        pi = np.nonzero(person)[0]
        if pi.size:
            m = i_obj[first[pi], pi]
            p = self.origin + t_dyn[pi, None] * d[pi]
            normals = raycast.capsule_normals(p, caps.a[m], caps.b[m])
            lit = (~world.in_static_shadow(self.world, p, self.lighting.s)).astype(np.float64)
            irr, _ = self.lighting.shade(normals, lit)
            stripe = 1.0 + caps.stripes[m] * np.sign(np.sin(2 * np.pi * p[:, 2] / 0.07))
            rgb[pi] = caps.color[m] * (irr * stripe)[:, None]
        out[v0:v1, u0:u1] = self._down(rgb.reshape(hk, wk, 3))
        for j in range(n_obj):
            full[j][v0:v1, u0:u1] = self._down(np.isfinite(t_obj[j]).reshape(hk, wk, 1).astype(np.float32))[..., 0]
            mine = person & (first == j)
            vis[j][v0:v1, u0:u1] = self._down(mine.reshape(hk, wk, 1).astype(np.float32))[..., 0]


def _shadow_box(caps: Capsules, m: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground-plane xy bounding box (lo (2,), hi (2,)) of capsule m's shadow for sun direction s."""
    ends = np.stack([caps.a[m], caps.b[m]])
    g = ends[:, :2] - (ends[:, 2:3] / s[2]) * s[None, :2]
    pad = caps.r[m] * (1.0 + 1.0 / s[2])
    lo = np.minimum(g.min(axis=0), ends[:, :2].min(axis=0)) - pad
    hi = np.maximum(g.max(axis=0), ends[:, :2].max(axis=0)) + pad
    return lo, hi


def _clamp_rect(rect, W: int, H: int) -> tuple[int, int, int, int] | None:
    u0 = int(max(0, np.floor(rect[0])))
    v0 = int(max(0, np.floor(rect[1])))
    u1 = int(min(W, np.ceil(rect[2]) + 1))
    v1 = int(min(H, np.ceil(rect[3]) + 1))
    if u1 <= u0 or v1 <= v0:
        return None
    return u0, v0, u1, v1


def _merge_rects(rects: list) -> list[tuple[int, int, int, int]]:
    """Merge overlapping integer rects (u0, v0, u1, v1) until they are disjoint."""
    rs = [r for r in rects if r is not None]
    merged = True
    while merged:
        merged = False
        for i in range(len(rs)):
            for j in range(i + 1, len(rs)):
                a, b = rs[i], rs[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    rs[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                    rs.pop(j)
                    merged = True
                    break
            if merged:
                break
    return rs


_LUT = np.clip(255.0 * np.linspace(0.0, 1.0, 2**_LUT_BITS) ** (1.0 / GAMMA), 0, 255).astype(np.float32)


def encode_float(linear: np.ndarray) -> np.ndarray:
    """Gamma-encode linear radiance (..., 3) to float 0..255 (no noise, no rounding)."""
    idx = np.clip(linear * (2**_LUT_BITS - 1) + 0.5, 0, 2**_LUT_BITS - 1).astype(np.int32)
    return _LUT[idx]


def encode(linear: np.ndarray, noise: np.ndarray | None) -> np.ndarray:
    """Gamma-encode (H, W, 3) linear radiance to uint8 RGB, adding ``noise`` (H, W, 3) in DN if given."""
    v = encode_float(linear)
    if noise is not None:
        v = v + noise
    return np.clip(v + 0.5, 0, 255).astype(np.uint8)
