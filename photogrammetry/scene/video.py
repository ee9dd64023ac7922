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
from photogrammetry.scene import lighting, raycast, world
from photogrammetry.scene.body import Capsules
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import ray_grid
from photogrammetry.scene.spec import LampSpec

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
    """Renders frames of one camera (site frame ``T_cam_site``) with ``supersample`` K.

    Per frame, each moving object is cast only over its own screen rect (and each of its capsules over the
    capsule's rect), keeping a running nearest hit per merged region, so time and memory grow with the sum
    of the objects' screen areas, not with their number times the merged area. Objects are shaded by the
    same light as the static world (sun, sky, lamps, static hard shadows) and cast hard shadows on the
    ground: from the sun (a parallel projection test) and from every lamp (a shadow ray from each ground
    sample to the lamp against the object's capsules). Objects cast no shadows on each other or on walls.
    """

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
        self.albedo_static = hits.albedo.reshape(hk, wk, 3)
        self.lit_static = hits.lit.reshape(hk, wk)
        self.ground_static = hits.kind.reshape(hk, wk) == world.KIND_GROUND
        self.static_linear = self._down(self.rgb_static)
        pts = self.origin + np.where(np.isfinite(self.t_static), self.t_static, 0.0)[..., None] * dirs
        self.ground_xy = self._down(pts[..., :2])
        sun = self._down(hits.sun_rgb.reshape(hk, wk, 3)).sum(axis=2)
        total = self.static_linear.sum(axis=2)
        # fraction of each pixel's static radiance that is not direct sunlight (summed over the channels)
        self.static_fac = np.where(total > 0, 1.0 - sun / np.maximum(total, 1e-12), 1.0).astype(np.float32)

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
        """Pixel bboxes [u0, v0, u1, v1] (unclamped) of point groups (M, P, 3) (site frame). Points far
        outside the field of view keep only their direction. A group wholly behind the camera is empty
        ([inf, inf, -inf, -inf]); a group that straddles the camera plane can project anywhere (its front
        part reaches the image border from any side), so its rect is the whole plane."""
        m, n = pts_site.shape[:2]
        pc = pts_site.reshape(-1, 3) @ self.T_cam_site[:3, :3].T + self.T_cam_site[:3, 3]
        front = pc[:, 2] > 0.05
        xy = pc[:, :2] / np.where(front, pc[:, 2], 1.0)[:, None]
        r = np.linalg.norm(xy, axis=1, keepdims=True)
        xy = np.where(r > 1.0, xy / np.maximum(r, 1e-12), xy)
        uv = self.camera.project(np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)).reshape(m, n, 2)
        front = front.reshape(m, n)
        lo = np.where(front[..., None], uv, np.inf).min(axis=1)
        hi = np.where(front[..., None], uv, -np.inf).max(axis=1)
        rects = np.concatenate([lo, hi], axis=1)
        rects = np.where(np.isfinite(rects), rects, np.array([np.inf, np.inf, -np.inf, -np.inf]))
        straddles = front.any(axis=1) & ~front.all(axis=1)
        rects[straddles] = (-np.inf, -np.inf, np.inf, np.inf)
        return rects

    def _capsule_rects(self, caps: Capsules) -> np.ndarray:
        """(M, 4) pixel rects [u0, v0, u1, v1] (unclamped, 2 px margin) of each capsule's bounding box."""
        return self._project_rects(_bbox_corners(caps)) + _MARGIN

    def _shadow_rects(self, caps: Capsules) -> np.ndarray:
        """(M, 4) pixel rects of each capsule's sun shadow footprint on the ground (2 px margin); empty
        (0, 4) without direct sun."""
        if not self.lighting.sun_up:
            return np.zeros((0, 4))
        lo, hi = _shadow_boxes(caps, self.lighting.s)
        corners = np.stack([np.stack([lo[:, 0], lo[:, 1]], 1), np.stack([hi[:, 0], lo[:, 1]], 1),
                            np.stack([lo[:, 0], hi[:, 1]], 1), np.stack([hi[:, 0], hi[:, 1]], 1)], axis=1)
        corners = np.concatenate([corners, np.zeros(corners.shape[:2] + (1,))], axis=2)
        return self._project_rects(corners) + _MARGIN

    def _lamp_rects(self, caps: Capsules, lamp: LampSpec) -> np.ndarray:
        """(M, 4) pixel rects of each capsule's shadow footprint on the ground under ``lamp`` (2 px margin):
        the capsule's bounding box projected from the lamp onto z = 0. Parts of a capsule at or above the
        lamp would cast an unbounded shadow; their footprint is cut at ``LAMP_SHADOW_REACH`` times the
        lamp's height (shadow beyond that is not drawn)."""
        L = np.asarray(lamp.position_m, dtype=float)
        c = _bbox_corners(caps)
        scale = L[2] / np.maximum(L[2] - c[..., 2:3], L[2] / LAMP_SHADOW_REACH)
        g = L + (c - L) * scale
        g[..., 2] = 0.0
        return self._project_rects(g) + _MARGIN

    def render(self, objects: list[Capsules]) -> tuple[np.ndarray, list[Coverage], list[tuple[int, int, int, int]]]:
        """Linear radiance (H, W, 3) float32 of one frame, per-object coverage truth, re-cast regions
        (u0, v0, u1, v1) (outside them the frame equals ``static_linear``)."""
        cam = self.camera
        W, H = cam.width_px, cam.height_px
        out = self.static_linear.copy()
        if not objects:
            return out, [], []
        lamps = [lamp for lamp in self.lighting.lamps if lamp.intensity > 0]
        rects = [self._capsule_rects(c) for c in objects]
        shadow_rects = [self._shadow_rects(c) for c in objects]
        lamp_rects = [[self._lamp_rects(c, lamp) for lamp in lamps] for c in objects]
        extents = [np.array([r[:, 0].min(), r[:, 1].min(), r[:, 2].max(), r[:, 3].max()]) for r in rects]
        clipped = [bool(e[0] < 0 or e[1] < 0 or e[2] > W - 1 or e[3] > H - 1) for e in extents]
        boxes = []
        for r, sr, lr in zip(rects, shadow_rects, lamp_rects):
            allr = np.concatenate([r, sr, *lr])
            boxes.append(_clamp_rect([allr[:, 0].min(), allr[:, 1].min(), allr[:, 2].max(), allr[:, 3].max()], W, H))
        regions = _merge_rects(boxes)
        clamped = [_clamp_rect(e, W, H) for e in extents]
        coverages = [Coverage(0, 0, np.zeros((0, 0), np.float32), 0.0, 0.0, c) for c in clipped]
        for region in regions:
            members = [j for j, b in enumerate(boxes) if b is not None and _inside(b, region)]
            job = _RegionJob(region, [objects[j] for j in members], [rects[j] for j in members],
                             [shadow_rects[j] for j in members], [lamp_rects[j] for j in members],
                             [clamped[j] for j in members])
            for j, cov in zip(members, self._render_region(out, job, lamps)):
                if cov is not None:
                    x0, y0, full, vis = cov
                    coverages[j] = Coverage(x0, y0, vis, float(vis.sum()), float(full.sum()), clipped[j])
        return out, coverages, regions

    def _sample_rect(self, rect, region) -> tuple[int, int, int, int]:
        """Supersample index bounds (row0, row1, col0, col1), relative to ``region``'s first sample, of the
        samples whose centres can fall in pixel rect ``rect`` (continuous px, OpenCV centres), clipped to
        the region."""
        k = self.k
        u0, v0, u1, v1 = region
        a0 = int(np.clip(np.floor((rect[0] - u0 + 0.5) * k), 0, (u1 - u0) * k))
        a1 = int(np.clip(np.ceil((rect[2] - u0 + 0.5) * k), 0, (u1 - u0) * k))
        b0 = int(np.clip(np.floor((rect[1] - v0 + 0.5) * k), 0, (v1 - v0) * k))
        b1 = int(np.clip(np.ceil((rect[3] - v0 + 0.5) * k), 0, (v1 - v0) * k))
        return b0, max(b0, b1), a0, max(a0, a1)

    def _render_region(self, out: np.ndarray, job: _RegionJob, lamps: list[LampSpec]) -> list:
        """Cast, shade and shadow the region's objects into ``out``; returns per member (x0, y0, full coverage,
        visible coverage) or None for an object outside the image."""
        k = self.k
        u0, v0, u1, v1 = job.region
        hk, wk = (v1 - v0) * k, (u1 - u0) * k
        rs, cs = slice(v0 * k, v1 * k), slice(u0 * k, u1 * k)
        t_static = self.t_static[rs, cs]
        t_best = np.full((hk, wk), np.inf)
        cap_best = np.full((hk, wk), -1, dtype=np.int64)
        caps = Capsules.concat(job.objects)
        offsets = np.cumsum([0] + [c.a.shape[0] for c in job.objects])
        full_cov = []
        for jj, (obj, rects, ext) in enumerate(zip(job.objects, job.rects, job.extents)):
            if ext is None:
                full_cov.append(None)
                continue
            ex0, ey0, ex1, ey1 = ext
            sub = (ext[0], ext[1], ext[2], ext[3])
            h, w = (ey1 - ey0) * k, (ex1 - ex0) * k
            d = self.dirs[ey0 * k:ey1 * k, ex0 * k:ex1 * k].reshape(-1, 3).astype(np.float64)
            subsets = [_flat_indices(*self._sample_rect(r, sub), w) for r in rects]
            t, i = raycast.capsules(self.origin, d, obj.a, obj.b, obj.r, subsets)
            t, i = t.reshape(h, w), i.reshape(h, w)
            full_cov.append(self._down(np.isfinite(t)[..., None].astype(np.float32))[..., 0])
            win = (slice((ey0 - v0) * k, (ey1 - v0) * k), slice((ex0 - u0) * k, (ex1 - u0) * k))
            tb, cb = t_best[win], cap_best[win]
            better = t < tb
            tb[better] = t[better]
            cb[better] = offsets[jj] + i[better]
        person = t_best < t_static
        owner = np.searchsorted(offsets, cap_best, side="right") - 1
        rgb = self.rgb_static[rs, cs].copy()
        self._cast_shadows(job, caps, offsets, person, rgb, lamps)
        pr, pc = np.nonzero(person)
        if pr.size:
            m = cap_best[pr, pc]
            d = self.dirs[v0 * k + pr, u0 * k + pc].astype(np.float64)
            p = self.origin + t_best[pr, pc, None] * d
            normals = raycast.capsule_normals(p, caps.a[m], caps.b[m])
            irr, _, _ = world.irradiance(self.world, self.lighting, p, normals)
            stripe = 1.0 + caps.stripes[m] * np.sign(np.sin(2 * np.pi * p[:, 2] / 0.07))
            rgb[pr, pc] = caps.color[m] * (irr * stripe[:, None])
        out[v0:v1, u0:u1] = self._down(rgb)
        result = []
        for jj, ext in enumerate(job.extents):
            if ext is None:
                result.append(None)
                continue
            ex0, ey0, ex1, ey1 = ext
            win = (slice((ey0 - v0) * k, (ey1 - v0) * k), slice((ex0 - u0) * k, (ex1 - u0) * k))
            seen = (person[win] & (owner[win] == jj))[..., None].astype(np.float32)
            result.append((ex0, ey0, full_cov[jj], self._down(seen)[..., 0]))
        return result

    def _cast_shadows(self, job: _RegionJob, caps: Capsules, offsets: np.ndarray, person: np.ndarray,
                      rgb: np.ndarray, lamps: list[LampSpec]) -> None:
        """Remove from ``rgb`` (region samples, in place) the light that the objects block on the ground.

        Sun: a ground point g is in a capsule's shadow iff the sun line through g meets the capsule, i.e. g
        lies in the capsule's parallel projection along the sun onto z = 0: the projected segment swept by
        the projected sphere, an ellipse (semi-axes r and r / s_z). Shrinking the sun-azimuth axis by s_z
        turns the ellipse into a circle, so the test is a 2-D point-to-segment distance <= r.
        Lamps: g is in a capsule's shadow iff the segment from g to the lamp meets the capsule (a ray cast).
        Each capsule is tested over its own footprint rect only. A shadowed sample loses exactly the blocked
        source's share (albedo x that source's irradiance), once per source however many capsules block
        it; only ground samples that the source reached are touched.
        """
        k = self.k
        u0, v0 = job.region[0], job.region[1]
        rs = slice(v0 * k, v0 * k + rgb.shape[0])
        cs = slice(u0 * k, u0 * k + rgb.shape[1])
        ground = self.ground_static[rs, cs] & ~person
        lit = self.lit_static[rs, cs]
        light = self.lighting
        sources: list[tuple[int, list[np.ndarray], LampSpec | None]] = []
        if light.sun_up:
            sources.append((0, job.shadow_rects, None))
        for li, lamp in enumerate(lamps):
            sources.append((1 + li, [lr[li] for lr in job.lamp_rects], lamp))
        for bit, rects_per_obj, lamp in sources:
            shadow = np.zeros(rgb.shape[:2], dtype=bool)
            cand = ground & ((lit & np.uint16(1 << bit)) > 0)
            for jj, rects in enumerate(rects_per_obj):
                blocks = [self._sample_rect(rect, job.region) for rect in rects]
                b0, a0 = min(b[0] for b in blocks), min(b[2] for b in blocks)
                b1, a1 = max(b[1] for b in blocks), max(b[3] for b in blocks)
                if b1 <= b0 or a1 <= a0 or not cand[b0:b1, a0:a1].any():
                    continue
                p = self._points(job.region, b0, b1, a0, a1, cand[b0:b1, a0:a1])
                geometry = self._sun_frame(p) if lamp is None else _towards(p, lamp)
                for mi, (c0, c1, d0, d1) in enumerate(blocks):
                    if c1 <= c0 or d1 <= d0:
                        continue
                    m = offsets[jj] + mi
                    view = [g[c0 - b0:c1 - b0, d0 - a0:d1 - a0] for g in geometry]
                    if lamp is None:
                        hit = self._sun_shadow_test(view, caps.a[m], caps.b[m], float(caps.r[m]))
                    else:
                        hit = _lamp_shadow_test(view, caps.a[m], caps.b[m], float(caps.r[m]))
                    shadow[c0:c1, d0:d1] |= hit
            rr, cc = np.nonzero(shadow)
            if rr.size == 0:
                continue
            albedo = self.albedo_static[rs, cs][rr, cc]
            if lamp is None:
                loss = albedo * (np.asarray(light.tint, dtype=float) * (light.sun * float(light.s[2])))
            else:
                p = self.origin + self.t_static[rs, cs][rr, cc, None].astype(np.float64) * \
                    self.dirs[rs, cs][rr, cc].astype(np.float64)
                e = lighting.lamp_irradiance(lamp, p, np.broadcast_to(np.array([0.0, 0.0, 1.0]), p.shape))
                loss = albedo * (e[:, None] * np.asarray(lamp.colour, dtype=float))
            rgb[rr, cc] = np.maximum(rgb[rr, cc] - loss, 0.0)

    def _points(self, region, b0: int, b1: int, a0: int, a1: int, keep: np.ndarray) -> np.ndarray:
        """(h, w, 3) static surface points of the region's sample block rows b0:b1, cols a0:a1 (float64, site
        frame); NaN where ``keep`` (h, w) is False."""
        k = self.k
        rs = slice(region[1] * k + b0, region[1] * k + b1)
        cs = slice(region[0] * k + a0, region[0] * k + a1)
        t = np.where(keep, self.t_static[rs, cs], np.nan).astype(np.float64)
        return self.origin + t[..., None] * self.dirs[rs, cs]

    def _sun_frame(self, p: np.ndarray) -> list[np.ndarray]:
        """Ground points ``p`` (..., 3) projected along the sun onto z = 0 and expressed in the shrunk
        sun-azimuth frame of ``_cast_shadows``: [q_along, q_across] (...,) each."""
        s = self.lighting.s
        az = s[:2] / np.linalg.norm(s[:2])
        gx = p[..., 0] - p[..., 2] / s[2] * s[0]
        gy = p[..., 1] - p[..., 2] / s[2] * s[1]
        return [(gx * az[0] + gy * az[1]) * s[2], gy * az[0] - gx * az[1]]

    def _sun_shadow_test(self, q: list[np.ndarray], a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
        """(...,) the points of ``q`` (``_sun_frame`` coordinates) in the sun shadow of capsule a-b, radius r."""
        qa = [float(v) for v in self._sun_frame(a)]
        qb = [float(v) for v in self._sun_frame(b)]
        ex, ey = qb[0] - qa[0], qb[1] - qa[1]
        wx, wy = q[0] - qa[0], q[1] - qa[1]
        ee = ex * ex + ey * ey
        h = np.clip((wx * ex + wy * ey) / ee, 0.0, 1.0) if ee > 1e-12 else 0.0
        dx, dy = wx - h * ex, wy - h * ey
        return dx * dx + dy * dy <= r * r


@dataclass(frozen=True)
class _RegionJob:
    """The objects of one merged region: their capsules, per-capsule pixel rects (primary, sun shadow, per
    lamp shadow) and clamped integer extents (None: outside the image)."""

    region: tuple[int, int, int, int]
    objects: list[Capsules]
    rects: list[np.ndarray]
    shadow_rects: list[np.ndarray]
    lamp_rects: list[list[np.ndarray]]
    extents: list[tuple[int, int, int, int] | None]


def _towards(p: np.ndarray, lamp: LampSpec) -> list[np.ndarray]:
    """Shadow rays from points ``p`` (..., 3) to ``lamp``: [ox, oy, oz, dx, dy, dz, distance] (...,) each."""
    to = np.asarray(lamp.position_m, dtype=float) - p
    dist = np.linalg.norm(to, axis=-1)
    d = to / dist[..., None]
    return [p[..., 0], p[..., 1], p[..., 2], d[..., 0], d[..., 1], d[..., 2], dist]


def _lamp_shadow_test(rays: list[np.ndarray], a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """(...,) the shadow rays of ``_towards`` that meet capsule a-b (radius r) before reaching the lamp."""
    with np.errstate(invalid="ignore"):
        t = raycast.capsule_distance(rays[0:3], rays[3:6], a, b, r)
        return t < rays[6]


LAMP_SHADOW_REACH = 25.0
"""A lamp shadow's footprint ends at this many lamp heights from the lamp (parts above the lamp)."""
_MARGIN = np.array([-2.0, -2.0, 2.0, 2.0])


def _bbox_corners(caps: Capsules) -> np.ndarray:
    """(M, 8, 3) corners of each capsule's axis-aligned bounding box (site frame, m)."""
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    lo = np.minimum(caps.a, caps.b) - caps.r[:, None]
    hi = np.maximum(caps.a, caps.b) + caps.r[:, None]
    return ((lo + hi) / 2)[:, None, :] + signs[None] * ((hi - lo) / 2)[:, None, :]


def _flat_indices(b0: int, b1: int, a0: int, a1: int, width: int) -> np.ndarray:
    """Row-major flat indices of the sample block rows b0:b1, columns a0:a1 of an array ``width`` wide."""
    return (np.arange(b0, b1)[:, None] * width + np.arange(a0, a1)[None, :]).ravel()


def _inside(rect, region) -> bool:
    """Integer rect (u0, v0, u1, v1) lies within ``region``."""
    return rect[0] >= region[0] and rect[1] >= region[1] and rect[2] <= region[2] and rect[3] <= region[3]


def _shadow_boxes(caps: Capsules, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground-plane xy bounding boxes (lo (M, 2), hi (M, 2)) of each capsule's shadow for sun direction s."""
    ga = caps.a[:, :2] - (caps.a[:, 2:3] / s[2]) * s[None, :2]
    gb = caps.b[:, :2] - (caps.b[:, 2:3] / s[2]) * s[None, :2]
    pad = (caps.r * (1.0 + 1.0 / s[2]))[:, None]
    lo = np.minimum.reduce([ga, gb, caps.a[:, :2], caps.b[:, :2]]) - pad
    hi = np.maximum.reduce([ga, gb, caps.a[:, :2], caps.b[:, :2]]) + pad
    return lo, hi


def _clamp_rect(rect, W: int, H: int) -> tuple[int, int, int, int] | None:
    """Integer pixel rect (u0, v0, u1, v1) of ``rect`` clamped to the W x H image (infinite bounds allowed);
    None when nothing of it is inside."""
    r = np.clip(np.asarray(rect, dtype=float), -1.0, float(max(W, H)) + 1.0)
    u0 = int(max(0, np.floor(r[0])))
    v0 = int(max(0, np.floor(r[1])))
    u1 = int(min(W, np.ceil(r[2]) + 1))
    v1 = int(min(H, np.ceil(r[3]) + 1))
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
