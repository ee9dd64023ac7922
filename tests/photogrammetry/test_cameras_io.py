"""Camera readers: every format round-trips (write → read → the same pixels) and refuses malformed files."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.calibration.io_json import save_calibration
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.cameras_io import PosedCamera, read_camera, size_from_principal_point
from photogrammetry.cameras_io.aniposelib import write_anipose
from photogrammetry.cameras_io.colmap import write_colmap
from photogrammetry.cameras_io.krtd import read_krtd, write_krtd
from photogrammetry.cameras_io.opencv_fs import write_opencv
from photogrammetry.cameras_io.stereotrack_json import write_poses_json
from photogrammetry.errors import InputError
from photogrammetry.poses import invert

sys.path.insert(0, str(Path(__file__).parent))
from _posed_cameras import ring, scene_points  # noqa: E402

X = scene_points(50)


def _same_projection(a: PosedCamera, b: PosedCamera, atol_px: float = 1e-9) -> None:
    np.testing.assert_allclose(b.project(X), a.project(X), atol=atol_px)


def test_krtd_round_trip(tmp_path):
    cam = ring(1)[0]
    write_krtd(tmp_path / "c.krtd", cam)
    back = read_camera("c", [tmp_path / "c.krtd"], size_px=(1280, 960))
    _same_projection(cam, back)
    assert back.camera.size == (1280, 960) and back.world_unit is None


def test_krtd_two_coefficients_and_size_from_principal_point(tmp_path):
    (tmp_path / "g.krtd").write_text("1460 0 959.5\n0 1460 535.5\n0 0 1\n\n1 0 0\n0 1 0\n0 0 1\n\n0 0 10\n\n"
                                     "-0.35 0.12\n")
    cam = read_krtd("G", tmp_path / "g.krtd")
    assert cam.camera.dist.tolist() == [-0.35, 0.12, 0.0, 0.0] and cam.camera.size == (1920, 1072)
    assert size_from_principal_point(np.array([[1, 0, 960.0], [0, 1, 540.0], [0, 0, 1]])) == (1920, 1080)


@pytest.mark.parametrize("split", [False, True])
@pytest.mark.parametrize("suffix", [".yml", ".xml"])
def test_opencv_filestorage_round_trip(tmp_path, suffix, split):
    cam = ring(2)[1]
    intr, extr = tmp_path / f"intr{suffix}", tmp_path / f"extr{suffix}"
    write_opencv(intr, cam, extr if split else None)
    back = read_camera("x", [intr, extr] if split else [intr])
    _same_projection(cam, back)
    assert back.world_unit == "m" and back.camera.size == (1280, 960)


def test_colmap_round_trip_by_image_name(tmp_path):
    cams = ring(3, dist=(-0.1, 0.02, 1e-3, -1e-3, 0.0))
    write_colmap(tmp_path, cams)
    for cam in cams:
        _same_projection(cam, read_camera(cam.name, [tmp_path]), 1e-7)  # quaternions: ~1e-16 rad
    back = read_camera("cam2", [tmp_path / "cameras.txt", tmp_path / "images.txt"])
    np.testing.assert_allclose(back.camera.K, cams[2].camera.K)


def test_anipose_round_trip(tmp_path):
    cams = ring(3)
    write_anipose(tmp_path / "calibration.toml", cams, units="m")
    for cam in cams:
        back = read_camera(cam.name, [tmp_path / "calibration.toml"])
        _same_projection(cam, back, 1e-8)
        assert back.world_unit == "m"
    assert read_camera("cam_1", [tmp_path / "calibration.toml"]).camera.name == "cam_1"


def test_stereotrack_stereo_json_and_poses_json(tmp_path):
    left, right = ring(2)
    cal = [Calibration(CameraModel(n, 1280, 960, c.camera.K, c.camera.dist), {}, 0.3)
           for n, c in zip(("left", "right"), (left, right))]
    T_rl = right.T_cam_world @ invert(left.T_cam_world)
    save_calibration(tmp_path / "stereo.json", StereoCalibration(cal[0], cal[1], T_rl[:3, :3], T_rl[:3, 3], 0.3))
    r = read_camera("right", [tmp_path / "stereo.json"])
    assert r.world_frame == "stereo-left" and r.world_unit == "m"
    np.testing.assert_allclose(r.T_cam_world, T_rl, atol=1e-12)
    write_poses_json(tmp_path / "poses.json", ["left", "right"], [left.T_cam_world, right.T_cam_world], "local-enu")
    save_calibration(tmp_path / "left.json", cal[0])
    back = read_camera("left", [tmp_path / "left.json", tmp_path / "poses.json"])
    _same_projection(left, back)
    assert back.world_frame == "local-enu"


@pytest.mark.parametrize("name,text,match", [
    ("a.krtd", "1 0 0\n0 1 0\n0 0 1\n", "found 9 numbers"),
    ("b.krtd", "1 0 x\n", "not a KRTD file"),
    ("c.krtd", "100 0 50\n0 100 50\n0 0 1\n\n1 0 0\n0 1 0\n0 0 2\n\n0 0 1\n", "not a rotation"),
    ("d.toml", "[cam_0\n", "not valid TOML"),
    ("e.toml", '[cam_0]\nname = "e"\nsize = [10, 10]\n', "lacks 'matrix'"),
    ("f.yml", "%YAML:1.0\n---\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
              "   data: [100., 0., 50., 0., 100., 50., 0., 0., 1.]\n", "no 'rvec' or 'R'"),
    ("g.json", "{", "not valid JSON"),
    ("h.foo", "x", "unknown camera file type"),
])
def test_malformed_files_say_which_and_why(tmp_path, name, text, match):
    (tmp_path / name).write_text(text)
    with pytest.raises(InputError, match=match) as info:
        read_camera(name.split(".")[0], [tmp_path / name])
    assert name in str(info.value) or "JSON" in str(info.value)


def test_colmap_errors(tmp_path):
    write_colmap(tmp_path, ring(2))
    with pytest.raises(InputError, match="no image named 'nope'.*cam0, cam1"):
        read_camera("nope", [tmp_path])
    (tmp_path / "cameras.txt").write_text("1 OPENCV_FISHEYE 10 10 1 2 3 4 5 6 7 8\n2 OPENCV 10 10 1 2 3\n")
    with pytest.raises(InputError, match="OPENCV_FISHEYE' not supported"):
        read_camera("cam0", [tmp_path])
    with pytest.raises(InputError, match="OPENCV has 8 parameters, the line has 3"):
        read_camera("cam1", [tmp_path])
    with pytest.raises(InputError, match="not found"):
        read_camera("cam1", [tmp_path / "missing.txt"])


def test_one_camera_json_without_pose_names_the_fix(tmp_path):
    save_calibration(tmp_path / "left.json", Calibration(ring(1)[0].camera, {}, 0.3))
    with pytest.raises(InputError, match="poses.json"):
        read_camera("left", [tmp_path / "left.json"])


def test_opencv_rotation_matrix_and_T_keys_without_image_size(tmp_path):
    """``R`` (3x3) + ``T`` instead of rvec/tvec, no image size (from the principal point), written by cv2."""
    import cv2

    cam = ring(1)[0]
    fs = cv2.FileStorage(str(tmp_path / "c.xml"), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", cam.camera.K)
    fs.write("distortion_coefficients", cam.camera.dist)
    fs.write("R", cam.T_cam_world[:3, :3])
    fs.write("T", cam.T_cam_world[:3, 3].reshape(3, 1))
    fs.release()
    back = read_camera("c", [tmp_path / "c.xml"])
    _same_projection(cam, back)
    assert back.world_unit is None and back.camera.size == size_from_principal_point(cam.camera.K)
    write_opencv(tmp_path / "i.yml", cam, tmp_path / "e.yml")
    with pytest.raises(InputError, match="'camera_matrix' is also in"):
        read_camera("c", [tmp_path / "i.yml", tmp_path / "c.xml"])
