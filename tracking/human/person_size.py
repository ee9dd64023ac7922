"""Expected image size of a person at an image position, learned from confirmed tracks; splitting merged silhouettes.

Principle (camera geometry): for a pinhole camera over a ground plane, a person of height H standing at a
ground point whose foot image row is v has an image height h(v) = H · (v - v_horizon) / Z_c-like factor that is
*linear* in v (the horizon row v_h is where h = 0): h(v) ≈ b · (v - v_h) = a + b v, exactly for a camera without
roll and tilt-independent to first order, with the spread of people's heights (about ±8 %, the adult
stature distribution) as the residual. A person's width is proportional to their height (w ≈ ρ h; shoulder width /
stature, with the stride changing it) at the same row. So two numbers (a, b) and one ratio ρ describe the expected
person at any foot row; they are fitted robustly (iteratively reweighted least squares with Tukey's biweight,
scale from the median absolute deviation) to the boxes of confirmed, isolated, unclipped detections.

Where the line may be used (statistic): the fitted line is uncertain, and more so away from the rows its samples
cover. With n_eff independent sources (distinct tracks: one person's boxes over many frames are one draw of a
stature), residual scale s and foot rows of mean v̄ and spread σ_v, the variance of the predicted height at row v
is s² (1 + (v - v̄)² / σ_v²) / n_eff. ``height_px`` (the area floor, the centroid's shape term) answers where that
is at most s², the spread of people's own heights (the line is then no less certain than a person's size is):
|v - v̄| ≤ σ_v √(n_eff - 1). The tests of one person's box (``fits_one``, ``parts``: grouping fragments, splitting
merges) answer at every row with the prediction interval of a new person there, σ_h² = s² + that variance (the
line itself follows from the camera geometry over the whole ground; only its uncertainty grows away from the
samples): people nearer the camera than any the model learned from (entering at the bottom of the image, the
warm-up seeing only far walkers) are still split from each other, with a tolerance as wide as the line is uncertain.

A silhouette's area a is compared with ρ h(v)² (the expected box) as the ratio a / (ρ h²), whose median m and
robust σ_a the samples give: a whole person at row v has an area of at least (m - k σ_a) ρ h(v)² (``min_area_px``),
which lets the tracker keep far people smaller than its fixed noise threshold.

Fragments of one silhouette (a person cut by a pole or a sign, clothing that matches the background) are one
person when their union fits one person's box at its foot row: width at most ρ h + k σ_ρ h and height at most
h + k s (k = ``fit_k_sigma``, σ_ρ the robust spread of the width ratio). Two people walking side by side are two
silhouettes, whatever the gap between them (``group_fragments``).

A connected silhouette too wide to be one person at its foot row (``fits_one`` is False: wider than ρ h + k σ_ρ h)
is n = max(2, round(w / ρ h)) people side by side (a group walking together, people crossing; round: the count
whose total expected width is nearest the silhouette's): it is cut at the n - 1 column-profile minima nearest the
equal-width cuts, each cut searched within half an expected width. The cost is O(pixels of the wide silhouettes),
nothing per target.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tracking.human.detections import BlobMask
from tracking.human.imaging import median


@dataclass(frozen=True)
class PersonSizeSettings:
    """Settings of the learned person-size model (px are full-resolution pixels).

    min_samples: boxes needed before the model predicts (fewer: no splitting).
    max_samples: ring buffer of the most recent boxes (memory flat in the video length).
    min_aspect: a sample box's height / width must be at least this (an isolated upright person; a merged
        pair of people is about as wide as tall).
    max_parts: at most this many people from one silhouette.
    refit_every: the robust fit is redone after this many new samples.
    fit_k_sigma: a box fits one person when it is within this many robust σ of one person's width and height at
        its foot row (``fits_one``): fragments are grouped into one person, a wider silhouette is split.
    """

    min_samples: int = 30
    max_samples: int = 400
    min_aspect: float = 1.5
    max_parts: int = 8
    refit_every: int = 20
    fit_k_sigma: float = 3.0


class PersonSizeModel:
    """h(v_foot) = a + b·v_foot and w = ρ·h, fitted robustly to the boxes of confirmed isolated people."""

    def __init__(self, settings: PersonSizeSettings | None = None) -> None:
        self.settings = settings or PersonSizeSettings()
        n = self.settings.max_samples
        self._v = np.zeros(n)
        self._h = np.zeros(n)
        self._w = np.zeros(n)
        self._src = np.full(n, -1, np.int64)
        self._a = np.full(n, np.nan)
        self._n = 0  # samples ever added
        self._since_fit = 0
        self.coef: tuple[float, float] | None = None  # (a, b)
        self.width_ratio: float | None = None
        self.width_ratio_sigma = 0.0  # robust σ of width / height
        self.height_sigma_px = 0.0  # robust σ of the heights about the line (s)
        self.area_ratio: float | None = None  # median area / (ρ h²) of the samples with an area
        self.area_ratio_sigma = 0.0
        self.rows_px = (np.inf, -np.inf)  # foot rows where the line's own σ is at most s (module docstring)
        self._line: tuple[float, float, float] | None = None  # the samples' mean foot row, its spread, n_eff

    @property
    def ready(self) -> bool:
        return self.coef is not None

    @property
    def next_source(self) -> int:
        """A source number above every one held (a later tracker's people are other people)."""
        m = min(self._n, self.settings.max_samples)
        return int(self._src[:m].max(initial=-1)) + 1

    def add(self, bbox_xywh_px, source: int = -1, area_px: float | None = None) -> None:
        """One box of a confirmed, isolated, unclipped person (boxes wider than ``min_aspect`` allows are skipped).

        source: who it is (a track key, >= 0): the boxes of one source count as one independent draw of a person's
        size (module docstring); -1: an independent sample. area_px: the silhouette's area (optional)."""
        x, y, w, h = (float(v) for v in bbox_xywh_px)
        if w <= 0 or h < self.settings.min_aspect * w:
            return
        k = self._n % self.settings.max_samples
        self._v[k], self._h[k], self._w[k], self._src[k] = y + h, h, w, int(source)
        self._a[k] = np.nan if area_px is None else float(area_px)
        self._n += 1
        self._since_fit += 1
        if self._n >= self.settings.min_samples and (self.coef is None or self._since_fit >= self.settings.refit_every):
            self._fit()

    def _fit(self) -> None:
        m = min(self._n, self.settings.max_samples)
        v, h, w = self._v[:m], self._h[:m], self._w[:m]
        A = np.stack([np.ones(m), v], axis=1)
        wt = np.ones(m)
        coef = np.array([median(h), 0.0])
        for _ in range(10):  # IRLS with Tukey's biweight, c = 4.685 robust σ
            sw = np.sqrt(wt)
            coef, *_ = np.linalg.lstsq(A * sw[:, None], h * sw, rcond=None)
            r = h - A @ coef
            s = 1.4826 * median(np.abs(r - median(r))) + 1e-6
            u = r / (4.685 * s)
            wt = np.where(np.abs(u) < 1, (1 - u**2) ** 2, 0.0)
            if wt.sum() < 3:
                break
        self.coef = (float(coef[0]), float(coef[1]))
        ratio = w / h
        self.width_ratio = float(median(ratio))
        self.width_ratio_sigma = float(1.4826 * median(np.abs(ratio - self.width_ratio)))
        self.height_sigma_px = float(s)
        inl = wt > 0
        he = A @ coef
        with np.errstate(divide="ignore", invalid="ignore"):
            ar = self._a[:m] / (self.width_ratio * he**2)
        ar = ar[inl & np.isfinite(ar) & (he > 0)]
        if len(ar) >= 3:
            self.area_ratio = float(median(ar))
            self.area_ratio_sigma = float(1.4826 * median(np.abs(ar - self.area_ratio)))
        src = self._src[:m][inl]
        n_eff = len(np.unique(src[src >= 0])) + int(np.count_nonzero(src < 0))
        if inl.sum() >= 3 and n_eff >= 2:
            vi = v[inl]
            reach = float(np.std(vi)) * np.sqrt(n_eff - 1.0)
            self.rows_px = (float(vi.mean() - reach), float(vi.mean() + reach))
            self._line = (float(vi.mean()), max(float(np.std(vi)), 1e-6), float(n_eff))
        else:
            self.rows_px = (np.inf, -np.inf)
            self._line = None
        self._since_fit = 0

    def height_px(self, v_foot_px: float) -> float | None:
        """Expected person height at foot row v (None before the model is ready, outside the foot rows its samples
        cover, or where it predicts <= 0)."""
        if self.coef is None or not self.rows_px[0] <= float(v_foot_px) <= self.rows_px[1]:
            return None  # a line fitted to one stretch of rows is no evidence elsewhere
        h = self.coef[0] + self.coef[1] * float(v_foot_px)
        return h if h > 0 else None

    def predicted_px(self, v_foot_px: float) -> tuple[float, float] | None:
        """The line's height at foot row v and the σ of a new person's height there, the prediction interval of the
        fit: s² (1 + (1 + z²) / n_eff), z = (v - v̄) / σ_v, s the people's own spread about the line and the rest the
        line's own uncertainty at that row (module docstring); None before the model is ready, where fewer than two
        sources were sampled or where the line predicts <= 0. Unlike ``height_px`` it answers at any row: the line
        follows from the camera geometry everywhere on the ground, and its uncertainty grows away from the samples."""
        if self.coef is None or self._line is None:
            return None
        he = self.coef[0] + self.coef[1] * float(v_foot_px)
        if he <= 0:
            return None
        vm, sv, n_eff = self._line
        z = (float(v_foot_px) - vm) / sv
        return he, self.height_sigma_px * float(np.sqrt(1.0 + (1.0 + z * z) / n_eff))

    def fits_one(self, bbox_xywh_px) -> bool | None:
        """Whether a box fits one person at its foot row (module docstring): width at most ρ h + k σ_w and height at
        most h + k σ_h, h and σ_h the prediction at that row (``predicted_px``), σ_w² = (σ_ρ h)² + (ρ σ_line)²;
        None where the model cannot say."""
        x, y, w, h = (float(v) for v in bbox_xywh_px)
        w_max = self._max_width_px(y + h)
        if w_max is None:
            return None
        he, sh = self.predicted_px(y + h)
        return w <= w_max and h <= he + self.settings.fit_k_sigma * sh

    def shape_cov_px2(self, bbox_xywh_px) -> np.ndarray:
        """(2, 2) px² covariance a box's departure from one whole person at its foot row adds to its centroid: a
        silhouette m px shorter or narrower than a whole person there (beyond k σ: legs hidden or matching the
        background, a body cut by a pole), or m px wider (a merge not split), has the body's centroid anywhere
        within m / 2 of its own along that axis: σ = m / 2. Zero where the model cannot say."""
        x, y, w, h = (float(v) for v in bbox_xywh_px)
        he = self.height_px(y + h)
        if he is None or self.width_ratio is None:
            return np.zeros((2, 2))
        k = self.settings.fit_k_sigma
        m_v = max(0.0, abs(h - he) - k * self.height_sigma_px)
        m_u = max(0.0, abs(w - self.width_ratio * he) - k * self.width_ratio_sigma * he)
        return np.diag([(m_u / 2) ** 2, (m_v / 2) ** 2])

    def min_area_px(self, v_foot_px: float) -> float | None:
        """Smallest area of a whole person with feet at row v (module docstring); None where the model cannot say
        or has no areas."""
        he = self.height_px(v_foot_px)
        if he is None or self.area_ratio is None:
            return None
        return max(0.0, self.area_ratio - self.settings.fit_k_sigma * self.area_ratio_sigma) * self.width_ratio * he**2

    def _max_width_px(self, v_foot_px: float) -> float | None:
        p = self.predicted_px(v_foot_px)
        if p is None or self.width_ratio is None:
            return None
        he, sh = p
        s_line = float(np.sqrt(max(sh**2 - self.height_sigma_px**2, 0.0)))  # the line's own σ at this row
        s_w = float(np.hypot(self.width_ratio_sigma * he, self.width_ratio * s_line))
        return self.width_ratio * he + self.settings.fit_k_sigma * s_w

    def parts(self, bbox_xywh_px) -> int:
        """How many people side by side a silhouette box holds (1: no split; module docstring): a box wider than one
        person at its foot row holds max(2, round(w / ρh)) (a box only too tall is no row of people)."""
        x, y, w, h = (float(v) for v in bbox_xywh_px)
        w_max = self._max_width_px(y + h)
        if w_max is None or w <= w_max:
            return 1
        we = self.width_ratio * self.predicted_px(y + h)[0]
        return int(min(self.settings.max_parts, max(2, round(w / max(we, 1.0)))))


def split_columns(mask: BlobMask, n: int, expected_width_px: float) -> list[BlobMask]:
    """Cut a silhouette crop into n side-by-side parts at column-profile minima (module docstring); parts
    without foreground are dropped."""
    wts = mask.weights
    prof = (wts >= 0.5).sum(axis=0).astype(np.float64)
    W = wts.shape[1]
    if n < 2 or W < 2 * n:
        return [mask]
    k = max(1, int(expected_width_px // 6)) | 1  # smooth over a sixth of a person (a leg, an arm)
    prof = np.convolve(prof, np.ones(k) / k, mode="same")
    half = max(1, int(expected_width_px / 2))
    cuts = []
    for j in range(1, n):
        c = int(round(j * W / n))
        lo, hi = max(1, c - half), min(W - 1, c + half)
        cuts.append(lo + int(np.argmin(prof[lo:hi])) if hi > lo else c)
    cuts = sorted(set(cuts))
    edges = [0, *cuts, W]
    out = []
    for a, b in zip(edges[:-1], edges[1:]):
        part = wts[:, a:b]
        rows = np.flatnonzero((part >= 0.5).any(axis=1))
        if b - a < 3 or len(rows) < 3:  # (cv2.moments reads an N x 1 or N x 2 array as points)
            continue
        r0, r1 = int(rows[0]), int(rows[-1]) + 1
        out.append(BlobMask(np.ascontiguousarray(part[r0:r1]), mask.x0 + a, mask.y0 + r0))
    return out or [mask]


def group_fragments(boxes_xywh_px: list, fits_one) -> list[list[int]]:
    """Fragments of foreground (boxes, full-resolution px) grouped into people: nearest pairs first (box gap), two
    groups join when ``fits_one(union box)`` is not False (``PersonSizeModel.fits_one``; None, no model: one
    silhouette, as one cluster was before). Returns lists of indices into ``boxes_xywh_px``.

    Greedy agglomeration over the k fragments of one region: each step joins the pair of least gap whose union fits
    (ties: the first pair in index order). The gaps are a k x k array updated by one row per join, and a pair whose
    union did not fit is not asked again until one of its groups changes, so a crowd's region of many fragments costs
    array operations and about one ``fits_one`` per pair, not a Python loop over all pairs at every join."""
    k = len(boxes_xywh_px)
    groups = [[i] for i in range(k)]
    gbox = [tuple(float(v) for v in b) for b in boxes_xywh_px]
    if k < 2:
        return groups
    xyxy = np.array([(x, y, x + w, y + h) for x, y, w, h in gbox])
    gaps = _gap_matrix(xyxy, xyxy)
    gaps[np.tril_indices(k)] = np.inf  # pairs (i, j), i < j
    refused = np.zeros((k, k), bool)
    alive = np.ones(k, bool)
    while True:
        cand = np.where(refused | ~alive[:, None] | ~alive[None], np.inf, gaps)
        order = np.argsort(cand, axis=None, kind="stable")  # least gap first, row-major among ties
        joined = False
        for flat in order:
            i, j = divmod(int(flat), k)
            if not np.isfinite(cand[i, j]):
                break
            u = _union(gbox[i], gbox[j])
            if fits_one(u) is False:
                refused[i, j] = True
                continue
            groups[i] = groups[i] + groups[j]
            gbox[i], alive[j] = u, False
            xyxy[i] = (u[0], u[1], u[0] + u[2], u[1] + u[3])
            g = _gap_matrix(xyxy[i:i + 1], xyxy)[0]
            gaps[i, i + 1:], gaps[:i, i] = g[i + 1:], g[:i]
            refused[i, :], refused[:, i] = False, False
            joined = True
            break
        if not joined:
            return [g for g, a in zip(groups, alive) if a]


def _gap_matrix(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) gaps of (x0, y0, x1, y1) boxes: the larger of the horizontal and vertical gap, 0 if they
    overlap on both axes."""
    gx = np.maximum(0.0, np.maximum(a[:, None, 0], b[None, :, 0]) - np.minimum(a[:, None, 2], b[None, :, 2]))
    gy = np.maximum(0.0, np.maximum(a[:, None, 1], b[None, :, 1]) - np.minimum(a[:, None, 3], b[None, :, 3]))
    return np.maximum(gx, gy)


def _union(a, b) -> tuple[float, float, float, float]:
    x0, y0 = min(a[0], b[0]), min(a[1], b[1])
    x1, y1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
    return (x0, y0, x1 - x0, y1 - y0)
