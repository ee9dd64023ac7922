"""Compare positions with a GNSS (RTK) log: clock offset, lever arm, interpolation, error statistics.

Two uses: a video trajectory (local ENU, video clock) against a GNSS log (``compare_trajectory``), and
one GNSS log against a reference log on the same clock (``compare_logs``). Differences are *tested minus
reference*, in the local ENU frame. Clock convention: ``t_log = t_video + clock_offset_s``. Lever arm
convention: the antenna is ``lever_arm_up_m`` above the tracked point and, where given, a known horizontal
offset along/left of the motion from it (both applied to the differences); the horizontal offset fitted with
the clock offset is reported only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import correlate

from georef.gnss.log import GnssLog
from georef.local_frame import LocalFrame
from photogrammetry._validate import as_float_array
from photogrammetry.errors import InputError
from photogrammetry.points import Trajectory

VELOCITY_BASELINE_S = 0.5  # velocities for the cross-correlation: differences over this span (noise ∝ 1/span)
MIN_HEADING_SPEED_MPS = 0.2  # slower than this the direction of motion (for the horizontal lever arm) is unknown
REFINE_HALF_WIDTH_S = 1.0  # the refinement searches the coarse offset ± max(this, 2 grid steps)
MAX_RECENTRES = 5  # ... moving that window up to this many times while its best node is in its outer part
RECENTRE_FRACTION = 0.75  # the outer part: beyond this fraction of the half-width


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
            motion (ridge-regularized towards ``lever_prior_m`` with σ = ``lever_sigma_m``; the prior where the
            speed never varies).
        sigma_s: 1-σ of ``offset_s``: the half-width of the offsets whose χ², profiled over the bias and
            the lever arm, stays within one (variance factor × correlation inflation) of the minimum, and
            at least the σ from the curvature at the minimum. Large where the speed never changes: there a
            forward antenna offset and a clock offset are the same displacement.
    """

    offset_s: float
    coarse_s: float
    bias_enu_m: np.ndarray
    lever_forward_left_m: np.ndarray
    sigma_s: float = float("nan")


