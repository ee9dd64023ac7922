"""GNSS readers: NMEA (real Trimble log vs gpsd's decoding; checksums; dates; random bytes), RTKLIB .pos in
both time formats, CSV and GPX logs, bad input."""

from __future__ import annotations

import datetime as dt
import json
import sys
from pathlib import Path

import gpxpy.gpx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from georef.gnss import read_log, select_quality
from georef.gnss.nmea import read_nmea
from photogrammetry.errors import InputError

sys.path.insert(0, str(Path(__file__).parent))
from _georef_helpers import nmea_lines, write_lines  # noqa: E402


def test_trimble_log_matches_gpsd(shared_data):
    folder = shared_data / "gnss_gpsd_trimble_rtk_nmea"
    log = read_nmea(folder / "nmea-rtk.log")
    assert len(log) == 122 and log.counts() == {"dgps": 104, "rtk-fixed": 18}
    assert log.skipped["checksum"] == 0 and log.skipped["malformed"] == 0
    tpv = [json.loads(s) for s in (folder / "nmea-rtk.log.chk").read_text().splitlines() if '"TPV"' in s]
    gpsd = {round(dt.datetime.fromisoformat(r["time"].replace("Z", "+00:00")).timestamp(), 2): r
            for r in tpv if "time" in r}
    assert sum(r["status"] == 3 for r in tpv) == 18
    fixed = select_quality(log, ("rtk-fixed",))
    for k in range(len(fixed)):
        ref = gpsd[round(fixed.t_s[k], 2)]
        assert ref["status"] == 3
        assert abs(ref["lat"] - fixed.lonlath[k, 1]) < 1e-8 and abs(ref["lon"] - fixed.lonlath[k, 0]) < 1e-8
        assert abs(ref["altHAE"] - fixed.lonlath[k, 2]) < 1e-3
    assert dt.datetime.fromtimestamp(log.t_s[0], dt.UTC) == dt.datetime(2020, 3, 18, 13, 28, 19, 600000, dt.UTC)


def test_checksum_errors_counted_and_dates_roll_over_midnight(tmp_path):
    t0 = dt.datetime(2024, 12, 31, 23, 59, 59, tzinfo=dt.UTC).timestamp()
    t = t0 + 0.5 * np.arange(6)
    llh = np.column_stack([np.full(6, 23.78), np.full(6, 37.97), np.linspace(200, 201, 6)])
    lines = nmea_lines(t, llh, quality=np.array([4, 4, 5, 4, 0, 4]))
    lines[2] = lines[2][:-2] + ("00" if not lines[2].endswith("00") else "11")  # corrupt one GGA checksum
    lines.insert(3, "garbage \x7f line")
    lines.insert(0, "$GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1*39")
    log = read_nmea(write_lines(tmp_path / "roll.nmea", lines))
    assert log.skipped["checksum"] == 1 and log.skipped["no-fix"] == 1 and log.skipped["malformed"] == 1
    # epochs 1 (bad checksum) and 4 (quality 0) are skipped; the float fix (index 2) is kept
    assert len(log) == 4 and np.allclose(log.t_s, t[[0, 2, 3, 5]])
    assert log.quality.tolist() == ["rtk-fixed", "rtk-float", "rtk-fixed", "rtk-fixed"]
    days = {dt.datetime.fromtimestamp(v, dt.UTC).date() for v in log.t_s}
    assert days == {dt.date(2024, 12, 31), dt.date(2025, 1, 1)}
    assert np.allclose(log.lonlath[:, 2], llh[[0, 2, 3, 5], 2], atol=1e-4)


def test_nmea_without_rmc_is_time_of_day(tmp_path):
    t = dt.datetime(2024, 5, 1, 10, 0, 0, tzinfo=dt.UTC).timestamp() + np.arange(3)
    llh = np.tile([23.78, 37.97, 200.0], (3, 1))
    log = read_nmea(write_lines(tmp_path / "gga.nmea", nmea_lines(t, llh, rmc=False)))
    assert log.time_scale == "UTC-time-of-day" and np.allclose(log.t_s, 36000 + np.arange(3))


@pytest.mark.parametrize(("content", "pattern"), [
    (b"", "line 1: empty NMEA log"),
    (bytes(range(256)) * 4, "line 1: .*NMEA log"),
    (b"\x89PNG\r\n\x1a\n" + b"\xff" * 100, "line 1: binary or non-NMEA data"),
])
def test_empty_or_binary_log_is_one_line_error(tmp_path, content, pattern):
    p = tmp_path / "bad.nmea"
    p.write_bytes(content)
    with pytest.raises(InputError, match=pattern) as info:
        read_log(p)
    assert "bad.nmea" in str(info.value) and "\n" not in str(info.value)


