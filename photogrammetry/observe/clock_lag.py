"""The right camera's clock offset from the people both cameras see: the shift that puts pairs on their epipolar lines.

Cameras that are not genlocked expose at different times. Without a timestamps file the right camera's frame times
are its nominal ones (frame / fps), off the left camera's clock by an unknown offset δ: a right row stamped t was
exposed at t + δ on the left clock. Triangulating a moving person from two exposures δ apart errs along the rays (a
walker at 1.3 m/s moves 5 cm in 40 ms; × range / base in depth), and the same shift shows in the image: the right
point sits off the epipolar line of its left partner by the person's image velocity across the line times δ. That
is what is estimated here, before the adjustment, from the pairs a first (wide-gate) association found:

- For a trial δ, every paired epoch's right point is the right track's point at the left exposure (the left row's
  time t less δ on the right clock); its signed symmetric epipolar distance to the left point is d_k(δ).
- Both tracks are low-passed by one Gaussian kernel in time, σ = ``SMOOTH_FRAMES`` frame intervals of the slower
  camera, the left at its rows and the right at any time (on a fine grid, then linearly). Linear interpolation
  between two rows averages their noise: at a row the point has the row's variance, midway half of it (white
  rows), so a trial δ putting the exposures midway between right rows would fit better, a ripple of one frame
  interval in the cost that pulls δ toward half-frame phases once the pairs' constants are taken out (below; measured:
  3 σ on white-noise walkers). Under a Gaussian kernel of one frame the smoothed point's noise is the same
  wherever it falls between rows (to 0.1 %); the same kernel on both tracks keeps them images of one motion, a
  turn blurred alike in both. Only epochs with rows ``KERNEL_REACH`` σ on either side of every time asked take
  part (a one-sided kernel at a track's end would pull the point inward).
- Each pair of tracks' distances share a constant: the relative pose's error where that person walks (a tenth of
  a degree is pixels: two cameras resected on ground marks are related to 0.2–0.3°, measured on a 4-camera test
  member, against 0.01° from a stereo calibration) and the two silhouettes' model error (``centroid_offset``).
  Along a straight walk at one speed a constant distance is exactly a clock offset times the (constant) image
  velocity across the lines, so the constant is a nuisance of every pair: each pair's distances are taken about
  their mean at every trial δ, and only how they change with the image velocity (turns, reversals, speed
  changes, perspective) measures δ.
- δ̂ minimises the truncated quadratic Σ min(d_k², c²) over a 1 ms grid in ±``max_offset_s`` (c = ``TRUNCATE_SIGMAS``
  robust σ of the residuals at the coarse minimum: a wrong row or a switch does not pull it), refined by a parabola
  through the three grid points around the minimum. Only epochs whose interpolation is defined over the whole
  search range take part, so every trial δ is scored on the same epochs.
- σ(δ̂) from the Gauss–Newton sandwich (JᵀJ)⁻¹ Jᵀ Σ J (JᵀJ)⁻¹, with J_k = ∂d_k/∂δ (px/s: the image velocity
  across the line, from a local line fit of the right track, not from two noisy rows; taken about its mean over
  each pair, whose constant is estimated alongside δ) and Σ the residuals'
  covariance: σ_d² (1.4826 · MAD of the inliers) split into a white share and a share correlated over time within
  a pair, exp(−|Δt| / τ), fitted as the observe stage fits the silhouettes' offset process (``centroid_offset``):
  consecutive epochs of one person share most of their silhouette error, so they are not independent
  measurements, and a stretch of a biased silhouette biases the offset as a whole.
- A person walking along the epipolar lines (parallel to the baseline, seen side-on) constrains nothing: the
  offset is undetermined when fewer than ``MIN_EPOCHS`` epochs take part or σ exceeds ``MAX_SIGMA_S``; it is then
  not applied (the caller says so), never guessed.
- σ from the curvature is the width of the cost's lowest valley where it is a parabola; two tests make it honest
  where it is not (a valley flatter than its bottom, a motion that repeats, few epochs on straight walks):
  - the profile: the cost is a sum of squared residuals, so its rise from the minimum over the residuals' variance
    times the sandwich's inflation for their correlation (meat / info) is a likelihood-ratio statistic, (Δ/σ)²
    near the minimum and χ²₁ at the true offset. Every trial offset whose rise stays under χ²₁ at
    ``PROFILE_ALPHA`` is in the confidence set; σ is at least its farthest point's distance over that quantile's
    root, so a flat or second valley widens σ (and an offset whose set reaches far is undetermined by σ);
  - a separate valley: two offsets far apart are two non-nested models of the same epochs, which the likelihood
    ratio does not calibrate (their residuals differ by independent noise), so they are compared by Vuong's
    closeness test: each epoch's truncated squared residual at the rival less that at the minimum, summed, over
    the sum's standard error under the residuals' time correlation within a pair (the sandwich's exponential
    model; for Gaussian residuals a product's correlation is the square of theirs, so this errs towards a larger
    error). Where an offset farther than ``RIVAL_SIGMAS`` σ is not worse by ``RIVAL_Z`` standard errors the
    offset is undetermined and ``rival_offset_s`` names the other one. The rivals are the bottoms of the cost's
    other valleys (its local minima) beyond ``RIVAL_SIGMAS`` σ: within a parabola the statistic is Δ / 2σ, so
    nearer than 2 ``RIVAL_Z`` σ even the estimate's own valley could not be told apart from it. A step in the
    offset (a dropped frame) makes two valleys too: the windows' test below still runs and names it.
- An epoch takes part only where both tracks cover every time the search asks of it, ± ``max_offset_s`` about
  the left row: short tracks give few. So, once that first search has determined δ, the search is repeated over
  the first estimate ± max(``NARROW_FRAMES`` frame intervals, ``NARROW_SIGMAS`` σ), with the epochs that cover
  that narrower range, and kept when it is determined from more epochs.
- One offset for the whole recording is a model: a camera that drops frames (or runs at another rate than its
  container says) shifts its stamps by a frame interval at every drop. The paired epochs are split at their time
  quantiles into ``CONSTANCY_WINDOWS`` windows fitted alone; when the determined ones scatter about their weighted
  mean beyond χ²_(k−1) at ``CONSTANCY_ALPHA`` the offset is not constant, and it is then undetermined too (only
  per-frame timestamps fix that).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.stats import chi2

from photogrammetry.association import CameraTracks, signed_epipolar_distance_px
from photogrammetry.camera import StereoCalibration
from photogrammetry.observe.centroid_offset import PRIOR_TAU_S, fit_exponential, lag_correlation

MAX_OFFSET_S = 0.25  # search range (s): start-up offsets of free-running cameras are a fraction of a second
STEP_S = 0.001  # grid step (s)
TRUNCATE_SIGMAS = 3.0  # residuals beyond this many robust σ cost a constant
MIN_EPOCHS = 10  # fewer paired epochs than this determine no offset
MAX_SIGMA_S = 0.010  # an offset with a larger σ is undetermined (s): less than a quarter frame at 25 fps
VELOCITY_WINDOW_S = 0.2  # half-width of the local line fit of the right track's image velocity (s)
CONSTANCY_WINDOWS = 4  # time windows whose separate offsets must agree
CONSTANCY_ALPHA = 0.999  # confidence of that χ² test
INTERPOLATE_MAX_GAP_FRAMES = 2.5  # right rows farther apart than this (frame intervals) are not interpolated
SMOOTH_FRAMES = 1.0  # σ of the Gaussian kernel both tracks are smoothed with (frame intervals of the slower camera)
KERNEL_REACH = 2.0  # the kernel's reach (σ): rows this far on either side of a smoothed point must exist
GRID_S = 0.001  # step of the fine time grid the right track is smoothed on (s)
NARROW_FRAMES = 2.0  # the second search spans the first estimate ± this many frame intervals, at least ...
NARROW_SIGMAS = 4.0  # ... and ± this many of its σ
PROFILE_ALPHA = 0.999  # confidence of the profile's set of offsets (χ²₁ 10.8)
RIVAL_Z = 3.09  # a rival fits worse by fewer standard errors than this (one-sided 0.999) in Vuong's test ...
RIVAL_SIGMAS = 2 * RIVAL_Z  # ... and lies farther than this many σ: nearer, Δ / 2σ is under RIVAL_Z by construction


@dataclass(frozen=True)
class ClockOffset:
    """The estimate: ``offset_s`` (right exposure = right stamp + offset, s) and its σ (s), the epochs used,
    the robust σ of their epipolar residuals (px), whether it is determined, and whether the recording's time
    windows agree on it (``constant``; False: the offset changes, as dropped frames make it: not determined) and,
    where they do not, the rate a straight line through the windows' offsets fits (``drift_ppm`` ± its σ; None where
    no line fits either: a staircase of dropped frames, not a clock running fast or slow)."""

    offset_s: float
    sigma_s: float
    epochs: int
    residual_sigma_px: float
    determined: bool
    constant: bool = True
    drift_ppm: float | None = None
    drift_sigma_ppm: float | None = None
    rival_offset_s: float | None = None
    interval_s: tuple[float, float] | None = None  # the profile's confidence set (s): its lowest and highest offset

    def to_dict(self) -> dict:
        return {"offset_s": self.offset_s, "sigma_s": self.sigma_s, "epochs": self.epochs,
                "residual_sigma_px": self.residual_sigma_px, "determined": self.determined,
                "constant": self.constant, "drift_ppm": self.drift_ppm, "drift_sigma_ppm": self.drift_sigma_ppm,
                "rival_offset_s": self.rival_offset_s,
                "interval_s": None if self.interval_s is None else list(self.interval_s)}


def _robust_sigma(x: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(x - np.median(x)))) if len(x) else float("nan")


class _Pair(NamedTuple):
    """One pair's samples: the left rows (smoothed uv (K, 2) px, times (K,) s), the right track's rows (times (M,),
    raw uv (M, 2)) and the right track smoothed on a fine time grid (times (G,), uv (G, 2))."""

    uv_l: np.ndarray
    t_l: np.ndarray
    t_r: np.ndarray
    uv_r: np.ndarray
    grid_t: np.ndarray
    grid_uv: np.ndarray


def _pair_samples(left: CameraTracks, right: CameraTracks, la: int, rb: int, centre_s: float, half_s: float,
                  frame_s: float, kernel_s: float) -> _Pair | None:
    """The left rows of one pair whose smoothed points are two-sided on both tracks at every trial offset in
    ``centre_s`` ± ``half_s`` (module docstring), or None. ``frame_s``: the right camera's frame interval;
    ``kernel_s``: the kernel's σ (s)."""
    rows_l = np.flatnonzero(left.track_id == la)
    rows_r = np.flatnonzero(right.track_id == rb)
    if len(rows_l) < 2 or len(rows_r) < 2:
        return None
    rows_l = rows_l[np.argsort(left.t_s[rows_l], kind="stable")]
    rows_r = rows_r[np.argsort(right.t_s[rows_r], kind="stable")]
    tl, uvl = left.t_s[rows_l], left.uv_px[rows_l]
    tr, uvr = right.t_s[rows_r], right.uv_px[rows_r]
    reach = KERNEL_REACH * kernel_s
    left_frame_s = float(np.median(np.diff(tl))) if len(tl) > 1 else frame_s
    ok = _spans(tr, tl - centre_s - half_s - reach, tl - centre_s + half_s + reach, frame_s) \
        & _spans(tl, tl - reach, tl + reach, left_frame_s)
    if not ok.any():
        return None
    lo, hi = tl[ok].min() - centre_s - half_s, tl[ok].max() - centre_s + half_s
    grid_t = np.arange(lo - GRID_S, hi + 2 * GRID_S, GRID_S)
    return _Pair(_smoothed(tl, uvl, tl[ok], kernel_s), tl[ok], tr, uvr, grid_t, _smoothed(tr, uvr, grid_t, kernel_s))


