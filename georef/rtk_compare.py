"""Compare positions with a GNSS (RTK) log: clock offset, lever arm, interpolation, error statistics.

Two uses: a video trajectory (local ENU, video clock) against a GNSS log (``compare_trajectory``), and
one GNSS log against a reference log on the same clock (``compare_logs``). Differences are *tested minus
reference*, in the local ENU frame. Clock convention: ``t_log = t_video + clock_offset_s``. Lever arm
convention: the antenna is ``lever_arm_up_m`` above the tracked point (applied to the differences); a
horizontal antenna offset along/left of the motion is fitted with the clock offset and reported only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import correlate

from georef.gnss.log import GnssLog
from georef.local_frame import LocalFrame
from photogrammetry.errors import InputError
from photogrammetry.points import Trajectory

VELOCITY_BASELINE_S = 0.5  # velocities for the cross-correlation: differences over this span (noise ∝ 1/span)
MIN_HEADING_SPEED_MPS = 0.2  # slower than this the direction of motion (for the horizontal lever arm) is unknown
REFINE_HALF_WIDTH_S = 1.0  # the refinement searches the coarse offset ± max(this, 2 grid steps)
MODEL_ERROR_ITERATIONS = 2  # weighted refinement: re-estimate the model-error variance, then search again


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of error magnitudes (m): n, RMSE, mean (signed for vertical), median, 95th percentile, max."""

    n: int
    rmse_m: float
    mean_m: float
    median_m: float
    p95_m: float
    max_m: float

    @classmethod
    def of(cls, values_m: np.ndarray, signed: bool = False) -> ErrorStats:
        """Stats of (N,) errors; for ``signed`` values mean is signed and the rest use |value|."""
        v = np.asarray(values_m, dtype=np.float64)
        if v.size == 0:
            return cls(0, *([float("nan")] * 5))
        a = np.abs(v)
        return cls(n=int(v.size), rmse_m=float(np.sqrt(np.mean(v * v))), mean_m=float(np.mean(v if signed else a)),
                   median_m=float(np.median(a)), p95_m=float(np.percentile(a, 95)), max_m=float(np.max(a)))


@dataclass(frozen=True)
class Comparison:
    """Result of a comparison.

    Attributes:
        t_s: (N,) compared epochs on the tested data's clock.
        d_enu_m: (N, 3) tested − reference (east, north, up), after the lever arm.
        quality: (N,) fix quality of the GNSS epoch (``unknown`` where none).
        horizontal, vertical: statistics of hypot(dE, dN) and of dU.
        by_quality: {quality: (horizontal, vertical)}.
        clock_offset_s: ``t_log − t_tested`` used; ``clock_offset_coarse_s`` from cross-correlation (NaN if given).
        lever_arm_up_m: vertical lever arm used (antenna above the tracked point).
        n_unmatched: tested epochs with no reference within the allowed gap.
        lever_forward_left_estimate_m: horizontal antenna offset along/left of the motion fitted with the
            clock offset (information only, not applied to ``d_enu_m``; NaN when the offset was given).
        clock_offset_sigma_s: 1-σ of the estimated clock offset (:attr:`ClockOffset.sigma_s`; NaN when given).
    """

    t_s: np.ndarray
    d_enu_m: np.ndarray
    quality: np.ndarray
    horizontal: ErrorStats
    vertical: ErrorStats
    by_quality: dict
    clock_offset_s: float
    clock_offset_coarse_s: float
    lever_arm_up_m: float
    n_unmatched: int
    lever_forward_left_estimate_m: tuple[float, float] = (float("nan"), float("nan"))
    clock_offset_sigma_s: float = float("nan")

    def summary(self) -> dict:
        """JSON-ready summary (statistics as dicts)."""
        return {
            "n": self.horizontal.n, "n_unmatched": self.n_unmatched, "clock_offset_s": self.clock_offset_s,
            "clock_offset_coarse_s": self.clock_offset_coarse_s, "clock_offset_sigma_s": self.clock_offset_sigma_s,
            "lever_arm_up_m": self.lever_arm_up_m,
            "lever_forward_left_estimate_m": list(self.lever_forward_left_estimate_m),
            "mean_d_enu_m": np.mean(self.d_enu_m, axis=0).tolist() if len(self.t_s) else None,
            "horizontal": self.horizontal.__dict__, "vertical": self.vertical.__dict__,
            "by_quality": {q: {"horizontal": h.__dict__, "vertical": v.__dict__}
                           for q, (h, v) in self.by_quality.items()},
        }


