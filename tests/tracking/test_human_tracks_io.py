"""tracking.human.tracks_io: the tracks table, CSV round trip, atomic write, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from tracking.errors import InputError
from tracking.human.tracks_io import (
    COLUMNS,
    TracksTable,
    format_tracks_csv,
    parse_tracks_csv,
    read_tracks_csv,
    write_tracks_csv,
)

ROWS = [(0, 0.0, 1, 10.25, 20.5, 5.0, 6.0, 10.0, 30.0, 0.04, -0.01, 0.09, "confirmed"),
        (1, 0.1, 1, 11.0, 20.0, 6.0, 6.0, 10.0, 30.0, 2.5, 0.0, 2.5, "coasting"),
        (1, 0.1, 2, 100.0, 50.0, 90.0, 20.0, 20.0, 60.0, 0.05, 0.0, 0.07, "tentative"),
        (2, 0.2, 1, 12.0, 20.0, 7.0, 6.0, 10.0, 30.0, 9.0, 0.0, 9.0, "lost")]


def test_round_trip_through_csv(tmp_path):
    table = TracksTable.from_rows(ROWS)
    path = write_tracks_csv(table, tmp_path / "tracks.csv", comments=["video: left.avi", "size 1024x768"])
    text = path.read_text()
    assert text.splitlines()[2] == ",".join(COLUMNS)
    back = read_tracks_csv(path)
    assert len(back) == 4 and back.track_ids() == [1, 2]
    assert np.allclose(back.uv_px, table.uv_px) and np.allclose(back.cov_px2, table.cov_px2)
    assert back.state.tolist() == table.state.tolist() and back.frame.tolist() == [0, 1, 1, 2]
    assert len(back.of_track(1)) == 3
    assert not list(tmp_path.glob(".*tmp"))  # no temporary file left behind


def test_columns_in_any_order_and_empty_table():
    text = format_tracks_csv(TracksTable.from_rows(ROWS[:1]))
    header, row = text.strip().splitlines()
    cols, vals = header.split(","), row.split(",")
    order = list(reversed(range(len(cols))))
    swapped = ",".join(cols[i] for i in order) + "\n" + ",".join(vals[i] for i in order) + "\n"
    assert parse_tracks_csv(swapped).rows()[0][3] == pytest.approx(10.25)
    empty = parse_tracks_csv(",".join(COLUMNS) + "\n")
    assert len(empty) == 0 and empty.cov_px2.shape == (0, 2, 2)


def test_bad_tables_raise():
    with pytest.raises(InputError, match="lacks columns"):
        parse_tracks_csv("frame,t_s\n0,0\n", "x.csv")
    with pytest.raises(InputError, match="row 2"):
        parse_tracks_csv(",".join(COLUMNS) + "\n0,0,1,a,2,3,4,5,6,1,0,1,confirmed\n", "x.csv")
    with pytest.raises(InputError, match="state"):
        TracksTable.from_rows([ROWS[0][:12] + ("walking",)])
    with pytest.raises(InputError, match="NaN"):
        TracksTable.from_rows([(0, 0.0, 1, np.nan, 1, 1, 1, 1, 1, 1, 0, 1, "confirmed")])
    with pytest.raises(InputError, match="not found"):
        read_tracks_csv("/nonexistent/tracks.csv")
    with pytest.raises(InputError, match="folder"):
        write_tracks_csv(TracksTable.from_rows(ROWS), "/nonexistent/dir/tracks.csv")
    with pytest.raises(InputError, match="empty"):
        parse_tracks_csv("# only a comment\n")


def test_head_columns_round_trip_and_old_tables_read_with_nan_heads(tmp_path):
    head = (12.5, 3.5, 1.1, 0.0, 1.2)
    rows = [ROWS[0] + head, ROWS[1]]  # a measured head, and a predicted row without one
    back = read_tracks_csv(write_tracks_csv(TracksTable.from_rows(rows), tmp_path / "t.csv"))
    assert np.allclose(back.head_px[0], [12.5, 3.5]) and np.allclose(back.head_cov_px2[0], [[1.1, 0], [0, 1.2]])
    assert np.all(np.isnan(back.head_px[1])) and np.all(np.isnan(back.head_cov_px2[1]))
    old = "\n".join([",".join(COLUMNS[:13]), "0,0.0,1,10,20,5,6,10,30,0.04,0,0.09,confirmed"])
    table = parse_tracks_csv(old)
    assert len(table) == 1 and np.all(np.isnan(table.head_px))
