"""Swapped left/right videos are recognised by the epipolar geometry of matched background points."""

from __future__ import annotations

import numpy as np

from photogrammetry.calibration.swap import swap_test
from tests.photogrammetry._synthetic_rig import make_rig


def _matches(rig, rng):
    xyz = np.array(list(rig.tie_xyz_m.values()))
    ul, il = rig.project("left", xyz)
    ur, ir = rig.project("right", xyz)
    keep = il & ir
    return ul[keep] + rng.normal(0, 0.3, ul[keep].shape), ur[keep] + rng.normal(0, 0.3, ur[keep].shape)


def test_matches_as_given_pass_and_exchanged_videos_are_called_swapped():
    rig = make_rig(n_epochs=5)
    ul, ur = _matches(rig, np.random.default_rng(1))
    given = swap_test(rig.stereo, ul, ur)
    assert not given.swapped and given.given_px < 1.0 and given.n >= 12
    swapped = swap_test(rig.stereo, ur, ul)  # the right video given as the left one
    assert swapped.swapped and swapped.exchanged_px < 1.0 and swapped.given_px > 5.0
    assert "exchange the video paths of [cameras.left] and [cameras.right]" in swapped.message("left", "right")


def test_too_few_matches_say_nothing():
    rig = make_rig(n_epochs=5)
    ul, ur = _matches(rig, np.random.default_rng(1))
    assert not swap_test(rig.stereo, ur[:5], ul[:5]).swapped


def test_a_parallel_rig_is_told_by_the_depth_sign():
    from photogrammetry.camera import StereoCalibration

    rig = make_rig(n_epochs=5)
    left = rig.calibrations["left"]
    stereo = StereoCalibration(left, left, np.eye(3), np.array([-1.0, 0.0, 0.0]), rms_px=0.3)  # right = left + 1 m x
    rng = np.random.default_rng(3)
    xyz = np.column_stack([rng.uniform(-3, 3, 60), rng.uniform(-1, 1, 60), rng.uniform(6, 20, 60)])  # left frame
    ul = left.camera.project(xyz)
    ur = left.camera.project(xyz + np.array([-1.0, 0.0, 0.0]))
    given = swap_test(stereo, ul, ur)
    assert not given.swapped and given.front_given == 1.0
    exchanged = swap_test(stereo, ur, ul)
    assert exchanged.given_px < 1.0  # the same epipolar lines either way round
    assert exchanged.swapped and exchanged.front_given == 0.0 and exchanged.front_exchanged == 1.0
