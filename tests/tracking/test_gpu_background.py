"""tracking.gpu: the torch MOG2, morphology and device choice against OpenCV (BackgroundSettings.device).

The torch MOG2 performs OpenCV's float32 operations in OpenCV's order, so the masks and background images are
asserted *equal* to cv2's (measured: 0 differing pixels on every sequence here, including 300-frame sequences
that fill, prune and replace all five modes). The one trap found on the way: torch evaluates
``python_float / tensor`` as ``tensor.reciprocal() * python_float`` (two roundings); with it, 1 background pixel
in 1.4 million differed by one grey level (a weighted mean one ulp above x.5).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the torch path needs torch: pip install '.[gpu]'")
pytest.importorskip("kornia", reason="the torch path needs kornia: pip install '.[gpu]'")

from tracking.errors import InputError  # noqa: E402
from tracking.gpu import morphology, torch_device  # noqa: E402
from tracking.gpu.mog2 import BatchedMOG2, TorchMOG2  # noqa: E402
from tracking.human.background import BackgroundSettings  # noqa: E402
from tracking.human.imaging import downscale  # noqa: E402
from tracking.human.tracker import HumanTrackerSettings  # noqa: E402


def _synthetic(n: int, seed: int = 0, h: int = 60, w: int = 80) -> list[np.ndarray]:
    """Noise over a random background, a moving square, its shadow (background × 0.7), a lighting step (× 1.15)."""
    rng = np.random.default_rng(seed)
    bg = rng.integers(30, 220, (h, w, 3)).astype(np.float32)
    frames = []
    for i in range(n):
        f = bg + rng.normal(0, 3, bg.shape)
        if i >= 5:
            x = (3 * i) % (w - 20)
            f[20:35, x:x + 15] = (40, 200, 90)
            f[35:50, x:x + 25] *= 0.7
        if i >= n // 2:
            f *= 1.15
        frames.append(np.clip(f, 0, 255).astype(np.uint8))
    return frames


def _churn(n: int, seed: int = 1, h: int = 40, w: int = 50) -> list[np.ndarray]:
    """Each frame one of four random images plus noise: fills, prunes and replaces all five modes."""
    rng = np.random.default_rng(seed)
    base = [rng.integers(0, 256, (h, w, 3)).astype(np.float32) for _ in range(4)]
    return [np.clip(base[rng.integers(0, 4)] + rng.normal(0, 6, (h, w, 3)), 0, 255).astype(np.uint8)
            for _ in range(n)]


def _tracker_rates(n: int) -> list[float]:
    """The tracker's schedule: 1 on the first frame, then apply at 0 every frame and learn at 0.01 every 2nd."""
    return [1.0] + [0.01 if i % 2 else 0.0 for i in range(n - 1)]


def _compare(frames: list[np.ndarray], rates: list[float], shadow_threshold: float = 0.5) -> tuple[int, int]:
    """(most mask pixels differing in a frame, largest background-image difference in grey levels) of cv2's MOG2
    and TorchMOG2 fed the same frames at the same learning rates (history 200, varThreshold 16, shadows on)."""
    ref = cv2.createBackgroundSubtractorMOG2(200, 16.0, True)
    ref.setShadowThreshold(shadow_threshold)
    got = TorchMOG2(200, 16.0, True, "cpu")
    got.setShadowThreshold(shadow_threshold)
    worst_mask = worst_bg = 0
    for frame, rate in zip(frames, rates, strict=True):
        m_ref, m_got = ref.apply(frame, learningRate=rate), got.apply(frame, learningRate=rate)
        assert m_got.dtype == np.uint8 and m_got.shape == frame.shape[:2]
        worst_mask = max(worst_mask, int((m_ref != m_got).sum()))
        diff = np.abs(ref.getBackgroundImage().astype(np.int16) - got.getBackgroundImage())
        worst_bg = max(worst_bg, int(diff.max()))
    return worst_mask, worst_bg


@pytest.mark.parametrize("rates", [
    pytest.param([1.0] * 40, id="lr1"),
    pytest.param([1.0] + [0.005] * 59, id="lr0.005"),
    pytest.param([1.0] + [0.0] * 39, id="lr0"),
    pytest.param(_tracker_rates(60), id="tracker"),
    pytest.param([-1.0] * 60, id="auto"),
])
def test_mog2_equals_opencv_on_synthetic_frames(rates):
    frames = _synthetic(len(rates))
    assert _compare(frames, rates) == (0, 0)


