"""The site against independent evidence: a control-point file in the wrong CRS, zone, hemisphere or height datum
is refused with its likely cause; resected cameras below the ground are flagged; GNSS log lines counted right."""

from __future__ import annotations

import numpy as np
import pytest

from georef.crs import make_transform
from georef.gnss.nmea import read_nmea
from georef.sanity import check_camera_geometry, check_gnss_near_site, check_height_datum
from photogrammetry.points import ControlPoint

ATHENS = (23.78300, 37.97805, 236.0)  # lon, lat, h_ell
CURITIBA = (-49.27, -25.43, 935.0)


def _site(centre, n: int = 6, radius_m: float = 8.0) -> np.ndarray:
    """(n, 3) WGS84 lon/lat/h of points on a circle of ``radius_m`` around ``centre`` (ground at its height)."""
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    dlat = radius_m * np.sin(ang) / 111_320.0
    dlon = radius_m * np.cos(ang) / (111_320.0 * np.cos(np.radians(centre[1])))
    return np.column_stack([centre[0] + dlon, centre[1] + dlat, np.full(n, centre[2])])


def _points(lonlath: np.ndarray, true_crs: str, declared: str) -> list[ControlPoint]:
    """Control points whose coordinates are ``lonlath`` expressed in ``true_crs`` but declared as ``declared``."""
    xyz = make_transform("EPSG:4979", true_crs).forward(lonlath)
    return [ControlPoint(f"P{k}", xyz[k], declared, [0.005, 0.005, 0.01]) for k in range(len(xyz))]


def _walk(centre, antenna_m: float = 1.8) -> np.ndarray:
    site = _site(centre, 40, 4.0)
    site[:, 2] += antenna_m
    return site


def test_greek_grid_declared_as_utm_34n_is_refused_naming_the_output_crs():
    pts = _points(_site(ATHENS), "EPSG:2100", "EPSG:32634")  # 264 km west of the walk, inside UTM 34N's area
    found = check_gnss_near_site(pts, _walk(ATHENS), "rtk.nmea", alternatives=["EPSG:2100"])
    assert [f.code for f in found] == ["gnss-far"]
    assert "EPSG:2100" in found[0].message and "26" in found[0].message.split("km")[0]
    assert check_gnss_near_site(_points(_site(ATHENS), "EPSG:2100", "EPSG:2100"), _walk(ATHENS), "rtk.nmea") == []


@pytest.mark.parametrize("declared, cause", [("EPSG:32723", "next to the declared"),
                                             ("EPSG:32622", "other hemisphere")])
def test_wrong_utm_zone_or_hemisphere_is_named(declared, cause):
    pts = _points(_site(CURITIBA), "EPSG:32722", declared)
    found = check_gnss_near_site(pts, _walk(CURITIBA), "walk.gpx")
    assert [f.code for f in found] == ["gnss-far"] and "EPSG:32722" in found[0].message and cause in found[0].message


def test_orthometric_heights_declared_ellipsoidal_are_refused_by_the_geoid_separation():
    n = 36.0  # the receiver's GGA geoid separation at the site
    ground = _site(ATHENS)
    orthometric = ground.copy()
    orthometric[:, 2] -= n  # H = h - N: what a levelling survey gives
    pts = _points(orthometric, "EPSG:4979", "EPSG:4979")
    found = check_height_datum(pts, _walk(ATHENS), "rtk.nmea", n)
    assert [f.code for f in found] == ["height-datum"] and "orthometric" in found[0].message
    assert check_height_datum(_points(ground, "EPSG:4979", "EPSG:4979"), _walk(ATHENS), "rtk.nmea", n) == []
    unknown_n = check_height_datum(pts, _walk(ATHENS), "rtk.nmea", None)
    assert [f.code for f in unknown_n] == ["height-offset"]


def test_a_camera_below_the_ground_or_far_away_is_flagged():
    control = np.array([[0, 0, 0], [10, 0, 0.1], [0, 10, -0.1], [10, 10, 0.0]], dtype=float)
    ok = check_camera_geometry(np.array([[-3, -3, 6.0], [13, -3, 6.0]]), ["left", "right"], control)
    assert ok == []
    bad = check_camera_geometry(np.array([[-3, -3, -6.0], [5000, 0, 6.0]]), ["left", "right"], control)
    assert [f.ids for f in bad] == [("left",), ("right",)] and all(f.code == "camera-geometry" for f in bad)


