"""Cast-shadow model of the full-resolution foreground: which foreground pixels are a shadow on the background.

A cast shadow darkens the background by a ratio in a range without changing its chromaticity. On textured ground
it also keeps the texture (local correlation of frame and background): confident shadow pixels teach the umbra's
darkening ratio (sun light blocked, sky light left: one ratio for the scene), after which a pixel darker than the
umbra is an object (dark hair, shoes), and a shadow-like region that is mostly lighter than it, or that does not
reach down to the person's feet, is part of the person.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from tracking.human.imaging import components8

if TYPE_CHECKING:
    from tracking.human.background import BackgroundSettings


def _local_ncc(a: np.ndarray, b: np.ndarray, window_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Local normalised cross-correlation of two float32 images over a square window, and where ``b`` has
    texture (local σ of b above 15 grey levels of a channel sum, well above sensor noise)."""
    k = (window_px, window_px)
    ma, mb = cv2.blur(a, k), cv2.blur(b, k)
    va = cv2.blur(a * a, k) - ma * ma
    vb = cv2.blur(b * b, k) - mb * mb
    cab = cv2.blur(a * b, k) - ma * mb
    ncc = cab / np.sqrt(np.maximum(va, 1e-3) * np.maximum(vb, 1e-3))
    return ncc, vb > 225.0


