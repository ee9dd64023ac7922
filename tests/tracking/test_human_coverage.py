"""tracking.human.coverage (boundary alpha) and the fine background's shadow model, against synthetic truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracking.errors import InputError
from tracking.human.background import BackgroundSettings, SaliencyGMMBackground
from tracking.human.coverage import rim_coverage
from tracking.human.shadows import ShadowModel

SS = 8


def _antialiased_ellipse(h: int, w: int, centre: tuple[float, float], axes: tuple[float, float]) -> np.ndarray:
    big = np.zeros((h * SS, w * SS), np.float32)
    c = (int(round((centre[0] + 0.5) * SS - 0.5)), int(round((centre[1] + 0.5) * SS - 0.5)))
    cv2.ellipse(big, c, (int(axes[0] * SS), int(axes[1] * SS)), 0, 0, 360, 1.0, -1)
    return cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)


def _centroid(wt: np.ndarray) -> np.ndarray:
    yy, xx = np.mgrid[0:wt.shape[0], 0:wt.shape[1]]
    return np.array([(wt * xx).sum(), (wt * yy).sum()]) / wt.sum()


def _scene(rng: np.random.Generator, centre, noise: float = 2.0):
    h, w = 90, 70
    cov = _antialiased_ellipse(h, w, centre, (14.3, 31.7))
    bg = 140 + 20 * cv2.GaussianBlur(rng.normal(0, 1, (h, w, 3)).astype(np.float32), (0, 0), 2.0)
    fg = np.empty_like(bg)
    fg[:] = (40, 60, 170)
    fg[:, : w // 2] = (60, 150, 200)  # two colours: F varies over the silhouette
    img = bg * (1 - cov[..., None]) + fg * cov[..., None] + rng.normal(0, noise, bg.shape)
    return img.astype(np.float32), bg.astype(np.float32), cov


def _masks(img, bg, tau: float = 10.0):
    diff = np.abs(img - bg).max(axis=2)
    binary = (diff >= tau).astype(np.uint8)
    ramp = np.clip((diff - 0.65 * tau) / (0.7 * tau), 0, 1).astype(np.float32)
    core = cv2.erode(binary, np.ones((3, 3), np.uint8))
    rim = cv2.dilate(binary, np.ones((3, 3), np.uint8)) & (1 - core) & (ramp > 0).astype(np.uint8)
    return core, rim, ramp


def test_rim_alpha_centroid_beats_the_ramped_weight_and_is_sub_tenth_pixel():
    rng = np.random.default_rng(3)
    err_alpha, err_ramp = [], []
    for _ in range(12):
        centre = (35 + rng.uniform(-3, 3), 45 + rng.uniform(-3, 3))
        img, bg, cov = _scene(rng, centre)
        core, rim, ramp = _masks(img, bg)
        w = rim_coverage(img, bg, core, rim, ramp, min_contrast=40.0)
        truth = _centroid(cov)
        err_alpha.append(np.hypot(*(_centroid(w) - truth)))
        err_ramp.append(np.hypot(*(_centroid(np.where(core > 0, 1.0, np.where(rim > 0, ramp, 0.0))) - truth)))
        assert w.min() >= 0 and w.max() <= 1 and w.dtype == np.float32
        assert abs(w.sum() - cov.sum()) < 0.02 * cov.sum()  # coverage, not a dilated mask
    assert np.median(err_alpha) < 0.1
    assert np.median(err_alpha) < 0.7 * np.median(err_ramp)


def test_low_contrast_rim_keeps_the_fallback_weight():
    rng = np.random.default_rng(4)
    img, bg, _ = _scene(rng, (35, 45))
    core, rim, ramp = _masks(img, bg)
    w = rim_coverage(img, bg, core, rim, ramp, min_contrast=1e4)  # no pixel contrasts enough
    sel = rim > 0
    assert np.array_equal(w[sel], ramp[sel]) and np.all(w[core > 0] == 1) and np.all(w[(core == 0) & ~sel] == 0)


def test_rim_coverage_rejects_bad_shapes():
    z = np.zeros((5, 5), np.uint8)
    with pytest.raises(InputError):
        rim_coverage(np.zeros((5, 5, 3), np.float32), np.zeros((5, 4, 3), np.float32), z, z,
                     np.zeros((5, 5), np.float32), 10.0)
    with pytest.raises(InputError):
        rim_coverage(np.zeros((5, 5, 3), np.float32), np.zeros((5, 5, 3), np.float32), z, z,
                     np.zeros((5, 5), np.float32), 10.0, window_px=4)
    with pytest.raises(InputError):
        BackgroundSettings(shadow_umbra_min_fraction=1.5)


def _ground(rng: np.random.Generator, h: int = 120, w: int = 160) -> np.ndarray:
    ground = 150 + 25 * cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.0)[..., None]
    return np.repeat(ground, 3, axis=2) * np.array([0.9, 1.0, 1.05], np.float32)


def _shadow_scene(rng: np.random.Generator, ground: np.ndarray, umbra_ratio: float = 0.6):
    """A textured ground with a cast shadow (one darkening ratio, thin penumbra) beside a grey-shaded 'face' of the
    ground's own chromaticity whose brightness ratio spans 0.6..0.95 (an object, not a shadow)."""
    h, w = ground.shape[:2]
    shadow = _antialiased_ellipse(h, w, (50, 80), (35, 10))
    face = _antialiased_ellipse(h, w, (115, 45), (14, 18))
    yy, _ = np.mgrid[0:h, 0:w]
    shade = 0.6 + 0.35 * np.clip((yy - 27) / 36.0, 0, 1)  # brightness ratio of the face against the ground
    frame = ground * (1 - shadow[..., None] * (1 - umbra_ratio))
    frame = frame * (1 - face[..., None]) + ground * shade[..., None] * face[..., None]
    frame = frame + rng.normal(0, 1.5, frame.shape)
    return np.clip(frame, 0, 255).astype(np.uint8), np.clip(ground, 0, 255).astype(np.uint8), shadow, face


