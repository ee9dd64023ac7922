"""The silhouette-centroid offset: a time-correlated measurement error, estimated from the two views' disagreement.

Model. A camera measures a person's silhouette centroid; the ray through it misses the body point the trajectory
stands for by an offset δ_c(t) (m, world frame). The offset follows the body's pose, the viewing direction,
clothing, shadow and segmentation, so it changes smoothly over a stride rather than from frame to frame: a
constant-velocity prior that averages many epochs as if their errors were independent shrinks the stated σ
far below the error. δ_c of each camera is modelled as an isotropic first-order Gauss–Markov process (σ_b per
axis, correlation time τ), independent between cameras, on top of white pixel noise (the tracker's covariance
and a white share of the model error).

Estimation. The signed symmetric epipolar distance d (px) of a paired epoch is the component of δ_L − δ_R (plus
white noise) perpendicular to the epipolar plane, imaged at depth Z: d_m = d · Z / f (m). Under the model the
autocorrelation of d_m about zero at time lag Δt within one track pair is ``A · exp(−Δt / τ)`` for Δt > 0 (an
exponential covariance with a nugget), where ``A = σ_b² / (σ_b² + σ_white²)`` is the correlated share. It is
taken about zero, not about the mean, because the expected disagreement of one body point is zero: a constant
offset is correlated at every lag and must show as such. A and τ are fitted to the pooled lag-binned
correlations; σ_b² = A · median(d_m²) / (2 · 0.455) (the distance is the difference of two cameras' offsets:
variance 2σ², and the median of χ²₁ is 0.455). Too few paired epochs to fit: τ = ``PRIOR_TAU_S`` (about one gait
cycle) and A = 1 (all of the disagreement treated as correlated, the cautious choice).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from photogrammetry.association import signed_epipolar_distance_px
from photogrammetry.camera import StereoCalibration

MEDIAN_CHI2_1 = 0.455  # median of χ²₁
PRIOR_TAU_S = 1.0  # correlation time (s) without enough data to fit one: about one gait cycle
MAX_LAG_S = 3.0  # correlations are fitted up to this lag (s)
MIN_PRODUCTS = 20  # a lag bin takes part in the fit with at least this many products
MIN_BINS = 3  # fewer usable lag bins: the prior τ
TAU_BOUNDS_S = (0.02, 60.0)


@dataclass(frozen=True)
class CentroidOffset:
    """The fitted offset process.

    Attributes:
        sigma_m: σ_b of the Gauss–Markov offset per axis (m); correlated_share: A (0–1); tau_s: τ (s);
        white_px: σ (px, per axis) of the model error's white share, added to every target row's covariance;
        total_px: σ (px) of the whole model error (as ``targets.model_error_px``); fitted: A and τ come from the
        data (False: the prior); n_epochs: paired epochs used; lags_s, correlation, products: the lag bins.
    """

    sigma_m: float
    correlated_share: float
    tau_s: float
    white_px: float
    total_px: float
    fitted: bool
    n_epochs: int
    lags_s: tuple[float, ...] = ()
    correlation: tuple[float, ...] = ()
    products: tuple[int, ...] = ()

    def to_dict(self) -> dict:
        return asdict(self)


def lag_correlation(series: list[tuple[np.ndarray, np.ndarray]], bin_s: float,
                    max_lag_s: float = MAX_LAG_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pooled autocorrelation about zero of several (t_s, x) series at lags binned by ``bin_s``.

    Bin k holds the products x_i x_j of one series with round(|t_i − t_j| / bin_s) = k ≥ 1; its correlation is
    their mean over the mean of x² of the same series (pooled). Returns (lag centres s, correlation, count)."""
    nbins = max(1, int(np.floor(max_lag_s / bin_s)))
    num, cnt, norm = np.zeros(nbins + 1), np.zeros(nbins + 1, dtype=np.int64), np.zeros(nbins + 1)
    for t, x in series:
        if len(t) < 2:
            continue
        msq = float(np.mean(x * x))
        k = np.rint(np.abs(t[:, None] - t[None, :]) / bin_s).astype(np.int64)
        iu = np.triu_indices(len(t), 1)
        kk, prod = k[iu], (x[:, None] * x[None, :])[iu]
        ok = (kk >= 1) & (kk <= nbins)
        np.add.at(num, kk[ok], prod[ok])
        np.add.at(cnt, kk[ok], 1)
        np.add.at(norm, kk[ok], msq)
    lags = np.arange(nbins + 1) * bin_s
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = num / norm
    keep = np.arange(nbins + 1) >= 1
    return lags[keep], rho[keep], cnt[keep]


