"""Saliency-selected Gaussian-mixture background model on a resolution pyramid, with selective update.

Two levels of one model:

* **coarse** (the frame downscaled by ``scale``, 1/4 by default): OpenCV's per-pixel Gaussian mixture (MOG2)
  with shadow detection, fed with gain-compensated frames. It finds candidate foreground blobs for the whole
  image cheaply. Its *input is selected* pixel by pixel: at pixels the caller holds (confirmed people,
  blobs still being judged) the model is fed its own background image, so it does not learn there; elsewhere
  it is fed the frame. Whether a change is held is decided by a spectral-residual saliency map of the
  frame-vs-background difference (``cv2.saliency``): compact, salient changes (objects) become blobs and are
  held while the tracker judges them; diffuse, non-salient changes (illumination drift, sensor noise) are
  learned at once. Periodic background motion (swaying leaves, a flag) is released by the tracker when motion
  confirmation rejects it and is then absorbed as extra mixture modes.
* **fine** (full resolution, only inside regions of interest): a running-mean background image updated with
  the same selection mask, compared with the frame after a local gain correction; a chromaticity test removes
  cast shadows (``tracking.human.shadows``); the result is a soft foreground weight in [0, 1] for sub-pixel
  silhouette centroids.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np

from tracking.errors import InputError
from tracking.gpu import DEVICES
from tracking.human.boxes import overlaps
from tracking.human.dynamic import DYNAMIC, DynamicSettings, SampleHistory
from tracking.human.imaging import channel_max, components8, downscale, median, nanmedian_rows
from tracking.human.shadows import ShadowModel


@dataclass(frozen=True)
class BackgroundSettings:
    """Background model parameters.

    scale: coarse level = frame / scale (power of two >= 1).
    history_frames: MOG2 history (learning rate 1 / history_frames).
    var_threshold: MOG2 squared Mahalanobis threshold for foreground.
    shadow_threshold: MOG2 shadow brightness ratio (a shadow darkens by at most this factor).
    saliency_min_ratio: a coarse blob is salient when its mean difference-saliency is at least this
        multiple of the image's mean saliency (0 disables the saliency selection).
    min_blob_area_px: smallest foreground blob considered, in full-resolution pixels.
    fine_alpha: learning rate of the full-resolution running-mean background where the coarse model sees
        background; fine_alpha_slow: its rate elsewhere (outside held regions), applied every fine_slow_every
        frames (0: never).
    fine_k_sigma: full-resolution foreground threshold in robust noise σ of the local difference.
    fine_min_diff: lowest full-resolution difference threshold (grey levels, max over channels).
    fine_soft_band: the soft foreground weight ramps from (1 - band)·τ to (1 + band)·τ.
    shadow_ratio_min, shadow_ratio_max: a pixel darker than the background by a brightness ratio in this range
        and with unchanged chromaticity is a shadow (full resolution).
    shadow_chroma_max: largest chromaticity change of a shadow pixel (normalised rgb, L1).
    shadow_texture_min_ncc: on textured ground a shadow must keep the texture: local normalised cross-correlation
        of frame and background over ``shadow_texture_window_px`` at least this (0 disables the texture test).
    shadow_ratio_k_sigma, shadow_ratio_tol: once the umbra ratio r and its spread σ_r (the mode of their histogram
        and its width) are learned from confident (textured, correlated) shadow pixels, a pixel darker
        than r - max(shadow_ratio_k_sigma·σ_r, shadow_ratio_tol) is an object (dark hair, shoes), not a shadow.
    shadow_umbra_min_fraction: a connected shadow region must have at least this fraction of umbra pixels (ratio
        within r ± max(shadow_ratio_k_sigma·σ_r, shadow_ratio_tol)); the rest of a shadow is its thin penumbra.
    shadow_min_depth: a connected shadow region must reach below this fraction of the region's foreground height
        (0: top, 1: bottom; a person's cast shadow lies on the ground at their feet).
    gain_compensation: divide each frame by the global gain against the background (illumination drift).
    gain_tile_px: also divide the coarse frame by a smooth local gain field estimated in tiles of this side
        (full-resolution px; soft cloud shadows, a background learned under a partial shadow); 0: global gain only.
    update_every: the model learns on every k-th frame at k times the per-frame rate (speed).
    dynamic: the sample-history test that turns foreground matching recent frames into dynamic background
        (``tracking.human.dynamic``; coarse mask value ``DYNAMIC``).
    device: where the coarse mixture model and its foreground's closing run: "cpu" OpenCV (the default),
        "torch-cpu" the torch reimplementation on the CPU (equivalence checks), "cuda" the torch reimplementation
        on the GPU (``tracking.gpu``; needs ``pip install '.[gpu]'``).
    """

    scale: int = 4
    history_frames: int = 200
    var_threshold: float = 16.0
    shadow_threshold: float = 0.5
    saliency_min_ratio: float = 1.2
    min_blob_area_px: float = 300.0
    fine_alpha: float = 0.05
    fine_alpha_slow: float = 0.004
    fine_slow_every: int = 8
    fine_k_sigma: float = 4.0
    fine_min_diff: float = 10.0
    fine_soft_band: float = 0.35
    shadow_ratio_min: float = 0.35
    shadow_ratio_max: float = 0.92
    shadow_chroma_max: float = 0.06
    shadow_texture_min_ncc: float = 0.5
    shadow_ratio_k_sigma: float = 4.0
    shadow_ratio_tol: float = 0.03
    shadow_umbra_min_fraction: float = 0.5
    shadow_min_depth: float = 0.5
    shadow_texture_window_px: int = 5
    gain_compensation: bool = True
    gain_tile_px: int = 128
    dynamic: DynamicSettings = field(default_factory=DynamicSettings)
    update_every: int = 2
    device: str = "cpu"

    def __post_init__(self) -> None:
        if self.device not in DEVICES:
            raise InputError(f"BackgroundSettings.device must be one of {list(DEVICES)}, got {self.device!r}")
        if self.scale < 1 or self.scale & (self.scale - 1):
            raise InputError(f"BackgroundSettings.scale must be a power of two >= 1, got {self.scale}")
        if self.update_every < 1:
            raise InputError(f"BackgroundSettings.update_every must be >= 1, got {self.update_every}")
        if self.history_frames < 2:
            raise InputError(f"BackgroundSettings.history_frames must be >= 2, got {self.history_frames}")
        if not (0 < self.fine_alpha <= 1):
            raise InputError(f"BackgroundSettings.fine_alpha must be in (0, 1], got {self.fine_alpha}")
        if not (0 <= self.shadow_min_depth <= 1):
            raise InputError(f"BackgroundSettings.shadow_min_depth must be in [0, 1], got {self.shadow_min_depth}")
        if not (0 <= self.shadow_umbra_min_fraction <= 1):
            raise InputError("BackgroundSettings.shadow_umbra_min_fraction must be in [0, 1], "
                             f"got {self.shadow_umbra_min_fraction}")
        if not (0 <= self.shadow_ratio_min < self.shadow_ratio_max <= 1):
            raise InputError("BackgroundSettings needs 0 <= shadow_ratio_min < shadow_ratio_max <= 1")


@dataclass(frozen=True)
class CoarseBlob:
    """A coarse foreground blob: its full-resolution box (x, y, w, h), area (full-res px) and saliency ratio."""

    bbox_xywh_px: tuple[int, int, int, int]
    area_px: float
    saliency_ratio: float
    label: int


@dataclass(frozen=True)
class CoarseForeground:
    """Result of :meth:`SaliencyGMMBackground.apply` for one frame.

    mask: (h, w) uint8 coarse MOG2 output (255 foreground, 127 shadow, ``DYNAMIC`` dynamic background, 0 background).
    labels: (h, w) int32 connected-component labels of the cleaned foreground (0 = background).
    blobs: the blobs at least ``min_blob_area_px`` large (salient or not: see ``saliency_ratio``).
    gain: global brightness gain of the frame against the background (1 = unchanged).
    """

    mask: np.ndarray
    labels: np.ndarray
    blobs: tuple[CoarseBlob, ...]
    gain: float


@dataclass(frozen=True)
class FineForeground:
    """Result of :meth:`SaliencyGMMBackground.fine_foreground` for one region of interest.

    weight: (h, w) float32 soft foreground weight in [0, 1] (shadows removed).
    image: (h, w, 3) float32 the frame's colours in the region; background: (h, w, 3) float32 the background model
        there, gain-corrected to the frame. tau: the region's foreground threshold (grey levels, max over channels).
    """

    weight: np.ndarray
    image: np.ndarray
    background: np.ndarray
    tau: float


def _gain_plane(ratio: np.ndarray, quiet: np.ndarray, shape_hw: tuple[int, int]) -> np.ndarray | None:
    """Brightness ratio of frame to background across a region as a robustly fitted plane, (h, w) float32 at full
    resolution, or None when it varies by less than 2 % over the region (a single gain does).

    ratio: (h', w') ratios on every 2nd pixel; quiet: (h', w') bool, where the coarse model sees background."""
    ys, xs = np.nonzero(quiet)
    if len(ys) > 1024:  # a plane needs few points
        pick = np.linspace(0, len(ys) - 1, 1024).astype(np.int64)
        ys, xs = ys[pick], xs[pick]
    r = ratio[ys, xs].astype(np.float64)
    A = np.column_stack([np.ones(len(r)), xs * 2.0, ys * 2.0])
    coef = np.array([median(r), 0.0, 0.0])  # start from the median: a cast shadow is a far outlier of it
    for _ in range(3):  # least squares on the inliers of the last fit (not foreground the coarse model missed)
        res = r - A @ coef
        mad = 1.4826 * median(np.abs(res))
        keep = np.abs(res) <= max(3.0 * mad, 0.01)
        if keep.sum() < 30:
            return None
        coef = np.linalg.lstsq(A[keep], r[keep], rcond=None)[0]
    h, w = shape_hw
    if abs(coef[1]) * w + abs(coef[2]) * h < 0.02 * abs(coef[0] + coef[1] * w / 2 + coef[2] * h / 2):
        return None
    return (coef[0] + coef[1] * np.arange(w, dtype=np.float32)[None, :]
            + coef[2] * np.arange(h, dtype=np.float32)[:, None]).astype(np.float32)


def _residual_gain(rel: np.ndarray, quiet: np.ndarray, shape_hw: tuple[int, int], tile: int = 8,
                   min_dev: float = 0.1) -> np.ndarray | None:
    """Smooth correction factor (h, w) float32 of a region's fitted gain, or None where the brightness ratio of
    every patch agrees with the fit within ``min_dev``.

    rel: (h', w') frame / (background × fitted gain) on every 2nd pixel; quiet: (h', w') bool, where the coarse
    model sees background. The median of ``rel`` over the quiet pixels of each tile (``tile`` samples a side, at
    least a quarter of them quiet: people and their shadows are not quiet) is spread into tiles without enough
    quiet pixels from their neighbours, then interpolated bilinearly between tile centres."""
    hq, wq = rel.shape
    ny, nx = -(-hq // tile), -(-wq // tile)
    r = np.full((ny * tile, nx * tile), np.nan, np.float32)
    r[:hq, :wq] = np.where(quiet, rel, np.nan)
    tiles = r.reshape(ny, tile, nx, tile).transpose(0, 2, 1, 3).reshape(ny, nx, tile * tile)
    ok = np.isfinite(tiles).sum(axis=2) >= tile * tile // 4
    if not ok.any():
        return None
    dev = np.zeros((ny, nx), np.float32)
    dev[ok] = nanmedian_rows(tiles[ok]) - 1.0
    if float(np.max(np.abs(dev))) < min_dev:
        return None
    have = ok.astype(np.float32)
    for _ in range(ny + nx):  # fill the tiles without quiet pixels from their filled neighbours
        if have.all():
            break
        num, den = cv2.blur(dev * have, (3, 3)), cv2.blur(have, (3, 3))
        fill = (have == 0) & (den > 0)
        dev[fill] = num[fill] / den[fill]
        have[fill] = 1.0
    h, w = shape_hw
    up = cv2.resize(dev, (nx * tile * 2, ny * tile * 2), interpolation=cv2.INTER_LINEAR)[:h, :w]
    return 1.0 + up


def median_of_video(path, n: int = 25) -> np.ndarray:
    """(H, W, 3) uint8 ``median_background`` of ``n`` frames spread evenly over the video at ``path``."""
    from tracking.video import count_frames, iter_frames

    count = count_frames(path)
    frames = [f.image for f in iter_frames(path, step=max(1, count // n))][:n]
    return median_background(frames)


def median_background(images: list[np.ndarray]) -> np.ndarray:
    """Per-pixel temporal median of a few frames spread over time: the empty scene when people move.

    images: K (H, W, 3) uint8 frames (K >= 1). Returns (H, W, 3) uint8. Raises ``InputError`` for sizes that
    differ or no images.
    """
    if not images:
        raise InputError("median_background needs at least one image")
    shape = images[0].shape
    if any(im.shape != shape for im in images):
        raise InputError("median_background: all images must have the same size")
    # odd-even transposition sort network on whole images (K passes of vectorised min/max): much faster than
    # np.median along a stacked axis for the few frames used here
    arr = [np.array(im, dtype=np.uint8, copy=True) for im in images]
    k = len(arr)
    for p in range(k):
        for i in range(p % 2, k - 1, 2):
            lo = np.minimum(arr[i], arr[i + 1])
            np.maximum(arr[i], arr[i + 1], out=arr[i + 1])
            arr[i] = lo
    return arr[(k - 1) // 2]


class SaliencyGMMBackground:
    """The two-level background model of one camera (see the module docstring).

    Call :meth:`apply` on each frame, then :meth:`fine_foreground` for regions of interest, then
    :meth:`update` with the coarse mask of pixels to hold (not learn).
    """

    def __init__(self, width_px: int, height_px: int, settings: BackgroundSettings | None = None) -> None:
        self.settings = s = settings or BackgroundSettings()
        self.width_px, self.height_px = int(width_px), int(height_px)
        self.coarse_size = (self.width_px // s.scale, self.height_px // s.scale)
        if min(self.coarse_size) < 16:
            raise InputError(f"frame {width_px}x{height_px} is too small for background scale {s.scale}")
        self._torch_device = None  # the torch device of the coarse model (None: OpenCV)
        if s.device == "cpu":
            self._mog = cv2.createBackgroundSubtractorMOG2(s.history_frames, s.var_threshold, True)
        else:
            from tracking.gpu import torch_device
            from tracking.gpu.mog2 import TorchMOG2

            self._torch_device = torch_device(s.device)
            self._mog = TorchMOG2(s.history_frames, s.var_threshold, True, self._torch_device)
        self._mog.setShadowThreshold(s.shadow_threshold)
        self._saliency = cv2.saliency.StaticSaliencySpectralResidual_create()
        self._bg_coarse: np.ndarray | None = None
        self._gain_ref: np.ndarray | None = None  # grey coarse background on every 2nd pixel (float32)
        self._gain_ref_ok: np.ndarray | None = None  # where it is bright enough for a brightness ratio
        self._bg_fine: np.ndarray | None = None
        self._coarse_in: np.ndarray | None = None
        self._gain = 1.0
        self._field_seen = False  # the last frame's brightness varied across the image (local gain field)
        self._field_rel: np.ndarray | None = None  # the last estimated gain field / its global gain (empty: uniform)
        self._shadows = ShadowModel(s)
        self._history = SampleHistory((self.coarse_size[1], self.coarse_size[0]), s.dynamic)
        g = 2 * max(1, 16 // s.scale) + 1  # held regions grown by 16 full-resolution px for the samples
        self._sample_guard = np.ones((g, g), np.uint8)
        self.frames_seen = 0

    @property
    def ready(self) -> bool:
        """True once the model has seen a frame (its background images exist)."""
        return self._bg_coarse is not None

    def prime(self, background_bgr: np.ndarray, repeats: int = 30) -> None:
        """Start the model from an image of the empty scene (optional; otherwise it starts from frame 0)."""
        self._check(background_bgr)
        small = downscale(background_bgr, self.settings.scale)
        for _ in range(repeats):
            self._mog.apply(small, learningRate=1.0 / max(repeats, 2))
        self._set_bg_coarse(self._mog.getBackgroundImage())
        self._bg_fine = background_bgr.astype(np.float32)

    def _check(self, frame: np.ndarray) -> None:
        if frame.shape != (self.height_px, self.width_px, 3) or frame.dtype != np.uint8:
            raise InputError(f"frame must be ({self.height_px}, {self.width_px}, 3) uint8 BGR, "
                             f"got {frame.shape} {frame.dtype} (all frames of a video must have one size)")

    def apply(self, frame_bgr: np.ndarray, known_xywh_px: Sequence[Sequence[float]] = ()) -> CoarseForeground:
        """Coarse foreground of a frame without learning (learning happens in :meth:`update`).

        known_xywh_px: full-resolution boxes (x, y, w, h) of known targets (the tracker's predictions): a blob
        overlapping one needs no saliency test, its ``saliency_ratio`` is inf, and the saliency map is only
        computed when some blob overlaps none (the map costs as much as the mixture model).
        """
        self._check(frame_bgr)
        s = self.settings
        small = downscale(frame_bgr, s.scale)
        if self._bg_coarse is None:
            self._mog.apply(small, learningRate=1.0)
            self._set_bg_coarse(self._mog.getBackgroundImage())
            self._bg_fine = frame_bgr.astype(np.float32)
        gain = self._estimate_gain(small) if s.gain_compensation else 1.0
        self._gain = gain
        field = None
        if s.gain_compensation and s.gain_tile_px > 0:
            # the field moves slowly (a cloud's shadow): estimated on the learning frames, relative to the gain
            if self._field_rel is None or self.frames_seen % s.update_every == 0:
                f = self._gain_field(small, gain)
                self._field_rel = np.zeros(0, np.float32) if f is None else f * (1.0 / gain)
            if self._field_rel.size:
                field = self._field_rel * gain
        self._field_seen = field is not None
        if field is not None:
            coarse_in = cv2.convertScaleAbs(small.astype(np.float32) * (1.0 / field)[..., None])
        else:
            coarse_in = small if abs(gain - 1.0) < 1e-3 else cv2.convertScaleAbs(small, alpha=1.0 / gain)
        self._coarse_in = coarse_in
        mask = self._mog.apply(coarse_in, learningRate=0.0)
        if self._history.size:
            self._mark_dynamic(mask, coarse_in, known_xywh_px)
        self._last_mask = mask
        fg = (mask == 255).astype(np.uint8)
        if self._torch_device is None:
            fg = cv2.morphologyEx(fg, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
        else:
            from tracking.gpu.morphology import close_numpy

            fg = close_numpy(fg, 3, self._torch_device)
        n, labels, stats = components8(fg)
        blobs = []
        min_area = s.min_blob_area_px / s.scale**2
        big = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= min_area]
        if big:
            unknown = {i for i in big if not any(overlaps(stats[i, :4] * s.scale, b) for b in known_xywh_px)}
            sal = self._difference_saliency(coarse_in) if s.saliency_min_ratio > 0 and unknown else None
            mean_sal = float(sal.mean()) + 1e-9 if sal is not None else 1.0
            for i in big:
                x, y, w, h, area = (int(v) for v in stats[i])
                if sal is not None and i in unknown:
                    ratio = float(sal[y:y + h, x:x + w][labels[y:y + h, x:x + w] == i].mean()) / mean_sal
                else:
                    ratio = np.inf
                blobs.append(CoarseBlob((x * s.scale, y * s.scale, w * s.scale, h * s.scale),
                                        float(area * s.scale**2), ratio, i))
        return CoarseForeground(mask=mask, labels=labels, blobs=tuple(blobs), gain=gain)

    def _mark_dynamic(self, mask: np.ndarray, coarse_in: np.ndarray, known_xywh_px: Sequence[Sequence[float]]) -> None:
        """Set foreground pixels (255) that match the recent samples to ``DYNAMIC``, blob by blob (only the blobs'
        boxes are tested). In a blob inside a known target's box only the samples where the pixel was dynamic
        background count (``tracking.human.dynamic``): the blob is the target, except where it covers the swaying
        bush the target walks past."""
        sc = self.settings.scale
        n, _, stats = components8(cv2.compare(mask, 255, cv2.CMP_EQ))
        for x, y, w, h, area in stats[1:]:
            if area < 4:
                continue
            inside = any(x * sc >= b[0] and y * sc >= b[1] and (x + w) * sc <= b[0] + b[2]
                         and (y + h) * sc <= b[1] + b[3] for b in known_xywh_px)
            sub = mask[y:y + h, x:x + w]
            sub[self._history.matched(coarse_in, (x, y, w, h), dynamic_only=inside) & (sub == 255)] = DYNAMIC

    def _set_bg_coarse(self, bg_coarse: np.ndarray) -> None:
        """Store the coarse background image and what the gain estimate needs of it (once per update)."""
        self._bg_coarse = bg_coarse
        ref = cv2.cvtColor(bg_coarse[::2, ::2], cv2.COLOR_BGR2GRAY)
        self._gain_ref_ok = ref > 10
        self._gain_ref = ref.astype(np.float32)

    def _estimate_gain(self, small: np.ndarray) -> float:
        cur = cv2.cvtColor(small[::4, ::4], cv2.COLOR_BGR2GRAY)  # every 4th coarse pixel: plenty for one number
        h, w = cur.shape
        ref, ref_ok = self._gain_ref[::2, ::2][:h, :w], self._gain_ref_ok[::2, ::2][:h, :w]
        cur = cur[:ref.shape[0], :ref.shape[1]]
        ok = ref_ok & (cur > 3)
        if cv2.countNonZero(ok.view(np.uint8)) < 50:
            return 1.0
        ratio = cur[ok].astype(np.float32) / ref[ok]
        gain = median(ratio)
        # ignore pixels far from the global gain (foreground) and re-estimate
        near = np.abs(ratio - gain) < 0.15 * gain
        return median(ratio[near]) if near.sum() > 50 else gain

    def _gain_field(self, small: np.ndarray, gain: float) -> np.ndarray | None:
        """Smooth brightness ratio of the frame against the background, (h, w) float32 at the coarse level, or None
        where it is uniform (within 1 % of ``gain``): a soft cloud shadow or a background learned under a partial
        shadow brightens or darkens large regions by a few percent, which a single gain cannot remove.

        Median of the ratio in tiles of ``gain_tile_px`` (robust to people and other objects covering less than
        half a tile); tiles where fewer than a quarter of the pixels lie within 10 % of it take the global gain, a
        3 x 3 median over the tiles removes the odd tile dominated by an object, then bilinear interpolation."""
        s = self.settings
        step = 4  # every 4th coarse pixel is plenty for a field that is smooth over a tile
        cur = cv2.cvtColor(small[::step, ::step], cv2.COLOR_BGR2GRAY).astype(np.float32)
        ref = self._gain_ref[::step // 2, ::step // 2][:cur.shape[0], :cur.shape[1]]
        ok = self._gain_ref_ok[::step // 2, ::step // 2][:cur.shape[0], :cur.shape[1]] & (cur > 3)
        ratio = np.where(ok, cur / np.maximum(ref, 1.0), np.float32(gain))  # no information: the global gain
        t = max(2, s.gain_tile_px // (step * s.scale))
        h, w = ratio.shape
        ny, nx = -(-h // t), -(-w // t)
        if ny < 2 and nx < 2:
            return None
        pad = np.full((ny * t, nx * t), gain, np.float32)
        pad[:h, :w] = ratio
        tiles = pad.reshape(ny, t, nx, t).transpose(0, 2, 1, 3).reshape(ny, nx, t * t)
        med = np.median(tiles, axis=2)
        count = (np.abs(tiles - med[..., None]) < 0.1 * med[..., None]).sum(axis=2)
        grid = np.where(count >= 0.25 * t * t, med, gain).astype(np.float32)
        if min(ny, nx) >= 3:
            grid = cv2.medianBlur(grid, 3)
        if float(np.max(np.abs(grid / gain - 1.0))) < 0.01:
            return None
        # tile centres at (i + 0.5) t on the sampled grid: stretch the grid over the tiles' full extent, crop
        field = cv2.resize(grid, (nx * t * step, ny * t * step), interpolation=cv2.INTER_LINEAR)
        return np.ascontiguousarray(field[:small.shape[0], :small.shape[1]])

    def _difference_saliency(self, coarse_in: np.ndarray) -> np.ndarray:
        diff = np.ascontiguousarray(channel_max(cv2.absdiff(coarse_in, self._bg_coarse)))
        ok, sal = self._saliency.computeSaliency(diff)
        if not ok:
            return np.ones(diff.shape, np.float32)
        return sal.astype(np.float32)

    def fine_foreground(self, frame_bgr: np.ndarray, roi_xywh: tuple[int, int, int, int],
                        coarse_mask: np.ndarray, level: int = 0) -> FineForeground:
        """Soft foreground weight (h, w) float32 in [0, 1] inside a region of interest, with the region's colours,
        background and threshold (:class:`FineForeground`), at full resolution or on pyramid ``level`` (frame and
        background area-averaged by 2**level; the region's x, y, w, h and the coarse scale multiples of it).

        roi_xywh: integer region (x, y, w, h) inside the frame, full-resolution px. coarse_mask: the coarse MOG2 mask
        of this frame (its background pixels in the region supply the local gain and noise estimates).
        """
        s = self.settings
        f = 1 << level
        x, y, w, h = roi_xywh
        if level:
            size = (w // f, h // f)
            img = cv2.resize(frame_bgr[y:y + h, x:x + w], size, interpolation=cv2.INTER_AREA).astype(np.float32)
            ref = cv2.resize(self._bg_fine[y:y + h, x:x + w], size, interpolation=cv2.INTER_AREA)
            x, y, w, h = x // f, y // f, w // f, h // f
        else:
            img = frame_bgr[y:y + h, x:x + w].astype(np.float32)
            ref = self._bg_fine[y:y + h, x:x + w]
        cs = s.scale // f
        cm = coarse_mask[y // cs:(y + h + cs - 1) // cs, x // cs:(x + w + cs - 1) // cs]
        cm = cv2.resize(cm, (cm.shape[1] * cs, cm.shape[0] * cs), interpolation=cv2.INTER_NEAREST)
        cm = cm[y % cs:y % cs + h, x % cs:x % cs + w]
        if cm.shape != (h, w):  # the frame's last rows/columns beyond the coarse grid
            cm = np.pad(cm, ((0, h - cm.shape[0]), (0, w - cm.shape[1])), mode="edge")
        quiet = cm[::2, ::2] == 0
        ones = np.ones((1, 3), np.float32)
        isum, rsum = cv2.transform(img, ones), cv2.transform(ref, ones) + 1e-3
        ratio = isum / rsum
        enough = int(quiet.sum()) > 30
        # where the frame's brightness varies across the image (the coarse gain field), the region's gain is a plane
        # fitted also to coarse shadow pixels: a soft cloud shadow is a smooth brightness change to follow (a
        # person's cast shadow is a minority of the region, and an outlier of the robust fit)
        gmap = (_gain_plane(ratio[::2, ::2], quiet | (cm[::2, ::2] == 127), (h, w))
                if enough and self._field_seen else None)
        if gmap is None:
            gain = median(ratio[::2, ::2][quiet]) if enough else self._gain
        else:  # brightness changes across the region (the soft edge of a cloud shadow)
            gain = gmap
        diff, ref_g = self._difference(img, ref, gain)
        noise = 1.4826 * median(diff[::2, ::2][quiet]) if enough else 2.0
        # what a plane misses (a cloud shadow's edge across a wall and the ground) inflates the noise estimate and so
        # the threshold, losing the person: patches of the region follow their own gain when that at least halves
        # the noise estimate (the miss, not the pixels' noise or the texture of swaying vegetation, sets it then)
        corr = (_residual_gain(ratio[::2, ::2] / (gain if gmap is None else gain[::2, ::2]), quiet, (h, w))
                if enough and self._field_seen else None)
        if corr is not None:
            gain_c = corr * gain
            diff_c, ref_c = self._difference(img, ref, gain_c)
            noise_c = 1.4826 * median(diff_c[::2, ::2][quiet])
            if noise_c < 0.5 * noise:
                gain, gmap, diff, ref_g, noise = gain_c, gain_c, diff_c, ref_c, noise_c
        tau = max(s.fine_k_sigma * noise, s.fine_min_diff)
        lo, hi = (1 - s.fine_soft_band) * tau, (1 + s.fine_soft_band) * tau
        weight = (diff - lo) * (1.0 / (hi - lo))
        np.clip(weight, 0.0, 1.0, out=weight)
        rel = ratio / gain if gmap is not None else ratio * (1.0 / gain)
        self._shadows.remove(weight, img, ref, isum, rsum, rel)
        return FineForeground(weight, img, ref_g, tau)

    @staticmethod
    def _difference(img: np.ndarray, ref: np.ndarray, gain: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Largest absolute channel difference (h, w) float32 of a region's frame (h, w, 3) and its background
        (h, w, 3) times ``gain`` (a number or (h, w)), and that gain-corrected background (h, w, 3) float32."""
        ref_g = ref * gain if np.ndim(gain) == 0 else ref * gain[..., None]
        return channel_max(cv2.absdiff(img, ref_g)), ref_g

    @property
    def shadow_ratio(self) -> float | None:
        """Learned brightness ratio of cast-shadow umbrae (None until enough shadow pixels were seen)."""
        return self._shadows.ratio

    def update(self, frame_bgr: np.ndarray, hold_coarse: np.ndarray | None) -> None:
        """Learn from the frame of the last :meth:`apply` except where ``hold_coarse`` (coarse bool mask) is set."""
        s = self.settings
        coarse_in = self._coarse_in
        if coarse_in is None:
            raise InputError("SaliencyGMMBackground.update called before apply")
        self.frames_seen += 1
        self._coarse_in = None
        # neither people (held regions, grown: a silhouette may have missed a camouflaged head) nor their cast shadows
        # (the mixture's shadow pixels) are dynamic background
        keep_out = self._last_mask == 127
        if hold_coarse is not None and hold_coarse.any():
            keep_out |= cv2.dilate(hold_coarse.view(np.uint8), self._sample_guard) > 0
        self._history.offer(coarse_in, self._bg_coarse, keep_out, self._last_mask == DYNAMIC)
        k = s.update_every
        if self.frames_seen % k:
            return  # learn on every k-th frame only, at k times the rate (the model changes slowly)
        if hold_coarse is not None and hold_coarse.any():
            feed = cv2.copyTo(self._bg_coarse, hold_coarse.view(np.uint8), coarse_in.copy())
        else:
            feed = coarse_in
        self._mog.apply(feed, learningRate=min(1.0, k / s.history_frames))
        self._set_bg_coarse(self._mog.getBackgroundImage())
        # fine level: fast learning where the coarse model sees background, slow learning (persistent changes,
        # stationary shadows) elsewhere, none in held regions
        quiet = cv2.erode((self._last_mask == 0).astype(np.uint8), np.ones((3, 3), np.uint8))
        held = hold_coarse if hold_coarse is not None and hold_coarse.any() else None
        if held is not None:
            quiet[held] = 0
        self._accumulate_outside(frame_bgr, 1.0 - (1.0 - s.fine_alpha) ** k, 1 - quiet)
        if s.fine_slow_every > 0 and (self.frames_seen // k) % s.fine_slow_every == 0:
            rate = min(1.0, s.fine_alpha_slow * s.fine_slow_every * k)
            self._accumulate_outside(frame_bgr, rate, None if held is None else held.view(np.uint8))

    def _accumulate_outside(self, frame_bgr: np.ndarray, rate: float, excluded: np.ndarray | None) -> None:
        """Running mean of the fine background, ``bg += rate · (frame - bg)``, except at the full-resolution pixels of
        the coarse (h, w) uint8 mask ``excluded`` (nonzero: keep).

        Same result as OpenCV's masked running mean with the mask upsampled to full resolution, but the excluded
        pixels (a few people-sized regions) are saved and put back around an unmasked update, which is several
        times cheaper; masks with many or large regions, or frames not a multiple of the scale, take the masked path.
        """
        if excluded is None:
            cv2.accumulateWeighted(frame_bgr, self._bg_fine, rate)
            return
        cs = self.settings.scale
        n, _, stats = components8(excluded)
        boxes = stats[1:, :4]
        exact = excluded.shape[0] * cs == self.height_px and excluded.shape[1] * cs == self.width_px
        if not exact or n > 64 or float((boxes[:, 2] * boxes[:, 3]).sum()) > 0.3 * excluded.size:
            keep = cv2.resize((excluded == 0).view(np.uint8), (self.width_px, self.height_px),
                              interpolation=cv2.INTER_NEAREST)
            cv2.accumulateWeighted(frame_bgr, self._bg_fine, rate, keep)
            return
        saved = []
        for x, y, w, h in boxes:
            sl = np.s_[y * cs:(y + h) * cs, x * cs:(x + w) * cs]
            saved.append((sl, self._bg_fine[sl].copy(), excluded[y:y + h, x:x + w]))
        cv2.accumulateWeighted(frame_bgr, self._bg_fine, rate)
        for sl, old, ex in saved:
            full = cv2.resize(ex, (ex.shape[1] * cs, ex.shape[0] * cs), interpolation=cv2.INTER_NEAREST)
            cv2.copyTo(old, full, self._bg_fine[sl])  # in place: the slice is a view of the background

    def background_fine(self) -> np.ndarray:
        """(H, W, 3) uint8 current full-resolution background image (for overlays and checks)."""
        return np.clip(self._bg_fine, 0, 255).astype(np.uint8)
