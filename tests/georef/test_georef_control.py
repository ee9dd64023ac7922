"""Control-point readers (CSV any CRS, gcp_list.txt, GeoJSON, marks), sanity checks, Umeyama similarity."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from georef.alignment import fit_similarity
from georef.control_io import read_control_csv, read_gcp_list, read_geojson_control, read_marks_csv
from georef.local_frame import LocalFrame
from georef.sanity import check_agreement, check_control_points, enu_of_points, raise_on_errors
from photogrammetry.errors import InputError
from photogrammetry.points import ControlPoint

MEVA_ORIGIN = LocalFrame(39.0491071345, -85.529451881, 242.348566139)


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_csv_wgs84_header_by_meaning(tmp_path):
    p = _write(tmp_path, "gcp.csv", "# survey 2026\nName,Latitude,Longitude,h_ell_m,sigma_xy,sigma_z,Role\n"
               "T01,37.9780123456,23.7830123456,182.412,0.005,0.008,control\n"
               "T02,37.9781,23.7832,182.9,0.005,0.008,check\n")
    pts = read_control_csv(p, "EPSG:4979")
    assert [q.id for q in pts] == ["T01", "T02"] and pts[1].role == "check"
    assert np.allclose(pts[0].coords, [23.7830123456, 37.9780123456, 182.412])  # always_xy order
    assert np.allclose(pts[0].sigma_m, [0.005, 0.005, 0.008]) and pts[0].crs == "EPSG:4979"


def test_csv_projected_and_local(tmp_path):
    p = _write(tmp_path, "g.csv", "id,easting,northing,z,sigma\nA,476100.1,4203400.2,180.0,0.01\n")
    (pt,) = read_control_csv(p, "EPSG:2100")
    assert pt.crs == "EPSG:2100" and np.allclose(pt.coords, [476100.1, 4203400.2, 180.0])
    q = _write(tmp_path, "l.csv", "point,e,n,u\nA,1,2,3\n")
    (lp,) = read_control_csv(q, "local-enu", default_sigma_m=(0.01, 0.02))
    assert lp.crs == "local-enu" and np.allclose(lp.sigma_m, [0.01, 0.01, 0.02])


@pytest.mark.parametrize(("text", "crs", "pattern"), [
    ("id,lat,lon,h,sigma\nA,37.9,23.7,nan,0.01\n", "EPSG:4979", r"line 2: column 'h' is 'nan'"),
    ("id,lat,lon,h,sigma\nA,4203000,476000,1,0.01\n", "EPSG:4979", r"line 2: .*look like projected"),
    ("id,x,y,h,sigma\nA,1,2,3,0.01\n", "EPSG:999999", "unknown CRS"),
    ("id,lat,lon,h\nA,37.9,23.7,1\n", "EPSG:4979", "no sigma column"),
    ("id,lat,lon,h,sigma\nA,37.9,23.7,1,0.01\n\nB,37.9,abc,1,0.01\n", "EPSG:4979", "line 4: column 'lon'"),
    ("id,lat,lon,h,sigma,role\nA,37.9,23.7,1,0.01,ctrl\n", "EPSG:4979", "role must be control or check"),
    ("", "EPSG:4979", "empty control points"),
])
def test_csv_bad_input_names_file_and_line(tmp_path, text, crs, pattern):
    p = _write(tmp_path, "bad.csv", text)
    with pytest.raises(InputError, match=pattern) as info:
        read_control_csv(p, crs)
    assert "bad.csv" in str(info.value) and "\n" not in str(info.value)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=400))
def test_csv_random_bytes_never_crash(tmp_path, data):
    p = tmp_path / "random.csv"
    p.write_bytes(b"id,lat,lon,h,sigma\n" + data)
    try:
        pts = read_control_csv(p, "EPSG:4979")
    except InputError as exc:
        assert "random.csv" in str(exc)
    else:
        assert all(np.all(np.isfinite(q.coords)) for q in pts)


def test_marks_csv(tmp_path):
    p = _write(tmp_path, "marks.csv", "id,camera,u,v,frame,sigma_px\nT01,left,512.37,611.02,-1,0.3\n"
               "T01,right,500,600,,\nT02,left,10,20,15,\n")
    m = read_marks_csv(p)
    assert [x.frame for x in m] == [-1, -1, 15] and m[0].sigma_px == 0.3 and m[1].sigma_px == 0.5
    with pytest.raises(InputError, match="line 2: frame"):
        read_marks_csv(_write(tmp_path, "m2.csv", "id,camera,u,v,frame\nT01,left,1,2,1.5\n"))


def test_opensfm_gcp_list(shared_data):
    gcp = read_gcp_list(shared_data / "opensfm_berlin_gcp" / "gcp_list.txt")
    assert gcp.crs == "EPSG:4979" and len(gcp.marks) == 26 and len(gcp.points) == 10
    per_point = {p.id: sum(m.id == p.id for m in gcp.marks) for p in gcp.points}
    assert sorted(per_point.values()) == [2] * 4 + [3] * 6
    assert {m.camera for m in gcp.marks} == {"01.jpg", "02.jpg", "03.jpg"}
    assert np.allclose(gcp.points[0].coords, [13.4007407457, 52.519134104, 12.0792090446])
    assert [f for f in check_control_points(gcp.points) if f.severity == "error"] == []


def test_meva_gcps_inconsistency_detected(shared_data):
    world, local = read_geojson_control(shared_data / "meva_2018-03_scene" / "gcps.json")
    assert len(world) == len(local) == 5 and world[0].id == "Subway Sidewalk"
    enu, _ = enu_of_points(world, MEVA_ORIGIN)
    findings = check_agreement(world, enu, np.array([p.coords for p in local]))
    assert [f.code for f in findings] == ["offset"]
    # the README: WGS84 converted about geo_origin.txt is ~(+11.6 E, +14.4 N) from 'location'
    offset = (enu - np.array([p.coords for p in local])).mean(axis=0)
    assert np.allclose(offset[:2], [11.6, 14.4], atol=0.2)
    with pytest.raises(InputError, match="near-constant offset"):
        raise_on_errors(findings, "gcps.json")


def _pts(xyz, crs="local-enu", roles=None, ids=None):
    return [ControlPoint(id=(ids or [f"P{k}" for k in range(len(xyz))])[k], coords=np.asarray(c, float), crs=crs,
                         sigma_m=np.array([0.01, 0.01, 0.02]), role=(roles or ["control"] * len(xyz))[k])
            for k, c in enumerate(xyz)]


def test_sanity_checks_each_problem():
    good = _pts([[0, 0, 0], [30, 0, 1], [0, 25, 0], [20, 20, 2]])
    assert check_control_points(good) == []
    codes = lambda pts: {f.code for f in check_control_points(pts)}  # noqa: E731
    assert "duplicate-id" in codes(_pts([[0, 0, 0], [30, 0, 1], [0, 25, 0], [5, 5, 0]], ids=["A", "B", "C", "A"]))
    assert "far-point" in codes(_pts([[0, 0, 0], [30, 0, 1], [0, 25, 0], [20, 20, 2], [5000, 3000, 0]]))
    assert "collinear" in codes(_pts([[0, 0, 0], [10, 10, 0], [20, 20.01, 0], [30, 30, 0]]))
    assert "too-few" in codes(_pts([[0, 0, 0], [10, 0, 0], [0, 10, 0]], roles=["control", "control", "check"]))
    assert "coincident" in codes(_pts([[0, 0, 0], [30, 0, 1], [0, 25, 0], [0, 25.0001, 0]]))
    wgs = [[23.7830, 37.9780, 180], [23.7835, 37.9781, 181], [23.7832, 37.9785, 182], [37.9783, 23.7834, 180]]
    found = check_control_points(_pts(wgs, crs="EPSG:4979"))
    assert found[0].code == "swapped-axes" and found[0].ids == ("P3",)


def test_similarity_recovers_truth_with_noise():
    rng = np.random.default_rng(3)
    src = rng.uniform(-20, 20, (12, 3))
    R = Rotation.from_euler("zyx", [37, 2, -1.5], degrees=True).as_matrix()
    t, s = np.array([100.0, -50.0, 3.0]), 1.0123
    dst = s * src @ R.T + t + rng.normal(0, 0.002, src.shape)
    sim = fit_similarity(src, dst)
    assert abs(sim.scale - s) < 2e-4 and np.allclose(sim.R_dst_src, R, atol=3e-4) and np.allclose(sim.t_dst_m, t,
                                                                                                 atol=5e-3)
    assert 0.001 < sim.rms_m < 0.006 and sim.dof == 29
    assert np.allclose(sim.inverse().apply(sim.apply(src)), src, atol=1e-9)
    assert abs(fit_similarity(src, src @ R.T, with_scale=False).rotation_deg - 37.07) < 0.2
    with pytest.raises(InputError, match="collinear"):
        fit_similarity(np.outer(np.arange(5.0), [1, 1, 0]), np.outer(np.arange(5.0), [1, 1, 0]))
    with pytest.raises(InputError, match="at least 3"):
        fit_similarity(src[:2], dst[:2])


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=300), st.sampled_from(["marks", "gcp"]))
def test_marks_and_gcp_list_random_bytes_never_crash(tmp_path, data, kind):
    p = tmp_path / f"fuzz_{kind}.txt"
    p.write_bytes((b"id,camera,u,v\n" if kind == "marks" else b"WGS84\n") + data)
    try:
        (read_marks_csv if kind == "marks" else read_gcp_list)(p)
    except InputError as exc:
        assert p.name in str(exc)


def test_gcp_list_utm_with_names(tmp_path):
    p = _write(tmp_path, "gcp_list.txt", "+proj=utm +zone=33 +datum=WGS84 +units=m +no_defs\n"
               "391000.1 5820000.2 35.0 100.5 200.5 img1.jpg gcpA\n391000.1 5820000.2 35.0 110.5 210.5 img2.jpg gcpA\n"
               "391050.0 5820020.0 36.0 300.0 400.0 img1.jpg gcpB\n")
    gcp = read_gcp_list(p)
    assert [q.id for q in gcp.points] == ["gcpA", "gcpB"] and len(gcp.marks) == 3
    frame = LocalFrame(52.52, 13.40, 40.0)
    enu, _ = enu_of_points(gcp.points, frame)
    assert np.isclose(np.linalg.norm(enu[1, :2] - enu[0, :2]), np.hypot(49.9, 19.8), rtol=2e-3)
