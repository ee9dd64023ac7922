"""The exports carry UTC times whenever the job knows them: given, or estimated from the GNSS log."""

from __future__ import annotations

import datetime as dt
from types import SimpleNamespace

import gpxpy
import numpy as np

from georef.exports import write_gpx
from georef.local_frame import LocalFrame
from photogrammetry.pipeline.stage_georef import export_start_time
from photogrammetry.points import Trajectory


def _config(start: str | None):
    return SimpleNamespace(source="p.toml", gnss=SimpleNamespace(video_start_utc=start))


def test_the_start_time_is_given_or_estimated_or_absent():
    rtk = {"status": "compared", "video_start_utc": "2014-06-12T10:00:00.350Z", "clock_offset_sigma_s": 0.03}
    t0, source = export_start_time(_config(None), rtk)
    assert t0 == dt.datetime(2014, 6, 12, 10, 0, 0, 350000, tzinfo=dt.UTC) and "estimated" in source
    t0, source = export_start_time(_config("2014-06-12T10:00:00Z"), rtk)
    assert t0 == dt.datetime(2014, 6, 12, 10, tzinfo=dt.UTC) and source == "[gnss] video_start_utc"
    assert export_start_time(_config(None), {"status": "failed", "reason": "x"}) == (None, None)


def test_gpx_points_carry_their_times(tmp_path):
    traj = Trajectory(1, np.array([0.0, 0.5]), np.array([0, 5]), np.zeros((2, 3)), np.tile(np.eye(3) * 1e-4, (2, 1, 1)),
                      np.array([2, 2]))
    t0 = dt.datetime(2014, 6, 12, 10, 0, 0, 350000, tzinfo=dt.UTC)
    path = write_gpx(tmp_path / "t.gpx", [traj], LocalFrame(37.97, 23.78, 236.0), t0)
    points = gpxpy.parse(path.read_text()).tracks[0].segments[0].points
    assert [p.time.replace(tzinfo=dt.UTC) for p in points] == [t0, t0 + dt.timedelta(seconds=0.5)]
