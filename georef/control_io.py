"""Readers for surveyed control points and their pixel marks.

Formats (docs/formats.md): our control CSV (header names matched by meaning, any CRS or ``local-enu``),
the OpenSfM/ODM ``gcp_list.txt`` (first line = CRS, then ``x y z px py image [name]``), a GeoJSON
FeatureCollection of points (e.g. MEVA's ``gcps.json``, optionally with a local ``properties.location``),
and the pixel-marks CSV ``id,camera,u,v[,frame][,sigma_px]``. Coordinates are stored in pyproj's
``always_xy`` order; every file is checked with :func:`georef.crs.check_plausible`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef._text import find_column, read_lines, split_csv, split_header, to_float
from georef.crs import LOCAL_ENU, WGS84_3D, check_plausible, parse_crs
from photogrammetry.errors import InputError
from photogrammetry.points import ROLES, ControlPoint

ID_NAMES = ("id", "name", "point")
LAT_NAMES = ("lat", "latitude", "lat_deg")
LON_NAMES = ("lon", "lng", "longitude", "lon_deg")
X_NAMES = ("x", "e", "east", "easting", "e_m")
Y_NAMES = ("y", "n", "north", "northing", "n_m")
H_NAMES = ("h", "z", "u", "height", "h_ell_m", "alt")


@dataclass(frozen=True)
class PixelMark:
    """A control point measured in one camera's image.

    Attributes:
        id: control point id.
        camera: camera name.
        uv_px: (2,) distorted pixel coordinates (OpenCV convention).
        frame: frame number, -1 when the mark holds for every frame of a fixed camera.
        sigma_px: 1-σ of each pixel coordinate.
    """

    id: str
    camera: str
    uv_px: np.ndarray
    frame: int = -1
    sigma_px: float = 0.5


@dataclass(frozen=True)
class GcpList:
    """Content of an OpenSfM/ODM ``gcp_list.txt``: distinct points and their image observations."""

    crs: str
    points: tuple[ControlPoint, ...]
    marks: tuple[PixelMark, ...]


def read_control_csv(path: str | Path, crs: str, default_sigma_m: tuple[float, float] | None = None,
                     ) -> list[ControlPoint]:
    """Read a control-point CSV whose coordinates are in ``crs`` (an EPSG name or ``local-enu``).

    Geographic CRSs need ``lat``/``lon`` columns, projected and local ones ``x|e|easting``/``y|n|northing``;
    the height column is ``h|z|u|height|h_ell_m|alt``. σ comes from ``sigma`` or ``sigma_xy``+``sigma_z``, else
    ``default_sigma_m`` = (σ_xy, σ_z). Raises InputError naming the file, line and fix.
    """
    lines = read_lines(path, "control points")
    header_line, header_text = lines[0]
    header, delimiter = split_header(header_text)
    local = crs.strip().lower() == LOCAL_ENU
    pcrs = None if local else parse_crs(crs, f"{path}: [control] crs")
    geographic = pcrs is not None and (pcrs.sub_crs_list[0] if pcrs.is_compound else pcrs).is_geographic

    def col(names: tuple[str, ...], meaning: str) -> int:
        idx = find_column(header, names)
        if idx is None:
            raise InputError(f"{path}, line {header_line}: no {meaning} column; expected one of {', '.join(names)}")
        return idx

    i_id = col(ID_NAMES, "id")
    if geographic:
        i_x, i_y = col(LON_NAMES, "longitude"), col(LAT_NAMES, "latitude")
    else:
        if find_column(header, LAT_NAMES) is not None and find_column(header, X_NAMES) is None:
            raise InputError(f"{path}, line {header_line}: lat/lon columns but CRS {crs} is not geographic; "
                             "use EPSG:4979 or rename the columns")
        i_x, i_y = col(X_NAMES, "easting/x"), col(Y_NAMES, "northing/y")
    i_h = col(H_NAMES, "height")
    i_s, i_sxy, i_sz = (find_column(header, ("sigma",)), find_column(header, ("sigma_xy",)),
                        find_column(header, ("sigma_z",)))
    i_role = find_column(header, ("role",))
    if i_s is None and (i_sxy is None or i_sz is None) and default_sigma_m is None:
        raise InputError(f"{path}, line {header_line}: no sigma column; add 'sigma' or 'sigma_xy,sigma_z' (metres)")

    rows, ids, sig, roles, line_nos = [], [], [], [], []
    for line, text in lines[1:]:
        f = split_csv(text, delimiter)
        if len(f) < len(header):
            raise InputError(f"{path}, line {line}: expected {len(header)} fields, got {len(f)}")
        rows.append([to_float(f[i], path, line, header[i]) for i in (i_x, i_y, i_h)])
        ids.append(f[i_id])
        if i_s is not None:
            s = to_float(f[i_s], path, line, "sigma")
            sig.append((s, s, s))
        elif i_sxy is not None and i_sz is not None:
            sxy, sz = to_float(f[i_sxy], path, line, "sigma_xy"), to_float(f[i_sz], path, line, "sigma_z")
            sig.append((sxy, sxy, sz))
        else:
            sig.append((default_sigma_m[0], default_sigma_m[0], default_sigma_m[1]))
        role = f[i_role].lower() if i_role is not None and f[i_role] else "control"
        if role not in ROLES:
            raise InputError(f"{path}, line {line}: role must be control or check, got {role!r}")
        if not ids[-1]:
            raise InputError(f"{path}, line {line}: empty point id")
        if min(sig[-1]) <= 0:
            raise InputError(f"{path}, line {line}: sigma must be > 0 m")
        roles.append(role)
        line_nos.append(line)
    if not rows:
        raise InputError(f"{path}: no control points after the header")
    xyz = np.asarray(rows, dtype=np.float64)
    if pcrs is not None:
        check_plausible(pcrs, xyz, str(path), line_numbers=line_nos)
    crs_name = LOCAL_ENU if local else _crs_name(pcrs, crs)
    return [ControlPoint(id=i, coords=c, crs=crs_name, sigma_m=np.asarray(s), role=r)
            for i, c, s, r in zip(ids, xyz, sig, roles)]


def read_gcp_list(path: str | Path, sigma_m: tuple[float, float] = (0.05, 0.1), sigma_px: float = 1.0) -> GcpList:
    """Read an OpenSfM/ODM ``gcp_list.txt``.

    Line 1 is the CRS (``WGS84``, ``EPSG:xxxx`` or a PROJ string); each further line is
    ``x y z pixel_x pixel_y image [gcp_name]`` with x = longitude for WGS84. Observations with identical
    world coordinates (or the same name) are one point; unnamed points are called ``gcp01``, ``gcp02``, ...
    ``sigma_m`` = (σ_xy, σ_z) and ``sigma_px`` are assigned (the format carries none).
    """
    lines = read_lines(path, "gcp_list")
    crs_text = lines[0][1]
    pcrs = parse_crs(crs_text, f"{path}, line {lines[0][0]}")
    crs_name = _crs_name(pcrs, crs_text)
    keys: dict = {}
    coords, line_nos, marks = [], [], []
    for line, text in lines[1:]:
        f = text.split()
        if len(f) < 6:
            raise InputError(f"{path}, line {line}: expected 'x y z pixel_x pixel_y image [name]', got {len(f)} fields")
        xyz = tuple(to_float(v, path, line, c) for v, c in zip(f[:3], ("x", "y", "z")))
        uv = np.array([to_float(f[3], path, line, "pixel_x"), to_float(f[4], path, line, "pixel_y")])
        key = f[6] if len(f) > 6 else xyz
        if key not in keys:
            keys[key] = f[6] if len(f) > 6 else f"gcp{len(keys) + 1:02d}"
            coords.append(xyz)
            line_nos.append(line)
        marks.append(PixelMark(id=keys[key], camera=f[5], uv_px=uv, frame=-1, sigma_px=sigma_px))
    if not coords:
        raise InputError(f"{path}: no GCP observations after the CRS line")
    xyz = np.asarray(coords)
    check_plausible(pcrs, xyz, str(path), line_numbers=line_nos)
    sig = np.array([sigma_m[0], sigma_m[0], sigma_m[1]])
    points = tuple(ControlPoint(id=name, coords=c, crs=crs_name, sigma_m=sig) for name, c in zip(keys.values(), xyz))
    return GcpList(crs=crs_name, points=points, marks=tuple(marks))


def read_geojson_control(path: str | Path, sigma_m: tuple[float, float] = (1.0, 1.0),
                         ) -> tuple[list[ControlPoint], list[ControlPoint]]:
    """Read a GeoJSON FeatureCollection of Point control points (WGS84 lon, lat, h).

    Returns (world points in EPSG:4979, local points in ``local-enu`` from ``properties.location`` where
    present, else an empty list). Ids come from ``properties.name`` (or ``id``), else ``gcp01`` ...
    """
    lines = read_lines(path, "GeoJSON")
    try:
        data = json.loads("\n".join(t for _, t in lines))
        features = data["features"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a GeoJSON FeatureCollection ({exc})") from exc
    sig = np.array([sigma_m[0], sigma_m[0], sigma_m[1]])
    world, local = [], []
    for k, feat in enumerate(features):
        try:
            geom = feat["geometry"]
            props = feat.get("properties") or {}
            if geom["type"] != "Point":
                continue
            c = [float(v) for v in geom["coordinates"]] + [0.0] * (3 - len(geom["coordinates"]))
            name = str(props.get("name") or feat.get("id") or f"gcp{k + 1:02d}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{path}: feature {k} is not a GeoJSON Point with coordinates ({exc})") from exc
        check_plausible(parse_crs(WGS84_3D), np.array(c[:3]), f"{path} (feature {k})")
        world.append(ControlPoint(id=name, coords=np.array(c[:3]), crs=WGS84_3D, sigma_m=sig))
        if "location" in props:
            try:
                loc = np.array([float(v) for v in props["location"]])
            except (TypeError, ValueError) as exc:
                raise InputError(f"{path}: feature {k} properties.location is not 3 numbers") from exc
            local.append(ControlPoint(id=name, coords=loc, crs=LOCAL_ENU, sigma_m=sig))
    if not world:
        raise InputError(f"{path}: no Point features")
    return world, local


def read_marks_csv(path: str | Path, default_sigma_px: float = 0.5) -> list[PixelMark]:
    """Read pixel marks ``id,camera,u,v[,frame][,sigma_px]`` (frame -1 or empty = every frame)."""
    lines = read_lines(path, "pixel marks")
    header_line, header_text = lines[0]
    header, delimiter = split_header(header_text)
    idx = {}
    for key, names in (("id", ID_NAMES), ("camera", ("camera", "cam", "view")), ("u", ("u", "u_px", "x_px")),
                       ("v", ("v", "v_px", "y_px"))):
        idx[key] = find_column(header, names)
        if idx[key] is None:
            raise InputError(f"{path}, line {header_line}: no {key} column; expected one of {', '.join(names)}")
    i_frame, i_sig = find_column(header, ("frame",)), find_column(header, ("sigma_px", "sigma"))
    marks = []
    for line, text in lines[1:]:
        f = split_csv(text, delimiter)
        if len(f) < len(header):
            raise InputError(f"{path}, line {line}: expected {len(header)} fields, got {len(f)}")
        uv = np.array([to_float(f[idx["u"]], path, line, "u"), to_float(f[idx["v"]], path, line, "v")])
        frame = -1
        if i_frame is not None and f[i_frame] not in ("", "-1"):
            value = to_float(f[i_frame], path, line, "frame")
            if value != int(value) or value < 0:
                raise InputError(f"{path}, line {line}: frame must be a non-negative integer or -1, got {f[i_frame]}")
            frame = int(value)
        sigma = to_float(f[i_sig], path, line, "sigma_px") if i_sig is not None and f[i_sig] else default_sigma_px
        if sigma <= 0:
            raise InputError(f"{path}, line {line}: sigma_px must be > 0")
        if not f[idx["id"]] or not f[idx["camera"]]:
            raise InputError(f"{path}, line {line}: empty id or camera")
        marks.append(PixelMark(id=f[idx["id"]], camera=f[idx["camera"]], uv_px=uv, frame=frame, sigma_px=sigma))
    if not marks:
        raise InputError(f"{path}: no marks after the header")
    return marks


def _crs_name(pcrs, text: str) -> str:
    auth = pcrs.to_authority()
    if auth is not None:
        return f"{auth[0]}:{auth[1]}"
    return text.strip() if text.strip().upper() not in ("WGS84", "WGS 84") else WGS84_3D