def _spans(t_rows: np.ndarray, lo_s: np.ndarray, hi_s: np.ndarray, frame_s: float) -> np.ndarray:
    """(K,) whether sorted rows ``t_rows`` cover each interval [lo, hi] with no gap over
    ``INTERPOLATE_MAX_GAP_FRAMES`` frame intervals."""
    inside = (lo_s >= t_rows[0]) & (hi_s <= t_rows[-1])
    gaps = np.diff(t_rows)
    ok = np.zeros(len(lo_s), bool)
    for k in np.flatnonzero(inside):
        a, b = np.searchsorted(t_rows, lo_s[k], side="right") - 1, np.searchsorted(t_rows, hi_s[k], side="left")
        ok[k] = np.all(gaps[max(a, 0):max(b, a + 1)] <= INTERPOLATE_MAX_GAP_FRAMES * frame_s)
    return ok


def _smoothed(t_rows: np.ndarray, uv_rows: np.ndarray, at_s: np.ndarray, kernel_s: float) -> np.ndarray:
    """(N, 2) the rows' Gaussian-kernel average (σ ``kernel_s``, s) at times ``at_s`` (Nadaraya–Watson), in chunks
    so that memory stays small."""
    out = np.empty((len(at_s), 2))
    for a in range(0, len(at_s), 2048):
        q = at_s[a:a + 2048]
        w = np.exp(-0.5 * ((q[:, None] - t_rows[None, :]) / kernel_s) ** 2)
        out[a:a + 2048] = (w @ uv_rows) / np.maximum(w.sum(1), 1e-300)[:, None]
    return out


