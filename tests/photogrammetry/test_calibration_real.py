"""Acceptance on OpenCV's real 9x6 stereo sample (../shared/data/opencv_stereo_chessboard_9x6)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera
from photogrammetry.calibration.stereo import StereoOptions, calibrate_stereo
from photogrammetry.calibration.views import load_pairs, load_views

BOARD = "chessboard:9x6:25mm"
# OpenCV's calibration sample: findChessboardCorners + cornerSubPix(winSize 11x11, i.e. a 23x23 window),
# flags = CALIB_FIX_ASPECT_RATIO, every view kept
OPENCV_RECIPE = CalibrationOptions(fix_aspect=True, detector="classic", subpix_half_window=11, reject_outliers=False)


@pytest.fixture(scope="module")
def data(shared_data):
    folder = shared_data / "opencv_stereo_chessboard_9x6"
    return (load_views(str(folder / "left*.jpg")), load_views(str(folder / "right*.jpg")),
            load_pairs(str(folder / "left*.jpg"), str(folder / "right*.jpg")))


def test_left_camera_reproduces_opencv_reference(data):
    left = calibrate_camera(data[0], BOARD, OPENCV_RECIPE, "left")
    assert abs(left.camera.fx / 535.91573396163199 - 1) < 0.005
    assert left.camera.fx == left.camera.fy
    assert abs(left.camera.cx - 342.283) < 2 and abs(left.camera.cy - 235.571) < 2
    assert left.rms_px <= 0.41 and len(left.views) == 13
    assert left.per_view_rms_px[1] == max(left.per_view_rms_px)  # left02.jpg is the worst, as in OpenCV's file


def test_stereo_matches_reference_baseline(data):
    left = calibrate_camera(data[0], BOARD, OPENCV_RECIPE, "left")
    right = calibrate_camera(data[1], BOARD, OPENCV_RECIPE, "right")
    stereo = calibrate_stereo(left, right, data[2], BOARD, StereoOptions(detector="classic", subpix_half_window=11))
    assert stereo.rms_px <= 0.61 and stereo.epipolar_error_px <= 0.45
    assert abs(stereo.baseline_m - 0.0834) < 0.001
    assert stereo.t_right_left_m[0] < 0  # right camera to the right of the left one
    assert 0.2 < np.degrees(np.linalg.norm(cv2.Rodrigues(stereo.R_right_left)[0])) < 2  # a slightly converged pair


def test_default_options_on_real_images(data):
    left = calibrate_camera(data[0], BOARD, CalibrationOptions(), "left")
    right = calibrate_camera(data[1], BOARD, CalibrationOptions(), "right")
    assert left.rms_px < 0.3 and right.rms_px < 0.3 and not left.rejected_views
    stereo = calibrate_stereo(left, right, data[2], BOARD)
    assert stereo.rms_px < 0.35 and stereo.epipolar_error_px < 0.25
    assert abs(stereo.baseline_m - 0.0834) < 0.001
    assert stereo.std["tx"] < 0.001


def test_the_corner_window_follows_the_board_scale_and_lowers_the_rms(data):
    from photogrammetry.calibration.detect import _subpix_half_window

    def grid(spacing: float) -> np.ndarray:
        x, y = np.meshgrid(np.arange(9) * spacing, np.arange(6) * spacing * 1.3)
        return np.column_stack([x.ravel(), y.ravel()])

    assert [_subpix_half_window(grid(s), 9) for s in (8.0, 34.0, 38.0, 46.0, 200.0)] == [2, 7, 8, 8, 8]
    left = calibrate_camera(data[0], BOARD, CalibrationOptions(), "left")
    right = calibrate_camera(data[1], BOARD, CalibrationOptions(), "right")
    assert left.rms_px < 0.186 and right.rms_px < 0.193  # a fixed half window of 5 px: 0.196 / 0.207