def interpolate_enu(t_ref: np.ndarray, enu_ref: np.ndarray, t_query: np.ndarray, max_gap_s: float,
                    exact_tol_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Reference (M, 3) at (N,) query times → ((N, 3), (N,) index of the nearest reference epoch).

    Linear between the two bracketing epochs when they are at most ``max_gap_s`` apart, or, with
    ``exact_tol_s``, only the reference epoch within that tolerance; NaN rows where neither holds.
    """
    t_ref = np.asarray(t_ref, dtype=np.float64)
    tq = np.asarray(t_query, dtype=np.float64)
    out = np.full((tq.size, 3), np.nan)
    j = np.clip(np.searchsorted(t_ref, tq), 1, max(t_ref.size - 1, 1))
    if t_ref.size < 2:
        return out, np.zeros(tq.size, dtype=int)
    t0, t1 = t_ref[j - 1], t_ref[j]
    nearest = np.where(np.abs(tq - t0) <= np.abs(tq - t1), j - 1, j)
    if exact_tol_s is not None:
        ok = np.abs(t_ref[nearest] - tq) <= exact_tol_s
        out[ok] = enu_ref[nearest[ok]]
        return out, nearest
    ok = (tq >= t0) & (tq <= t1) & (t1 - t0 <= max_gap_s)
    w = np.where(ok, (tq - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)[:, None]
    out[ok] = ((1 - w) * enu_ref[j - 1] + w * enu_ref[j])[ok]
    return out, nearest


@dataclass(frozen=True)
class ClockOffset:
    """Estimated clock offset and the nuisance parameters fitted with it.

    Attributes:
        offset_s: refined ``t_b − t_a``; coarse_s: from the cross-correlation alone.
        bias_enu_m: (3,) mean ``b − a`` at the refined offset (georeferencing bias + lever arm), metres.
        lever_forward_left_m: (2,) horizontal offset of ``b`` from ``a`` along / left of the direction of
            motion (ridge-regularized towards 0 with σ = ``lever_sigma_m``; 0 where the speed never varies).
        sigma_s: 1-σ of ``offset_s`` from the curvature of the cost profiled over the bias and the lever arm
            (scaled by the fit's variance factor; epochs taken as independent, so correlated errors along
            the track make it optimistic). Large where the speed never changes: there a forward antenna
            offset and a clock offset are the same displacement.
    """

    offset_s: float
    coarse_s: float
    bias_enu_m: np.ndarray
    lever_forward_left_m: np.ndarray
    sigma_s: float = float("nan")


def estimate_clock_offset(t_a: np.ndarray, enu_a: np.ndarray, t_b: np.ndarray, enu_b: np.ndarray, *,
                          dt_s: float | None = None, max_gap_s: float = 1.0, min_overlap: float = 0.5,
                          prior_s: float | None = None, max_from_prior_s: float | None = None,
                          lever_sigma_m: float = 0.1, cov_a_m2: np.ndarray | None = None,
                          sigma_b_m: np.ndarray | None = None) -> ClockOffset:
    """Clock offset ``t_b − t_a`` between two position series of the same motion (``a`` e.g. the video
    trajectory, ``b`` the GNSS antenna).

    Coarse: normalized cross-correlation of the horizontal velocities (complex vE + i·vN, differences
    over 0.5 s) on a common grid of step ``dt_s`` (default: the median step of ``a``), over every lag where
    the series overlap by at least ``min_overlap`` of the shorter one. Refinement: bounded 1-D minimization
    over ±max(1 s, 2 steps) (grid, then Brent) of the weighted squared 3D position differences, profiled over
    a constant ENU bias (georeferencing bias, vertical lever arm) and a horizontal lever arm in the direction
    of motion (forward, left), the latter with a ridge prior of σ ``lever_sigma_m``: a forward offset is
    indistinguishable from a clock offset while the speed is constant, so it is only estimated as far as
    speed changes reveal it. With ``prior_s`` and ``max_from_prior_s`` only offsets within that window are
    searched (e.g. the video start time in UTC ± the clock uncertainty).

    Weights: the covariance of each difference is ``cov_a_m2`` (N, 3, 3) (default 0) plus the interpolated
    log's variance (``sigma_b_m`` (M, 3), 1-σ east/north/up per log epoch, scaled by (1−w)² + w² for linear
    interpolation weight w, so that interpolating between noisy epochs does not favour some offsets) plus a
    model-error variance (horizontal, vertical) estimated from the residuals (motion of the antenna relative
    to the tracked point, unknown log noise where ``sigma_b_m`` is NaN). Without either the fit is unweighted.
    Raises InputError when the motion gives no usable correlation.
    """
    t_a, t_b = np.asarray(t_a, dtype=np.float64), np.asarray(t_b, dtype=np.float64)
    enu_a, enu_b = np.asarray(enu_a, dtype=np.float64), np.asarray(enu_b, dtype=np.float64)
    if t_a.size < 5 or t_b.size < 5:
        raise InputError(f"clock offset: need at least 5 epochs in each series, got {t_a.size} and {t_b.size}")
    step = float(dt_s if dt_s is not None else np.median(np.diff(t_a)))
    coarse = _coarse_offset(t_a, enu_a, t_b, enu_b, step, max_gap_s, min_overlap, prior_s, max_from_prior_s)
    heading = _headings(t_a, enu_a)
    cov_a = np.zeros((t_a.size, 3, 3)) if cov_a_m2 is None else np.asarray(cov_a_m2, dtype=np.float64)
    var_b = np.zeros((t_b.size, 3)) if sigma_b_m is None else np.nan_to_num(np.asarray(sigma_b_m, float) ** 2)
    weighted = cov_a_m2 is not None or sigma_b_m is not None
    model_var = np.zeros(3)  # model-error variance (east, north, up), m²

    def fit(delta: float, ridge: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(cost per epoch, [bias E, N, U, lever forward, left], residuals (n, 3) m, their predicted
        variance without the model error (n, 3) m²)."""
        ref, var_ref = _interpolate_with_variance(t_b, enu_b, var_b, t_a + coarse + delta, max_gap_s)
        ok = np.all(np.isfinite(ref), axis=1)
        if ok.sum() < 5:
            return 1e12, np.zeros(5), np.zeros((0, 3)), np.zeros((0, 3))
        d, A = ref[ok] - enu_a[ok], _lever_design(heading[ok])
        predicted = np.diagonal(cov_a[ok], axis1=1, axis2=2) + var_ref[ok]
        if weighted:
            cov = cov_a[ok] + var_ref[ok, :, None] * np.eye(3) + np.diag(model_var)
            white = np.linalg.inv(np.linalg.cholesky(cov + 1e-12 * np.eye(3)))
            Aw, yw = np.einsum("nij,njk->nik", white, A).reshape(-1, 5), np.einsum("nij,nj->ni", white, d).ravel()
        else:
            Aw, yw = A.reshape(-1, 5), d.ravel()
        x = np.linalg.solve(Aw.T @ Aw + np.diag([0.0, 0.0, 0.0, ridge, ridge]), Aw.T @ yw)
        r = yw - Aw @ x
        cost = float((r @ r + ridge * (x[3] ** 2 + x[4] ** 2)) / ok.sum())
        return cost, x, d - np.einsum("nij,j->ni", A, x), predicted

    def search(ridge: float) -> float:
        half = max(REFINE_HALF_WIDTH_S, 2 * step)
        # delta is relative to the coarse offset (Brent's tolerance is relative to |x|, and |t| ~ 1e9 s);
        # a grid first, then Brent around its best node, so that a noisy cost does not trap the search
        grid = np.linspace(-half, half, 41)
        best = float(grid[int(np.argmin([fit(float(g), ridge)[0] for g in grid]))])
        h = grid[1] - grid[0]
        res = minimize_scalar(lambda dl: fit(dl, ridge)[0], bounds=(best - h, best + h), method="bounded",
                              options={"xatol": 1e-4})
        return float(res.x)

    if weighted:
        ridge = 1.0 / lever_sigma_m**2
        delta = search(ridge)
        for _ in range(MODEL_ERROR_ITERATIONS):
            _, _, residual, predicted = fit(delta, ridge)
            model_var = _model_error_variance(residual, predicted)
            delta = search(ridge)
    else:
        noise_var = fit(0.0, 1e12)[0] / 3.0  # per-coordinate residual variance with the lever arm held at 0
        ridge = max(noise_var, 1e-12) / lever_sigma_m**2
        delta = search(ridge)
    cost, x, residual, used = fit(delta, ridge)
    h = 0.5 * float(np.median(np.diff(t_b)))
    chi2 = [fit(delta + k * h, ridge) for k in (-1, 1)]
    curvature = (sum(c * u.shape[0] for c, _, _, u in chi2) - 2 * cost * used.shape[0]) / h**2
    variance_factor = cost * used.shape[0] / max(3 * used.shape[0] - 5, 1)
    sigma = float(np.sqrt(2 * variance_factor * _correlation_inflation(residual) / curvature)) \
        if curvature > 0 else float("inf")
    return ClockOffset(offset_s=coarse + delta, coarse_s=coarse, bias_enu_m=x[:3], lever_forward_left_m=x[3:],
                       sigma_s=sigma)