def _right_at(pair: _Pair, at_s: np.ndarray) -> np.ndarray:
    """(K, 2) the right track's smoothed point at its own times ``at_s``."""
    return np.column_stack([np.interp(at_s, pair.grid_t, pair.grid_uv[:, 0]),
                            np.interp(at_s, pair.grid_t, pair.grid_uv[:, 1])])


def _residuals(stereo: StereoCalibration, samples: list, offset_s: float) -> list[np.ndarray]:
    """Per pair: the signed epipolar distance (px) of each sample (smoothed left point) to the smoothed right point
    at the left exposure, about the pair's mean (its constant is a nuisance: module docstring)."""
    out = []
    for pair in samples:
        d = signed_epipolar_distance_px(stereo, pair.uv_l, _right_at(pair, pair.t_l - offset_s))
        out.append(d - np.mean(d))
    return out


def estimate_clock_offset(left: CameraTracks, right: CameraTracks, stereo: StereoCalibration,
                          pairs: list[tuple[int, int]], max_offset_s: float = MAX_OFFSET_S) -> ClockOffset:
    """The right camera's clock offset from the matched ``pairs`` (left id, right id) of a first association
    (module docstring). ``left`` and ``right`` times: each camera's own stamps (s)."""
    dt = np.diff(np.unique(right.t_s))
    frame_s = float(np.median(dt)) if len(dt) else 0.04
    dt_l = np.diff(np.unique(left.t_s))
    kernel_s = SMOOTH_FRAMES * max(frame_s, float(np.median(dt_l)) if len(dt_l) else frame_s)

    def fit_in(centre_s: float, half_s: float) -> tuple[ClockOffset, list]:
        samples = [s for la, rb in pairs
                   if (s := _pair_samples(left, right, la, rb, centre_s, half_s, frame_s, kernel_s)) is not None]
        return _fit(stereo, samples, centre_s, half_s, frame_s), samples

    centre_s, half_s = 0.0, max_offset_s
    whole, samples = fit_in(centre_s, half_s)
    if not whole.determined and whole.rival_offset_s is None:
        return whole
    narrow_s = max(NARROW_FRAMES * frame_s, NARROW_SIGMAS * whole.sigma_s)
    if whole.determined and narrow_s < max_offset_s:  # the epochs that fit only a narrower search, about it
        narrow, more = fit_in(whole.offset_s, narrow_s)
        if narrow.determined and narrow.epochs > whole.epochs:
            centre_s, half_s, whole, samples = whole.offset_s, narrow_s, narrow, more
    times = np.concatenate([s[1] for s in samples])
    edges = np.quantile(times, np.linspace(0, 1, CONSTANCY_WINDOWS + 1))
    edges[-1] = np.inf
    windows = [_between(samples, a, b) for a, b in zip(edges[:-1], edges[1:])]
    parts = [_fit(stereo, w, centre_s, half_s, frame_s) for w in windows]
    mids = [float(np.median(np.concatenate([s.t_l for s in w]))) if w else np.nan for w in windows]
    kept = [(p, t) for p, t in zip(parts, mids) if p.determined]
    if len(kept) >= 2:
        x, w = np.array([p.offset_s for p, _ in kept]), np.array([p.sigma_s for p, _ in kept]) ** -2.0
        q = float(np.sum(w * (x - np.sum(w * x) / np.sum(w)) ** 2))
        if q > chi2.ppf(CONSTANCY_ALPHA, len(kept) - 1):
            drift, drift_sigma = _drift(np.array([t for _, t in kept]), x, w)
            return ClockOffset(whole.offset_s, whole.sigma_s, whole.epochs, whole.residual_sigma_px, False, False,
                               drift, drift_sigma)
    return whole


