"""A person's head-centre height above the ground, measured from one camera's rows of its track.

Single-view metrology over a known plane: the ray through the box's bottom centre meets the ground plane of the
control points ``u = a e + b n + c`` (local ENU, m) at the sole; the point under the body lies ``FEET_LEAD_M``
further from the camera (the lowest image point of a walker is the front of the nearer shoe) and the head leads
it by ``LEAN_M`` in the direction of travel (``walking_direction``, from the rows' ground points). The ray through
the top of the head (the tracker's head top pixel where it measured one, else the box's top centre) is followed
to that horizontal position, and its height above the ground there is the top of the head. The head is a sphere
of radius r (``head.HEAD_RADIUS_M``): the top ray is tangent to it, so where it passes above the sphere's centre
it lies ``r / cos θ`` above it (θ the ray's depression); the head centre, the trajectory's point
(``photogrammetry.observe.head``), is that much lower.

Rows that test nothing: a box within ``border_px`` of the image border (clipped: its top or bottom is not the
person's), a row whose feet ray does not meet the ground in front of the camera; rows whose height lies outside
``head.HEAD_CENTRE_BAND_M`` are not a whole standing person and are left out (``MIN_WHOLE_FRACTION``).

Location and spread. The height of one person is one number; the rows differ by the gait (the lower foot, the
head's bob), the silhouette's edges and occasional gross errors (a merged shadow, a raised arm). The location is
the median of the rows; the spread s is 1.4826 MAD (the σ of a normal sample, robust to a minority of gross rows).
Neighbouring frames are not independent draws: ``effective_rows`` says how many independent rows they are worth
(n_eff, from their autocorrelation at lags 1 and 2), and the median's σ is ``√(π/2) s / √(n_eff − 1)`` (the
median's asymptotic efficiency under a normal law; ``n_eff − 1`` because the spread is about the rows' own
centre). Measured on synthetic rows with AR(1) box noise (ρ 0.8) and on i.i.d. noise: the stated σ within
±20 % of the error's (tests/photogrammetry/test_track_height.py).

Systematic floor, one error for the whole track that no number of rows averages down: the head radius
(``HEAD_RADIUS_SIGMA_M`` enters as ``σ_r / cos θ``) and what the feet corrections leave (``FEET_OFFSET_SIGMA_M``
of ground distance, ``tan θ`` times that of height); θ is the median depression of the rows' top rays.

Returns None (nothing measured: the track keeps the population's prior) with fewer than ``MIN_ROWS`` rows in the
band, when fewer than ``MIN_WHOLE_FRACTION`` of the testable rows are in it, or when the height disagrees with the
adult population (``POPULATION_K``). ``TrackHeight.prior_m`` is the prior for the adjustment: the measurement
combined with the population's.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from photogrammetry.adjustment.coverage import DEFAULT_HEIGHTS_M
from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.observe.head import HEAD_CENTRE_BAND_M, HEAD_RADIUS_M, HEAD_RADIUS_SIGMA_M
from photogrammetry.observe.jumps import ground_points
from photogrammetry.observe.lone_tracks import clipped_boxes, ray_above

FEET_LEAD_M = 0.12
"""How much nearer the camera (m, along the ground) the sole that bounds the box lies than the point under the
ankles' midpoint: the lowest image point of a walker is the front edge of the nearer shoe. Calibrated on the
ensemble's train split (median over the one-camera tracks of six members: 0.11-0.12 m)."""
LEAN_M = 0.18
"""How far (m) a walker's head leads the midpoint of the ankles in the direction of travel (the trunk leans into
the walk). Calibrated on the train split: 0.15-0.20 m on every walking track."""
WALK_WINDOW_ROWS = 5
"""Rows before and after a row whose median ground positions give its direction of travel: a median of five
rows is robust to two glitches."""
STANDING_M = 0.2
"""A displacement (m) between those two medians under this is standing (no lean): about a shoe length, above
the ground position's noise of a few centimetres."""
MIN_WHOLE_FRACTION = 0.5
"""Share of the testable rows that must lie in ``head.HEAD_CENTRE_BAND_M``: a row outside it is not a whole
standing person (the lower body lost by the segmentation or hidden, a blob merged with a shadow); when most rows
are such, the track's boxes do not measure the person at all."""
MIN_ROWS = 5
"""Fewest rows in the band for a height: below five the median and MAD of the rows say nothing of their spread."""
FEET_OFFSET_SIGMA_M = 0.06
"""σ (m, along the ground) of what ``FEET_LEAD_M`` and ``LEAN_M`` leave between the corrected feet point and the
point under the head centre, constant for a track (shoe size, gait, posture). Calibrated on the train split: with
it the 28 tracks of six members that get a height have z = error / σ of RMS 1.06 (0.85 without the one whose
silhouettes the tracker cut short in most rows: 0.41 m low)."""
POPULATION_K = 2.576
"""A measured height more than this many combined σ from the adult population's (``coverage.DEFAULT_HEIGHTS_M``,
two-sided 99 %) is not trusted: a silhouette consistently cut short (legs lost in the background) or merged
with a shadow looks like a very short or very tall person, with a small spread over its rows."""
MAD_TO_SIGMA = 1.4826
MEDIAN_EFFICIENCY = np.sqrt(np.pi / 2)
"""The median's σ over the mean's of a normal sample (asymptotic)."""


