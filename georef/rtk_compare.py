"""Compare positions with a GNSS (RTK) log: clock offset, lever arm, interpolation, error statistics.

Two uses: a video trajectory (local ENU, video clock) against a GNSS log (``compare_trajectory``), and
one GNSS log against a reference log on the same clock (``compare_logs``). Differences are *tested minus
reference*, in the local ENU frame. Clock convention: ``t_log = t_video + clock_offset_s``. Lever arm
convention: the antenna is ``lever_arm_up_m`` above the tracked point and, where given, a known horizontal
offset along/left of the motion from it (both applied to the differences); the horizontal offset fitted with
the clock offset is reported only. The clock offset, when not given, is estimated jointly with the track
that carries the antenna (:mod:`georef.gnss.clock`); when the data cannot decide it, :class:`ClockUndetermined`
says why (never a wrong number).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from georef.gnss.clock import ClockEstimate, estimate_clock, headings, lever_design, log_sigma_enu
from georef.gnss.log import GnssLog
from georef.local_frame import LocalFrame
from photogrammetry._validate import as_float_array
from photogrammetry.errors import InputError
from photogrammetry.points import Trajectory


class ClockUndetermined(InputError):
    """The clock offset cannot be estimated from these data (``estimate`` says why); give it instead."""

    def __init__(self, message: str, estimate: ClockEstimate):
        super().__init__(message)
        self.estimate = estimate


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
        clock_offset_s: ``t_log − t_tested`` used; ``clock_offset_coarse_s``: the best offset of the search (NaN
            if given).
        lever_arm_up_m: vertical lever arm used (antenna above the tracked point).
        n_unmatched: tested epochs with no reference within the allowed gap.
        lever_forward_left_estimate_m: horizontal antenna offset along/left of the motion fitted with the
            clock offset (information only, not applied to ``d_enu_m``; NaN when the offset was given).
        clock_offset_sigma_s: 1-σ of the estimated clock offset (NaN when given).
        clock_offset_source: ``estimated`` or ``given``; track_id: the compared track (-1 for logs);
        clock: the estimate's details (candidates, variance factor, inflation) for the report.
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
    clock_offset_source: str = "given"
    track_id: int = -1
    clock: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """JSON-ready summary (statistics as dicts)."""
        return {
            "status": "compared", "clock_offset_source": self.clock_offset_source, "track_id": self.track_id,
            "clock": self.clock, "n": self.horizontal.n, "n_unmatched": self.n_unmatched,
            "clock_offset_s": self.clock_offset_s,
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


def clock_summary(est: ClockEstimate) -> dict:
    """JSON-ready details of a clock estimate (also of an undetermined one)."""
    return {"status": est.status, "reason": est.reason, "track_id": est.track_id, "offset_s": est.offset_s,
            "sigma_s": est.sigma_s, "best_offset_s": est.best_s, "model_sigma_m": est.model_sigma_m,
            "correlation_inflation": est.inflation, "matched_epochs": est.matched, "log_epochs": est.n_log,
            "bias_enu_m": [float(x) for x in est.bias_enu_m],
            "candidates": [c.as_dict() for c in est.candidates]}


def estimate_trajectory_clock(trajectories: Trajectory | list[Trajectory], log: GnssLog, frame: LocalFrame, *,
                              prior_offset_s: float | None = None, max_clock_offset_s: float | None = None,
                              lever_forward_left_m: tuple[float, float] = (0.0, 0.0), lever_sigma_m: float = 0.1,
                              bias_sigma_m: float | None = None, accel_sigma_mps2: float = 0.5,
                              max_gap_s: float = 1.0) -> ClockEstimate:
    """The clock offset ``t_log − t_video`` and the track carrying the antenna among ``trajectories``
    (:func:`georef.gnss.clock.estimate_clock`; its ``status`` may be ``undetermined``)."""
    trajs = [trajectories] if isinstance(trajectories, Trajectory) else list(trajectories)
    enu = _log_enu(trajs, log, frame)
    return estimate_clock(trajs, log.t_s, enu, log_sigma_enu(log.quality, log.sigma_enu_m, log.t_s, enu),
                          prior_s=prior_offset_s,
                          max_from_prior_s=max_clock_offset_s, lever_prior_m=lever_forward_left_m,
                          lever_sigma_m=lever_sigma_m, bias_sigma_m=bias_sigma_m, accel_sigma_mps2=accel_sigma_mps2,
                          segment_gap_s=max_gap_s)


def _log_enu(trajs: list[Trajectory], log: GnssLog, frame: LocalFrame) -> np.ndarray:
    """The log in the trajectories' local ENU frame; InputError unless every trajectory is in local ENU and the
    log has two epochs."""
    for t in trajs:
        if t.frame_label != "local-enu":
            raise InputError(f"trajectory {t.track_id} is in frame {t.frame_label!r}; georeference it first")
    if len(log) < 2:
        raise InputError(f"{log.source}: fewer than 2 GNSS epochs")
    return frame.enu_from_geodetic(_finite_heights(log))


def compare_trajectory(traj: Trajectory | list[Trajectory], log: GnssLog, frame: LocalFrame, *,
                       clock_offset_s: float | None = None, lever_arm_up_m: float | None = None,
                       max_gap_s: float = 1.0, prior_offset_s: float | None = None,
                       max_clock_offset_s: float | None = None, lever_forward_left_m: tuple[float, float] = (0.0, 0.0),
                       lever_sigma_m: float = 0.1, bias_sigma_m: float | None = None,
                       accel_sigma_mps2: float = 0.5) -> Comparison:
    """Compare a local-ENU trajectory (video clock) — or the one of several that carries the antenna — with a
    GNSS log (its own clock).

    ``clock_offset_s`` None → estimated jointly with the track (:func:`estimate_trajectory_clock`; raises
    :class:`ClockUndetermined` when the data cannot decide); given → used as is, with the given trajectory (the
    longest of a list). ``lever_arm_up_m`` None → the median vertical difference (antenna above the tracked
    point). ``prior_offset_s`` ± ``max_clock_offset_s`` bounds the search (e.g. the UTC time of video t = 0 and
    ``[gnss] max_clock_offset_s``). ``lever_forward_left_m`` ± ``lever_sigma_m``: what is known of the
    antenna's horizontal offset from the tracked point, along / left of the direction of motion (removed from
    the differences); ``bias_sigma_m``: how well the horizontal positions agree apart from it (None: unknown).
    Raises InputError without overlap.
    """
    trajs = [traj] if isinstance(traj, Trajectory) else list(traj)
    if not trajs:
        raise InputError(f"{log.source}: no trajectory to compare with")
    enu_log = _log_enu(trajs, log, frame)
    coarse, lever_h, sigma, source, details = float("nan"), (float("nan"), float("nan")), float("nan"), "given", {}
    chosen = max(trajs, key=len)
    if clock_offset_s is None:
        est = estimate_trajectory_clock(trajs, log, frame, prior_offset_s=prior_offset_s,
                                        max_clock_offset_s=max_clock_offset_s,
                                        lever_forward_left_m=lever_forward_left_m, lever_sigma_m=lever_sigma_m,
                                        bias_sigma_m=bias_sigma_m, accel_sigma_mps2=accel_sigma_mps2,
                                        max_gap_s=max_gap_s)
        if not est.determined:
            raise ClockUndetermined(f"{log.source}: clock offset undetermined: {est.reason}; give it as [gnss] "
                                    "clock_offset_s (rtk-compare: --clock-offset)", est)
        chosen = next(t for t in trajs if t.track_id == est.track_id)
        clock_offset_s, coarse, sigma, source = est.offset_s, est.best_s, est.sigma_s, "estimated"
        lever_h = (float(est.lever_forward_left_m[0]), float(est.lever_forward_left_m[1]))
        details = clock_summary(est)
    ref, nearest = interpolate_enu(log.t_s, enu_log, chosen.t_s + clock_offset_s, max_gap_s)
    ref = ref - np.einsum("nij,j->ni", lever_design(headings(chosen.t_s, chosen.xyz_m))[:, :, 3:],
                          as_float_array(lever_forward_left_m, "lever_forward_left_m", (2,)))
    out = _finish(chosen.t_s, chosen.xyz_m, ref, log.quality[nearest], clock_offset_s, coarse, lever_arm_up_m)
    return replace(out, lever_forward_left_estimate_m=lever_h, clock_offset_sigma_s=sigma,
                   clock_offset_source=source, track_id=int(chosen.track_id), clock=details)


def compare_logs(test: GnssLog, reference: GnssLog, frame: LocalFrame | None = None, *, interpolate: bool = False,
                 exact_tol_s: float = 1e-3, max_gap_s: float = 1.0, clock_offset_s: float | None = None,
                 lever_arm_up_m: float = 0.0) -> Comparison:
    """Compare a GNSS log with a reference log; ``t_reference = t_tested + clock_offset_s``.

    The time scales must agree unless a clock offset is given (None: 0 on one time scale; an explicit 0 is
    taken as said, also across time scales).
    Epochs are matched exactly (within ``exact_tol_s``), or with ``interpolate`` the reference is
    interpolated linearly across gaps ≤ ``max_gap_s``. ENU about ``frame`` (default: the first reference
    epoch). Statistics are given overall and per fix quality of the tested log.
    """
    if test.time_scale != reference.time_scale and clock_offset_s is None:
        raise InputError(f"{test.source} is in {test.time_scale} but {reference.source} in {reference.time_scale}; "
                         "give the clock offset (t_reference - t_tested, e.g. 18 s for GPST - UTC since 2017)")
    clock_offset_s = 0.0 if clock_offset_s is None else float(clock_offset_s)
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