def _drift(t_s: np.ndarray, offset_s: np.ndarray, weight: np.ndarray) -> tuple[float | None, float | None]:
    """(ppm, σ ppm) of the weighted straight line through the windows' offsets at their median times, where it
    fits (χ² over k − 2 at ``CONSTANCY_ALPHA``) and its slope is significant (3 σ); (None, None) otherwise."""
    if len(t_s) < 3:
        return None, None
    A = np.column_stack([np.ones(len(t_s)), t_s - np.average(t_s, weights=weight)])
    N = A.T @ (weight[:, None] * A)
    coef = np.linalg.solve(N, A.T @ (weight * offset_s))
    q = float(np.sum(weight * (offset_s - A @ coef) ** 2))
    sigma = float(np.sqrt(np.linalg.inv(N)[1, 1]))
    if q > chi2.ppf(CONSTANCY_ALPHA, len(t_s) - 2) or abs(coef[1]) < 3 * sigma:
        return None, None
    return 1e6 * float(coef[1]), 1e6 * sigma


def _between(samples: list, t0_s: float, t1_s: float) -> list:
    """The samples' epochs with left times in [t0_s, t1_s)."""
    out = []
    for pair in samples:
        m = (pair.t_l >= t0_s) & (pair.t_l < t1_s)
        if m.any():
            out.append(pair._replace(uv_l=pair.uv_l[m], t_l=pair.t_l[m]))
    return out