class ShadowModel:
    """The learned cast-shadow model of one camera (its parameters are the ``shadow_*`` fields of
    :class:`tracking.human.background.BackgroundSettings`)."""

    def __init__(self, settings: BackgroundSettings) -> None:
        self.settings = settings
        self._ratio: float | None = None
        self._hist = np.zeros(200)  # confident shadow ratios in bins of 0.005
        self._floor: float | None = None  # darkest ratio of a shadow once r is learned
        self._ceil = 1.0  # lightest ratio of an umbra (lighter: penumbra)
        self._samples = 0
        self._calls = 0

    @property
    def ratio(self) -> float | None:
        """Learned brightness ratio of cast-shadow umbrae (None until enough shadow pixels were seen)."""
        return self._ratio

    def remove(self, weight: np.ndarray, img: np.ndarray, ref: np.ndarray, isum: np.ndarray, rsum: np.ndarray,
               rel: np.ndarray) -> None:
        """Zero the soft foreground ``weight`` (h, w) float32 in place at cast-shadow pixels (and learn the umbra).

        img, ref: (h, w, 3) float32 frame and background (not gain-corrected); isum, rsum: (h, w) float32 their
        channel sums (rsum > 0); rel: (h, w) float32 brightness ratio of frame to gain-corrected background.
        Called once per full-resolution region.
        """
        s = self.settings
        self._calls += 1
        # shadow candidates: foreground, darker than the background by a ratio in the shadow range (uint8 masks and
        # whole-region OpenCV operations: cheaper than gathering the candidate pixels)
        cand = cv2.inRange(rel, s.shadow_ratio_min, s.shadow_ratio_max)
        cand &= cv2.compare(weight, 0.0, cv2.CMP_GT)
        if not cv2.countNonZero(cand):
            return
        # the chromaticity change only in the candidates' box (the rest of the region holds no candidate), channel by
        # channel into preallocated planes: a per-pixel factor broadcast over 3 channels is several times slower
        cx, cy, cw, ch = cv2.boundingRect(cand)
        cb = np.s_[cy:cy + ch, cx:cx + cw]
        with np.errstate(divide="ignore", invalid="ignore"):  # black pixels (isum 0) are no candidates
            inv_i, inv_r = 1.0 / isum[cb], 1.0 / rsum[cb]
            im, bg = img[cb], ref[cb]
            chroma, part, tmp = np.zeros_like(inv_i), np.empty_like(inv_i), np.empty_like(inv_i)
            for c in range(3):  # chroma = sum over c of |I_c / sum(I) - B_c / sum(B)|
                np.multiply(im[..., c], inv_i, out=part)
                np.multiply(bg[..., c], inv_r, out=tmp)
                part -= tmp
                chroma += np.abs(part, out=part)
        shadow = np.zeros_like(cand)
        # numpy's comparison, not cv2.compare: OpenCV takes a box of one pixel for a scalar
        shadow[cb] = cand[cb] & (chroma <= s.shadow_chroma_max).view(np.uint8) * np.uint8(255)
        # the texture test teaches the umbra ratio; once learned it only refreshes it on every 8th call
        if s.shadow_texture_min_ncc > 0 and (self._ratio is None or self._calls % 8 == 0):
            # a cast shadow darkens the ground but keeps its texture; a dark object (shoes, hair) replaces it.
            # The local correlation is only computed in the candidates' box grown by the window's half-size
            # (the same values at the candidates, inside the region's border handling).
            r = s.shadow_texture_window_px // 2 + 1
            bx, by, bw, bh = cv2.boundingRect(cand)
            box = np.s_[max(0, by - r):by + bh + r, max(0, bx - r):bx + bw + r]
            ncc, textured = _local_ncc(isum[box], rsum[box], s.shadow_texture_window_px)
            tex = textured.view(np.uint8) * np.uint8(255)
            sh = shadow[box]
            sure = sh & tex & cv2.compare(ncc, max(0.7, s.shadow_texture_min_ncc), cv2.CMP_GE)
            self.learn(rel[box][sure > 0])
            if self._ratio is None:
                sh &= ~tex | cv2.compare(ncc, s.shadow_texture_min_ncc, cv2.CMP_GE)
        if self._floor is not None:
            # the umbra of cast shadows has one darkening ratio (sun vs sky light): darker is an object; once
            # it is known it replaces the texture test (which fails in windows straddling the feet). Lighter
            # shadow pixels are penumbra, a thin band along an umbra's border: a connected shadow-like region
            # that is mostly lighter than the umbra is an object of the background's colour (a shaded face in
            # front of a wooden crate, whose brightness varies over a wide range of ratios).
            shadow &= cv2.compare(rel, self._floor, cv2.CMP_GE)
            n, lab, stats = components8(shadow)
            if n > 1:
                umbra = shadow & cv2.compare(rel, self._ceil, cv2.CMP_LE)
                umb = np.bincount(lab[umbra > 0], minlength=n)
                keep = umb >= s.shadow_umbra_min_fraction * stats[:, cv2.CC_STAT_AREA]
                # a person's cast shadow lies on the ground at their feet: shadow-like regions whose lowest
                # row is in the upper part of the foreground (hair, a shaded face) are the person
                solid = cv2.compare(weight, 0.5, cv2.CMP_GE)
                _, top, _, n_obj = cv2.boundingRect(solid & ~shadow)  # the object's rows (first and count)
                if n_obj:
                    _, top_all, _, n_all = cv2.boundingRect(solid)
                    low = top + s.shadow_min_depth * (top_all + n_all - 1 - top)
                    keep &= stats[:, cv2.CC_STAT_TOP] + stats[:, cv2.CC_STAT_HEIGHT] - 1 >= low
                keep[0] = False
                dropped = np.flatnonzero(~keep[1:]) + 1
                if 0 < len(dropped) <= 4:  # a few components dropped: clear them (cheaper than a lookup of all labels)
                    for d in dropped:
                        shadow[lab == d] = 0
                elif len(dropped):
                    shadow = keep.view(np.uint8)[lab]
        weight[shadow > 0] = 0.0

    def learn(self, ratios: np.ndarray) -> None:
        """Running estimate of the umbra's darkening ratio and spread from confidently detected shadow pixels.

        The umbra is one narrow mode of their ratios; penumbra pixels and the odd dark object that passed the texture
        test are broad tails. The samples go into a slowly forgetting histogram: r is its darkest mode at least half
        as high as the highest, σ_r its half width at half maximum on the dark side (/ 1.1774, the Gaussian
        σ), so neither tail nor the lighter shadow of a passing cloud moves the estimate."""
        if len(ratios) < 30:
            return
        hist = self._hist
        hist *= 0.95
        hist += np.bincount(np.clip((ratios * len(hist)).astype(np.int64), 0, len(hist) - 1), minlength=len(hist))
        self._samples += len(ratios)
        if self._samples < 300:
            return
        smooth = np.convolve(hist, np.array([1.0, 2.0, 1.0]) / 4.0, mode="same")
        # the darkest substantial mode: sunlight blocked by a person gives the darkest shadows of the scene, the soft
        # edge of a passing cloud or a fading penumbra lighter ones
        peak = (smooth >= np.roll(smooth, 1)) & (smooth >= np.roll(smooth, -1)) & (smooth >= 0.5 * smooth.max())
        mode = int(np.flatnonzero(peak)[0])
        below = np.nonzero(smooth[:mode + 1] < 0.5 * smooth[mode])[0]
        half = (mode - below[-1]) if len(below) else mode + 1
        step = 1.0 / len(hist)
        s = self.settings
        self._ratio = (mode + 0.5) * step
        tol = max(s.shadow_ratio_k_sigma * half * step / 1.1774, s.shadow_ratio_tol)
        self._floor, self._ceil = self._ratio - tol, self._ratio + tol