def fit_exponential(lags_s: np.ndarray, rho: np.ndarray, count: np.ndarray) -> tuple[float, float] | None:
    """(A, τ) of ``ρ(Δt) = A exp(−Δt/τ)`` fitted by least squares weighted by √count over the bins with at
    least ``MIN_PRODUCTS`` products; None with fewer than ``MIN_BINS`` such bins."""
    use = (count >= MIN_PRODUCTS) & np.isfinite(rho)
    if use.sum() < MIN_BINS:
        return None
    lag, r, w = lags_s[use], rho[use], np.sqrt(count[use].astype(float))

    def residual(p):
        return w * (p[0] * np.exp(-lag / p[1]) - r)

    a0 = float(np.clip(r[0], 0.05, 1.0))
    fit = least_squares(residual, x0=[a0, 0.5], bounds=([0.0, TAU_BOUNDS_S[0]], [1.0, TAU_BOUNDS_S[1]]))
    return float(fit.x[0]), float(fit.x[1])


def estimate_offset(stereo: StereoCalibration, uv_left_px: np.ndarray, uv_right_px: np.ndarray,
                    depth_m: np.ndarray, t_s: np.ndarray, pair_of_epoch: np.ndarray) -> CentroidOffset | None:
    """Fit the offset process (module docstring) to N paired epochs.

    Args: (N, 2) distorted pixels of both views, (N,) depth (m, left camera), times (s) and a label per epoch
    naming its track pair (correlations are taken within a pair only). None with fewer than 5 epochs.
    """
    n = len(t_s)
    if n < 5:
        return None
    d_px = signed_epipolar_distance_px(stereo, uv_left_px, uv_right_px)
    f = 0.5 * (stereo.left.camera.fy + stereo.right.camera.fy)
    d_m = d_px * depth_m / f
    good = np.isfinite(d_m) & (depth_m > 0)
    total_px = float(np.sqrt(np.median(d_px[good] ** 2) / (2 * MEDIAN_CHI2_1))) if good.any() else 0.0
    var_m = float(np.median(d_m[good] ** 2) / (2 * MEDIAN_CHI2_1)) if good.any() else 0.0
    scale = np.sqrt(2 * var_m)  # σ of d_m: winsorise at 3σ so that a wrong pairing does not own the correlation
    clipped = np.clip(d_m, -3 * scale, 3 * scale) if scale > 0 else d_m
    series = []
    for label in np.unique(pair_of_epoch[good]):
        k = np.flatnonzero(good & (pair_of_epoch == label))
        k = k[np.argsort(t_s[k], kind="stable")]
        series.append((t_s[k], clipped[k]))
    steps = np.concatenate([np.diff(t) for t, _ in series if len(t) > 1] or [np.zeros(0)])
    steps = steps[steps > 0]
    bin_s = float(np.median(steps)) if len(steps) else 1.0
    lags, rho, count = lag_correlation(series, bin_s)
    fit = fit_exponential(lags, rho, count)
    share, tau, fitted = (1.0, PRIOR_TAU_S, False) if fit is None else (fit[0], fit[1], True)
    return CentroidOffset(sigma_m=float(np.sqrt(share * var_m)), correlated_share=share, tau_s=tau,
                          white_px=float(np.sqrt(1.0 - share) * total_px), total_px=total_px, fitted=fitted,
                          n_epochs=int(good.sum()), lags_s=tuple(float(x) for x in lags[:12]),
                          correlation=tuple(float(x) for x in rho[:12]), products=tuple(int(c) for c in count[:12]))