def _fit(stereo: StereoCalibration, samples: list, centre_s: float, half_s: float, frame_s: float) -> ClockOffset:
    """One constant offset in ``centre_s`` ± ``half_s`` from ``samples`` (module docstring)."""
    n = int(sum(len(s[1]) for s in samples))
    if n < MIN_EPOCHS:
        return ClockOffset(float("nan"), float("inf"), n, float("nan"), False,
                           interval_s=(centre_s - half_s, centre_s + half_s))
    grid = centre_s + np.arange(-half_s, half_s + 0.5 * STEP_S, STEP_S)
    d_all = np.stack([np.concatenate(_residuals(stereo, samples, g)) for g in grid])  # (G, n)
    coarse = int(np.argmin(np.sum(np.minimum(d_all**2, 20.0**2), axis=1)))
    c = TRUNCATE_SIGMAS * max(_robust_sigma(d_all[coarse]), 0.1)
    cost = np.sum(np.minimum(d_all**2, c**2), axis=1)
    i = int(np.clip(np.argmin(cost), 1, len(grid) - 2))
    y0, y1, y2 = cost[i - 1], cost[i], cost[i + 1]
    curv = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / curv if curv > 0 else 0.0
    offset = float(grid[i] + np.clip(shift, -1.0, 1.0) * STEP_S)
    per_pair = _residuals(stereo, samples, offset)
    d = np.concatenate(per_pair)
    sigma_d = _robust_sigma(d)
    inlier = np.abs(d - np.median(d)) <= TRUNCATE_SIGMAS * max(sigma_d, 0.1)
    J = _sensitivity(stereo, samples, offset, frame_s)
    info = float(np.sum(J[inlier] ** 2))
    correlation = _correlation(samples, per_pair, inlier, frame_s)
    meat = _sandwich(samples, J, inlier, sigma_d, correlation)
    sigma = float(np.sqrt(meat) / info) if info > 0 else float("inf")
    interval = (float(grid[0]), float(grid[-1]))
    if info > 0 and meat > 0:
        interval = _profile_set(grid, cost, meat / info)
        sigma = max(sigma, max(abs(interval[0] - offset), abs(interval[1] - offset)) / np.sqrt(
            chi2.ppf(PROFILE_ALPHA, 1)))
    rival = _rival(grid, np.minimum(d_all**2, c**2), offset, sigma, samples, correlation) if info > 0 else None
    return ClockOffset(offset, sigma, int(inlier.sum()), sigma_d, bool(sigma <= MAX_SIGMA_S and rival is None),
                       rival_offset_s=rival, interval_s=interval)


