"""Board detection on rendered images: chessboard order, ChArUco (partial), symmetric and asymmetric circles."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from photogrammetry.calibration.boards import parse_board
from photogrammetry.calibration.detect import detect_board
from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera
from tests.photogrammetry import _calibration_helpers as calibration_helpers

H = calibration_helpers
CAM = H.SMALL_LEFT


def _pose(yaw_deg: float, roll_deg: float, board, distance_m: float = 0.5):
    R, _ = cv2.Rodrigues(np.radians([12.0, yaw_deg, roll_deg]))
    centre = board.object_points().mean(axis=0)
    return cv2.Rodrigues(R)[0].ravel(), np.array([0.0, 0.0, distance_m]) - R @ centre


def _truth(board, rvec, tvec):
    uv, _ = cv2.projectPoints(board.object_points(), rvec, tvec, CAM.K, CAM.dist)
    return uv.reshape(-1, 2)


@pytest.mark.parametrize("detector", ["auto", "classic", "sb"])
def test_chessboard_corners_accurate_and_canonically_ordered(detector):
    board = parse_board("chessboard:9x6:30mm")
    for roll in (0.0, 180.0):  # the board upside down gives the same numbering
        rvec, tvec = _pose(20.0, roll, board)
        found = detect_board(H.render_board(CAM, board, rvec, tvec), board, detector)
        assert found is not None and found.method == ("sb" if detector == "sb" else "classic")
        err = np.linalg.norm(found.image_points_px - _truth(board, rvec, tvec), axis=1)
        assert err.max() < 0.3


def test_charuco_partial_board_detected():
    board = parse_board("charuco:5x7:30mm:22mm:DICT_4X4_50")
    sq_px, margin = 40, 40
    cv_board = board.charuco_board()
    texture = cv_board.generateImage((board.cols * sq_px + 2 * margin, board.rows * sq_px + 2 * margin),
                                     marginSize=margin)
    m_per_px = board.square_m / sq_px
    rvec, tvec = _pose(15.0, 5.0, board, 0.45)
    img = H.render_board(CAM, board, rvec, tvec, texture, -margin * m_per_px, m_per_px)
    found = detect_board(img, board)
    assert found is not None and found.method == "charuco" and found.n_points == board.n_points
    err = np.linalg.norm(found.image_points_px - _truth(board, rvec, tvec)[found.ids], axis=1)
    assert err.max() < 0.5
    img[:, : int(found.image_points_px[:, 0].mean())] = 255  # hide the left half of the board
    partial = detect_board(img, board)
    assert partial is not None and 6 <= partial.n_points < board.n_points
    np.testing.assert_allclose(partial.object_points_m, board.object_points()[partial.ids])


@pytest.mark.parametrize("spec", ["circles:7x5:25mm", "acircles:4x9:15mm"])
def test_circle_grids_detected_and_calibrate(spec):
    board = parse_board(spec)
    px = 40
    m_per_px = board.square_m / px
    pts = board.object_points()
    size = (pts[:, :2].max(axis=0) / m_per_px + 2 * px).astype(int) + 1
    texture = np.full((size[1], size[0]), 255, np.uint8)
    for x, y, _ in pts:  # texture pixel i spans board [(i - px) m_per_px, (i + 1 - px) m_per_px): centre at i + 0.5
        centre = (int(round((x / m_per_px + px - 0.5) * 16)), int(round((y / m_per_px + px - 0.5) * 16)))
        cv2.circle(texture, centre, px // 3 * 16, 0, -1, cv2.LINE_AA, shift=4)
    views = []
    for k, (yaw, roll) in enumerate([(-25, 0), (0, 8), (25, -5), (10, 15), (-12, -12)]):
        rvec, tvec = _pose(yaw, roll, board, 0.45)
        img = H.render_board(CAM, board, rvec, tvec, texture, -px * m_per_px, m_per_px)
        found = detect_board(img, board)
        assert found is not None and found.method.startswith("circles")
        err = np.linalg.norm(found.image_points_px - _truth(board, rvec, tvec), axis=1)
        assert np.median(err) < 0.3  # blob centres are biased a little under perspective
        views.append((f"c{k}.png", img))
    cal = calibrate_camera(views, board, CalibrationOptions(model="fix_k3", zero_tangent=True))
    assert abs(cal.camera.fx / CAM.fx - 1) < 0.03


def test_steep_board_with_narrow_squares_found_on_upscaled_image():
    board = parse_board("chessboard:13x9:12mm")
    R, _ = cv2.Rodrigues(np.radians([0.0, 65.0, 0.0]))
    rvec, tvec = cv2.Rodrigues(R)[0].ravel(), np.array([0.0, 0.0, 0.6]) - R @ board.object_points().mean(axis=0)
    img = H.render_board(CAM, board, rvec, tvec)
    assert detect_board(img, board, "classic") is None and detect_board(img, board, "sb") is None
    found = detect_board(img, board)
    assert found is not None and found.method == "classic-x2"
    truth = _truth(board, rvec, tvec)
    err = min((np.linalg.norm(pts - truth, axis=1) for pts in (found.image_points_px, found.image_points_px[::-1])),
              key=lambda e: e.max())  # a symmetric board may be numbered from either end
    assert np.median(err) < 0.35 and err.max() < 0.6  # 65° tilt: squares 4-5 px wide, texture aliasing
