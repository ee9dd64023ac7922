"""Exports of georeferenced trajectories: trajectory.csv, its metadata JSON, GeoJSON, KML, GPX.

All files are written atomically. ``trajectory.csv`` columns follow docs/formats.md:
``track_id, frame, t_s, lat_deg, lon_deg, h_ell_m, e_m, n_m, u_m, sigma_e_m, sigma_n_m, sigma_u_m, n_views``,
then ``easting_m, northing_m, crs_height_m`` when an output CRS is set, then the off-diagonal covariances
``cov_en_m2, cov_eu_m2, cov_nu_m2`` (so precision ellipses survive the file). GeoJSON is written by hand
(plain JSON, RFC 7946 lon/lat/h); KML with simplekml, GPX with gpxpy.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
from collections.abc import Sequence
from pathlib import Path

import gpxpy.gpx
import numpy as np
import pyproj
import simplekml

from georef._text import find_column, read_lines, split_csv, split_header, to_float
from georef.accuracy import precision_summary
from georef.crs import WGS84_3D, make_transform, parse_crs, vertical_datum
from georef.local_frame import LocalFrame
from photogrammetry import __version__
from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError
from photogrammetry.points import Trajectory

BASE_COLUMNS = ("track_id", "frame", "t_s", "lat_deg", "lon_deg", "h_ell_m", "e_m", "n_m", "u_m",
                "sigma_e_m", "sigma_n_m", "sigma_u_m", "n_views")
CRS_COLUMNS = ("easting_m", "northing_m", "crs_height_m")
COV_COLUMNS = ("cov_en_m2", "cov_eu_m2", "cov_nu_m2")


def _check_local(trajectories: Sequence[Trajectory]) -> None:
    if not trajectories:
        raise InputError("no trajectories to export")
    for tr in trajectories:
        if tr.frame_label != "local-enu":
            raise InputError(f"trajectory {tr.track_id} is in frame {tr.frame_label!r}, not local-enu: "
                             "georeference it (control points) before exporting world coordinates")


def write_trajectory_csv(path: str | Path, trajectories: Sequence[Trajectory], frame: LocalFrame,
                         output_crs: str | None = None) -> Path:
    """Write ``trajectory.csv`` (local-ENU trajectories → WGS84 and, if set, ``output_crs``). Returns the path."""
    _check_local(trajectories)
    out_tr = make_transform(WGS84_3D, output_crs, "output CRS") if output_crs else None
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(BASE_COLUMNS + (CRS_COLUMNS if out_tr else ()) + COV_COLUMNS)
    for tr in trajectories:
        if len(tr) == 0:
            continue
        llh = frame.geodetic_from_enu(tr.xyz_m)
        grid = out_tr.forward(llh, "trajectory") if out_tr else None
        sig = tr.sigma_m
        for k in range(len(tr)):
            row = [tr.track_id, int(tr.frame[k]), f"{tr.t_s[k]:.6f}", f"{llh[k, 1]:.10f}", f"{llh[k, 0]:.10f}",
                   f"{llh[k, 2]:.4f}", *(f"{v:.4f}" for v in tr.xyz_m[k]), *(f"{v:.5f}" for v in sig[k]),
                   int(tr.n_views[k])]
            if grid is not None:
                row += [f"{grid[k, 0]:.4f}", f"{grid[k, 1]:.4f}", f"{grid[k, 2]:.4f}"]
            c = tr.cov_m2[k]
            row += [f"{c[0, 1]:.4e}", f"{c[0, 2]:.4e}", f"{c[1, 2]:.4e}"]
            w.writerow(row)
    return atomic_write_text(path, buf.getvalue())


def read_trajectory_csv(path: str | Path, frame: LocalFrame | None = None) -> tuple[list[Trajectory], LocalFrame]:
    """Read a ``trajectory.csv``; positions are rebuilt from lat/lon/h in ``frame`` (default: the frame of
    ``<stem>.meta.json`` beside it, else one anchored at the mean position). Covariances from σ and the
    optional off-diagonal columns. Returns (trajectories, frame)."""
    p = Path(path)
    lines = read_lines(p, "trajectory")
    header, delimiter = split_header(lines[0][1])
    idx = {c: find_column(header, (c,)) for c in BASE_COLUMNS + COV_COLUMNS}
    missing = [c for c in BASE_COLUMNS if idx[c] is None]
    if missing:
        raise InputError(f"{p}, line {lines[0][0]}: missing column(s) {', '.join(missing)}")
    rows = []
    for n, text in lines[1:]:
        f = split_csv(text, delimiter)
        if len(f) < len(header):
            raise InputError(f"{p}, line {n}: expected {len(header)} fields, got {len(f)}")
        rows.append([to_float(f[idx[c]], p, n, c) if idx[c] is not None else 0.0 for c in BASE_COLUMNS + COV_COLUMNS])
    if not rows:
        raise InputError(f"{p}: no trajectory rows")
    a = np.asarray(rows)
    col = {c: a[:, i] for i, c in enumerate(BASE_COLUMNS + COV_COLUMNS)}
    llh = np.column_stack([col["lon_deg"], col["lat_deg"], col["h_ell_m"]])
    if frame is None:
        meta = p.with_name(p.stem + ".meta.json")
        frame = LocalFrame.from_dict(read_metadata(meta)["frame_origin"]) if meta.exists() \
            else LocalFrame.from_geodetic_points(llh)
    enu = frame.enu_from_geodetic(llh)
    out = []
    for tid in dict.fromkeys(col["track_id"].astype(int).tolist()):
        m = col["track_id"].astype(int) == tid
        s = np.column_stack([col["sigma_e_m"][m], col["sigma_n_m"][m], col["sigma_u_m"][m]])
        cov = np.einsum("ni,ij->nij", s**2, np.eye(3))
        cov[:, 0, 1] = cov[:, 1, 0] = col["cov_en_m2"][m]
        cov[:, 0, 2] = cov[:, 2, 0] = col["cov_eu_m2"][m]
        cov[:, 1, 2] = cov[:, 2, 1] = col["cov_nu_m2"][m]
        out.append(Trajectory(track_id=tid, t_s=col["t_s"][m], frame=col["frame"][m].astype(int), xyz_m=enu[m],
                              cov_m2=cov, n_views=col["n_views"][m].astype(int), frame_label="local-enu"))
    return out, frame


def metadata(frame: LocalFrame, output_crs: str | None = None, extra: dict | None = None) -> dict:
    """Metadata for exported files: CRSs, vertical datum, frame origin, versions, time of writing."""
    out = {
        "software": {"stereotrack": __version__, "pyproj": pyproj.__version__, "proj": pyproj.proj_version_str},
        "created_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "geographic_crs": WGS84_3D, "geographic_vertical_datum": "WGS84 ellipsoidal height",
        "frame_origin": frame.to_dict(),
        "columns": {"t_s": "seconds on the video clock", "e_m/n_m/u_m": "local ENU about frame_origin",
                    "h_ell_m": "WGS84 ellipsoidal height of the tracked point (see tracked_point), not of the ground",
                    "crs_height_m": "the tracked point's height in the output CRS's vertical datum "
                                    "(output_vertical_datum)"},
    }
    if output_crs:
        crs = parse_crs(output_crs, "output CRS")
        tr = make_transform(WGS84_3D, crs, "output CRS")
        out.update({"output_crs": output_crs, "output_crs_name": crs.name, "output_vertical_datum": vertical_datum(crs),
                    "output_transform": tr.description, "output_crs_wkt": crs.to_wkt()})
    out.update(extra or {})
    return out


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON (atomic); NumPy scalars and arrays are converted."""
    text = json.dumps(_finite_or_none(data), indent=2, default=_json_default, allow_nan=False)
    return atomic_write_text(path, text + "\n")