def _profile_set(grid: np.ndarray, cost: np.ndarray, variance_px2: float) -> tuple[float, float]:
    """The profile's confidence set (module docstring): the lowest and highest trial offset (s) whose cost (px²)
    rises less than χ²₁ at ``PROFILE_ALPHA`` times ``variance_px2`` above the minimum."""
    inside = grid[(cost - cost.min()) < chi2.ppf(PROFILE_ALPHA, 1) * variance_px2]
    return float(inside.min()), float(inside.max())


def _rival(grid: np.ndarray, terms: np.ndarray, offset_s: float, sigma_s: float, samples: list,
           correlation: tuple[float, float]) -> float | None:
    """The bottom of another valley of the cost (a local minimum farther than ``RIVAL_SIGMAS`` σ from the
    estimate) that fits least worse than it, when Vuong's statistic says the two fit alike (module docstring);
    else None. ``terms``: (G, n) each epoch's truncated squared residual (px²) at every trial offset ``grid``;
    ``correlation``: (share, τ s) of the residuals within a pair."""
    cost = terms.sum(axis=1)
    valley = np.r_[True, cost[1:] <= cost[:-1]] & np.r_[cost[:-1] <= cost[1:], True]  # a local minimum
    away = np.flatnonzero(valley & (np.abs(grid - offset_s) > RIVAL_SIGMAS * sigma_s))
    if not len(away):
        return None
    best = terms[int(np.argmin(np.abs(grid - offset_s)))]
    diff = terms[away] - best  # (A, n) how much worse each epoch fits at each rival
    centred = diff - diff.mean(axis=1, keepdims=True)
    variance, k = np.zeros(len(away)), 0
    for pair in samples:
        block = centred[:, k:k + len(pair.t_l)]
        variance += np.einsum("an,nm,am->a", block, _correlation_matrix(pair.t_l, correlation), block)
        k += len(pair.t_l)
    z = diff.sum(axis=1) / np.sqrt(np.maximum(variance, 1e-30))
    j = int(np.argmin(z))
    return float(grid[away[j]]) if z[j] < RIVAL_Z else None


def _sensitivity(stereo: StereoCalibration, samples: list, offset_s: float, frame_s: float) -> np.ndarray:
    """(n,) ∂d_k/∂δ (px/s): the epipolar distance's gradient in the right point times the right track's image
    velocity, from a local straight-line fit over ±``VELOCITY_WINDOW_S`` (a difference of two noisy rows would
    lend a person walking along the lines a spurious sensitivity of √2 σ_px per frame interval)."""
    window = max(VELOCITY_WINDOW_S, 1.5 * frame_s)  # at least the rows on either side
    out = []
    for pair in samples:
        uv_l, t_l, t_r, uv_r = pair[:4]
        at = t_l - offset_s
        uv = _right_at(pair, at)
        vel = line_velocity_px_s(t_r, uv_r, at, window)
        grad = np.zeros_like(uv)
        for axis in (0, 1):
            step = np.zeros(2)
            step[axis] = 0.5
            grad[:, axis] = (signed_epipolar_distance_px(stereo, uv_l, uv + step)
                             - signed_epipolar_distance_px(stereo, uv_l, uv - step))
        j = -np.sum(grad * vel, axis=1)  # the right point at t − δ moves by −v per unit δ
        out.append(j - j.mean())  # what the pair's constant does not absorb
    return np.concatenate(out)


def line_velocity_px_s(t_rows: np.ndarray, uv_rows: np.ndarray, at_s: np.ndarray, window_s: float) -> np.ndarray:
    """(K, 2) image velocity (px/s) at each time ``at_s``: the slope of the least-squares line through the rows
    (sorted times ``t_rows`` s, points ``uv_rows`` px) within ±``window_s`` of it; zero where fewer than three rows
    lie there. Running sums over the sorted rows: O((N + K) log N)."""
    t = t_rows - (t_rows.mean() if len(t_rows) else 0.0)  # the slope does not depend on the origin
    reach = window_s * (1 + 1e-9)  # a row exactly at the window's edge is in it
    lo = np.searchsorted(t_rows, at_s - reach, side="left")
    hi = np.searchsorted(t_rows, at_s + reach, side="right")

    def window_sum(x: np.ndarray) -> np.ndarray:
        c = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
        return c[hi] - c[lo]

    n = (hi - lo).astype(float)
    s1, s2 = window_sum(t), window_sum(t * t)
    sy, sty = window_sum(uv_rows), window_sum(t[:, None] * uv_rows)
    denom = n * s2 - s1 * s1
    ok = (n >= 3) & (denom > 1e-12 * np.maximum(n * s2, 1e-300))
    return np.where(ok[:, None], (n[:, None] * sty - s1[:, None] * sy) / np.where(ok, denom, 1.0)[:, None], 0.0)


