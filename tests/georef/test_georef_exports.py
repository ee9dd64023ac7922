"""Exports: trajectory.csv contract and WGS84 -> EPSG:2100 -> WGS84 round trip, GeoJSON/KML/GPX, metadata;
the accuracy report against an independent recomputation; figures."""

from __future__ import annotations

import csv
import datetime as dt
import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import gpxpy
import numpy as np
import pytest
from scipy.stats import chi2

from georef.accuracy import (
    PointResiduals,
    accuracy_stats,
    epoch_precision,
    error_ellipses,
    nees_values,
    point_residuals,
)
from georef.crs import make_transform
from georef.exports import (
    BASE_COLUMNS,
    export_all,
    metadata,
    read_trajectory_csv,
    write_geojson,
    write_gpx,
    write_json,
    write_kml,
    write_trajectory_csv,
)
from georef.figures import plan_view
from georef.local_frame import local_control_points
from georef.reports import write_accuracy
from photogrammetry.errors import InputError
from photogrammetry.points import ControlPoint, Trajectory

sys.path.insert(0, str(Path(__file__).parent))
from _georef_helpers import ATHENS, synthetic_trajectory  # noqa: E402


def _correlated(traj: Trajectory) -> Trajectory:
    cov = np.array(traj.cov_m2)
    cov[:, 0, 1] = cov[:, 1, 0] = 0.5e-4
    return Trajectory(traj.track_id, traj.t_s, traj.frame, traj.xyz_m, cov, traj.n_views)


def test_trajectory_csv_columns_and_greek_grid_round_trip(tmp_path):
    tracks = [_correlated(synthetic_trajectory(n=300, seed=s, track_id=s)[0]) for s in (1, 2)]
    path = write_trajectory_csv(tmp_path / "trajectory.csv", tracks, ATHENS, output_crs="EPSG:2100")
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert tuple(rows[0])[: len(BASE_COLUMNS)] == BASE_COLUMNS
    assert {"easting_m", "northing_m", "crs_height_m"} <= set(rows[0]) and len(rows) == 600
    llh = np.array([[float(r["lon_deg"]), float(r["lat_deg"]), float(r["h_ell_m"])] for r in rows])
    grid = np.array([[float(r["easting_m"]), float(r["northing_m"]), float(r["crs_height_m"])] for r in rows])
    back = make_transform("EPSG:4979", "EPSG:2100").inverse(grid)
    d = ATHENS.enu_from_geodetic(back) - ATHENS.enu_from_geodetic(llh)
    assert np.abs(d).max() < 0.002  # WGS84 -> EPSG:2100 -> WGS84 of the exported file < 2 mm
    enu_file = np.array([[float(r["e_m"]), float(r["n_m"]), float(r["u_m"])] for r in rows])
    assert np.abs(enu_file - np.vstack([t.xyz_m for t in tracks])).max() < 1e-4
    again, frame = read_trajectory_csv(path, ATHENS)
    assert [t.track_id for t in again] == [1, 2] and frame == ATHENS
    assert np.abs(again[0].xyz_m - tracks[0].xyz_m).max() < 1e-3
    assert np.allclose(again[0].cov_m2, tracks[0].cov_m2, rtol=1e-3, atol=1e-9)


