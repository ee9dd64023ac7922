"""tracking.human.dynamic (sample history) and the background's local gain (cloud-shadow gradients)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tracking.errors import InputError
from tracking.human.background import (
    BackgroundSettings,
    SaliencyGMMBackground,
    _gain_plane,
    _residual_gain,
)
from tracking.human.dynamic import DYNAMIC, DynamicSettings, SampleHistory


def _textured(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    base = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 1.5)
    img = 110 + 40 * base[..., None] * np.array([1.0, 0.8, 0.6], np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_sample_history_recognises_a_swaying_patch_but_not_a_newcomer_or_a_camouflaged_one():
    rng = np.random.default_rng(1)
    h, w = 60, 80
    bg = np.full((h, w, 3), 120, np.uint8)
    leaves = _textured(rng, h, w)
    hist = SampleHistory((h, w), DynamicSettings(n_samples=8, every=1))
    for k in range(8):  # a bush swaying over columns 20..40 by +-2 px
        frame = bg.copy()
        off = int(round(2 * np.sin(2 * np.pi * k / 5)))
        frame[10:50, 20 + off:40 + off] = leaves[10:50, 20:40]  # the leaves move with the bush
        hist.offer(frame, bg, None)
    assert hist.size == 8
    frame = bg.copy()
    frame[10:50, 21:41] = leaves[10:50, 20:40]  # the bush again, at a new phase
    frame[10:50, 55:70] = (30, 200, 60)  # a newcomer
    m = hist.matched(frame, (0, 0, w, h))
    assert m[15:45, 25:36].mean() > 0.5  # most of the bush is dynamic background (smooth leaves do not vary)
    assert not m[10:50, 55:70].any()
    # a camouflaged object: matches the static background's samples, which do not vary there
    frame[10:50, 5:15] = 122
    assert not hist.matched(frame, (0, 0, w, h))[10:50, 5:15].any()


def test_held_regions_never_enter_the_samples():
    h, w = 40, 40
    bg = np.full((h, w, 3), 100, np.uint8)
    hist = SampleHistory((h, w), DynamicSettings(n_samples=4, every=1, min_spread=0.0))
    held = np.zeros((h, w), bool)
    held[10:30, 10:30] = True
    for k in range(4):
        frame = bg.copy()
        frame[10:30, 10:30] = 200 if k % 2 else 20  # a person standing, held by the tracker
        hist.offer(frame, bg, held)
    frame = bg.copy()
    frame[10:30, 10:30] = 200
    assert not hist.matched(frame, (0, 0, w, h))[12:28, 12:28].any()



def test_inside_a_target_only_samples_of_dynamic_background_count():
    """A person's colour close to the static background matches its samples loosely; inside a tracked person's box
    only samples where the pixel was dynamic background when taken count (the bush the person walks past)."""
    h, w = 40, 60
    rng = np.random.default_rng(3)
    bg = np.full((h, w, 3), 100, np.uint8)
    hist = SampleHistory((h, w), DynamicSettings(n_samples=6, every=1))
    dynamic = np.zeros((h, w), bool)
    dynamic[:, 30:] = True  # the right half was recognised as swaying background, the left half was static
    held = np.zeros((h, w), bool)
    held[:, 50:] = True  # a held person there: never dynamic in the samples
    for _ in range(6):
        frame = np.clip(bg + rng.normal(0, 6, bg.shape), 0, 255).astype(np.uint8)  # the samples vary a little
        hist.offer(frame, bg, held, dynamic)
    frame = np.full((h, w, 3), 115, np.uint8)  # within the loose tolerance of every sample
    loose = hist.matched(frame, (0, 0, w, h))
    strict = hist.matched(frame, (0, 0, w, h), dynamic_only=True)
    assert loose[:, 5:25].all() and loose[:, 35:45].all()
    assert not strict[:, :30].any() and strict[:, 32:48].all() and not strict[:, 50:].any()

def test_background_marks_a_swaying_bush_as_dynamic_at_once():
    rng = np.random.default_rng(2)
    W, H = 320, 240
    ground = _textured(rng, H, W)
    leaves = np.clip(_textured(rng, H, W).astype(np.int16) + np.array([-40, 40, -40]), 0, 255).astype(np.uint8)
    bgm = SaliencyGMMBackground(W, H, BackgroundSettings(scale=4, dynamic=DynamicSettings(every=1)))

    def frame_at(k):
        f = ground.copy()
        off = int(round(8 * np.sin(2 * np.pi * k / 7)))
        f[60:160, 100 + off:180 + off] = leaves[60:160, 100:180]
        return f

    bgm.prime(frame_at(0))  # the bush at rest is part of the empty scene; its sway is foreground for the mixture

    for k in range(14):
        fg = bgm.apply(frame_at(k))
        bgm.update(frame_at(k), None)
    mask = bgm.apply(frame_at(16)).mask
    bush = mask[60 // 4:160 // 4, 92 // 4:188 // 4]
    assert (bush == DYNAMIC).sum() > 3 * (bush == 255).sum() > 0
    assert fg.mask.shape == (H // 4, W // 4)


def test_gain_plane_follows_a_brightness_gradient_and_ignores_a_cast_shadow():
    rng = np.random.default_rng(3)
    h, w = 100, 80
    yy, xx = np.mgrid[0:h:2, 0:w:2]
    truth = 0.9 + 0.15 * xx / w  # the soft edge of a cloud shadow across the region
    ratio = truth + rng.normal(0, 0.005, truth.shape)
    ratio[30:45, 5:25] = 0.6  # a person's cast shadow: outliers
    quiet = np.ones(truth.shape, bool)
    plane = _gain_plane(ratio.astype(np.float32), quiet, (h, w))
    assert plane.shape == (h, w)
    assert np.allclose(plane[::2, ::2], truth, atol=0.01)
    flat = 1.02 + rng.normal(0, 0.005, truth.shape)
    assert _gain_plane(flat.astype(np.float32), quiet, (h, w)) is None  # uniform: one gain does


def test_residual_gain_follows_a_brightness_step_a_plane_misses_and_fills_the_person():
    rng = np.random.default_rng(5)
    h, w = 128, 96
    rel = 1.0 + rng.normal(0, 0.005, (h // 2, w // 2))
    rel[:24] *= 0.75  # a wall in a cloud's shadow above sunlit ground: a step, not a plane
    quiet = np.ones(rel.shape, bool)
    quiet[30:60, 16:32] = False  # the person (not quiet): their tiles take their neighbours' gain
    corr = _residual_gain(rel.astype(np.float32), quiet, (h, w))
    assert corr.shape == (h, w)
    assert np.allclose(corr[:32], 0.75, atol=0.02) and np.allclose(corr[72:], 1.0, atol=0.02)
    assert np.allclose(corr[80:110, 40:56], 1.0, atol=0.02)
    small = 1.0 + rng.normal(0, 0.005, rel.shape)
    small[:24] *= 0.95  # within min_dev: the fitted gain stands
    assert _residual_gain(small.astype(np.float32), quiet, (h, w)) is None
    assert _residual_gain(rel.astype(np.float32), np.zeros(rel.shape, bool), (h, w)) is None


def test_dynamic_settings_validate():
    with pytest.raises(InputError):
        DynamicSettings(every=0)
    with pytest.raises(InputError):
        DynamicSettings(min_spread=-1.0)
    with pytest.raises(InputError):
        SampleHistory((10, 10)).offer(np.zeros((5, 5, 3), np.uint8), np.zeros((5, 5, 3), np.uint8), None)