def test_shadow_model_learns_the_umbra_and_keeps_a_shadow_coloured_object():
    rng = np.random.default_rng(5)
    h, w = 120, 160
    bgm = SaliencyGMMBackground(w, h, BackgroundSettings(scale=4))
    ground = _ground(rng, h, w)
    bgm.prime(np.clip(ground, 0, 255).astype(np.uint8))
    coarse = np.zeros((h // 4, w // 4), np.uint8)  # the whole region counts as quiet for the gain estimate
    for _ in range(12):  # enough confident shadow pixels to learn the umbra ratio
        frame, _, shadow, face = _shadow_scene(rng, ground)
        fine = bgm.fine_foreground(frame, (0, 0, w, h), coarse)
    assert bgm.shadow_ratio == pytest.approx(0.6, abs=0.03)
    weight = fine.weight
    assert weight[shadow > 0.99].mean() < 0.05  # the cast shadow is removed
    assert weight[face > 0.99].mean() > 0.8  # the face of the same chromaticity is kept
    assert fine.image.shape == (h, w, 3) and fine.background.shape == (h, w, 3) and fine.tau > 0


def test_shadow_coloured_hair_above_the_body_is_kept():
    """Hair exactly as dark as the umbra, with the ground's chromaticity, on top of a body: only the region at the
    feet is a cast shadow."""
    rng = np.random.default_rng(6)
    h, w = 120, 160
    bgm = SaliencyGMMBackground(w, h, BackgroundSettings(scale=4))
    ground = _ground(rng, h, w)
    bgm.prime(np.clip(ground, 0, 255).astype(np.uint8))
    coarse = np.zeros((h // 4, w // 4), np.uint8)
    for _ in range(12):
        frame, _, _, _ = _shadow_scene(rng, ground)
        bgm.fine_foreground(frame, (0, 0, w, h), coarse)  # learn the umbra ratio (0.6)
    body = np.zeros((h, w), np.float32)
    body[30:95, 100:130] = 1.0
    hair = _antialiased_ellipse(h, w, (115, 24), (12, 8)) * (1 - body)
    shadow = _antialiased_ellipse(h, w, (80, 92), (30, 4)) * (1 - body)
    frame = ground * (1 - 0.4 * shadow[..., None])
    frame = frame * (1 - hair[..., None]) + 0.6 * ground.mean(axis=(0, 1)) * hair[..., None]
    frame = frame * (1 - body[..., None]) + np.array([40, 60, 170], np.float32) * body[..., None]
    frame = np.clip(frame + rng.normal(0, 1.5, frame.shape), 0, 255).astype(np.uint8)
    weight = bgm.fine_foreground(frame, (0, 0, w, h), coarse).weight
    assert weight[hair > 0.99].mean() > 0.8
    assert weight[shadow > 0.99].mean() < 0.05
    assert weight[body > 0.99].mean() > 0.95


def test_umbra_is_the_darkest_substantial_mode():
    rng = np.random.default_rng(7)
    shadows = ShadowModel(BackgroundSettings(scale=4))
    for _ in range(5):  # a person's cast shadows (0.6) and more pixels of a passing cloud's soft shadow (0.9)
        shadows.learn(np.concatenate([rng.normal(0.6, 0.01, 300), rng.normal(0.9, 0.01, 500),
                                                rng.uniform(0.3, 0.5, 20)]))  # and a few dark objects
    assert shadows.ratio == pytest.approx(0.6, abs=0.01)


@pytest.mark.parametrize("tint, removed", [((1.0, 1.0, 1.0), True), ((0.5, 1.0, 1.5), False)])
def test_a_single_shadow_candidate_pixel_is_judged_by_its_chromaticity(tint, removed):
    """The chromaticity test runs over the candidates' box only: a box of one pixel (which OpenCV's arithmetic would
    take for a scalar) is a pixel like any other, a shadow when darkened without a colour change."""
    h, w = 20, 30
    ref = np.full((h, w, 3), 120.0, np.float32)
    img = ref.copy()
    img[7, 11] = 0.6 * ref[7, 11] * np.array(tint, np.float32)  # darker by 0.6 (the shadow range), tinted or not
    weight = np.zeros((h, w), np.float32)
    weight[5:10, 9:14] = 1.0
    ones = np.ones((1, 3), np.float32)
    isum, rsum = cv2.transform(img, ones), cv2.transform(ref, ones) + 1e-3
    ShadowModel(BackgroundSettings(scale=4)).remove(weight, img, ref, isum, rsum, isum / rsum)
    assert (weight[7, 11] == 0.0) == removed
    assert weight[5:10, 9:14].sum() == 25.0 - removed
