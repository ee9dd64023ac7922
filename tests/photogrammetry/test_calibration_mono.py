"""Mono calibration against synthetic truth, outlier rejection, σ consistency, bad input."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from photogrammetry.calibration.mono import (
    CalibrationOptions,
    calibrate_camera,
    calibrate_from_detections,
    refit_from_provenance,
)
from photogrammetry.calibration.views import load_views
from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from tests.photogrammetry import _calibration_helpers as calibration_helpers

H = calibration_helpers
SIZE = (1024, 768)
SMALL = CameraModel("small", 640, 480, [[560.0, 0, 322.0], [0, 561.0, 236.0], [0, 0, 1]], [-0.2, 0.08, 0, 0, 0])


def _rendered_views(n: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    board = H.parse_board("chessboard:9x6:30mm")
    views = []
    while len(views) < n:
        rvec, tvec = H.board_poses(rng, 1, board, distance_m=(0.45, 0.7), spread_m=0.25)[0]
        if H.project_detection(SMALL, board, rvec, tvec, rng, 0.0) is None:
            continue
        views.append((f"img{len(views):02d}.png", H.render_board(SMALL, board, rvec, tvec)))
    return board, views


def test_synthetic_points_recover_truth_and_noise_level():
    cal = calibrate_from_detections(H.mono_detections(0, 25, 0.1), H.BOARD, SIZE, CalibrationOptions(), "left")
    cam, true = cal.camera, H.TRUE_LEFT
    assert abs(cam.fx / true.fx - 1) < 0.003 and abs(cam.fy / true.fy - 1) < 0.003
    assert abs(cam.cx - true.cx) < 1.5 and abs(cam.cy - true.cy) < 1.5
    assert 0.12 < cal.rms_px < 0.15  # OpenCV's RMS is per 2-D point: 0.1 px x sqrt(2), less the fitted dof
    for name, truth in (("fx", true.fx), ("fy", true.fy), ("cx", true.cx), ("cy", true.cy)):
        value = {"fx": cam.fx, "fy": cam.fy, "cx": cam.cx, "cy": cam.cy}[name]
        assert 0 < cal.std[name] < 1.0
        assert abs(value - truth) < 3 * cal.std[name]
    assert len(cal.per_view_rms_px) == 25 and not cal.rejected_views
    assert cal.provenance["coverage"]["fraction"] > 0.5


def test_sigma_consistent_with_errors_over_five_seeds():
    true = H.TRUE_LEFT
    truth = {"fx": true.fx, "fy": true.fy, "cx": true.cx, "cy": true.cy, "k1": true.dist[0], "k2": true.dist[1],
             "p1": true.dist[2], "p2": true.dist[3]}
    z = []
    for seed in range(5):
        cal = calibrate_from_detections(H.mono_detections(100 + seed, 20, 0.3), H.BOARD, SIZE,
                                        CalibrationOptions(model="fix_k3"), "left")
        est = {"fx": cal.camera.fx, "fy": cal.camera.fy, "cx": cal.camera.cx, "cy": cal.camera.cy,
               **{k: cal.camera.distortion(k) for k in ("k1", "k2", "p1", "p2")}}
        for key in truth:
            z.append((est[key] - truth[key]) / cal.std[key])
    z = np.abs(np.array(z))
    assert z.max() < 3.0, z
    assert 0.3 < np.sqrt(np.mean(z**2)) < 1.6  # σ neither wildly optimistic nor pessimistic


def test_outlier_view_rejected_with_reason():
    views = H.mono_detections(1, 12, 0.3)
    name, det = views[4]
    rng = np.random.default_rng(9)
    bad = H.Detection(det.ids, det.object_points_m, det.image_points_px + rng.normal(0, 3.0, det.image_points_px.shape),
                      det.method)
    views[4] = (name, bad)
    cal = calibrate_from_detections(views, H.BOARD, SIZE, CalibrationOptions(), "left")
    assert [v for v, _ in cal.rejected_views] == [name]
    assert "outlier" in cal.rejected_views[0][1] and "median" in cal.rejected_views[0][1]
    assert name not in cal.views and cal.rms_px < 0.4
    kept = calibrate_from_detections(views, H.BOARD, SIZE, CalibrationOptions(reject_outliers=False), "left")
    assert not kept.rejected_views and kept.rms_px > 0.6


def test_models_and_flags():
    views = H.mono_detections(2, 12, 0.2)
    rational = calibrate_from_detections(views, H.BOARD, SIZE, CalibrationOptions(model="rational"), "c")
    assert rational.camera.dist.size == 8 and "k6" in rational.std
    prism = calibrate_from_detections(views, H.BOARD, SIZE, CalibrationOptions(model="thin_prism"), "c")
    assert prism.camera.dist.size == 12
    fixed = calibrate_from_detections(views, H.BOARD, SIZE, CalibrationOptions(
        model="fix_k3", fix_aspect=True, fix_principal_point=True, zero_tangent=True), "c")
    assert fixed.camera.dist[4] == 0 and fixed.camera.dist[2] == 0 and fixed.std["k3"] == 0
    assert fixed.camera.fx == pytest.approx(fixed.camera.fy)
    assert fixed.camera.cx == pytest.approx(511.5, abs=0.6) and fixed.std["cx"] == 0
    assert set(fixed.provenance["flag_names"]) == {"FIX_K3", "FIX_ASPECT_RATIO", "FIX_PRINCIPAL_POINT",
                                                   "ZERO_TANGENT_DIST"}
    assert fixed.std["fx"] > 0 and fixed.std["fy"] > 0


def test_refit_from_provenance_reproduces_the_calibration():
    cal = calibrate_from_detections(H.mono_detections(3, 8, 0.3), H.BOARD, SIZE, CalibrationOptions(), "left")
    again = refit_from_provenance(cal)
    np.testing.assert_allclose(again.camera.K, cal.camera.K, rtol=1e-9)
    assert again.std == pytest.approx(cal.std, rel=1e-6)


def test_few_views_and_poor_coverage_warn():
    views = H.mono_detections(4, 4, 0.3)
    cal = calibrate_from_detections(views, H.BOARD, SIZE, CalibrationOptions(), "left")
    assert any("fewer than 6" in w for w in cal.provenance["warnings"])


def test_rendered_chessboards_detect_and_calibrate():
    board, views = _rendered_views(8)
    cal = calibrate_camera(views, board, CalibrationOptions(model="fix_k3"), "small")
    assert abs(cal.camera.fx / SMALL.fx - 1) < 0.005
    assert abs(cal.camera.cx - SMALL.cx) < 2.0 and abs(cal.camera.cy - SMALL.cy) < 2.0
    assert cal.rms_px < 0.3
    classic = calibrate_camera(views, board, CalibrationOptions(model="fix_k3", detector="classic"), "small")
    assert abs(classic.camera.fx / SMALL.fx - 1) < 0.01


def test_bad_input_messages():
    board, views = _rendered_views(4)
    blank = np.full((480, 640), 128, np.uint8)
    with pytest.raises(InputError, match=r"blank.png: board chessboard:9x6:30mm not found.*INNER corners"):
        calibrate_camera(views + [("blank.png", blank)], board)
    lenient = CalibrationOptions(require_board_everywhere=False)
    skipped = calibrate_camera(views + [("blank.png", blank)], board, lenient)
    assert ("blank.png", "board chessboard:9x6:30mm not found") in skipped.rejected_views
    with pytest.raises(InputError, match=r"a.png: board .* not found in any of the 2 images"):
        calibrate_camera([("a.png", blank), ("b.png", blank)], board)
    with pytest.raises(InputError, match=r"only 2 usable view"):
        calibrate_camera(views[:2], board)
    with pytest.raises(InputError, match=r"big.png: image is 800x600 but img00.png is 640x480"):
        calibrate_camera(views + [("big.png", np.zeros((600, 800), np.uint8))], board)
    with pytest.raises(InputError, match=r"inner corners|INNER"):
        calibrate_camera(views, "chessboard:8x6:30mm")
    with pytest.raises(InputError, match="no calibration images"):
        calibrate_camera([], board)


def test_load_views_errors(tmp_path):
    with pytest.raises(InputError, match="no file matches"):
        load_views(str(tmp_path / "*.png"))
    (tmp_path / "bad.png").write_bytes(b"not an image")
    with pytest.raises(InputError, match=r"bad.png: cannot read"):
        load_views(str(tmp_path / "*.png"))
    with pytest.raises(InputError, match="needs the board"):
        load_views(str(tmp_path / "calib.mp4"))


def test_video_frames_are_picked_sharp_and_diverse(tmp_path):
    board, views = _rendered_views(6, seed=5)
    path = tmp_path / "calib.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
    for _, img in views:
        for k in range(3):  # each pose held 3 frames, the middle one blurred
            frame = cv2.GaussianBlur(img, (0, 0), 4) if k == 1 else img
            writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    writer.release()
    picked = load_views(str(path), board, n_frames=4)
    assert len(picked) == 4
    frames = [int(name.split("#")[1]) for name, _ in picked]
    assert all(f % 3 != 1 for f in frames)  # never the blurred frame
    assert len({f // 3 for f in frames}) == 4  # four different poses