def compare_trajectory(traj: Trajectory, log: GnssLog, frame: LocalFrame, *, clock_offset_s: float | None = None,
                       lever_arm_up_m: float | None = None, max_gap_s: float = 1.0, prior_offset_s: float | None = None,
                       max_clock_offset_s: float | None = None) -> Comparison:
    """Compare a local-ENU trajectory (video clock) with a GNSS log (its own clock).

    ``clock_offset_s`` None → estimated (:func:`estimate_clock_offset`, weighted by the trajectory's
    covariances and the log's reported σ where it has them); ``lever_arm_up_m`` None → the
    median vertical difference (antenna above the tracked point). ``prior_offset_s`` ± ``max_clock_offset_s``
    bounds the search (e.g. the UTC time of video t = 0 and the ``[gnss] max_clock_offset_s`` setting).
    Raises InputError without overlap.
    """
    if traj.frame_label != "local-enu":
        raise InputError(f"trajectory {traj.track_id} is in frame {traj.frame_label!r}; georeference it first")
    if len(log) < 2:
        raise InputError(f"{log.source}: fewer than 2 GNSS epochs")
    enu_log = frame.enu_from_geodetic(_finite_heights(log))
    coarse, lever_h, sigma = float("nan"), (float("nan"), float("nan")), float("nan")
    if clock_offset_s is None:
        est = estimate_clock_offset(traj.t_s, traj.xyz_m, log.t_s, enu_log, max_gap_s=max_gap_s,
                                    prior_s=prior_offset_s, max_from_prior_s=max_clock_offset_s,
                                    cov_a_m2=traj.cov_m2, sigma_b_m=log.sigma_enu_m)
        clock_offset_s, coarse = est.offset_s, est.coarse_s
        lever_h = (float(est.lever_forward_left_m[0]), float(est.lever_forward_left_m[1]))
        sigma = est.sigma_s
    ref, nearest = interpolate_enu(log.t_s, enu_log, traj.t_s + clock_offset_s, max_gap_s)
    out = _finish(traj.t_s, traj.xyz_m, ref, log.quality[nearest], clock_offset_s, coarse, lever_arm_up_m)
    return replace(out, lever_forward_left_estimate_m=lever_h, clock_offset_sigma_s=sigma)


