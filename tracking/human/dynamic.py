"""Dynamic background: recent coarse frames as samples, to recognise swaying vegetation and flags at once.

A Gaussian mixture learns a periodically moving background (a bush swaying, a flag fluttering) only after many
seconds of exposure, and not at all while the tracker holds the region as a candidate. A sample-based test
(in the spirit of ViBe) recognises it immediately: the last ``n_samples`` coarse frames, one every ``every``
frames, are kept with the held regions (people being tracked) replaced by the background, so a person is never a
sample. A foreground pixel whose colour matches at least ``min_matches`` samples, each within ``match_diff``
grey levels of the sample's range over a 3 x 3 neighbourhood (the sway moves things by a pixel or so at the coarse
level; the range is capped at twice that about the pixel's own value, sharp static edges would match anything), is
something the scene has shown recently at that place: dynamic background, not a new object, provided
the samples themselves vary there by ``min_spread`` or more (a static background that matches is a camouflaged
object, which the mixture model has already judged). A walker
crossing the region does not match (the samples there show the background or the bush, not the walker); a person
who stops is held and so never enters the samples.

Inside a tracked person's box the test is stricter: only samples where the pixel was itself recognised as dynamic
background when taken count (each sample remembers where). A person's colours often lie within the tolerance of the
static background's samples (the mixture judged them foreground with a finer test), and the frames before a person
was first detected (entering the image, emerging from behind something) are not held, so a sample may even show
the person at the very place they still cover; the swaying bush the person walks past was dynamic background when
sampled.

Memory: 2 x n_samples coarse frames (uint8) and n_samples coarse masks, flat in the video length.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracking.errors import InputError

DYNAMIC = 64  # coarse mask value of foreground explained by the recent samples (swaying vegetation, a flag)


@dataclass(frozen=True)
class DynamicSettings:
    """Sample-history parameters (see the module docstring); n_samples 0 disables the test."""

    n_samples: int = 12
    every: int = 3
    match_diff: float = 20.0
    min_matches: int = 2
    min_spread: float = 5.0

    def __post_init__(self) -> None:
        if (self.n_samples < 0 or self.every < 1 or self.min_matches < 1 or not self.match_diff >= 0
                or not self.min_spread >= 0):
            raise InputError("DynamicSettings needs n_samples >= 0, every >= 1, min_matches >= 1, match_diff >= 0, "
                             "min_spread >= 0")


class SampleHistory:
    """Ring buffer of per-pixel colour ranges of recent coarse frames (see the module docstring)."""

    def __init__(self, shape_hw: tuple[int, int], settings: DynamicSettings | None = None) -> None:
        self.settings = s = settings or DynamicSettings()
        h, w = shape_hw
        self._lo = np.zeros((s.n_samples, h, w, 3), np.uint8)
        self._hi = np.zeros((s.n_samples, h, w, 3), np.uint8)
        self._dynamic = np.zeros((s.n_samples, h, w), bool)  # where each sample was dynamic background
        self._count = 0
        self._calls = 0
        self._kernel = np.ones((3, 3), np.uint8)

    @property
    def size(self) -> int:
        """Number of samples held (at most ``n_samples``)."""
        return min(self._count, self.settings.n_samples)

    def offer(self, coarse_bgr: np.ndarray, background_bgr: np.ndarray, held: np.ndarray | None,
              dynamic: np.ndarray | None = None) -> None:
        """Called once per frame: every ``every``-th call stores the frame (``background_bgr`` where ``held``).

        dynamic: (h, w) bool, where the frame was recognised as dynamic background (held pixels never count);
        None: nowhere."""
        s = self.settings
        self._calls += 1
        if s.n_samples == 0 or (self._calls - 1) % s.every:
            return
        if coarse_bgr.shape != self._lo.shape[1:] or background_bgr.shape != coarse_bgr.shape:
            raise InputError(f"SampleHistory: frames must be {self._lo.shape[1:]}, got {coarse_bgr.shape}")
        sample = coarse_bgr
        if held is not None and held.any():
            sample = cv2.copyTo(background_bgr, held.view(np.uint8), coarse_bgr.copy())
        k = self._count % s.n_samples
        if dynamic is None:
            self._dynamic[k] = False
        else:
            np.copyto(self._dynamic[k], dynamic)
            if held is not None:
                self._dynamic[k] &= ~held
        t = int(round(s.match_diff))
        c = 2 * t  # the neighbourhood's range is capped: at a sharp static edge it would accept any colour
        cv2.max(cv2.subtract(cv2.erode(sample, self._kernel), (t, t, t, 0)), cv2.subtract(sample, (c, c, c, 0)),
                dst=self._lo[k])
        cv2.min(cv2.add(cv2.dilate(sample, self._kernel), (t, t, t, 0)), cv2.add(sample, (c, c, c, 0)),
                dst=self._hi[k])
        self._count += 1

    def matched(self, coarse_bgr: np.ndarray, box_xywh: tuple[int, int, int, int],
                dynamic_only: bool = False) -> np.ndarray:
        """(h, w) bool of the box's pixels whose colour matches at least ``min_matches`` samples (with
        ``dynamic_only``: samples where the pixel was dynamic background when taken, see the module docstring)."""
        x, y, w, h = box_xywh
        n = self.size
        if n < self.settings.min_matches:
            return np.zeros((h, w), bool)
        samples = range(n)
        if dynamic_only:  # samples of dynamic background vary by definition: only those with some in the box count
            dyn = self._dynamic[:n, y:y + h, x:x + w]
            samples = [k for k in samples if dyn[k].any()]
            if len(samples) < self.settings.min_matches:
                return np.zeros((h, w), bool)
        cur = np.ascontiguousarray(coarse_bgr[y:y + h, x:x + w])
        lo = self._lo[:n, y:y + h, x:x + w]
        count = np.zeros((h, w), np.uint8)
        for k in samples:  # inRange: every channel within the sample's range (255), per sample
            ok = cv2.inRange(cur, lo[k], self._hi[k, y:y + h, x:x + w])
            if dynamic_only:
                ok &= dyn[k].view(np.uint8)
            count += ok & 1
        out = count >= self.settings.min_matches
        if dynamic_only:
            return out
        if out.any():  # only where the samples themselves vary: a static background that matches is camouflage
            spread = (lo.max(axis=0).astype(np.int16) - lo.min(axis=0)).max(axis=2)
            out &= spread >= self.settings.min_spread
        return out