def _correlation(samples: list, per_pair: list[np.ndarray], inlier: np.ndarray, frame_s: float
                 ) -> tuple[float, float]:
    """(A, τ s) of the inlier residuals within a pair: the share of their variance correlated as exp(−|Δt| / τ),
    fitted to their pooled lag correlations as the observe stage fits the silhouettes' offset process
    (``centroid_offset``; without enough lags A = 1, τ = its prior)."""
    series, k = [], 0
    for (_, t_l, *_), d in zip(samples, per_pair):
        m = inlier[k:k + len(d)]
        series.append((t_l[m], d[m]))
        k += len(d)
    fit = fit_exponential(*lag_correlation(series, frame_s))
    return (1.0, PRIOR_TAU_S) if fit is None else fit


def _sandwich(samples: list, J: np.ndarray, inlier: np.ndarray, sigma_d: float,
              correlation: tuple[float, float]) -> float:
    """Σ_pairs J_pᵀ Σ_p J_p (px²·px²/s²) for the inlier residuals, with Σ_p their covariance within a pair:
    σ_d² ((1 − A) I + A exp(−|Δt| / τ)), (A, τ) = ``correlation``."""
    total, k = 0.0, 0
    for pair in samples:
        n = len(pair.t_l)
        m = inlier[k:k + n]
        j = J[k:k + n][m]
        total += float(j @ _correlation_matrix(pair.t_l[m], correlation) @ j)
        k += n
    return sigma_d**2 * total


def _correlation_matrix(t_s: np.ndarray, correlation: tuple[float, float]) -> np.ndarray:
    """(n, n) correlation of one pair's residuals at times ``t_s``: (1 − A) I + A exp(−|Δt| / τ), (A, τ s) =
    ``correlation``."""
    share, tau = correlation
    return share * np.exp(-np.abs(t_s[:, None] - t_s[None, :]) / tau) + (1.0 - share) * np.eye(len(t_s))


def clock_text(clock: dict | None, camera: str = "right", left_out: bool = False) -> str | None:
    """One line on an estimate (``ClockOffset.to_dict``) for the run's log and summary; a refused one starts with
    "ATTENTION" and asks for timestamps (``left_out``: that camera's target rows were left out, as with three or
    more cameras, rather than taken as synchronised); None without an estimate (a timestamps file was given)."""
    if not clock:
        return None
    if clock["determined"]:
        return (f"{camera} camera clock (no timestamps file): exposes {1e3 * clock['offset_s']:+.1f} ± "
                f"{1e3 * clock['sigma_s']:.1f} ms after its frame / fps, estimated from {clock['epochs']} paired "
                "epochs and applied")
    sigma = f"σ {1e3 * clock['sigma_s']:.0f} ms" if np.isfinite(clock["sigma_s"]) else "σ unknown"
    drift = clock.get("drift_ppm")
    staircase = "not constant over the recording (dropped frames?)" if drift is None else (
        f"drifting {drift:+.0f} ± {clock['drift_sigma_ppm']:.0f} ppm (a clock running fast or slow)")
    rival = clock.get("rival_offset_s")
    why = (staircase if not clock.get("constant", True)
           else f"undetermined from {clock['epochs']} paired epochs ({1e3 * clock['offset_s']:+.0f} and "
                f"{1e3 * rival:+.0f} ms fit about as well)" if rival is not None
           else f"undetermined from {clock['epochs']} paired epochs ({sigma})")
    fate = ("its target rows were left out (its ties and control marks kept)" if left_out
            else "the cameras were taken as synchronised")
    return (f"ATTENTION: {camera} camera clock {why}: {fate}; give [cameras.{camera}] time_offset_s or [stereo] "
            "timestamps")