@pytest.mark.parametrize("rate", [0.3, 0.005, -1.0])
def test_mog2_equals_opencv_when_modes_fill_prune_and_are_replaced(rate):
    frames = _churn(300)
    assert _compare(frames, [rate] * len(frames)) == (0, 0)


def test_mog2_shadow_threshold_and_mask_values():
    frames = _synthetic(30)
    assert _compare(frames, [1.0] + [0.02] * 29, shadow_threshold=0.8) == (0, 0)
    model = TorchMOG2(200, 16.0, True)
    masks = [model.apply(f, learningRate=0.02) for f in frames]
    assert set(np.unique(np.stack(masks))) == {0, 127, 255}  # the shadow below the square is found


def test_batched_streams_equal_one_opencv_model_each():
    streams = [_synthetic(30, seed=s) for s in range(3)]
    refs = [cv2.createBackgroundSubtractorMOG2(200, 16.0, True) for _ in streams]
    batch = BatchedMOG2(200, 16.0, True, "cpu")
    for i, rate in enumerate(_tracker_rates(30)):
        frames = np.stack([s[i] for s in streams])
        masks = batch.apply(torch.from_numpy(frames), rate).numpy()
        bgs = batch.background_image().numpy()
        for k, ref in enumerate(refs):
            assert np.array_equal(masks[k], ref.apply(frames[k], learningRate=rate))
            assert np.array_equal(bgs[k], ref.getBackgroundImage())


def test_mog2_equals_opencv_on_real_frames(shared_data):
    from tracking.video import iter_frames

    frames = []
    for f in iter_frames(shared_data / "pets2009_s2l1_view001" / "s2l1_view001_480x360.avi"):
        frames.append(downscale(f.image, 4))  # 120 x 90, as the tracker's coarse level
        if len(frames) == 80:
            break
    assert _compare(frames, _tracker_rates(80)) == (0, 0)
    assert _compare(frames, [1.0] + [0.005] * 79) == (0, 0)


@pytest.mark.parametrize("size", [3, 5, 9])
def test_morphology_equals_opencv_including_borders(size):
    rng = np.random.default_rng(size)
    kernel = np.ones((size, size), np.uint8)
    for trial in range(12):
        masks = (rng.random((2, 37, 53)) < rng.uniform(0.05, 0.95)).astype(np.uint8) * (255 if trial % 2 else 1)
        t = torch.from_numpy(masks)
        for got, ref in ((morphology.dilate(t, size), lambda m: cv2.dilate(m, kernel)),
                         (morphology.erode(t, size), lambda m: cv2.erode(m, kernel)),
                         (morphology.close(t, size), lambda m: cv2.morphologyEx(m, cv2.MORPH_CLOSE, kernel))):
            assert np.array_equal(got.numpy(), np.stack([ref(m) for m in masks]))
    assert np.array_equal(morphology.close_numpy(masks[0], size, torch.device("cpu")),
                          cv2.morphologyEx(masks[0], cv2.MORPH_CLOSE, kernel))
    with pytest.raises(InputError, match="odd"):
        morphology.close(t, 4)


def test_device_setting_errors(monkeypatch):
    with pytest.raises(InputError, match="device must be one of"):
        BackgroundSettings(device="gpu")
    if not torch.cuda.is_available():
        with pytest.raises(InputError, match=r"no CUDA device.*pip install '\.\[gpu\]'.*device = \"cpu\""):
            torch_device("cuda")
    monkeypatch.setitem(sys.modules, "kornia", None)  # as if kornia were not installed
    with pytest.raises(InputError, match=r"kornia is not installed\): pip install '\.\[gpu\]', or set device"):
        torch_device("torch-cpu")


def test_tracker_on_torch_cpu_gives_the_same_tracks_as_opencv():
    sys.path.insert(0, str(Path(__file__).parent))  # the tracker tests' scene helpers
    helpers, evaluation = importlib.import_module("_human_helpers"), importlib.import_module("_human_eval")
    walker = helpers.Walker((-10, 200), (35, -2), height_px=80)
    frames, truth = helpers.render(helpers.SceneSpec(n_frames=40, walkers=[walker], shadow=True,
                                                     illumination_ramp=0.1, seed=1))
    rows = {device: evaluation.run_tracker(frames, settings=HumanTrackerSettings(
        background=BackgroundSettings(device=device))) for device in ("cpu", "torch-cpu")}
    assert sum(r.state == "confirmed" for r in rows["cpu"]) >= 30
    assert [repr(r) for r in rows["torch-cpu"]] == [repr(r) for r in rows["cpu"]]  # repr: NaN fields compare equal
