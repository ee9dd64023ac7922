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
        """Mean over each pixel's K x K supersamples: (H*K, W*K, ...) -> (H, W, ...) float32."""
        k = self.k
        if k == 1:
            return a.astype(np.float32)
        acc = a[0::k, 0::k].astype(np.float32)
        for i in range(k):
            for j in range(k):
                if i or j:
                    acc += a[i::k, j::k]
        return acc * np.float32(1.0 / (k * k))

    def _project_rects(self, pts_site: np.ndarray) -> np.ndarray:
        """Pixel bboxes [u0, v0, u1, v1] (unclamped) of point groups (M, P, 3) (site frame); points behind
        the camera are ignored, points far outside the field of view keep only their direction."""
        m, n = pts_site.shape[:2]
        pc = pts_site.reshape(-1, 3) @ self.T_cam_site[:3, :3].T + self.T_cam_site[:3, 3]
        front = pc[:, 2] > 0.05
        xy = pc[:, :2] / np.where(front, pc[:, 2], 1.0)[:, None]
        r = np.linalg.norm(xy, axis=1, keepdims=True)
        xy = np.where(r > 1.0, xy / np.maximum(r, 1e-12), xy)
        uv = self.camera.project(np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)).reshape(m, n, 2)
        front = front.reshape(m, n)
        big = np.where(front[..., None], uv, np.nan)
        with np.errstate(all="ignore"):
            lo, hi = np.nanmin(big, axis=1), np.nanmax(big, axis=1)
        rects = np.concatenate([lo, hi], axis=1)
        return np.where(np.isfinite(rects), rects, np.array([np.inf, np.inf, -np.inf, -np.inf]))

    def _capsule_rects(self, caps: Capsules) -> np.ndarray:
        """(M, 4) pixel rects [u0, v0, u1, v1] (unclamped, 2 px margin) of each capsule's bounding box."""
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        lo = np.minimum(caps.a, caps.b) - caps.r[:, None]
        hi = np.maximum(caps.a, caps.b) + caps.r[:, None]
        corners = ((lo + hi) / 2)[:, None, :] + signs[None] * ((hi - lo) / 2)[:, None, :]
        return self._project_rects(corners) + np.array([-2.0, -2.0, 2.0, 2.0])

    def _shadow_rects(self, caps: Capsules) -> np.ndarray:
        """(M, 4) pixel rects of each capsule's shadow footprint on the ground (2 px margin)."""
        lo, hi = _shadow_boxes(caps, self.lighting.s)
        corners = np.stack([np.stack([lo[:, 0], lo[:, 1]], 1), np.stack([hi[:, 0], lo[:, 1]], 1),
                            np.stack([lo[:, 0], hi[:, 1]], 1), np.stack([hi[:, 0], hi[:, 1]], 1)], axis=1)
        corners = np.concatenate([corners, np.zeros(corners.shape[:2] + (1,))], axis=2)
        return self._project_rects(corners) + np.array([-2.0, -2.0, 2.0, 2.0])

    def render(self, objects: list[Capsules]) -> tuple[np.ndarray, list[Coverage], list[tuple[int, int, int, int]]]:
        """Linear radiance (H, W, 3) float32 of one frame, per-object coverage truth, re-cast regions
        (u0, v0, u1, v1) (outside them the frame equals ``static_linear``)."""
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
        clamped = [_clamp_rect(e, W, H) for e in extents]
        acc = [(e, np.zeros((e[3] - e[1], e[2] - e[0]), np.float32), np.zeros((e[3] - e[1], e[2] - e[0]), np.float32))
               if e is not None else None for e in clamped]
        for region in regions:
            self._render_region(out, caps_all, owner, np.concatenate(rects), np.concatenate(shadow_rects), region, acc)
        coverages = []
        for j in range(len(objects)):
            if acc[j] is None:
                coverages.append(Coverage(0, 0, np.zeros((0, 0), np.float32), 0.0, 0.0, clipped[j]))
                continue
            (u0, v0, _, _), full, vis = acc[j]
            coverages.append(Coverage(u0, v0, vis, float(vis.sum()), float(full.sum()), clipped[j]))
        return out, coverages, regions

    def _render_region(self, out, caps: Capsules, owner, rects, shadow_rects, region, acc) -> None:
        k = self.k
        u0, v0, u1, v1 = region
        hk, wk = (v1 - v0) * k, (u1 - u0) * k
        d = self.dirs[v0 * k:v1 * k, u0 * k:u1 * k].reshape(-1, 3).astype(np.float64)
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

        n_obj = len(acc)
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
        self._cast_shadows(caps, shadow_rects, subset, d, t_static, person, rgb, fac)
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
            if acc[j] is None:
                continue
            (e0, f0, e1, f1), full, vis = acc[j]
            a0, b0, a1, b1 = max(u0, e0), max(v0, f0), min(u1, e1), min(v1, f1)
            if a1 <= a0 or b1 <= b0:
                continue
            sl = (slice(b0 - v0, b1 - v0), slice(a0 - u0, a1 - u0))
            dst = (slice(b0 - f0, b1 - f0), slice(a0 - e0, a1 - e0))
            full[dst] = self._down(np.isfinite(t_obj[j]).reshape(hk, wk, 1).astype(np.float32))[..., 0][sl]
            vis[dst] = self._down((person & (first == j)).reshape(hk, wk, 1).astype(np.float32))[..., 0][sl]

    def _cast_shadows(self, caps: Capsules, shadow_rects, subset, d, t_static, person, rgb, fac) -> None:
        """Darken ground samples whose sunlight a capsule blocks (rgb scaled by the shadow factor in place).

        A ground point g is in a capsule's shadow iff the sun line through g meets the capsule, i.e. g lies in
        the capsule's parallel projection along the sun onto z = 0: the projected segment swept by the
        projected sphere, an ellipse (semi-axes r and r / s_z). Shrinking the sun-azimuth axis by s_z turns
        the ellipse into a circle, so the test is a 2-D point-to-segment distance <= r.
        """
        s = self.lighting.s
        union = np.array([shadow_rects[:, 0].min(), shadow_rects[:, 1].min(), shadow_rects[:, 2].max(),
                          shadow_rects[:, 3].max()])
        cand = subset(union)
        if cand.size == 0:
            return
        cand = cand[~person[cand] & np.isfinite(t_static[cand])]
        p = self.origin + t_static[cand, None] * d[cand]
        ground = np.abs(p[:, 2]) < 1e-3
        cand, p = cand[ground], p[ground]
        if cand.size == 0:
            return
        az = s[:2] / np.linalg.norm(s[:2])
        M = np.stack([az * s[2], np.array([-az[1], az[0]])])  # rows: shrunk sun-azimuth axis, perpendicular

        def flat(points):
            g = points[:, :2] - (points[:, 2:3] / s[2]) * s[None, :2]
            return g @ M.T

        q = flat(p)
        qa, qb = flat(caps.a), flat(caps.b)
        qx, qy = q[:, 0], q[:, 1]
        shadowed = np.zeros(cand.size, dtype=bool)
        for m in range(caps.a.shape[0]):
            ex, ey = qb[m] - qa[m]
            wx, wy = qx - qa[m, 0], qy - qa[m, 1]
            ee = ex * ex + ey * ey
            h = np.clip((wx * ex + wy * ey) / ee, 0.0, 1.0) if ee > 1e-12 else 0.0
            dx, dy = wx - h * ex, wy - h * ey
            shadowed |= dx * dx + dy * dy <= caps.r[m] ** 2
        hit = cand[shadowed]
        rgb[hit] *= fac[hit, None]