def estimate_clock_offset(t_a: np.ndarray, enu_a: np.ndarray, t_b: np.ndarray, enu_b: np.ndarray, *,
                          dt_s: float | None = None, max_gap_s: float = 1.0, min_overlap: float = 0.5,
                          prior_s: float | None = None, max_from_prior_s: float | None = None,
                          lever_sigma_m: float = 0.1, lever_prior_m: tuple[float, float] = (0.0, 0.0)) -> ClockOffset:
    """Clock offset ``t_b − t_a`` between two position series of the same motion (``a`` e.g. the video
    trajectory, ``b`` the GNSS antenna).

    Coarse: normalized cross-correlation of the horizontal velocities (complex vE + i·vN, differences
    over 0.5 s) on a common grid of step ``dt_s`` (default: the median step of ``a``), over every lag where
    the series overlap by at least ``min_overlap`` of the shorter one. Refinement: bounded 1-D minimization
    over ±max(1 s, 2 steps) (grid, then Brent) of the squared 3D position differences, profiled over a
    constant ENU bias (georeferencing bias, vertical lever arm) and a horizontal lever arm in the direction
    of motion (forward, left; the direction from ``a``'s own velocity, never across its gaps), the latter
    with a prior ``lever_prior_m`` ± ``lever_sigma_m`` (e.g. a backpack antenna 0.15 m behind the tracked
    point: (−0.15, 0) ± 0.02): a forward offset is indistinguishable from a clock offset while the speed is
    constant, so the data estimate it only as far as speed changes reveal it. With ``prior_s`` and
    ``max_from_prior_s`` only offsets within that window are searched (e.g. the video start time in UTC ±
    the clock uncertainty). Raises InputError when the motion gives no usable correlation.
    """
    t_a, t_b = np.asarray(t_a, dtype=np.float64), np.asarray(t_b, dtype=np.float64)
    enu_a, enu_b = np.asarray(enu_a, dtype=np.float64), np.asarray(enu_b, dtype=np.float64)
    if t_a.size < 5 or t_b.size < 5:
        raise InputError(f"clock offset: need at least 5 epochs in each series, got {t_a.size} and {t_b.size}")
    step = float(dt_s if dt_s is not None else np.median(np.diff(t_a)))
    coarse = _coarse_offset(t_a, enu_a, t_b, enu_b, step, max_gap_s, min_overlap, prior_s, max_from_prior_s)
    heading = _headings(t_a, enu_a)
    prior = np.array([0.0, 0.0, 0.0, *as_float_array(lever_prior_m, "lever_prior_m", (2,))])

    def fit(delta: float, ridge: float) -> tuple[np.ndarray, np.ndarray, float]:
        """([bias E, N, U, lever forward, left], residuals (n, 3) m, χ² of the residuals and the prior m²)."""
        ref, _ = interpolate_enu(t_b, enu_b, t_a + coarse + delta, max_gap_s)
        ok = np.all(np.isfinite(ref), axis=1)
        if ok.sum() < 5:
            return np.zeros(5), np.zeros((0, 3)), 1e12
        d, A = ref[ok] - enu_a[ok], _lever_design(heading[ok])
        A2 = A.reshape(-1, 5)
        x = np.linalg.solve(A2.T @ A2 + np.diag([0.0, 0.0, 0.0, ridge, ridge]), A2.T @ d.ravel() + ridge * prior)
        r = d - np.einsum("nij,j->ni", A, x)
        return x, r, float(np.sum(r * r) + ridge * np.sum((x - prior)[3:] ** 2))

    def cost(delta: float, ridge: float) -> float:
        _, r, chi2 = fit(delta, ridge)
        return chi2 / max(r.shape[0], 1)

    half = max(REFINE_HALF_WIDTH_S, 2 * step)

    def search(ridge: float) -> float:
        # delta is relative to the coarse offset (Brent's tolerance is relative to |x|, and |t| ~ 1e9 s);
        # a grid first, then Brent around its best node, so that a noisy cost does not trap the search; a
        # best node in the outer quarter of the grid (the cross-correlation peak may be off by more than the
        # window) moves the grid there, within the prior window when one is given
        centre = 0.0
        for _ in range(MAX_RECENTRES + 1):
            grid = centre + np.linspace(-half, half, 41)
            if prior_s is not None and max_from_prior_s is not None:
                grid = grid[np.abs(coarse + grid - prior_s) <= max_from_prior_s]
            k = int(np.argmin([cost(float(g), ridge) for g in grid]))
            if abs(grid[k] - centre) <= RECENTRE_FRACTION * half or grid[k] == centre:
                break
            centre = float(grid[k])
        h = 2 * half / 40
        return float(minimize_scalar(lambda dl: cost(dl, ridge), bounds=(grid[k] - h, grid[k] + h),
                                     method="bounded", options={"xatol": 1e-4}).x)

    # the prior's weight against the data: the per-coordinate residual variance at the best offset with the
    # lever arm held at the prior (the clock then absorbs what a lever arm would explain), inflated for the
    # residuals' correlation along the track (the data hold fewer independent epochs than rows)
    _, r0, chi2_0 = fit(search(1e12), 1e12)
    unit0 = chi2_0 / max(3 * r0.shape[0], 1) * _correlation_inflation(r0)
    ridge = max(unit0, 1e-12) / lever_sigma_m**2
    delta = search(ridge)
    x, residual, chi2 = fit(delta, ridge)
    unit = chi2 / max(3 * residual.shape[0] - 5, 1) * _correlation_inflation(residual)
    sigma = _profile_sigma(lambda dl: fit(dl, ridge)[2], delta, unit, half, 0.5 * float(np.median(np.diff(t_b))))
    return ClockOffset(offset_s=coarse + delta, coarse_s=coarse, bias_enu_m=x[:3], lever_forward_left_m=x[3:],
                       sigma_s=sigma)


