"""Synthetic videos with exact truth for the human tracker tests.

A textured background (blurred noise + edges), walking figures (torso, head, two swinging legs, two arms)
drawn at 4× and area-downsampled (anti-aliased), sensor noise, and optional distractors: a swaying textured
bush, a global illumination ramp, a cast shadow attached to the walker, a stop. Truth per frame and figure:
the coverage-weighted centroid of the rendered silhouette (the same definition the tracker measures) and its
visible-area fraction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

SS = 4  # supersampling


@dataclass
class Walker:
    start_px: tuple[float, float]  # foot-centre position at frame 0 (u, v)
    velocity_px_s: tuple[float, float]
    height_px: float = 120.0
    color: tuple[int, int, int] = (40, 60, 170)
    stop_from_s: float | None = None
    stop_to_s: float | None = None

    def foot(self, t: float) -> tuple[float, float]:
        tt = t
        if self.stop_from_s is not None and t > self.stop_from_s:
            tt = self.stop_from_s + max(0.0, t - self.stop_to_s) if t > self.stop_to_s else self.stop_from_s
        return (self.start_px[0] + self.velocity_px_s[0] * tt, self.start_px[1] + self.velocity_px_s[1] * tt)

    def phase(self, t: float) -> float:
        moving = self.stop_from_s is None or not (self.stop_from_s < t <= self.stop_to_s)
        return np.sin(2 * np.pi * 1.8 * t) if moving else 0.0


@dataclass
class SceneSpec:
    width_px: int = 320
    height_px: int = 240
    fps: float = 10.0
    n_frames: int = 60
    walkers: list[Walker] = field(default_factory=list)
    noise_sigma: float = 2.0
    bush: bool = False
    illumination_ramp: float = 0.0  # relative brightness change over the clip
    shadow: bool = False
    pole_u_px: float | None = None
    seed: int = 0


def _texture(h: int, w: int, rng: np.random.Generator) -> np.ndarray:
    base = rng.normal(0, 1, (h // 4 + 1, w // 4 + 1, 3)).astype(np.float32)
    base = cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC)[:h, :w]
    fine = cv2.GaussianBlur(rng.normal(0, 1, (h, w, 3)).astype(np.float32), (0, 0), 1.0)
    img = 120 + 25 * base + 12 * fine
    img[:, :, 1] += 10
    for _ in range(8):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        cv2.rectangle(img, (x, y), (x + int(rng.integers(10, 40)), y + int(rng.integers(5, 30))),
                      tuple(float(c) for c in rng.uniform(60, 200, 3)), -1)
    return img


def _draw_walker(canvas: np.ndarray, wk: Walker, t: float, scale: int) -> None:
    u, v = wk.foot(t)
    H = wk.height_px
    ph = wk.phase(t)
    S = scale

    def P(x, y):
        return (int(round(x * S)), int(round(y * S)))

    hip = (u, v - 0.5 * H)
    leg = 0.5 * H
    for sgn in (1, -1):
        ang = sgn * 0.35 * ph
        foot = (hip[0] + leg * np.sin(ang), hip[1] + leg * np.cos(ang))
        cv2.line(canvas, P(*hip), P(*foot), 1.0, int(0.09 * H * S))
    cv2.ellipse(canvas, P(u, v - 0.7 * H), (int(0.12 * H * S), int(0.2 * H * S)), 0, 0, 360, 1.0, -1)
    cv2.circle(canvas, P(u, v - 0.92 * H), int(0.07 * H * S), 1.0, -1)
    sh = (u, v - 0.83 * H)
    for sgn in (1, -1):
        ang = -sgn * 0.3 * ph
        hand = (sh[0] + 0.38 * H * np.sin(ang) + sgn * 0.08 * H, sh[1] + 0.38 * H * np.cos(ang))
        cv2.line(canvas, P(sh[0] + sgn * 0.1 * H, sh[1]), P(*hand), 1.0, int(0.05 * H * S))


def _coverage(spec: SceneSpec, draw) -> np.ndarray:
    big = np.zeros((spec.height_px * SS, spec.width_px * SS), np.float32)
    draw(big)
    return cv2.resize(big, (spec.width_px, spec.height_px), interpolation=cv2.INTER_AREA)


def render(spec: SceneSpec):
    """Frames (list of (H, W, 3) uint8), truth dict per walker: centroid (n, 2) NaN when absent, visible (n,)."""
    rng = np.random.default_rng(spec.seed)
    h, w = spec.height_px, spec.width_px
    bg = _texture(h, w, rng)
    tex = [_texture(h, w, rng) * 0.5 + np.array(wk.color, np.float32) * 0.6 for wk in spec.walkers]
    bush_tex = _texture(h, w, rng) * 0.7 + np.array([30, 110, 40], np.float32) * 0.4
    frames, centroids, visible = [], np.full((len(spec.walkers), spec.n_frames, 2), np.nan), \
        np.zeros((len(spec.walkers), spec.n_frames))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    for k in range(spec.n_frames):
        t = k / spec.fps
        img = bg.copy()
        if spec.bush:
            off = 6.0 * np.sin(2 * np.pi * 0.7 * t)
            cov = _coverage(spec, lambda c, off=off: cv2.ellipse(
                c, (int((0.8 * w + off) * SS), int(0.3 * h * SS)), (int(0.07 * w * SS), int(0.12 * h * SS)),
                0, 0, 360, 1.0, -1))
            img = img * (1 - cov[..., None]) + np.roll(bush_tex, int(off), axis=1) * cov[..., None]
        occl = np.zeros((h, w), np.float32)
        if spec.pole_u_px is not None:
            occl = _coverage(spec, lambda c: cv2.rectangle(
                c, (int(spec.pole_u_px * SS), 0), (int((spec.pole_u_px + 4) * SS), h * SS), 1.0, -1))
        for i, wk in enumerate(spec.walkers):
            if spec.shadow:
                u, v = wk.foot(t)
                sh = _coverage(spec, lambda c, u=u, v=v, wk=wk: cv2.ellipse(
                    c, (int((u + 0.3 * wk.height_px) * SS), int(v * SS)),
                    (int(0.35 * wk.height_px * SS), int(0.06 * wk.height_px * SS)), 0, 0, 360, 1.0, -1))
                img = img * (1 - 0.45 * sh[..., None])
            cov = _coverage(spec, lambda c, wk=wk, t=t: _draw_walker(c, wk, t, SS))
            full = cov.copy()
            cov = cov * (1 - occl)
            u, v = wk.foot(t)
            moved = cv2.warpAffine(tex[i], np.float32([[1, 0, u], [0, 1, v]]), (w, h), borderMode=cv2.BORDER_WRAP)
            img = img * (1 - cov[..., None]) + moved * cov[..., None]
            a = cov.sum()
            on_border = cov[0].any() or cov[-1].any() or cov[:, 0].any() or cov[:, -1].any()
            if a > 0:
                centroids[i, k] = ((cov * xx).sum() / a, (cov * yy).sum() / a)
                visible[i, k] = 0.0 if on_border else a / max(full.sum(), 1e-9)
        if spec.pole_u_px is not None:
            img = img * (1 - occl[..., None]) + 90 * occl[..., None]
        gain = 1.0 + spec.illumination_ramp * k / max(spec.n_frames - 1, 1)
        img = img * gain + rng.normal(0, spec.noise_sigma, img.shape)
        frames.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return frames, {"centroid": centroids, "visible": visible}


def write_video(path, frames, fps: float = 10.0, fourcc: str = "MJPG"):
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (w, h))
    for f in frames:
        writer.write(f)
    writer.release()
    return path