def _shadow_boxes(caps: Capsules, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground-plane xy bounding boxes (lo (M, 2), hi (M, 2)) of each capsule's shadow for sun direction s."""
    ga = caps.a[:, :2] - (caps.a[:, 2:3] / s[2]) * s[None, :2]
    gb = caps.b[:, :2] - (caps.b[:, 2:3] / s[2]) * s[None, :2]
    pad = (caps.r * (1.0 + 1.0 / s[2]))[:, None]
    lo = np.minimum.reduce([ga, gb, caps.a[:, :2], caps.b[:, :2]]) - pad
    hi = np.maximum.reduce([ga, gb, caps.a[:, :2], caps.b[:, :2]]) + pad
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


class SensorNoise:
    """Gaussian sensor noise (σ in DN) drawn from a few padded noise fields at random offsets, and a set
    of pre-noised static frames so that a frame only re-encodes its re-cast regions."""

    def __init__(self, rng: np.random.Generator, height: int, width: int, sigma_dn: float, n_fields: int = 4,
                 pad: int = 16):
        self.rng = rng
        self.h, self.w, self.pad = height, width, pad
        self.fields = [rng.normal(0.0, sigma_dn, (height + pad, width + pad, 3)).astype(np.float32)
                       for _ in range(n_fields)]
        self._static: dict[int, list[np.ndarray]] = {}

    def field(self) -> np.ndarray:
        """(H, W, 3) noise in DN (a view into one of the fields)."""
        f = self.fields[int(self.rng.integers(len(self.fields)))]
        oy, ox = (int(v) for v in self.rng.integers(0, self.pad, 2))
        return f[oy:oy + self.h, ox:ox + self.w]

    def frame(self, renderer: CameraRenderer, linear: np.ndarray, regions, n_static: int = 12) -> np.ndarray:
        """uint8 RGB frame of ``linear`` whose pixels outside ``regions`` equal the renderer's static image."""
        key = id(renderer)
        if key not in self._static:
            self._static[key] = [encode(renderer.static_linear, self.field()) for _ in range(n_static)]
        base = self._static[key][int(self.rng.integers(n_static))].copy()
        noise = self.field()
        for u0, v0, u1, v1 in regions:
            base[v0:v1, u0:u1] = encode(linear[v0:v1, u0:u1], noise[v0:v1, u0:u1])
        return base
