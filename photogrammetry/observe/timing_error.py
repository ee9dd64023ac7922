"""A camera's clock error in its rows' covariance: where a person was when the camera really exposed.

A row stamped t but exposed at t + ε (ε in s, on the reference camera's clock) shows the person where they were ε
later than the stamp says, so its image point is off by v ε, with v the person's image velocity (px/s) at that row
(first order). With ε of mean square σ_ε², the row's covariance (px²) gains σ_ε² v vᵀ: the error lies along the
image motion. Across the epipolar lines it is what the association measures as disagreement; along them it moves
the triangulated point along the rays, which nothing else in the covariance carries, so without this term a camera
on an unknown clock states a walker's position as if it were timed.

σ_ε per camera (``timing_sigma_s``):
- a clock offset given or from timestamps: 0 (they are the model's own times);
- an estimated offset that is applied (determined): its σ;
- one that is not applied (undetermined: the rows keep their own stamps, ε is the true offset itself): the true
  offset lies in the estimate's confidence set [a, b] (``ClockOffset.interval_s``; the whole search range when
  the pairs measure nothing), taken as uniform there, so the mean square of ε is (a² + ab + b²) / 3. It is the
  error's mean square, not a variance about zero: where [a, b] lies to one side of 0 the rows are biased as well,
  and the σ stated covers that bias.

The velocity of each row is a straight-line fit over the rows of its track within ±``VELOCITY_WINDOW_S``
(``clock_lag.line_velocity_px_s``, as the clock estimate measures its sensitivity): a difference of two noisy rows
would add their noise to v.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from photogrammetry.association import CameraTracks
from photogrammetry.observe.clock_lag import MAX_OFFSET_S, VELOCITY_WINDOW_S, line_velocity_px_s


def timing_sigma_s(clock: dict | None, applied: bool) -> float:
    """σ_ε (s) of a camera's rows (module docstring): ``clock`` its estimate (``ClockOffset.to_dict``; None: given
    or timestamped), ``applied`` whether its offset was added to the rows' times."""
    if not clock:
        return 0.0
    if applied:
        return float(clock["sigma_s"])
    a, b = clock.get("interval_s") or (-MAX_OFFSET_S, MAX_OFFSET_S)
    return float(np.sqrt((a * a + a * b + b * b) / 3.0))


def row_velocities_px_s(tracks: CameraTracks) -> np.ndarray:
    """(N, 2) each row's image velocity (px/s) from a straight line through its track's rows within
    ±``VELOCITY_WINDOW_S`` (``clock_lag.line_velocity_px_s``; zero where fewer than three rows lie there)."""
    v = np.zeros((len(tracks.frame), 2))
    for tid in np.unique(tracks.track_id):
        rows = np.flatnonzero(tracks.track_id == tid)
        rows = rows[np.argsort(tracks.t_s[rows], kind="stable")]
        t = tracks.t_s[rows]
        v[rows] = line_velocity_px_s(t, tracks.uv_px[rows], t, VELOCITY_WINDOW_S)
    return v


def with_timing_error(tracks: CameraTracks, sigma_s: float) -> CameraTracks:
    """The rows with σ_ε² v vᵀ (px²) added to their covariance (``sigma_s``: σ_ε, s); unchanged for 0."""
    if not sigma_s > 0 or not len(tracks.frame):
        return tracks
    v = row_velocities_px_s(tracks)
    return replace(tracks, cov_px2=tracks.cov_px2 + sigma_s**2 * v[:, :, None] * v[:, None, :])