def compare_logs(test: GnssLog, reference: GnssLog, frame: LocalFrame | None = None, *, interpolate: bool = False,
                 exact_tol_s: float = 1e-3, max_gap_s: float = 1.0, clock_offset_s: float = 0.0,
                 lever_arm_up_m: float = 0.0) -> Comparison:
    """Compare a GNSS log with a reference log; ``t_reference = t_tested + clock_offset_s``.

    The time scales must agree unless a clock offset is given.
    Epochs are matched exactly (within ``exact_tol_s``), or with ``interpolate`` the reference is
    interpolated linearly across gaps ≤ ``max_gap_s``. ENU about ``frame`` (default: the first reference
    epoch). Statistics are given overall and per fix quality of the tested log.
    """
    if test.time_scale != reference.time_scale and clock_offset_s == 0.0:
        raise InputError(f"{test.source} is in {test.time_scale} but {reference.source} in {reference.time_scale}; "
                         "give the clock offset (t_reference - t_tested, e.g. 18 s for GPST - UTC since 2017)")
    ref_llh = _finite_heights(reference)
    frame = frame or LocalFrame(lat_deg=ref_llh[0, 1], lon_deg=ref_llh[0, 0], h_ell_m=ref_llh[0, 2])
    enu_ref = frame.enu_from_geodetic(ref_llh)
    enu_test = frame.enu_from_geodetic(_finite_heights(test))
    ref, _ = interpolate_enu(reference.t_s, enu_ref, test.t_s + clock_offset_s, max_gap_s,
                             None if interpolate else exact_tol_s)
    return _finish(test.t_s, enu_test, ref, test.quality, clock_offset_s, float("nan"), lever_arm_up_m)