@dataclass(frozen=True)
class TrackHeight:
    """One track's head-centre height above the ground plane (m) and its σ (m): ``sigma_m`` is the quadrature of
    ``sigma_rows_m`` (the median's σ from the rows' spread and time correlation) and ``sigma_floor_m`` (the
    track-wide systematic floor); ``rows_used`` testable rows of ``rows``, ``n_eff`` their effective number,
    ``depression_deg`` the median depression of the top rays; ``why`` says how it was measured."""

    height_m: float
    sigma_m: float
    rows_used: int
    rows: int
    n_eff: float
    sigma_rows_m: float
    sigma_floor_m: float
    depression_deg: float
    why: str

    def to_dict(self) -> dict:
        return asdict(self)

    def prior_m(self, population_m: tuple[float, float] = DEFAULT_HEIGHTS_M["head"]) -> tuple[float, float]:
        """(mean, σ) m of this track's height prior for the adjustment: the measurement combined with the adult
        population's prior (independent; inverse-variance weights), so a measurement less certain than the
        population is never worse than it."""
        w_m, w_p = self.sigma_m**-2, population_m[1] ** -2
        return (w_m * self.height_m + w_p * population_m[0]) / (w_m + w_p), float((w_m + w_p) ** -0.5)


def row_heights(camera: CameraModel, T_world_cam: np.ndarray, plane: tuple[float, float, float],
                box_xywh_px: np.ndarray, head_px: np.ndarray | None = None, frame: np.ndarray | None = None,
                border_px: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """(N,) head-centre height (m) of each row above the ground plane and (N,) depression angle (rad) of its top
    ray, NaN where the row tests nothing (module docstring). ``box_xywh_px`` (N, 4) px; ``head_px`` (N, 2) head
    top px, NaN rows falling back to the box top centre."""
    box = np.asarray(box_xywh_px, dtype=float).reshape(-1, 4)
    n = len(box)
    frames = np.arange(n) if frame is None else np.asarray(frame).reshape(-1)
    head = np.full((n, 2), np.nan) if head_px is None else np.asarray(head_px, dtype=float).reshape(n, 2)
    cx = box[:, 0] + 0.5 * box[:, 2]
    top = np.where(np.isfinite(head).all(axis=1)[:, None], head, np.column_stack([cx, box[:, 1]]))
    clipped = clipped_boxes(box, camera, border_px) | ~(box[:, 3] > 0)
    C = T_world_cam[:3, 3]
    a, b, c = plane
    sole = ground_points(camera, T_world_cam, plane, np.column_stack([cx, box[:, 1] + box[:, 3]]), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        away = (sole - C[:2]) / np.linalg.norm(sole - C[:2], axis=1, keepdims=True)
    feet = sole + FEET_LEAD_M * away + LEAN_M * walking_direction(np.where(clipped[:, None], np.nan, sole), frames)
    point, s, d = ray_above(camera, T_world_cam, top, feet)
    with np.errstate(divide="ignore", invalid="ignore"):
        depression = np.arctan2(-d[:, 2], np.hypot(d[:, 0], d[:, 1]))
        height = point[:, 2] - (a * feet[:, 0] + b * feet[:, 1] + c) - HEAD_RADIUS_M / np.cos(depression)
    ok = ~clipped & (s > 0) & np.isfinite(height)
    return np.where(ok, height, np.nan), np.where(ok, depression, np.nan)


def walking_direction(ground_m: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """(N, 2) unit horizontal direction of travel at each row (zero where the walker stands or it is unknown):
    from the median ground position of the ``WALK_WINDOW_ROWS`` rows before to that of the rows after (in frame
    order, rows without a ground point skipped); a displacement under ``STANDING_M`` is standing."""
    out = np.zeros((len(ground_m), 2))
    good = np.flatnonzero(np.all(np.isfinite(ground_m), axis=1))
    good = good[np.argsort(frame[good], kind="stable")]
    w = WALK_WINDOW_ROWS
    for j, k in enumerate(good):
        before, after = good[max(j - w, 0):j], good[j + 1:j + 1 + w]
        if len(before) and len(after):
            step = np.median(ground_m[after], axis=0) - np.median(ground_m[before], axis=0)
            norm = float(np.hypot(*step))
            if norm >= STANDING_M:
                out[k] = step / norm
    return out


def effective_rows(deviation: np.ndarray, frame: np.ndarray) -> float:
    """How many independent rows the rows' deviations from their location at ``frame`` are worth (1 to n).

    The rows' errors are a slow wander (the same stride, the same segmentation error over frames: an AR(1)
    process) seen through per-frame noise: their autocorrelation is ``ρ_k = ρ_1 φ^(k−1)`` (ARMA(1, 1)), and the
    variance of their mean that of ``n_eff = n / (1 + 2 ρ_1 / (1 − φ))`` independent rows, ``φ = ρ_2 / ρ_1``.
    ρ_1 and ρ_2 come from the pairs of rows 1 and 2 frames apart. Deviations from a location estimated from the
    same rows have every autocovariance low by that location's variance ``V = γ_0 / n_eff`` (the classic bias of
    sample autocovariances): ``γ_k = c_k + V``, solved for V by fixed-point iteration. ``φ`` is clipped to
    [0, 0.95]; a ρ_1 ≤ 0 counts as 0 (a negative correlation is not trusted to beat independence)."""
    n = len(deviation)
    order = np.argsort(frame, kind="stable")
    x, f = deviation[order], frame[order]
    c = [float(np.mean(x**2))]
    for lag in (1, 2):  # rows ``lag`` frames apart (frames are unique within a track; sorted here)
        b = np.minimum(np.searchsorted(f, f + lag), n - 1)
        a = np.flatnonzero(f[b] == f + lag)
        c.append(float(np.mean(x[a] * x[b[a]])) if len(a) else np.nan)
    if not c[0] > 0 or not np.isfinite(c[1]):
        return float(n)
    n_eff, V = float(n), 0.0
    for _ in range(20):
        rho1 = min(max((c[1] + V) / (c[0] + V), 0.0), 0.99)
        phi = min(max((c[2] + V) / (c[0] + V) / rho1, 0.0), 0.95) if rho1 > 0 and np.isfinite(c[2]) else 0.0
        n_eff = float(min(max(n / (1 + 2 * rho1 / (1 - phi)), 1.0), n))
        V = (c[0] + V) / n_eff
    return n_eff


def measure_track_height(camera: CameraModel, T_world_cam: np.ndarray, plane: tuple[float, float, float],
                         box_xywh_px: np.ndarray, head_px: np.ndarray | None = None, frame: np.ndarray | None = None,
                         border_px: float = 2.0, population_m: tuple[float, float] = DEFAULT_HEIGHTS_M["head"]
                         ) -> TrackHeight | None:
    """The head-centre height of one track from one camera's rows (module docstring), or None when nothing is
    measured: fewer than ``MIN_ROWS`` whole rows (clipped boxes, feet rays that miss the ground and heights
    outside the head-centre band test nothing), fewer than ``MIN_WHOLE_FRACTION`` of the testable rows whole, or
    a height the adult population ``population_m`` (mean, σ m) does not allow (``POPULATION_K``).

    ``camera``: the camera model (distorted px); ``T_world_cam`` (4, 4): camera → the control points' frame (local
    ENU, m); ``plane``: ``(a, b, c)`` of ``u = a e + b n + c``; ``box_xywh_px`` (N, 4) the rows' boxes; ``head_px``
    (N, 2) the head top pixel where the tracker measured it (NaN elsewhere; None: none); ``frame`` (N,) the rows'
    frame numbers, for their time correlation (None: consecutive rows are consecutive frames); ``border_px``: a box
    this close to the image border is clipped."""
    box = np.asarray(box_xywh_px, dtype=float).reshape(-1, 4)
    frames = np.arange(len(box)) if frame is None else np.asarray(frame).astype(np.int64).reshape(-1)
    if len(frames) != len(box) or (head_px is not None and np.asarray(head_px).size != 2 * len(box)):
        raise InputError(f"measure_track_height: box_xywh_px has {len(box)} rows, frame {len(frames)}, head_px "
                         f"{None if head_px is None else np.asarray(head_px).shape}: give one per row")
    h, depression = row_heights(camera, T_world_cam, plane, box, head_px, frames, border_px)
    testable = np.isfinite(h)
    lo, hi = HEAD_CENTRE_BAND_M
    ok = testable & (h >= lo) & (h <= hi)
    if ok.sum() < MIN_ROWS or ok.sum() < MIN_WHOLE_FRACTION * testable.sum():
        return None
    h, theta = h[ok], float(np.median(depression[ok]))
    median = float(np.median(h))
    spread = MAD_TO_SIGMA * float(np.median(np.abs(h - median)))
    n_eff = effective_rows(h - median, frames[ok])
    sigma_rows = MEDIAN_EFFICIENCY * spread / np.sqrt(max(n_eff - 1.0, 1.0))  # the spread is about the rows' own centre
    sigma_floor = float(np.hypot(HEAD_RADIUS_SIGMA_M / np.cos(theta), FEET_OFFSET_SIGMA_M * np.tan(theta)))
    sigma = float(np.hypot(sigma_rows, sigma_floor))
    if abs(median - population_m[0]) > POPULATION_K * np.hypot(sigma, population_m[1]):
        return None
    used = int(ok.sum())
    why = (f"median of {used} of {len(box)} rows (the rest clipped, off the ground or outside the head-centre "
           f"band), n_eff {n_eff:.1f}, depression {np.degrees(theta):.0f} deg")
    return TrackHeight(median, sigma, used, len(box), n_eff, float(sigma_rows),
                       sigma_floor, float(np.degrees(theta)), why)