def test_gnths_and_gpsd_json_lines_are_other_sentences_not_malformed(tmp_path):
    text = ("$GPGGA,100000.00,3758.68702923,N,02346.97956958,E,4,14,0.7,201.7910,M,36.0000,M,1.0,0001*44\n"
            "$GNTHS,77.52,A*2E\n"
            '{"class":"TPV","device":"/dev/ttyUSB0","mode":3,"lat":37.9,"lon":23.7}\n'
            '{"class":"SKY","satellites":[]}\n'
            "\x01\x02 not a sentence\n")
    path = tmp_path / "gpsd.nmea"
    path.write_text(text)
    log = read_nmea(path)
    assert log.skipped["other-sentence"] == 3 and log.skipped["malformed"] == 1
    assert log.geoid_separation_m() == pytest.approx(36.0)


@pytest.mark.parametrize("delimiter", [";", "\t"])
def test_semicolon_and_tab_delimited_files_read_like_comma_ones(tmp_path, delimiter):
    from georef.control_io import read_control_csv, read_marks_csv

    rows = ["id,lat,lon,h,sigma_xy,sigma_z,role", "T01,37.97811,23.78302,236.0,0.005,0.008,control",
            "T02,37.97809,23.78306,236.0,0.005,0.008,check"]
    comma, other = tmp_path / "comma.csv", tmp_path / "other.csv"
    comma.write_text("\n".join(rows) + "\n")
    other.write_text("\n".join(r.replace(",", delimiter) for r in rows) + "\n")
    a, b = read_control_csv(comma, "EPSG:4979"), read_control_csv(other, "EPSG:4979")
    assert [(p.id, p.role, p.coords.tolist()) for p in a] == [(p.id, p.role, p.coords.tolist()) for p in b]
    marks = tmp_path / "marks.csv"
    marks.write_text(delimiter.join(["id", "camera", "u", "v"]) + "\n" + delimiter.join(["T01", "left", "1.5", "2"]))
    assert read_marks_csv(marks)[0].camera == "left"


def _gpx(tracks: dict[str, list[tuple[float, str]]]) -> str:
    body = "".join(f"<trk><name>{name}</name><trkseg>" + "".join(
        f'<trkpt lat="{37.978 + 1e-5 * k}" lon="{23.783}"><ele>237.8</ele><time>{t}</time></trkpt>'
        for k, (_, t) in enumerate(points)) + "</trkseg></trk>" for name, points in tracks.items())
    return f'<?xml version="1.0"?><gpx version="1.1" creator="t" xmlns="http://www.topografix.com/GPX/1/1">{body}</gpx>'


def test_a_gpx_of_several_loggers_is_read_one_track_at_a_time(tmp_path):
    from georef.gnss.dispatch import read_log
    from photogrammetry.errors import InputError

    times = [(0, f"2018-03-07T10:00:0{k}Z") for k in range(5)]
    path = tmp_path / "meva.gpx"
    path.write_text(_gpx({"G301": times, "G302": times[1:], "G303": times[:3]}))  # same times: merged, they repeat
    with pytest.raises(InputError, match=r"3 GPX tracks \(one per logger: 'G301', 'G302', 'G303'\); choose one "
                                         r"with --gpx-track NAME \(\[gnss\] gpx_track\)"):
        read_log(path)
    assert len(read_log(path, gpx_track="G302")) == 4 and len(read_log(path, gpx_track="G303")) == 3
    with pytest.raises(InputError, match=r"no GPX track 'G9'; the tracks are \['G301', 'G302', 'G303'\]"):
        read_log(path, gpx_track="G9")
    bad = tmp_path / "bad.gpx"
    bad.write_text(_gpx({"G301": [times[0], times[2], times[1]]}))
    with pytest.raises(InputError, match=r"GPX track 'G301', point 3: time .* does not increase"):
        read_log(bad)
