"""The right camera's clock offset from the pairs' epipolar residuals (``photogrammetry.observe.clock_lag``).

Synthetic rig (``_synthetic_rig``, baseline along east): people pace back and forth diagonally through the field
(their image motion crosses the epipolar lines, one way and then the other) and the right camera exposes
``offset`` later than its stamps say. The estimate must find the offset within its stated σ (pixel noise 0.3 px);
a walker moving only along the baseline (image motion along the epipolar lines) must leave it undetermined, and so
must a straight walk when the relative pose is a little off (a constant epipolar distance is then a clock offset
times a constant image velocity).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.association import CameraTracks, signed_epipolar_distance_px
from photogrammetry.camera import StereoCalibration
from photogrammetry.observe.clock_lag import MAX_SIGMA_S, clock_text, estimate_clock_offset

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig, walk, walker_tracks  # noqa: E402

FPS = 25.0
PERIOD_S = 4.0  # the walkers turn round every 2 s


def _tracks(rig, cam, walkers, offset_s, rng, sigma_px=0.3, period_s=PERIOD_S):
    """Rows stamped k / FPS; the camera exposes at stamp + offset_s."""
    return walker_tracks(rig, cam, walkers, offset_s, rng, FPS, 6.0, sigma_px, period_s)


@pytest.mark.parametrize("offset_s", [0.037, -0.061, 0.0])
def test_the_offset_of_walkers_crossing_the_epipolar_lines_is_found_within_its_sigma(offset_s):
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(int(1000 * abs(offset_s)))
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0)), ((2.0, 7.0, 1.0), (-0.5, 0.9, 0.0))]
    left = _tracks(rig, "left", walkers, 0.0, rng)
    right = _tracks(rig, "right", walkers, offset_s, rng)
    est = estimate_clock_offset(left, right, rig.stereo, [(1, 1), (2, 2)])
    assert est.determined and est.epochs > 200
    assert abs(est.offset_s - offset_s) <= max(3 * est.sigma_s, 0.001)
    assert est.sigma_s < 0.003


def test_a_walker_along_the_baseline_leaves_the_offset_undetermined():
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(3)
    walkers = [((-2.0, 10.0, 1.0), (1.2, 0.0, 0.0))]  # level, parallel to the baseline: along the epipolar lines
    left = _tracks(rig, "left", walkers, 0.0, rng)
    right = _tracks(rig, "right", walkers, 0.04, rng)
    est = estimate_clock_offset(left, right, rig.stereo, [(1, 1)])
    assert not est.determined and est.sigma_s > 0.01


def test_too_few_paired_epochs_determine_nothing():
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(4)
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0))]
    left = _tracks(rig, "left", walkers, 0.0, rng)
    right = _tracks(rig, "right", walkers, 0.02, rng)
    est = estimate_clock_offset(left.select(np.arange(8)), right, rig.stereo, [(1, 1)])
    assert not est.determined and est.epochs < 10


def test_a_dropped_frame_half_way_makes_the_offset_not_constant_and_undetermined():
    """After a dropped frame the right camera's stamps (frame / fps) are one frame interval early: no one offset
    fits the recording, and the estimate must say so rather than return their average."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(5)
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0)), ((2.0, 7.0, 1.0), (-0.5, 0.9, 0.0))]
    left = _tracks(rig, "left", walkers, 0.0, rng)
    right = _tracks(rig, "right", walkers, 0.02, rng)
    late = right.t_s >= 3.0
    uv = right.uv_px.copy()
    for tid, (start, vel) in enumerate(walkers, start=1):
        rows = late & (right.track_id == tid)
        uv[rows] = rig.project("right", walk(right.t_s[rows] + 0.02 + 1 / FPS, start, vel, PERIOD_S))[0]
    dropped = CameraTracks("right", right.frame, right.t_s, right.track_id, uv, right.cov_px2)
    est = estimate_clock_offset(left, dropped, rig.stereo, [(1, 1), (2, 2)])
    assert not est.determined and not est.constant
    assert est.drift_ppm is None  # a step, not a clock running fast: no straight line fits the windows