def _finish(t, enu_test, ref, quality, offset, coarse, lever) -> Comparison:
    ok = np.all(np.isfinite(ref), axis=1)
    if not ok.any():
        raise InputError("no tested epoch has a reference epoch at the same time (check the clocks and time scales)")
    d = enu_test[ok] - ref[ok]
    if lever is None:
        lever = -float(np.median(d[:, 2]))
    d = d + np.array([0.0, 0.0, lever])
    q = np.asarray(quality)[ok]
    h = np.hypot(d[:, 0], d[:, 1])
    by_q = {str(k): (ErrorStats.of(h[q == k]), ErrorStats.of(d[q == k, 2], signed=True)) for k in np.unique(q)}
    return Comparison(t_s=np.asarray(t)[ok], d_enu_m=d, quality=q, horizontal=ErrorStats.of(h),
                      vertical=ErrorStats.of(d[:, 2], signed=True), by_quality=by_q, clock_offset_s=float(offset),
                      clock_offset_coarse_s=float(coarse), lever_arm_up_m=float(lever), n_unmatched=int((~ok).sum()))


def _finite_heights(log: GnssLog) -> np.ndarray:
    if np.isnan(log.lonlath[:, 2]).any():
        k = int(np.argmax(np.isnan(log.lonlath[:, 2])))
        raise InputError(f"{log.source}, line {int(log.line[k])}: no ellipsoidal height (geoid separation missing)")
    return log.lonlath


def _headings(t: np.ndarray, enu: np.ndarray) -> np.ndarray:
    """(N, 2) unit direction of horizontal motion (velocity over ~VELOCITY_BASELINE_S); 0 where slower than
    MIN_HEADING_SPEED_MPS (no direction while standing)."""
    v = np.zeros((t.size, 2))
    k = max(1, int(round(VELOCITY_BASELINE_S / (2 * float(np.median(np.diff(t)))))))
    if t.size > 2 * k:
        v[k:-k] = (enu[2 * k:, :2] - enu[:-2 * k, :2]) / (t[2 * k:] - t[:-2 * k])[:, None]
    speed = np.linalg.norm(v, axis=1)
    moving = speed >= MIN_HEADING_SPEED_MPS
    out = np.zeros_like(v)
    out[moving] = v[moving] / speed[moving, None]
    return out