def read_metadata(path: str | Path) -> dict:
    """Read a metadata JSON file; raises InputError naming the file."""
    p = Path(path)
    try:
        return json.loads("\n".join(t for _, t in read_lines(p, "metadata JSON")))
    except json.JSONDecodeError as exc:
        raise InputError(f"{p}, line {exc.lineno}: not valid JSON ({exc.msg})") from exc


def write_geojson(path: str | Path, trajectories: Sequence[Trajectory], frame: LocalFrame) -> Path:
    """GeoJSON FeatureCollection: one Point per epoch (σ, time, frame, views) and one LineString per track."""
    _check_local(trajectories)
    features = []
    for tr in trajectories:
        llh = frame.geodetic_from_enu(tr.xyz_m) if len(tr) else np.zeros((0, 3))
        sig = tr.sigma_m
        for k in range(len(tr)):
            features.append({"type": "Feature",
                             "geometry": {"type": "Point", "coordinates": [round(float(v), 10) for v in llh[k, :2]]
                                          + [round(float(llh[k, 2]), 4)]},
                             "properties": {"track_id": tr.track_id, "frame": int(tr.frame[k]), "t_s": float(tr.t_s[k]),
                                            "sigma_e_m": float(sig[k, 0]), "sigma_n_m": float(sig[k, 1]),
                                            "sigma_u_m": float(sig[k, 2]), "n_views": int(tr.n_views[k])}})
        if len(tr) >= 2:
            features.append({"type": "Feature",
                             "geometry": {"type": "LineString",
                                          "coordinates": [[round(float(a), 10), round(float(b), 10), round(float(h), 4)]
                                                          for a, b, h in llh]},
                             "properties": {"track_id": tr.track_id, "t_start_s": float(tr.t_s[0]),
                                            "t_end_s": float(tr.t_s[-1]), "n_epochs": len(tr)}})
    return write_json(path, {"type": "FeatureCollection", "features": features})


