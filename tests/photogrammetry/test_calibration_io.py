"""Round trips of every calibration file format, boards, and reading the real reference files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from photogrammetry.calibration.boards import BoardSpec, board_from_mapping, parse_board
from photogrammetry.calibration.interop import (
    read_anipose_toml,
    read_calibration_file,
    read_colmap_cameras,
    read_opencv_yaml,
    read_thesis_camera,
    read_thesis_stereo,
    write_anipose_toml,
    write_colmap_cameras,
    write_opencv_yaml,
    write_thesis_camera,
    write_thesis_stereo,
)
from photogrammetry.calibration.io_json import load_calibration, load_calibration_with_rectification, save_calibration
from photogrammetry.calibration.mono import CalibrationOptions, calibrate_from_detections, intrinsic_covariance
from photogrammetry.calibration.photogrammetric import format_table1, photogrammetric_parameters
from photogrammetry.calibration.stereo import StereoOptions, rectify_stereo, stereo_from_detections
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.errors import InputError
from tests.photogrammetry import _calibration_helpers as calibration_helpers

H = calibration_helpers


@pytest.fixture(scope="module")
def stereo() -> StereoCalibration:
    opts = CalibrationOptions(model="fix_k3", pixel_pitch_mm=0.0044)
    left = calibrate_from_detections(H.mono_detections(1, 10, 0.2, H.TRUE_LEFT), H.BOARD, (1024, 768), opts, "left")
    right = calibrate_from_detections(H.mono_detections(2, 10, 0.2, H.TRUE_RIGHT), H.BOARD, (1024, 768), opts,
                                      "right")
    return stereo_from_detections(left, right, H.stereo_detections(3, 6, 0.2), StereoOptions())


def _same_camera(a: CameraModel, b: CameraModel, atol: float = 1e-9) -> None:
    assert a.size == b.size
    np.testing.assert_allclose(a.K, b.K, atol=atol)
    np.testing.assert_allclose(a.dist, b.dist, atol=atol)


def test_board_specs_round_trip_and_object_points():
    for spec in ("chessboard:9x6:25mm", "charuco:5x7:40mm:30mm:DICT_5X5_100", "circles:4x11:20mm",
                 "acircles:4x11:2cm"):
        board = parse_board(spec)
        assert parse_board(board.spec) == board
        pts = board.object_points()
        assert pts.shape == (board.n_points, 3) and not pts[:, 2].any()
    assert parse_board("chessboard:9x6:0.025m").square_m == pytest.approx(0.025)
    assert parse_board("charuco:5x7:40mm:30mm:5X5_100").dictionary == "DICT_5X5_100"
    chess = parse_board("chessboard:9x6:25mm").object_points()
    np.testing.assert_allclose(chess[[0, 1, 9]], [[0, 0, 0], [0.025, 0, 0], [0, 0.025, 0]])
    acircles = parse_board("acircles:4x11:20mm").object_points()
    np.testing.assert_allclose(acircles[[0, 1, 4]], [[0, 0, 0], [0.04, 0, 0], [0.02, 0.02, 0]])
    assert board_from_mapping({"spec": "chessboard:9x6:80mm"}) == BoardSpec("chessboard", 9, 6, 0.08)


@pytest.mark.parametrize("spec, match", [
    ("chess:9x6:25mm", "not understood"), ("chessboard:9-6:25mm", "COLSxROWS"), ("chessboard:9x6:25in", "mm, cm"),
    ("chessboard:2x6:25mm", "at least 3x3"), ("charuco:5x7:40mm:50mm:DICT_5X5_100", "smaller than the square"),
    ("charuco:5x7:40mm:30mm:DICT_NOPE", "unknown ArUco"), ("", "board spec must be"),
    ("chessboard:9x6:0.05", r"size '0.05' has no unit; write it with mm, cm or m \(e.g. 0.05m or 0.05mm\)"),
    ("charuco:5x7:40mm:30:DICT_5X5_100", "'30' has no unit"),
])
def test_bad_board_specs(spec, match):
    with pytest.raises(InputError, match=match):
        parse_board(spec)


def test_json_round_trip_mono_and_stereo_with_provenance(stereo, tmp_path):
    path = tmp_path / "cal.json"
    save_calibration(path, stereo.left)
    mono = load_calibration(path)
    _same_camera(mono.camera, stereo.left.camera, 0)
    assert mono.std == stereo.left.std and mono.views == stereo.left.views
    assert mono.provenance == json.loads(json.dumps(stereo.left.provenance))
    assert mono.pixel_pitch_mm == 0.0044
    names, cov = intrinsic_covariance(mono)  # σ recomputed from the file alone
    assert np.sqrt(cov[names.index("fx"), names.index("fx")]) == pytest.approx(mono.std["fx"], rel=1e-3)
    rect = rectify_stereo(stereo, 0.5)
    save_calibration(path, stereo, rect)
    back, rect_back = load_calibration_with_rectification(path)
    assert isinstance(back, StereoCalibration)
    np.testing.assert_allclose(back.R_right_left, stereo.R_right_left, atol=1e-12)
    np.testing.assert_allclose(back.t_right_left_m, stereo.t_right_left_m, atol=1e-15)
    assert back.std == stereo.std and back.pairs == stereo.pairs
    assert back.epipolar_error_px == pytest.approx(stereo.epipolar_error_px)
    assert back.left.provenance["stereo"]["pairs"][0]["name"] == "pair00"
    np.testing.assert_allclose(rect_back.P2, rect.P2)
    assert rect_back.roi_left == rect.roi_left and rect_back.alpha == 0.5
    assert not list(tmp_path.glob(".*tmp"))  # atomic write leaves no temp file


def test_json_bad_files(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="bad.json: not valid JSON"):
        load_calibration(bad)
    bad.write_text(json.dumps({"format": "other"}))
    with pytest.raises(InputError, match="not a stereotrack calibration"):
        load_calibration(bad)


def test_opencv_yaml_round_trip(stereo, tmp_path):
    path = tmp_path / "left.yml"
    write_opencv_yaml(path, stereo.left)
    back = read_opencv_yaml(path, "left")
    _same_camera(back.camera, stereo.left.camera)
    assert back.rms_px == pytest.approx(stereo.left.rms_px) and back.board == stereo.left.board
    assert back.per_view_rms_px == pytest.approx(stereo.left.per_view_rms_px, rel=1e-6)
    spath = tmp_path / "stereo.yaml"
    write_opencv_yaml(spath, stereo)
    sback = read_opencv_yaml(spath)
    _same_camera(sback.right.camera, stereo.right.camera)
    np.testing.assert_allclose(sback.t_right_left_m, stereo.t_right_left_m, atol=1e-12)
    assert isinstance(read_calibration_file(spath), StereoCalibration)


def test_thesis_json_round_trip(stereo, tmp_path):
    write_thesis_camera(tmp_path / "1.json", stereo.left)
    write_thesis_camera(tmp_path / "2.json", stereo.right)
    write_thesis_stereo(tmp_path / "s.json", stereo)
    left = read_thesis_camera(tmp_path / "1.json", "left", 1024, 768)
    right = read_thesis_camera(tmp_path / "2.json", "right", 1024, 768)
    _same_camera(left.camera, stereo.left.camera)
    back = read_thesis_stereo(tmp_path / "s.json", left, right)
    np.testing.assert_allclose(back.t_right_left_m, stereo.t_right_left_m, atol=1e-12)
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["fundamental_matrix"][2][2] == pytest.approx(1.0)


def test_colmap_round_trip(stereo, tmp_path):
    path = tmp_path / "cameras.txt"
    write_colmap_cameras(path, [stereo.left, stereo.right])
    text = path.read_text()
    assert "1 OPENCV 1024 768" in text
    back = read_colmap_cameras(path, ["left", "right"])
    _same_camera(back[0].camera, stereo.left.camera)
    _same_camera(back[1].camera, stereo.right.camera)
    k3 = Calibration(stereo.left.camera.with_distortion([-0.1, 0.02, 0, 0, 0.01]), {}, 0.0)
    write_colmap_cameras(path, [k3])
    assert "FULL_OPENCV" in path.read_text()
    _same_camera(read_colmap_cameras(path)[0].camera, k3.camera)
    prism = Calibration(stereo.left.camera.with_distortion(np.zeros(12)), {}, 0.0)
    with pytest.raises(InputError, match="no COLMAP model"):
        write_colmap_cameras(path, [prism])


def test_anipose_round_trip(stereo, tmp_path):
    path = tmp_path / "calibration.toml"
    write_anipose_toml(path, stereo)
    back = read_anipose_toml(path)
    _same_camera(back.left.camera, stereo.left.camera)
    _same_camera(back.right.camera, stereo.right.camera)
    np.testing.assert_allclose(back.R_right_left, stereo.R_right_left, atol=1e-12)
    np.testing.assert_allclose(back.t_right_left_m, stereo.t_right_left_m, atol=1e-12)
    mm = path.read_text().replace('units = "m"', 'units = "mm"')
    path.write_text(mm)
    assert read_anipose_toml(path).baseline_m == pytest.approx(stereo.baseline_m * 1e-3)


def test_real_reference_files(shared_data):
    ref = read_opencv_yaml(shared_data / "opencv_stereo_chessboard_9x6" / "left_intrinsics.yml", "left")
    assert ref.camera.fx == pytest.approx(535.91573396163199) and ref.rms_px == pytest.approx(0.39259, abs=1e-5)
    with pytest.raises(InputError, match="image_width/image_height missing"):
        read_opencv_yaml(shared_data / "opencv_stereo_chessboard_9x6" / "intrinsics.yml")
    with pytest.raises(InputError, match="no R, T"):
        read_opencv_yaml(shared_data / "opencv_stereo_chessboard_9x6" / "intrinsics.yml", size_px=(640, 480))
    thesis = shared_data / "thesis_calib_results_16_38_43cm"
    left = read_thesis_camera(thesis / "1" / "16.json", "left")
    right = read_thesis_camera(thesis / "2" / "16.json", "right")
    st = read_thesis_stereo(thesis / "stereo_calib_results" / "16.json", left, right)
    assert st.baseline_m == pytest.approx(0.1664, abs=5e-4) and st.rms_px == pytest.approx(1.659, abs=1e-3)
    assert read_calibration_file(thesis / "1" / "43.json").camera.width_px == 640


def test_photogrammetric_units_match_table1_convention():
    # a camera built from the paper's left-camera Table 1 row (PhotoModeler correction r_u = r_d (1+K1 r² + K2 r⁴))
    pitch, c_mm, K1, K2 = 0.0044, 5.79, 7.282e-3, 2.444e-4
    r_d = np.linspace(1e-3, 0.6, 400)
    r_u = r_d * (1 + K1 * c_mm**2 * r_d**2 + K2 * c_mm**4 * r_d**4)
    A = np.stack([r_u**2, r_u**4], axis=1)
    (k1, k2), *_ = np.linalg.lstsq(A, r_d / r_u - 1.0, rcond=None)
    f = c_mm / pitch
    cam = CameraModel("left", 1024, 768, [[f, 0, 3.03 / pitch - 0.5], [0, f, 2.09 / pitch - 0.5], [0, 0, 1]],
                      [k1, k2, 0, 0, 0])
    p = photogrammetric_parameters(Calibration(cam, {"fx": 1.0, "cx": 0.5, "k1": 1e-3}, 0.2), pixel_pitch_mm=pitch)
    assert p.c_mm == pytest.approx(5.79) and p.x0_mm == pytest.approx(3.03) and p.y0_mm == pytest.approx(2.09)
    assert p.K1 == pytest.approx(K1, rel=0.06) and p.K2 == pytest.approx(K2, rel=0.5)
    assert p.sigma_c_mm == pytest.approx(pitch) and p.sigma_K1 > 0
    by_width = photogrammetric_parameters(Calibration(cam, {}, 0.2), sensor_width_mm=1024 * pitch)
    assert by_width.c_mm == pytest.approx(p.c_mm)
    assert "Left" not in format_table1([p]) and "5.7900" in format_table1([p])
    with pytest.raises(InputError, match="pixel pitch"):
        photogrammetric_parameters(Calibration(cam, {}, 0.2))