def compare_trajectory(traj: Trajectory, log: GnssLog, frame: LocalFrame, *, clock_offset_s: float | None = None,
                       lever_arm_up_m: float | None = None, max_gap_s: float = 1.0, prior_offset_s: float | None = None,
                       max_clock_offset_s: float | None = None, lever_forward_left_m: tuple[float, float] = (0.0, 0.0),
                       lever_sigma_m: float = 0.1) -> Comparison:
    """Compare a local-ENU trajectory (video clock) with a GNSS log (its own clock).

    ``clock_offset_s`` None → estimated (:func:`estimate_clock_offset`); ``lever_arm_up_m`` None → the
    median vertical difference (antenna above the tracked point). ``prior_offset_s`` ± ``max_clock_offset_s``
    bounds the search (e.g. the UTC time of video t = 0 and the ``[gnss] max_clock_offset_s`` setting).
    ``lever_forward_left_m`` ± ``lever_sigma_m``: what is known of the antenna's horizontal offset from the
    tracked point, along / left of the direction of motion (the clock estimate needs it where the speed is
    constant; the differences are taken to the tracked point, i.e. with it removed). Raises InputError without
    overlap.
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
                                    lever_prior_m=lever_forward_left_m, lever_sigma_m=lever_sigma_m)
        clock_offset_s, coarse = est.offset_s, est.coarse_s
        lever_h = (float(est.lever_forward_left_m[0]), float(est.lever_forward_left_m[1]))
        sigma = est.sigma_s
    ref, nearest = interpolate_enu(log.t_s, enu_log, traj.t_s + clock_offset_s, max_gap_s)
    ref = ref - np.einsum("nij,j->ni", _lever_design(_headings(traj.t_s, traj.xyz_m))[:, :, 3:],
                          as_float_array(lever_forward_left_m, "lever_forward_left_m", (2,)))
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
    """(N, 2) unit direction of horizontal motion (velocity over ~VELOCITY_BASELINE_S, one-sided next to a
    gap of the series or its ends, never across a gap of more than 3 median steps); 0 where slower than
    MIN_HEADING_SPEED_MPS (no direction while standing) or where no neighbour is in reach."""
    half = VELOCITY_BASELINE_S / 2
    gap = 3.0 * float(np.median(np.diff(t)))
    xy = enu[:, :2]
    ahead, behind = (interpolate_enu(t, enu, t + dt, gap)[0][:, :2] for dt in (half, -half))
    has_a, has_b = np.isfinite(ahead[:, 0]), np.isfinite(behind[:, 0])
    v = np.zeros((t.size, 2))
    both = has_a & has_b
    v[both] = (ahead[both] - behind[both]) / (2 * half)
    only_a, only_b = has_a & ~has_b, has_b & ~has_a
    v[only_a] = (ahead[only_a] - xy[only_a]) / half
    v[only_b] = (xy[only_b] - behind[only_b]) / half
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


def _lever_design(heading: np.ndarray) -> np.ndarray:
    """(N, 3, 5) design of a difference: bias east, north, up and a lever arm forward / left of the (N, 2)
    unit direction of motion."""
    A = np.zeros((heading.shape[0], 3, 5))
    A[:, 0, 0] = A[:, 1, 1] = A[:, 2, 2] = 1.0
    A[:, 0, 3], A[:, 1, 3] = heading[:, 0], heading[:, 1]
    A[:, 0, 4], A[:, 1, 4] = -heading[:, 1], heading[:, 0]
    return A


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


def _profile_sigma(chi2_at, best: float, unit_chi2: float, half_width_s: float, step_s: float) -> float:
    """1-σ of a 1-D estimate ``best`` from its profiled χ² (callable of the parameter): the largest distance
    from ``best`` at which χ² on a grid of ``step_s`` over ±``half_width_s`` is within ``unit_chi2`` of the
    minimum, or the σ from the curvature at ``best`` where that is larger (inf where the profile is flat)."""
    chi2_min = chi2_at(best)
    curvature = (chi2_at(best - step_s) + chi2_at(best + step_s) - 2 * chi2_min) / step_s**2
    local = float(np.sqrt(2 * unit_chi2 / curvature)) if curvature > 0 else float("inf")
    grid = best + np.arange(-half_width_s, half_width_s + step_s / 2, step_s)
    inside = [abs(g - best) for g in grid if chi2_at(float(g)) <= chi2_min + unit_chi2]
    return float(max(local, max(inside, default=0.0)))