def test_metadata_geojson_kml_gpx(tmp_path):
    traj, _ = synthetic_trajectory(n=50)
    meta = metadata(ATHENS, "EPSG:2100")
    write_json(tmp_path / "trajectory.meta.json", meta)
    loaded = json.loads((tmp_path / "trajectory.meta.json").read_text())
    assert loaded["frame_origin"]["lat_deg"] == ATHENS.lat_deg and loaded["output_crs"] == "EPSG:2100"
    assert "ellipsoidal" in loaded["output_vertical_datum"] and loaded["software"]["stereotrack"]
    write_trajectory_csv(tmp_path / "trajectory.csv", [traj], ATHENS)
    assert read_trajectory_csv(tmp_path / "trajectory.csv")[1] == ATHENS  # frame from the .meta.json
    gj = json.loads(write_geojson(tmp_path / "t.geojson", [traj], ATHENS).read_text())
    kinds = [f["geometry"]["type"] for f in gj["features"]]
    assert kinds.count("Point") == 50 and kinds.count("LineString") == 1
    first = gj["features"][0]
    assert np.allclose(ATHENS.enu_from_geodetic(np.array([first["geometry"]["coordinates"]])), traj.xyz_m[:1],
                       atol=1e-3)
    assert np.isclose(first["properties"]["sigma_u_m"], traj.sigma_m[0, 2])
    root = ET.parse(write_kml(tmp_path / "t.kml", [traj], ATHENS, point_every=10)).getroot()
    assert sum(1 for e in root.iter() if e.tag.endswith("Placemark")) == 1 + 5
    t0 = dt.datetime(2026, 5, 1, 10, 0, tzinfo=dt.UTC)
    gpx = gpxpy.parse(write_gpx(tmp_path / "t.gpx", [traj], ATHENS, t0_utc=t0).read_text())
    pts = gpx.tracks[0].segments[0].points
    assert len(pts) == 50 and pts[1].time == t0 + dt.timedelta(seconds=float(traj.t_s[1]))
    stereo = Trajectory(1, traj.t_s, traj.frame, traj.xyz_m, traj.cov_m2, traj.n_views, frame_label="stereo-left")
    with pytest.raises(InputError, match="not local-enu"):
        write_geojson(tmp_path / "x.geojson", [stereo], ATHENS)


def test_accuracy_report_matches_independent_recomputation(tmp_path):
    rng = np.random.default_rng(11)
    n = 400
    surveyed = rng.uniform(-30, 30, (n, 3))
    sig_est = np.array([0.01, 0.012, 0.02])
    sig_sur = np.array([0.005, 0.005, 0.008])
    cov_est = np.tile(np.diag(sig_est**2), (n, 1, 1))
    err = rng.normal(0, 1, (n, 3)) * np.sqrt(sig_est**2 + sig_sur**2)
    res = point_residuals([f"P{k}" for k in range(n)], ["check"] * n, surveyed + err, surveyed, cov_est,
                          np.tile(sig_sur, (n, 1)))
    st = accuracy_stats(res)
    # independent recomputation, written out long-hand
    e, nn, u = err[:, 0], err[:, 1], err[:, 2]
    rmse_e, rmse_n, rmse_u = (float(np.sqrt(np.sum(x**2) / n)) for x in (e, nn, u))
    assert np.allclose(st.rmse_enu_m, [rmse_e, rmse_n, rmse_u])
    assert np.isclose(st.rmse_horizontal_m, np.sqrt(rmse_e**2 + rmse_n**2))
    assert np.isclose(st.rmse_3d_m, np.sqrt(np.sum(err**2) / n))
    assert np.isclose(st.ce90_m, 1.5175 * np.sqrt(rmse_e**2 + rmse_n**2)) and np.isclose(st.le90_m, 1.6449 * rmse_u)
    assert np.isclose(st.ce95_m, 1.7308 * np.sqrt(rmse_e**2 + rmse_n**2)) and np.isclose(st.le95_m, 1.96 * rmse_u)
    assert np.allclose(st.mean_enu_m, err.mean(axis=0)) and np.allclose(st.std_enu_m, err.std(axis=0, ddof=1))
    var = sig_est**2 + sig_sur**2
    assert np.isclose(st.nees_mean, np.mean(np.sum(err**2 / var, axis=1)))
    assert st.nees_interval_95 == pytest.approx((chi2.ppf(0.025, 3 * n) / n, chi2.ppf(0.975, 3 * n) / n))
    assert st.consistency == "consistent"
    # empirical CE90 close to the formula for normal errors with similar E/N RMSE
    assert abs(st.p90_horizontal_m - st.ce90_m) / st.ce90_m < 0.12
    optimistic = point_residuals(res.ids, res.roles, surveyed + 3 * err, surveyed, cov_est, np.tile(sig_sur, (n, 1)))
    assert accuracy_stats(optimistic).consistency == "optimistic"
    assert np.allclose(nees_values(err[:2], np.tile(np.diag(var), (2, 1, 1))), np.sum(err[:2] ** 2 / var, axis=1))
    few = PointResiduals(res.ids[:20], res.roles[:20], res.d_enu_m[:20], res.cov_m2[:20])
    paths = write_accuracy(tmp_path, few, surveyed[:20])
    report = json.loads(paths["json"].read_text())
    assert report["check"]["n"] == 20 and np.isclose(report["check"]["rmse_3d_m"], accuracy_stats(few).rmse_3d_m)
    assert len(report["points"]) == 20 and paths["csv"].read_text().count("\n") == 21
    with pytest.raises(InputError):
        accuracy_stats(res.select("control"))