def test_a_clock_running_fast_is_named_as_a_drift_not_applied():
    """The right clock gains 5 ms a second (5000 ppm: what 20 ppm does over 25 minutes): one offset fits no
    window well, a straight line through the four windows' offsets does; the estimate is refused, and the message
    names the rate (rough, from four windows: measured 7100 ± 900 ppm)."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(8)
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0)), ((2.0, 7.0, 1.0), (-0.5, 0.9, 0.0))]
    stamps = np.arange(int(6.0 * FPS)) / FPS
    left = _tracks(rig, "left", walkers, 0.0, rng)
    right = _tracks(rig, "right", walkers, 0.02 + 5000e-6 * stamps, rng)
    est = estimate_clock_offset(left, right, rig.stereo, [(1, 1), (2, 2)])
    assert not est.determined and not est.constant
    assert est.drift_ppm is not None and abs(est.drift_ppm - 5000.0) <= 3 * est.drift_sigma_ppm
    text = clock_text(est.to_dict())
    assert text.startswith("ATTENTION") and "drifting" in text and "ppm" in text
    assert "[cameras.right] time_offset_s" in text and "[stereo] timestamps" in text


def test_a_relative_pose_a_fifth_of_a_degree_off_does_not_move_the_offset():
    """Cameras resected on ground marks are related to a few tenths of a degree: a constant epipolar distance of
    pixels along each track. It is each pair's nuisance constant, not a clock offset: pacing walkers give the same
    offset with the pose as calibrated and tilted by 0.2° (and within its σ of the truth)."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0)), ((2.0, 7.0, 1.0), (-0.5, 0.9, 0.0))]
    rng = np.random.default_rng(3)
    left = _tracks(rig, "left", walkers, 0.0, rng)
    right = _tracks(rig, "right", walkers, 0.037, rng)
    s = rig.stereo
    tilt = cv2.Rodrigues(np.radians([0.2, 0.0, 0.0]))[0]
    tilted = StereoCalibration(s.left, s.right, tilt @ s.R_right_left, s.t_right_left_m, rms_px=s.rms_px)
    shift = signed_epipolar_distance_px(tilted, left.uv_px, right.uv_px) - signed_epipolar_distance_px(
        s, left.uv_px, right.uv_px)
    assert np.median(np.abs(shift)) > 2.0  # pixels of constant epipolar error
    calibrated = estimate_clock_offset(left, right, s, [(1, 1), (2, 2)])
    off = estimate_clock_offset(left, right, tilted, [(1, 1), (2, 2)])
    assert calibrated.determined and off.determined
    assert abs(off.offset_s - calibrated.offset_s) < 0.001
    assert abs(off.offset_s - 0.037) <= 3 * off.sigma_s


def test_a_motion_that_repeats_within_the_search_leaves_the_offset_undetermined_naming_the_rival():
    """Walkers turning round every 0.1 s repeat their image motion every 0.2 s: the cost has a valley as deep at
    the true offset ± 0.2 s as at the true one, and each valley alone is narrow (small σ). The likelihood-ratio
    test of the rival valley must leave the offset undetermined, naming the other offset; the log line says so."""
    rig = make_rig(n_epochs=10, n_control=4, n_tie=4)
    rng = np.random.default_rng(8)
    walkers = [((-2.0, 12.0, 1.0), (0.6, -1.0, 0.0)), ((2.0, 7.0, 1.0), (-0.5, 0.9, 0.0))]
    left = _tracks(rig, "left", walkers, 0.0, rng, period_s=0.2)
    right = _tracks(rig, "right", walkers, 0.03, rng, period_s=0.2)
    est = estimate_clock_offset(left, right, rig.stereo, [(1, 1), (2, 2)])
    assert est.sigma_s <= MAX_SIGMA_S  # each valley alone is sharp: σ alone would call it determined
    assert not est.determined and est.rival_offset_s is not None
    assert {round(est.offset_s / 0.2 - 0.15), round(est.rival_offset_s / 0.2 - 0.15)} <= {-1, 0, 1}
    assert abs(abs(est.offset_s - est.rival_offset_s) - 0.2) < 0.01  # one motion period apart
    assert "fit about as well" in clock_text(est.to_dict())
