"""Stereo calibration against the synthetic 2 m rig: baseline, rotation, σ, epipolar error, bad pairs."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from photogrammetry.calibration.boards import parse_board
from photogrammetry.calibration.mono import CalibrationOptions, calibrate_camera, calibrate_from_detections
from photogrammetry.calibration.stereo import (
    StereoOptions,
    calibrate_stereo,
    is_point_symmetric,
    rectify_stereo,
    resolve_symmetric_order,
    stereo_from_detections,
)
from photogrammetry.calibration.views import load_pairs
from photogrammetry.errors import InputError
from tests.photogrammetry import _calibration_helpers as calibration_helpers

H = calibration_helpers
SIZE = (1024, 768)
OPTS = CalibrationOptions(model="fix_k3")


def _rig(seed: int, noise_px: float):
    left = calibrate_from_detections(H.mono_detections(10 + seed, 20, noise_px, H.TRUE_LEFT), H.BOARD, SIZE, OPTS,
                                     "left")
    right = calibrate_from_detections(H.mono_detections(20 + seed, 20, noise_px, H.TRUE_RIGHT), H.BOARD, SIZE, OPTS,
                                      "right")
    return stereo_from_detections(left, right, H.stereo_detections(30 + seed, 15, noise_px), StereoOptions())


def _errors(stereo):
    rvec = cv2.Rodrigues(stereo.R_right_left @ H.TRUE_R_RIGHT_LEFT.T)[0].ravel()
    return np.r_[rvec, stereo.t_right_left_m - H.TRUE_T_RIGHT_LEFT]


def test_stereo_recovers_the_2m_rig():
    stereo = _rig(1, 0.1)
    err = _errors(stereo)
    assert abs(stereo.baseline_m - np.linalg.norm(H.TRUE_T_RIGHT_LEFT)) < 0.002
    assert np.degrees(np.linalg.norm(err[:3])) < 0.1
    assert 0.12 < stereo.rms_px < 0.16 and stereo.epipolar_error_px < 0.2
    sigma = np.array([stereo.std[k] for k in ("rx", "ry", "rz", "tx", "ty", "tz")])
    assert np.all(sigma > 0) and np.all(np.abs(err) < 3 * sigma)
    rect = rectify_stereo(stereo)
    assert rect.P2[0, 3] / rect.P2[0, 0] == pytest.approx(-stereo.baseline_m, rel=1e-6)


def test_symmetric_board_orders_are_made_to_agree():
    assert is_point_symmetric(parse_board("chessboard:13x9:50mm"))
    assert is_point_symmetric(parse_board("circles:4x5:1cm"))
    assert not is_point_symmetric(parse_board("chessboard:9x6:80mm"))
    left = calibrate_from_detections(H.mono_detections(11, 12, 0.1, H.TRUE_LEFT), H.BOARD, SIZE, OPTS, "left")
    right = calibrate_from_detections(H.mono_detections(21, 12, 0.1, H.TRUE_RIGHT), H.BOARD, SIZE, OPTS, "right")
    pairs = H.stereo_detections(31, 8, 0.1)
    scrambled = [(n, dl, H.Detection(dr.ids, dr.object_points_m, dr.image_points_px[::-1].copy(), dr.method))
                 if k in (1, 4, 5) else (n, dl, dr) for k, (n, dl, dr) in enumerate(pairs)]
    assert stereo_from_detections(left, right, scrambled, StereoOptions()).rms_px > 5
    fixed = resolve_symmetric_order(scrambled, left, right)
    for (_, _, good), (_, _, repaired) in zip(pairs, fixed):
        np.testing.assert_array_equal(good.image_points_px, repaired.image_points_px)
    assert stereo_from_detections(left, right, fixed, StereoOptions()).rms_px < 0.2


@pytest.mark.slow
def test_stereo_sigma_consistent_over_five_seeds():
    z = np.array([_errors(s) / [s.std[k] for k in ("rx", "ry", "rz", "tx", "ty", "tz")]
                  for s in (_rig(seed, 0.1) for seed in range(1, 6))])
    assert np.abs(z).max() < 3.0, z
    assert 0.3 < np.sqrt(np.mean(z**2)) < 1.6


def test_stereo_on_rendered_pairs_and_bad_pairs(tmp_path):
    cam_l, cam_r = H.SMALL_LEFT, H.SMALL_RIGHT
    board = H.parse_board("chessboard:9x6:30mm")
    rng = np.random.default_rng(4)
    mono = {"left": [], "right": []}
    for cam in (cam_l, cam_r):
        while len(mono[cam.name]) < 6:
            rvec, tvec = H.board_poses(rng, 1, board, distance_m=(0.45, 0.7), spread_m=0.25)[0]
            if H.project_detection(cam, board, rvec, tvec, rng, 0.0) is not None:
                mono[cam.name].append((f"{cam.name}{len(mono[cam.name])}.png", H.render_board(cam, board, rvec, tvec)))
    left = calibrate_camera(mono["left"], board, OPTS, "left")
    right = calibrate_camera(mono["right"], board, OPTS, "right")
    pairs = []
    while len(pairs) < 4:
        rvec, tvec = H.board_poses(rng, 1, board, centre_left=np.array([0.05, 0.0, 0.8]))[0]
        R_r = H.SMALL_R @ cv2.Rodrigues(rvec)[0]
        t_r = H.SMALL_R @ tvec + H.SMALL_T
        rvec_r = cv2.Rodrigues(R_r)[0].ravel()
        if (H.project_detection(cam_l, board, rvec, tvec, rng, 0.0) is None
                or H.project_detection(cam_r, board, rvec_r, t_r, rng, 0.0) is None):
            continue
        img_l, img_r = H.render_board(cam_l, board, rvec, tvec), H.render_board(cam_r, board, rvec_r, t_r)
        cv2.imwrite(str(tmp_path / f"l{len(pairs)}.png"), img_l)
        cv2.imwrite(str(tmp_path / f"r{len(pairs)}.png"), img_r)
        pairs.append((f"pair{len(pairs)}", img_l, img_r))
    stereo = calibrate_stereo(left, right, pairs, board)
    assert abs(stereo.baseline_m - np.linalg.norm(H.SMALL_T)) < 0.003
    assert stereo.epipolar_error_px < 0.3
    loaded = load_pairs(str(tmp_path / "l*.png"), str(tmp_path / "r*.png"))
    assert len(loaded) == 4 and loaded[0][0].endswith("l0.png | " + str(tmp_path / "r0.png"))
    (tmp_path / "r4.png").write_bytes((tmp_path / "r0.png").read_bytes())
    with pytest.raises(InputError, match="5 right images but 4 left images"):
        load_pairs(str(tmp_path / "l*.png"), str(tmp_path / "r*.png"))
    blank = np.full_like(pairs[0][1], 128)
    with pytest.raises(InputError, match="blank: board .* not found in the right image"):
        calibrate_stereo(left, right, pairs + [("blank", pairs[0][1], blank)], board)
    lenient = calibrate_stereo(left, right, pairs + [("blank", pairs[0][1], blank)], board,
                               StereoOptions(require_board_everywhere=False))
    assert lenient.pairs == stereo.pairs
    with pytest.raises(InputError, match="image is 320x240 but its calibration is 640x480"):
        calibrate_stereo(left, right, [("small", cv2.resize(pairs[0][1], (320, 240)), pairs[0][2])], board)
    with pytest.raises(InputError, match="no stereo pairs"):
        calibrate_stereo(left, right, [], board)
    videos = [tmp_path / "left.avi", tmp_path / "right.avi"]
    for path, side in zip(videos, (1, 2)):
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
        for pair in pairs:
            writer.write(cv2.cvtColor(pair[side], cv2.COLOR_GRAY2BGR))
        writer.write(cv2.cvtColor(blank, cv2.COLOR_GRAY2BGR))
        writer.release()
    from_video = load_pairs(str(videos[0]), str(videos[1]), board, n_frames=3)
    assert len(from_video) == 3 and all("#4" not in name for name, _, _ in from_video)
    with pytest.raises(InputError, match="two image globs or two videos"):
        load_pairs(str(videos[0]), str(tmp_path / "r*.png"), board)