def test_error_ellipses_and_epoch_precision():
    theta = np.radians(30.0)  # major axis 30 deg east of north
    R = np.array([[np.sin(theta), np.cos(theta)], [np.cos(theta), -np.sin(theta)]])
    c2 = R @ np.diag([0.04**2, 0.01**2]) @ R.T
    cov = np.zeros((1, 3, 3))
    cov[0, :2, :2] = c2
    cov[0, 2, 2] = 0.03**2
    a, b, az = error_ellipses(cov)[0]
    assert np.isclose(a, 0.04) and np.isclose(b, 0.01) and np.isclose(az, 30.0)
    assert np.isclose(error_ellipses(cov, 0.95)[0, 0], 0.04 * np.sqrt(chi2.ppf(0.95, 2)))
    prec = epoch_precision(cov)
    assert np.isclose(prec["sigma_u_m"][0], 0.03) and np.isclose(prec["sigma_h_m"][0], np.sqrt(0.04**2 + 0.01**2))


def test_plan_view_writes_png(tmp_path):
    traj, _ = synthetic_trajectory(n=200)
    surveyed = np.array([[0.0, 0, 0], [10, 5, 0], [-8, 6, 0], [3, -9, 0]])
    res = point_residuals(["A", "B", "C", "D"], ["control", "control", "control", "check"],
                          surveyed + 0.01, surveyed, survey_sigma_m=np.full((4, 3), 0.005))
    p = plan_view(tmp_path / "plan.png", [traj], surveyed, res)
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000


def test_export_all_and_local_control_points(tmp_path):
    traj, _ = synthetic_trajectory(n=30)
    paths = export_all(tmp_path / "out", [traj], ATHENS, "EPSG:2100",
                       t0_utc=dt.datetime(2026, 5, 1, 10, 0, tzinfo=dt.UTC))
    assert set(paths) == {"csv", "meta", "geojson", "kml", "gpx"} and all(p.exists() for p in paths.values())
    meta = json.loads(paths["meta"].read_text())
    assert meta["n_epochs"] == 30 and meta["t0_utc"].startswith("2026-05-01T10:00")
    assert np.isclose(meta["precision"]["1"]["sigma_u_median_m"], 0.02)
    enu = np.array([[5.0, -3.0, 1.0]])
    grid = ATHENS.crs_from_enu("EPSG:2100", enu)[0]
    pts = [ControlPoint("A", grid, "EPSG:2100", np.array([0.01, 0.01, 0.02]), "check"),
           ControlPoint("B", enu[0], "local-enu", np.array([0.01, 0.01, 0.02]))]
    local = local_control_points(pts, ATHENS)
    assert local[0].crs == "local-enu" and local[0].role == "check" and np.allclose(local[0].coords, enu[0], atol=1e-6)
    assert local[1] is pts[1]
