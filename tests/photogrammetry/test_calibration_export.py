"""``stereotrack calibrate --export``: the interop writers from the command line, each file read back; the thesis
stereo JSON recognised by ``read_calibration_file``."""

from __future__ import annotations

import numpy as np
import pytest

from photogrammetry.calibration import interop
from photogrammetry.calibration.io_json import save_calibration
from photogrammetry.camera import StereoCalibration
from photogrammetry.cli import main
from tests.photogrammetry._synthetic_rig import make_rig


def test_export_writes_every_format_and_each_reads_back(tmp_path, capsys):
    stereo = make_rig(n_epochs=3).stereo
    save_calibration(tmp_path / "rig.json", stereo)
    out = tmp_path / "copy.json"
    code = main(["calibrate", "--board", "chessboard:9x6:25mm", "--left", str(tmp_path / "rig.json"), "--out", str(out),
                 "--export", "opencv-yaml,colmap,anipose,thesis"])
    assert code == 0, capsys.readouterr().err
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["copy.json", "copy.yml", "copy_anipose.toml", "copy_cameras.txt", "copy_thesis_left.json",
                     "copy_thesis_right.json", "copy_thesis_stereo.json", "rig.json"]
    yml = interop.read_opencv_yaml(tmp_path / "copy.yml")
    ani = interop.read_anipose_toml(tmp_path / "copy_anipose.toml")
    for back in (yml, ani):
        assert isinstance(back, StereoCalibration)
        np.testing.assert_allclose(back.R_right_left, stereo.R_right_left, atol=1e-12)
        np.testing.assert_allclose(back.t_right_left_m, stereo.t_right_left_m, atol=1e-12)
        np.testing.assert_allclose(back.left.camera.K, stereo.left.camera.K, atol=1e-9)
    colmap = interop.read_colmap_cameras(tmp_path / "copy_cameras.txt")
    np.testing.assert_allclose(colmap[1].camera.K, stereo.right.camera.K, atol=1e-9)
    thesis = interop.read_thesis_stereo(tmp_path / "copy_thesis_stereo.json",
                                        interop.read_thesis_camera(tmp_path / "copy_thesis_left.json", "left"),
                                        interop.read_thesis_camera(tmp_path / "copy_thesis_right.json", "right"))
    np.testing.assert_allclose(thesis.t_right_left_m, stereo.t_right_left_m, atol=1e-12)


def test_export_of_an_unknown_format_or_anipose_of_one_camera_is_one_line(tmp_path, capsys):
    cal = make_rig(n_epochs=3).calibrations["left"]
    save_calibration(tmp_path / "left.json", cal)
    base = ["calibrate", "--board", "chessboard:9x6:25mm", "--left", str(tmp_path / "left.json"), "--out",
            str(tmp_path / "o.json")]
    assert main(base + ["--export", "opencv-yaml,kalibr"]) == 2
    err = capsys.readouterr().err
    assert "unknown format(s) ['kalibr']; expected some of opencv-yaml, colmap, anipose, thesis" in err
    assert main(base + ["--export", "anipose"]) == 2
    assert "needs a stereo pair" in capsys.readouterr().err and not (tmp_path / "o.json").exists()


@pytest.mark.shared_data
def test_the_thesis_stereo_json_is_read_with_its_cameras(shared_data, tmp_path):
    folder = shared_data / "thesis_calib_results_16_38_43cm"
    stereo = interop.read_calibration_file(folder / "stereo_calib_results" / "43.json")
    assert isinstance(stereo, StereoCalibration)
    assert stereo.baseline_m == pytest.approx(0.4393, abs=1e-4)  # the README's abs(T) 439.3 mm
    assert stereo.left.camera.K[0, 0] == interop.read_thesis_camera(folder / "1" / "43.json", "l").camera.K[0, 0]
    lonely = tmp_path / "stereo_calib_results" / "43.json"
    lonely.parent.mkdir()
    lonely.write_bytes((folder / "stereo_calib_results" / "43.json").read_bytes())
    with pytest.raises(Exception, match="holds no intrinsics"):
        interop.read_calibration_file(lonely)
