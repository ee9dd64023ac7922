"""``stereotrack track``: tracks table, overlay video, contact sheet, bad input as one-line errors."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.cli import main
from tracking.human.tracks_io import read_tracks_csv


def _helpers():
    spec = importlib.util.spec_from_file_location("_human_helpers", Path(__file__).with_name("_human_helpers.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules["_human_helpers"] = mod
    spec.loader.exec_module(mod)
    return mod


def test_track_command_writes_table_overlay_and_sheet(tmp_path, capsys):
    H = _helpers()
    frames, truth = H.render(H.SceneSpec(n_frames=50, walkers=[H.Walker((-10, 200), (35, -2), height_px=80)]))
    video = H.write_video(tmp_path / "cam.avi", frames)
    out, overlay, sheet = tmp_path / "tracks.csv", tmp_path / "overlay.avi", tmp_path / "sheet.png"
    code = main(["track", str(video), "--out", str(out), "--overlay", str(overlay), "--sheet", str(sheet)])
    assert code == 0
    table = read_tracks_csv(out)
    assert table.track_ids() == [1] and len(table) > 30
    cap = cv2.VideoCapture(str(overlay))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 50
    cap.release()
    assert cv2.imread(str(sheet)) is not None
    assert "1 tracks" in capsys.readouterr().out


def test_track_command_bad_input_is_one_line_error(tmp_path, capsys):
    empty = tmp_path / "empty.avi"
    empty.write_bytes(b"")
    assert main(["track", str(empty), "--out", str(tmp_path / "t.csv")]) == 2
    err = capsys.readouterr().err
    assert "empty.avi" in err and len(err.strip().splitlines()) == 1
    assert main(["track", str(empty), "--out", str(tmp_path / "no" / "t.csv")]) == 2
    assert "folder does not exist" in capsys.readouterr().err
    frames = [np.zeros((48, 64, 3), np.uint8)] * 3
    _helpers().write_video(tmp_path / "tiny.avi", frames)
    assert main(["track", str(tmp_path / "tiny.avi"), "--out", str(tmp_path / "t.csv"), "--overlay",
                 str(tmp_path / "o.mp4")]) == 2
