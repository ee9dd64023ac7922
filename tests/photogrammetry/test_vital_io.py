"""Kitware VITAL scene files: frames.txt, tracks.txt, ASCII PLY landmarks; malformed files name the line."""

from __future__ import annotations

import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.vital_io import read_frames_txt, read_ply_vertices, read_tracks_txt

PLY = """ply
format ascii 1.0
comment written by VITAL
element vertex 2
property float x
property float y
property float z
property uint track_id
end_header
1.5 2 -0.25 7
3 4 5 9
"""


def test_tracks_frames_and_ply(tmp_path):
    (tmp_path / "frames.txt").write_text("frames/G328.png\nframes/G336.png\n")
    (tmp_path / "tracks.txt").write_text("7 1 10.5 20.25 1 1 0 255 255 255 0\n7 2 30 40 1 1 0 255 255 255 0\n")
    (tmp_path / "l.ply").write_text(PLY)
    names = read_frames_txt(tmp_path / "frames.txt")
    assert names == ("G328", "G336")
    tracks = read_tracks_txt(tmp_path / "tracks.txt", names)
    assert tracks.track_id.tolist() == [7, 7] and tracks.frame.tolist() == [0, 1]
    np.testing.assert_array_equal(tracks.uv_px, [[10.5, 20.25], [30, 40]])
    ply = read_ply_vertices(tmp_path / "l.ply")
    assert ply["track_id"].tolist() == [7, 9] and ply["z"].tolist() == [-0.25, 5]


def test_malformed(tmp_path):
    (tmp_path / "t.txt").write_text("7 1 10 20\n7 3 1 2\n")
    with pytest.raises(InputError, match="line 2: frame index 3 outside 1..2"):
        read_tracks_txt(tmp_path / "t.txt", ("a", "b"))
    (tmp_path / "u.txt").write_text("7 x 10 20\n")
    with pytest.raises(InputError, match="u.txt, line 1: expected 'track_id frame_index x y"):
        read_tracks_txt(tmp_path / "u.txt", ("a",))
    (tmp_path / "b.ply").write_text(PLY.replace("ascii", "binary_little_endian"))
    with pytest.raises(InputError, match="only ASCII PLY"):
        read_ply_vertices(tmp_path / "b.ply")
    (tmp_path / "c.ply").write_text(PLY.replace("3 4 5 9\n", ""))
    with pytest.raises(InputError, match="2 vertices of 4 numbers"):
        read_ply_vertices(tmp_path / "c.ply")