NMEA_ALPHABET = st.sampled_from(list("$GPNGAR,.*0123456789ABCDEFNSEW-\n\r ") + ["$GNGGA,", "$GNRMC,", "*6A\n"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.binary(max_size=600), st.lists(NMEA_ALPHABET, max_size=200).map(lambda x: "".join(x).encode())))
def test_nmea_random_bytes_never_crash(tmp_path, data):
    good = nmea_lines(np.array([1.7e9]), np.array([[23.78, 37.97, 200.0]]))
    p = tmp_path / "fuzz.nmea"
    p.write_bytes(data + b"\n" + "\n".join(good).encode() + b"\n" + data)
    log = read_nmea(p)  # the valid fix survives, everything else is skipped and counted
    assert len(log) >= 1 and np.all(np.isfinite(log.lonlath[:, :2]))
    p.write_bytes(data)
    try:
        read_nmea(p)
    except InputError as exc:
        assert "fuzz.nmea" in str(exc)


def test_rtklib_pos_both_time_formats(shared_data):
    folder = shared_data / "gnss_matrtklib_kinematic"
    cal = read_log(folder / "rover_1Hz_rtk.pos")
    week = read_log(folder / "rover_rtk.pos")
    assert len(cal) == 531 and cal.counts() == {"rtk-fixed": 142, "rtk-float": 389} and cal.time_scale == "GPST"
    assert len(week) == 5395 and week.counts() == {"rtk-fixed": 1799, "rtk-float": 3596}
    # GPS week 2270, TOW 194670 = 2023-07-11 06:04:30 (GPST, calendar without leap seconds)
    assert week.t_s[0] == dt.datetime(2023, 7, 11, 6, 4, 30, tzinfo=dt.UTC).timestamp()
    assert np.allclose(cal.sigma_enu_m[0], [0.0045, 0.0045, 0.0097])
    common, i, j = np.intersect1d(cal.t_s, week.t_s, return_indices=True)
    both_fixed = (cal.quality[i] == "rtk-fixed") & (week.quality[j] == "rtk-fixed")
    assert common.size > 400 and both_fixed.sum() > 50
    d = np.abs(cal.lonlath[i][both_fixed] - week.lonlath[j][both_fixed])
    assert np.median(d[:, 0]) < 1e-6 and np.median(d[:, 2]) < 0.05  # two RTK runs of the same data agree
    ref_csv = read_log(folder / "reference.csv")
    ref_pos = read_log(folder / "reference_1Hz.pos")
    _, a, b = np.intersect1d(ref_csv.t_s, ref_pos.t_s, return_indices=True)
    assert a.size == len(ref_pos) and np.allclose(ref_csv.lonlath[a], ref_pos.lonlath[b], atol=1e-7)


def test_pos_bad_line_named(tmp_path):
    p = tmp_path / "x.pos"
    p.write_text("% GPST latitude(deg) longitude(deg) height(m) Q ns\n2023/07/11 06:04:32.000 35.1 136.8 41.4 1 19\n"
                 "2023/07/11 06:04:33.000 35.1 oops 41.4 1 19\n")
    with pytest.raises(InputError, match=r"x.pos, line 3: not an RTKLIB solution line"):
        read_log(p)


def test_csv_and_gpx_logs(tmp_path):
    p = tmp_path / "log.csv"
    p.write_text("time,lat,lon,h\n2024-05-01T10:00:00Z,37.97,23.78,200\n2024-05-01T10:00:01Z,37.9701,23.78,200.5\n")
    log = read_log(p)
    assert log.time_scale == "UTC" and np.allclose(log.lonlath[1], [23.78, 37.9701, 200.5])
    gpx = gpxpy.gpx.GPX()
    trk, seg = gpxpy.gpx.GPXTrack(), gpxpy.gpx.GPXTrackSegment()
    for k in range(3):
        seg.points.append(gpxpy.gpx.GPXTrackPoint(37.97 + k * 1e-5, 23.78, elevation=200.0 + k,
                                                  time=dt.datetime(2024, 5, 1, 10, 0, k, tzinfo=dt.UTC)))
    seg.points.append(gpxpy.gpx.GPXTrackPoint(37.0, 23.0))
    trk.segments.append(seg)
    gpx.tracks.append(trk)
    q = tmp_path / "log.gpx"
    q.write_text(gpx.to_xml())
    g = read_log(q)
    assert len(g) == 3 and g.skipped["no-time"] == 1 and np.allclose(g.t_s - g.t_s[0], [0, 1, 2])
    bad = tmp_path / "bad.csv"
    bad.write_text("time,lat,lon,h\n1.0,37.9,23.7,nan\n")
    with pytest.raises(InputError, match="bad.csv, line 2"):
        read_log(bad)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400))
def test_csv_log_random_bytes_never_crash(tmp_path, data):
    p = tmp_path / "fuzz.csv"
    p.write_bytes(b"t_s,lat,lon,h\n" + data)
    try:
        log = read_log(p)
    except InputError as exc:
        assert "fuzz.csv" in str(exc)
    else:
        assert np.all(np.isfinite(log.lonlath))
