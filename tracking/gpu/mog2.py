"""OpenCV's BackgroundSubtractorMOG2 (Zivkovic's adaptive Gaussian mixture, as OpenCV implements it) in torch,
batched over N camera streams.

The per-pixel update of OpenCV's ``MOG2Invoker`` (modules/video/src/bgfg_gaussmix2.cpp, OpenCV 4.x) is a loop
over the modes of one pixel, sorted by weight, that stops at the first mode the pixel fits; here the same loop
runs over the (at most ``nmixtures``) mode slots, each step on every pixel of every stream at once, with the
pixel's state carried in masks. The order of the floating-point operations is OpenCV's, in float32, so the
state, the masks and the background image are OpenCV's up to the rounding of individual operations (the tests
state what is measured). What OpenCV does and this follows, step by step:

1. every used mode's weight decays, ``w = (1 - α) w - α c_T``; the first mode (in weight order) within
   ``varThresholdGen`` squared Mahalanobis distance takes the sample (weight ``+ α``, mean and variance move by
   ``α / w``, variance clamped to [fVarMin, fVarMax]) and bubbles up past lighter modes; the pixel is background
   when a mode within ``varThreshold`` is reached before the weights passed ``backgroundRatio``;
2. a mode whose weight falls below ``α c_T`` is zeroed and the pixel's mode count drops by one, which also ends
   the loop one mode early (OpenCV drops the last mode, not the zeroed one);
3. the weights are renormalised (set to 0 where they sum to at most FLT_EPSILON);
4. with no fit and ``α > 0`` a new mode (the sample, fVarInit, weight α; weight 1 when it is the only mode)
   replaces the lightest mode or is added, the others are scaled by ``1 - α``, and it bubbles up;
5. a foreground pixel is a shadow (``shadow value`` 127) when it is a darker copy (brightness ratio in
   [τ, 1]) of a mode, within ``varThreshold`` after scaling, among the modes up to ``backgroundRatio``.

Frames are (N, H, W, 3) uint8 in any channel order (OpenCV's BGR in this project); masks (N, H, W) uint8;
learning rates per frame (OpenCV's ``learningRate``: negative = automatic 1 / min(2 n, history), 0 = no
learning, >= 1 = restart from this frame).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tracking.errors import InputError

FLT_EPSILON = float(np.finfo(np.float32).eps)


def _f32(value: float) -> float:
    """``value`` rounded to float32 (OpenCV keeps its parameters as float), as a Python float."""
    return float(np.float32(value))


class BatchedMOG2:
    """MOG2 background models of N same-sized camera streams, state in float32 torch tensors on ``device``.

    State: ``weight``, ``variance`` (M, N, H, W), ``mean`` (M, 3, N, H, W) in grey levels (variance in grey
    levels squared), ``modes`` (N, H, W) the number of used modes per pixel; M = ``nmixtures`` mode slots
    sorted by weight, as OpenCV keeps them. Parameters and defaults are OpenCV's.
    """

    def __init__(self, history: int = 500, var_threshold: float = 16.0, detect_shadows: bool = True,
                 device: Any = "cpu", *, nmixtures: int = 5, background_ratio: float = 0.9,
                 var_threshold_gen: float = 9.0, var_init: float = 15.0, var_min: float = 4.0,
                 var_max: float = 75.0, complexity_reduction: float = 0.05, shadow_value: int = 127,
                 shadow_threshold: float = 0.5) -> None:
        import torch

        self._torch = torch
        self.device = torch.device(device)
        self.history = int(history) if history > 0 else 500
        self.var_threshold = float(var_threshold) if var_threshold > 0 else 16.0
        self.detect_shadows = bool(detect_shadows)
        self.nmixtures = int(nmixtures)
        self.background_ratio = background_ratio
        self.var_threshold_gen = var_threshold_gen
        self.var_init, self.var_min, self.var_max = var_init, var_min, var_max
        self.complexity_reduction = complexity_reduction
        self.shadow_value = int(shadow_value)
        self.shadow_threshold = shadow_threshold
        self.nframes = 0
        self._shape: tuple[int, int, int] | None = None  # (N, H, W)
        self.weight = self.variance = self.mean = self.modes = None

    def _initialize(self, shape: tuple[int, int, int]) -> None:
        t = self._torch
        m = self.nmixtures
        self._shape = shape
        self.nframes = 0
        self.weight = t.zeros((m, *shape), dtype=t.float32, device=self.device)
        self.variance = t.zeros((m, *shape), dtype=t.float32, device=self.device)
        self.mean = t.zeros((m, 3, *shape), dtype=t.float32, device=self.device)
        self.modes = t.zeros(shape, dtype=t.int64, device=self.device)

    def _frames(self, frames: Any) -> Any:
        t = self._torch
        x = t.from_numpy(np.ascontiguousarray(frames)) if isinstance(frames, np.ndarray) else frames
        if x.dim() != 4 or x.shape[-1] != 3 or x.dtype != t.uint8:
            raise InputError(f"BatchedMOG2.apply needs (N, H, W, 3) uint8 frames, got {tuple(x.shape)} {x.dtype}")
        return x.to(self.device).permute(3, 0, 1, 2).to(t.float32).contiguous()  # (3, N, H, W)

    def apply(self, frames: Any, learning_rate: float = -1.0) -> Any:
        """Update the models with one frame per stream and return the masks.

        frames: (N, H, W, 3) uint8 torch tensor or numpy array. learning_rate: OpenCV's ``learningRate`` (one
        for all streams). Returns (N, H, W) uint8 tensor on ``device``: 0 background, ``shadow_value`` shadow,
        255 foreground."""
        t = self._torch
        data = self._frames(frames)
        shape = tuple(data.shape[1:])
        if self.nframes == 0 or learning_rate >= 1 or shape != self._shape:
            self._initialize(shape)
        self.nframes += 1
        lr = learning_rate if learning_rate >= 0 and self.nframes > 1 else 1.0 / min(2 * self.nframes, self.history)
        alpha = _f32(lr)
        alpha1 = _f32(np.float32(1.0) - np.float32(alpha))
        prune = _f32(-lr * float(np.float32(self.complexity_reduction)))  # OpenCV: float(-learningRate * fCT)
        tb, tg, big_tb = _f32(self.var_threshold), _f32(self.var_threshold_gen), _f32(self.background_ratio)
        var_min = _f32(min(self.var_min, self.var_max))
        var_max = _f32(max(self.var_min, self.var_max))
        w, var, mean = self.weight, self.variance, self.mean
        ncur = self.modes.clone()
        zero = t.zeros(shape, dtype=t.float32, device=self.device)
        total = zero.clone()
        fitted = t.zeros(shape, dtype=t.bool, device=self.device)
        background = t.zeros(shape, dtype=t.bool, device=self.device)
        fit_at = t.full(shape, -1, dtype=t.int64, device=self.device)
        alpha_t = t.tensor(alpha, dtype=t.float32, device=self.device)
        for m in range(self.nmixtures):
            active = ncur > m
            w_new = w[m] * alpha1 + prune
            check = active & ~fitted
            d = mean[m] - data  # (3, N, H, W): mean - sample, OpenCV's dData
            dist2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
            var_m = var[m]
            background |= check & (total < big_tb) & (dist2 < var_m * tb)
            fit = check & (dist2 < var_m * tg)
            w_fit = w_new + alpha
            k = alpha_t / w_fit  # a tensor numerator: `float / tensor` is reciprocal × float in torch
            mean[m] = t.where(fit, mean[m] - k * d, mean[m])
            var[m] = t.where(fit, (var_m + k * (dist2 - var_m)).clamp(var_min, var_max), var_m)
            w_new = t.where(fit, w_fit, w_new)
            pruned = active & (w_new < -prune)
            w_new = t.where(pruned, zero, w_new)
            ncur -= pruned.to(t.int64)
            w[m] = t.where(active, w_new, w[m])
            total = t.where(active, total + w_new, total)
            fit_at = t.where(fit, m, fit_at)
            fitted |= fit
        self._bubble(fit_at, None)  # the fitted mode moves up past lighter (or equal) modes
        inv = t.where(total.abs() > FLT_EPSILON, total.reciprocal(), zero)
        for m in range(self.nmixtures):
            w[m] = t.where(ncur > m, w[m] * inv, w[m])
        if alpha > 0:
            new = ~fitted
            full = ncur == self.nmixtures
            slot = t.where(full, self.nmixtures - 1, ncur)
            ncur = t.where(new & ~full, ncur + 1, ncur)
            only = ncur == 1
            for m in range(self.nmixtures):
                here = new & (slot == m)
                scaled = new & (ncur - 1 > m)
                w[m] = t.where(here, t.where(only, 1.0, alpha), t.where(scaled, w[m] * alpha1, w[m]))
                var[m] = t.where(here, _f32(self.var_init), var[m])
                mean[m] = t.where(here, data, mean[m])
            self._bubble(t.where(new, slot, -1), alpha)
        self.modes = ncur
        mask = t.full(shape, 255, dtype=t.uint8, device=self.device)
        if self.detect_shadows:
            mask[self._shadow(data)] = self.shadow_value
        mask[background] = 0
        return mask

    def _bubble(self, pos: Any, key: float | None) -> None:
        """Move the mode at slot ``pos`` (N, H, W; -1: none) up while its weight is not below the next heavier
        one's (OpenCV's insertion step). key: the weight to compare (the new mode's α), None: the mode's own."""
        t = self._torch
        w, var, mean = self.weight, self.variance, self.mean
        for i in range(self.nmixtures - 1, 0, -1):
            value = w[i] if key is None else key
            up = (pos == i) & ~(value < w[i - 1])
            wi, wj = w[i].clone(), w[i - 1].clone()
            w[i], w[i - 1] = t.where(up, wj, wi), t.where(up, wi, wj)
            vi, vj = var[i].clone(), var[i - 1].clone()
            var[i], var[i - 1] = t.where(up, vj, vi), t.where(up, vi, vj)
            mi, mj = mean[i].clone(), mean[i - 1].clone()
            mean[i], mean[i - 1] = t.where(up, mj, mi), t.where(up, mi, mj)
            pos = t.where(up, i - 1, pos)

    def _shadow(self, data: Any) -> Any:
        """(N, H, W) bool, OpenCV's ``detectShadowGMM`` on the updated model: the sample is a darker copy of a mode
        (before the weights pass ``backgroundRatio``; a mode of zero mean ends the search)."""
        t = self._torch
        tb, big_tb, tau = _f32(self.var_threshold), _f32(self.background_ratio), _f32(self.shadow_threshold)
        shape = data.shape[1:]
        searching = t.ones(shape, dtype=t.bool, device=self.device)
        shadow = t.zeros(shape, dtype=t.bool, device=self.device)
        t_weight = t.zeros(shape, dtype=t.float32, device=self.device)
        for m in range(self.nmixtures):
            act = searching & (self.modes > m)
            mu = self.mean[m]
            num = data[0] * mu[0] + data[1] * mu[1] + data[2] * mu[2]
            den = mu[0] * mu[0] + mu[1] * mu[1] + mu[2] * mu[2]
            zero_den = den == 0
            a = num / t.where(zero_den, 1.0, den)
            dd = a * mu - data
            dist2a = dd[0] * dd[0] + dd[1] * dd[1] + dd[2] * dd[2]
            hit = (act & ~zero_den & (num <= den) & (num >= den * tau)
                   & (dist2a < self.variance[m] * tb * a * a))
            shadow |= hit
            t_weight = t.where(act, t_weight + self.weight[m], t_weight)
            searching = act & ~zero_den & ~hit & ~(t_weight > big_tb)
        return shadow

    def background_image(self) -> Any:
        """(N, H, W, 3) uint8 tensor: per pixel the weight-averaged mean of the heaviest modes up to (and including
        the one that passes) ``background_ratio``, rounded half to even and saturated, as OpenCV's
        ``getBackgroundImage``."""
        t = self._torch
        if self._shape is None:
            raise InputError("BatchedMOG2.background_image called before apply")
        big_tb = _f32(self.background_ratio)
        acc = t.zeros((3, *self._shape), dtype=t.float32, device=self.device)
        total = t.zeros(self._shape, dtype=t.float32, device=self.device)
        searching = t.ones(self._shape, dtype=t.bool, device=self.device)
        for m in range(self.nmixtures):
            act = searching & (self.modes > m)
            acc = t.where(act, acc + self.weight[m] * self.mean[m], acc)
            total = t.where(act, total + self.weight[m], total)
            searching = act & ~(total > big_tb)
        inv = t.where(total.abs() > FLT_EPSILON, total.reciprocal(), t.zeros_like(total))
        return (acc * inv).round().clamp(0, 255).to(t.uint8).permute(1, 2, 3, 0).contiguous()


class TorchMOG2:
    """One camera's MOG2 on the torch path with OpenCV's interface (``apply``, ``getBackgroundImage``,
    ``setShadowThreshold``): what ``cv2.createBackgroundSubtractorMOG2(history, var_threshold, detect_shadows)``
    returns, numpy in and out, the model on ``device`` (a ``torch.device`` or its name)."""

    def __init__(self, history: int, var_threshold: float, detect_shadows: bool = True, device: Any = "cpu") -> None:
        self._model = BatchedMOG2(history, var_threshold, detect_shadows, device)

    def setShadowThreshold(self, value: float) -> None:  # noqa: N802 (OpenCV's name)
        """Shadow brightness ratio τ (a shadow darkens by at most this factor)."""
        self._model.shadow_threshold = float(value)

    def apply(self, image: np.ndarray, learningRate: float = -1.0) -> np.ndarray:  # noqa: N803 (OpenCV's name)
        """(H, W) uint8 mask (0 / 127 / 255) of an (H, W, 3) uint8 image, learning at ``learningRate``."""
        return self._model.apply(image[None], learningRate)[0].cpu().numpy()

    def getBackgroundImage(self) -> np.ndarray:  # noqa: N802 (OpenCV's name)
        """(H, W, 3) uint8 background image."""
        return self._model.background_image()[0].cpu().numpy()
