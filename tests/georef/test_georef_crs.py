"""CRS factory and local ENU frame: round trips (hypothesis), 3D promotion, missing grids, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from georef.crs import check_plausible, make_transform, parse_crs, vertical_datum
from georef.local_frame import LocalFrame
from photogrammetry.errors import InputError

GREECE = st.tuples(st.floats(20.5, 26.5), st.floats(35.0, 41.5), st.floats(-50.0, 2500.0))


def test_parse_promotes_2d_to_3d_and_names_vertical_datum():
    crs = parse_crs("EPSG:2100")
    assert len(crs.axis_info) == 3 and crs.is_projected
    assert "ellipsoidal" in vertical_datum(crs)
    assert parse_crs("WGS84").equals(parse_crs("EPSG:4979"))
    assert "EGM2008" in vertical_datum(parse_crs("EPSG:4326+3855"))


def test_greek_grid_3d_differs_from_2d_path_by_millimetres():
    lonlath = np.array([[23.783, 37.978, 182.4]])
    e3 = make_transform("EPSG:4979", "EPSG:2100").forward(lonlath)
    assert 470_000 < e3[0, 0] < 490_000 and 4_200_000 < e3[0, 1] < 4_210_000
    assert abs(e3[0, 2] - 182.4) > 1.0  # GGRS87 ellipsoid: height changes with the datum shift


@settings(max_examples=60, deadline=None)
@given(GREECE)
def test_wgs84_greek_grid_round_trip_below_a_millimetre(p):
    tr = make_transform("EPSG:4979", "EPSG:2100")
    llh = np.array([p])
    back = tr.inverse(tr.forward(llh))
    frame = LocalFrame(p[1], p[0], p[2])
    d = frame.enu_from_geodetic(back)
    assert np.linalg.norm(d) < 1e-3


@settings(max_examples=60, deadline=None)
@given(st.floats(-80, 80), st.floats(-179, 179), st.floats(-100, 3000),
       st.lists(st.floats(-5000, 5000), min_size=3, max_size=3))
def test_local_frame_round_trip_nanometres(lat, lon, h, enu):
    frame = LocalFrame(lat, lon, h)
    llh = frame.geodetic_from_enu(np.array([enu]))
    assert np.allclose(frame.enu_from_geodetic(llh), [enu], atol=1e-6)


def test_local_frame_axes_and_crs_round_trip():
    frame = LocalFrame(37.978, 23.783, 182.0)
    assert np.allclose(frame.enu_from_geodetic(np.array([[23.783, 37.978, 182.0]])), 0, atol=1e-6)
    north = frame.enu_from_geodetic(np.array([[23.783, 37.979, 182.0]]))[0]
    assert 110 < north[1] < 112 and abs(north[0]) < 1e-6
    enu = np.array([[10.0, -20.0, 1.5], [-300.0, 250.0, -3.0]])
    grid = frame.crs_from_enu("EPSG:2100", enu)
    assert np.allclose(frame.enu_from_crs("EPSG:2100", grid), enu, atol=1e-4)
    assert LocalFrame.from_dict(frame.to_dict()) == frame
    centre = LocalFrame.from_geodetic_points(frame.geodetic_from_enu(np.array([[-5.0, 0, 0], [5.0, 0, 0]])))
    assert np.allclose(frame.enu_from_geodetic(np.array([[centre.lon_deg, centre.lat_deg, centre.h_ell_m]])), 0,
                       atol=1e-3)


def test_unknown_epsg_is_one_line_input_error():
    with pytest.raises(InputError, match="unknown CRS 'EPSG:999999'"):
        parse_crs("EPSG:999999", "site.toml [control] crs")


def test_missing_geoid_grid_is_reported_not_ignored():
    with pytest.raises(InputError, match=r"grid file\(s\) .*egm08"):
        make_transform("EPSG:4979", "EPSG:4326+3855")


def test_geographic_crs_with_projected_numbers_and_nan():
    crs = parse_crs("EPSG:4979")
    with pytest.raises(InputError, match="line 7: .*look like projected"):
        check_plausible(crs, np.array([[476000.0, 4203000.0, 100.0]]), "gcp.csv", line_numbers=[7])
    with pytest.raises(InputError, match="line 3: NaN"):
        check_plausible(crs, np.array([[23.0, 37.0, 1.0], [np.nan, 37.0, 1.0]]), "gcp.csv", line_numbers=[2, 3])
    with pytest.raises(InputError, match="far outside the area"):
        check_plausible(parse_crs("EPSG:2100"), np.array([[4203000.0, 476000.0, 100.0]]), "gcp.csv")
    with pytest.raises(InputError, match="NaN"):
        make_transform("EPSG:4979", "EPSG:2100").forward(np.array([[np.nan, 37.0, 1.0]]))
    with pytest.raises(InputError):
        LocalFrame(95.0, 0.0, 0.0)


@settings(max_examples=40, deadline=None)
@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(-5, 5), st.integers(1, 60), st.floats(-70, 70))
def test_local_frame_through_utm_round_trip(e, n, u, zone, lat):
    lon = -183.0 + 6.0 * zone  # the zone's central meridian
    frame = LocalFrame(lat, lon, 100.0)
    crs = f"EPSG:{32600 + zone if lat >= 0 else 32700 + zone}"
    enu = np.array([[e, n, u]])
    assert np.allclose(frame.enu_from_crs(crs, frame.crs_from_enu(crs, enu)), enu, atol=1e-6)