def write_kml(path: str | Path, trajectories: Sequence[Trajectory], frame: LocalFrame, point_every: int = 10) -> Path:
    """KML (simplekml): one folder per track with its line and every ``point_every``-th epoch as a point.

    Geometry is clamped to the ground: KML altitudes are above the geoid, and no geoid model is assumed.
    """
    _check_local(trajectories)
    # simplekml numbers its elements' ids process-wide; from 0 per document, the same trajectories give the same
    # bytes whatever the process wrote before (a batch worker writes many)
    simplekml.base.Kmlable._globalid = 0
    kml = simplekml.Kml(name="stereotrack trajectories")
    for tr in trajectories:
        folder = kml.newfolder(name=f"track {tr.track_id}")
        llh = frame.geodetic_from_enu(tr.xyz_m) if len(tr) else np.zeros((0, 3))
        if len(tr) >= 2:
            line = folder.newlinestring(name=f"track {tr.track_id}", coords=[(a, b) for a, b, _ in llh])
            line.altitudemode = simplekml.AltitudeMode.clamptoground
        sig = tr.sigma_m
        for k in range(0, len(tr), max(point_every, 1)):
            pt = folder.newpoint(name=f"{tr.t_s[k]:.2f} s", coords=[(llh[k, 0], llh[k, 1])])
            pt.description = (f"frame {int(tr.frame[k])}, h_ell {llh[k, 2]:.3f} m, sigma E/N/U "
                              f"{sig[k, 0]:.3f}/{sig[k, 1]:.3f}/{sig[k, 2]:.3f} m, {int(tr.n_views[k])} views")
    return atomic_write_text(path, kml.kml())


def write_gpx(path: str | Path, trajectories: Sequence[Trajectory], frame: LocalFrame,
              t0_utc: dt.datetime | None = None) -> Path:
    """GPX (gpxpy): one track per trajectory; elevation = WGS84 ellipsoidal height; times = ``t0_utc`` +
    ``t_s`` when the UTC time of video t = 0 is known (else none)."""
    _check_local(trajectories)
    gpx = gpxpy.gpx.GPX()
    gpx.creator = f"stereotrack {__version__}"
    for tr in trajectories:
        track = gpxpy.gpx.GPXTrack(name=f"track {tr.track_id}", description="elevation: WGS84 ellipsoidal height")
        seg = gpxpy.gpx.GPXTrackSegment()
        llh = frame.geodetic_from_enu(tr.xyz_m) if len(tr) else np.zeros((0, 3))
        for k in range(len(tr)):
            when = t0_utc + dt.timedelta(seconds=float(tr.t_s[k])) if t0_utc is not None else None
            seg.points.append(gpxpy.gpx.GPXTrackPoint(latitude=float(llh[k, 1]), longitude=float(llh[k, 0]),
                                                      elevation=round(float(llh[k, 2]), 4), time=when))
        track.segments.append(seg)
        gpx.tracks.append(track)
    return atomic_write_text(path, gpx.to_xml())


def export_all(out_dir: str | Path, trajectories: Sequence[Trajectory], frame: LocalFrame,
               output_crs: str | None = None, t0_utc: dt.datetime | None = None,
               extra_metadata: dict | None = None) -> dict[str, Path]:
    """Write ``trajectory.csv``, ``trajectory.meta.json``, ``trajectory.geojson``, ``trajectory.kml`` and
    ``trajectory.gpx`` into ``out_dir`` (created). Returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    extra = {"n_tracks": len(trajectories), "n_epochs": int(sum(len(t) for t in trajectories)),
             "precision": {str(t.track_id): precision_summary(t.cov_m2) for t in trajectories},
             "t0_utc": t0_utc.isoformat() if t0_utc is not None else None, **(extra_metadata or {})}
    return {"csv": write_trajectory_csv(out / "trajectory.csv", trajectories, frame, output_crs),
            "meta": write_json(out / "trajectory.meta.json", metadata(frame, output_crs, extra)),
            "geojson": write_geojson(out / "trajectory.geojson", trajectories, frame),
            "kml": write_kml(out / "trajectory.kml", trajectories, frame),
            "gpx": write_gpx(out / "trajectory.gpx", trajectories, frame, t0_utc)}


def _finite_or_none(value):
    """NaN/inf → None (JSON has no NaN), recursively through dicts, lists and arrays."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, np.ndarray):
        return _finite_or_none(value.tolist())
    if isinstance(value, float | np.floating) and not np.isfinite(value):
        return None
    return value


def _json_default(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float | int | str):
        return value
    raise TypeError(f"not JSON serializable: {type(value).__name__}")
