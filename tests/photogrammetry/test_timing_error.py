"""A camera's clock error in its rows' covariance (``photogrammetry.observe.timing_error``).

A row exposed ε later than its stamp shows the walker v ε further on (v: image velocity): the covariance gains
σ_ε² v vᵀ. Checked against a walker on the synthetic rig: the rows' actual displacement by a clock error lies along
the added covariance and is as large as it says, and the velocity fit reads the image motion of its track."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.association import CameraTracks
from photogrammetry.observe.clock_lag import MAX_OFFSET_S
from photogrammetry.observe.targets import associate_pair
from photogrammetry.observe.timing_error import row_velocities_px_s, timing_sigma_s, with_timing_error

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig, walker_tracks  # noqa: E402


def _track(t_s, uv, track_id=1):
    n = len(t_s)
    return CameraTracks("right", np.arange(n), t_s, np.full(n, track_id), uv, np.tile(np.eye(2) * 0.25, (n, 1, 1)))


def test_row_velocities_are_each_tracks_own_image_motion_across_gaps_and_tracks():
    t = np.r_[np.arange(20), np.arange(30, 50)] / 10.0  # a 1 s gap
    a = _track(t, np.column_stack([100 + 30 * t, 200 - 5 * t]))
    b = _track(t, np.column_stack([400 - 12 * t**2, 300 + 0 * t]), track_id=2)  # accelerating: v = -24 t
    both = CameraTracks("right", np.r_[a.frame, b.frame], np.r_[a.t_s, b.t_s], np.r_[a.track_id, b.track_id],
                        np.r_[a.uv_px, b.uv_px], np.r_[a.cov_px2, b.cov_px2])
    v = row_velocities_px_s(both)
    assert np.allclose(v[:40], [30.0, -5.0])
    inner = np.flatnonzero((b.t_s > 0.25) & (b.t_s < 4.65) & (np.abs(b.t_s - 2.5) > 1.3))  # full windows
    assert np.allclose(v[40 + inner, 0], -24.0 * b.t_s[inner], atol=0.05) and np.allclose(v[40:, 1], 0.0)
    lone = _track(np.array([0.0, 5.0]), np.array([[0.0, 0.0], [10.0, 0.0]]))
    assert np.all(row_velocities_px_s(lone) == 0.0)  # fewer than three rows in a window: no velocity


def test_the_added_covariance_matches_the_displacement_a_clock_error_makes():
    """Walker rows stamped on a clock 30 ms off land 30 ms × v from where they should: that displacement is
    exactly one σ along the added covariance of σ_ε = 30 ms, and the covariance across the motion is unchanged."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0))]
    rng = np.random.default_rng(0)
    exact = walker_tracks(rig, "right", walkers, 0.0, rng, 25.0, 6.0, 0.0, None)
    late = walker_tracks(rig, "right", walkers, 0.030, rng, 25.0, 6.0, 0.0, None)
    shift = late.uv_px - exact.uv_px
    inflated = with_timing_error(exact, 0.030)
    extra = inflated.cov_px2 - exact.cov_px2
    inner = slice(10, -10)
    mahalanobis = np.einsum("ni,nij,nj->n", shift[inner], np.linalg.pinv(extra[inner]), shift[inner])
    assert np.allclose(mahalanobis, 1.0, atol=0.02)
    across = np.column_stack([-shift[:, 1], shift[:, 0]])
    assert np.allclose(np.einsum("ni,nij,nj->n", across, extra, across)[inner], 0.0, atol=1e-6)
    assert with_timing_error(exact, 0.0) is exact


@pytest.mark.parametrize("clock, applied, expected", [
    (None, False, 0.0),  # given or timestamped
    ({"sigma_s": 0.004, "interval_s": [0.02, 0.04]}, True, 0.004),  # applied: its σ
    ({"sigma_s": 0.02, "interval_s": [-0.01, 0.03]}, False, np.sqrt(7e-4 / 3)),  # not applied: the set's RMS
    ({"sigma_s": float("inf"), "interval_s": None}, False, MAX_OFFSET_S / np.sqrt(3)),  # nothing measured
])
def test_the_clock_error_of_a_camera(clock, applied, expected):
    assert timing_sigma_s(clock, applied) == pytest.approx(expected)


def test_an_undetermined_clock_leaves_its_offset_in_the_right_rows_covariance():
    """A walker along the baseline moves along the epipolar lines: the pair cannot time the right camera (40 ms
    late); its rows keep their stamps, and their covariance along the motion carries the unknown offset."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(3)
    walkers = [((-2.0, 10.0, 1.0), (1.2, 0.0, 0.0))]
    left = walker_tracks(rig, "left", walkers, 0.0, rng, 25.0, 6.0, 0.3, None)
    right = walker_tracks(rig, "right", walkers, 0.04, rng, 25.0, 6.0, 0.3, None)
    pair = associate_pair(left, right, rig.stereo, None, "centroid", True)
    clock = pair.summary["clock"]
    assert not clock["determined"]
    sigma = timing_sigma_s(clock, applied=False)
    assert sigma > 0.04  # the confidence set reaches past the true offset
    rows = pair.observations.of_camera("right")
    v = row_velocities_px_s(right)
    speed = np.median(np.linalg.norm(v, axis=1))
    along = np.einsum("i,nij,j->n", v[0] / np.linalg.norm(v[0]), rows.cov_px2, v[0] / np.linalg.norm(v[0]))
    assert np.median(along) >= 0.9 * (sigma * speed) ** 2