def _velocity_signal(t: np.ndarray, enu: np.ndarray, step: float, max_gap_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal velocity as a complex series on a grid from t[0] with ``step``, and its validity mask."""
    grid = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step)) + 1)
    pos, _ = interpolate_enu(t, np.asarray(enu, dtype=np.float64), grid, max_gap_s)
    k = max(1, int(round(VELOCITY_BASELINE_S / (2 * step))))  # central difference over ~VELOCITY_BASELINE_S
    vel = np.full((grid.size, 2), np.nan)
    if grid.size > 2 * k:
        vel[k:-k] = (pos[2 * k:, :2] - pos[:-2 * k, :2]) / (2 * k * step)
    valid = np.all(np.isfinite(vel), axis=1)
    z = vel[:, 0] + 1j * vel[:, 1]
    z[~valid] = 0.0
    return z, valid


def _coarse_offset(t_a, enu_a, t_b, enu_b, step, max_gap_s, min_overlap, prior_s, max_from_prior_s) -> float:
    """``t_b − t_a`` at the peak of the normalized cross-correlation of the horizontal velocities (s)."""
    za, ma = _velocity_signal(t_a, enu_a, step, max_gap_s)
    zb, mb = _velocity_signal(t_b, enu_b, step, max_gap_s)
    num = correlate(zb, za, mode="full", method="fft").real
    en_a = correlate(mb.astype(float), np.abs(za) ** 2, mode="full", method="fft").real
    en_b = correlate(np.abs(zb) ** 2, ma.astype(float), mode="full", method="fft").real
    overlap = correlate(mb.astype(float), ma.astype(float), mode="full", method="fft").real
    offsets = t_b[0] - t_a[0] + (np.arange(num.size) - (za.size - 1)) * step
    window = np.ones(num.size, dtype=bool)
    if prior_s is not None and max_from_prior_s is not None:
        window = np.abs(offsets - prior_s) <= max_from_prior_s
    score = np.where(window & (overlap >= min_overlap * min(ma.sum(), mb.sum())) & (en_a > 0) & (en_b > 0),
                     num / np.sqrt(np.maximum(en_a * en_b, 1e-300)), -np.inf)
    if not np.isfinite(score).any() or np.max(score) <= 0.1:
        raise InputError("clock offset: the motion does not correlate between log and trajectory "
                         "(no overlap in time, or too little movement); give the offset explicitly")
    return float(offsets[int(np.argmax(score))])


def _interpolate_with_variance(t_ref: np.ndarray, enu_ref: np.ndarray, var_ref: np.ndarray, t_query: np.ndarray,
                               max_gap_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of (M, 3) positions and of their independent (M, 3) variances at (N,) times:
    ((N, 3) positions, NaN outside or across gaps > ``max_gap_s``; (N, 3) variances (1−w)²·σ²₀ + w²·σ²₁)."""
    ref, _ = interpolate_enu(t_ref, enu_ref, t_query, max_gap_s)
    j = np.clip(np.searchsorted(t_ref, t_query), 1, max(t_ref.size - 1, 1))
    span = t_ref[j] - t_ref[j - 1]
    w = np.clip((t_query - t_ref[j - 1]) / np.where(span > 0, span, 1.0), 0.0, 1.0)[:, None]
    return ref, (1 - w) ** 2 * var_ref[j - 1] + w**2 * var_ref[j]


def _lever_design(heading: np.ndarray) -> np.ndarray:
    """(N, 3, 5) design of a difference: bias east, north, up and a lever arm forward / left of the (N, 2)
    unit direction of motion."""
    A = np.zeros((heading.shape[0], 3, 5))
    A[:, 0, 0] = A[:, 1, 1] = A[:, 2, 2] = 1.0
    A[:, 0, 3], A[:, 1, 3] = heading[:, 0], heading[:, 1]
    A[:, 0, 4], A[:, 1, 4] = -heading[:, 1], heading[:, 0]
    return A


def _model_error_variance(residual_m: np.ndarray, predicted_m2: np.ndarray) -> np.ndarray:
    """(3,) variance (east, north, up), m², that the (n, 3) residuals show beyond their predicted (n, 3)
    variance: a moment estimate, one value shared by east and north, clipped at 0."""
    excess = np.mean(residual_m**2 - predicted_m2, axis=0)
    horizontal = max(0.5 * float(excess[0] + excess[1]), 0.0)
    return np.array([horizontal, horizontal, max(float(excess[2]), 0.0)])


def _correlation_inflation(residual_m: np.ndarray) -> float:
    """Variance inflation 1 + 2·Σ ρ_k of an estimate from (n, 3) residuals in time order that are correlated
    along the track (smoothed trajectories, systematic motion of the antenna relative to the tracked point):
    the mean autocorrelation of the three components, summed over lags until it first drops to ≤ 0."""
    r = residual_m - residual_m.mean(axis=0)
    denom = np.sum(r * r, axis=0)
    if r.shape[0] < 3 or np.any(denom <= 0):
        return 1.0
    total = 0.0
    for lag in range(1, r.shape[0] // 2):
        rho = float(np.mean(np.sum(r[lag:] * r[:-lag], axis=0) / denom))
        if rho <= 0:
            break
        total += rho
    return 1.0 + 2.0 * total
