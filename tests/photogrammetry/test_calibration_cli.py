"""``stereotrack calibrate`` end to end: summary, files written, one-line errors with exit 2 and no output."""

from __future__ import annotations

import json
import shutil

import pytest

from photogrammetry.calibration.io_json import load_calibration
from photogrammetry.camera import StereoCalibration
from photogrammetry.cli import main

BOARD = "chessboard:9x6:25mm"


@pytest.fixture(scope="module")
def folder(shared_data):
    return shared_data / "opencv_stereo_chessboard_9x6"


def test_stereo_run_writes_json_and_figure(folder, tmp_path, capsys):
    out, fig = tmp_path / "calibration.json", tmp_path / "calibration.png"
    code = main(["calibrate", "--board", BOARD, "--left", str(folder / "left*.jpg"), "--right",
                 str(folder / "right*.jpg"), "--out", str(out), "--figure", str(fig), "--pixel-pitch-mm", "0.006",
                 "--rectify", "0"])
    text = capsys.readouterr().out
    assert code == 0
    assert "c (mm)" in text and "baseline 8" in text and "left" in text and "right" in text
    cal = load_calibration(out)
    assert isinstance(cal, StereoCalibration) and abs(cal.baseline_m - 0.0834) < 0.001
    assert json.loads(out.read_text())["rectification"]["alpha"] == 0.0
    assert fig.read_bytes()[:4] == b"\x89PNG"


def test_left_from_a_calibration_file_plus_stereo_pairs(folder, tmp_path, capsys):
    out = tmp_path / "rig.json"
    code = main(["calibrate", "--board", BOARD, "--left", str(folder / "left_intrinsics.yml"), "--right",
                 str(folder / "right*.jpg"), "--stereo-left", str(folder / "left*.jpg"), "--stereo-right",
                 str(folder / "right*.jpg"), "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    cal = load_calibration(out)
    assert cal.left.camera.fx == 535.91573396163199 and abs(cal.baseline_m - 0.0834) < 0.0015
    assert main(["calibrate", "--board", BOARD, "--left", str(out), "--out", str(tmp_path / "copy.json")]) == 0
    assert isinstance(load_calibration(tmp_path / "copy.json"), StereoCalibration)


def _error(argv, capsys, tmp_path) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("stereotrack: error:") and "\n" not in err
    assert not (tmp_path / "out.json").exists()
    return err


def test_bad_inputs_exit_2_with_one_line_and_no_output(folder, tmp_path, capsys):
    out = str(tmp_path / "out.json")
    base = ["calibrate", "--out", out]
    err = _error(base + ["--board", "chessboard:8x6:25mm", "--left", str(folder / "left*.jpg")], capsys, tmp_path)
    assert "left01.jpg" in err and "INNER corners" in err
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    for name in ("left01.jpg", "left02.jpg"):
        shutil.copy(folder / name, imgs / name)
    err = _error(base + ["--board", BOARD, "--left", str(imgs / "*.jpg")], capsys, tmp_path)
    assert "only 2 usable view" in err
    (imgs / "broken.jpg").write_bytes(b"\xff\xd8 not really")
    err = _error(base + ["--board", BOARD, "--left", str(imgs / "*.jpg")], capsys, tmp_path)
    assert "broken.jpg: cannot read" in err
    err = _error(base + ["--board", BOARD, "--left", str(folder / "left*.jpg"), "--right",
                         str(folder / "right*.jpg"), "--stereo-left", str(folder / "left0*.jpg"),
                         "--stereo-right", str(folder / "right*.jpg")], capsys, tmp_path)
    assert "13 right images but 9 left images" in err
    err = _error(base + ["--board", "chessboard:9x6", "--left", str(folder / "left*.jpg")], capsys, tmp_path)
    assert "not understood" in err
    err = _error(base + ["--board", BOARD, "--left", str(tmp_path / "nothing*.png")], capsys, tmp_path)
    assert "no file matches" in err
