"""GNSS logs as CSV (header names by meaning) and GPX (gpxpy).

CSV: a time column ``t_s``/``time`` (seconds, or ISO 8601 UTC), or ``gps tow`` + ``gps week`` (GPST);
``lat``/``latitude``, ``lon``/``longitude``, a height ``h``/``h_ell_m``/``height``/``ellipsoid height``
(ellipsoidal), optional ``quality``/``q`` (RTKLIB codes). Units in parentheses in header names are ignored.
"""

from __future__ import annotations

import datetime as dt
import re
from pathlib import Path

import gpxpy
import gpxpy.gpx
import numpy as np

from georef._text import find_column, read_lines, split_csv, split_header, to_float
from georef.gnss.log import GPS_EPOCH_POSIX_S, GnssLog
from georef.gnss.rtklib import POS_QUALITY
from photogrammetry.errors import InputError

_LAT = ("lat", "latitude", "lat_deg")
_LON = ("lon", "lng", "longitude", "lon_deg")
_H = ("h", "h_ell_m", "height", "ellipsoid height", "ellipsoidal height", "alt", "z")


def read_csv_log(path: str | Path) -> GnssLog:
    """Read a CSV GNSS log (see module docstring). Raises InputError naming file and line."""
    p = Path(path)
    lines = read_lines(p, "GNSS CSV log")
    header_line, header_text = lines[0]
    header = [re.sub(r"\(.*?\)", "", h).strip() for h in split_header(header_text)[0]]
    delimiter = split_header(header_text)[1]
    i_lat, i_lon, i_h = find_column(header, _LAT), find_column(header, _LON), find_column(header, _H)
    i_t, i_tow, i_week = find_column(header, ("t_s", "time", "t")), find_column(header, ("gps tow", "tow")), \
        find_column(header, ("gps week", "week"))
    i_q = find_column(header, ("quality", "q"))
    if i_lat is None or i_lon is None or i_h is None:
        raise InputError(f"{p}, line {header_line}: need lat, lon and h (ellipsoidal) columns, got {header}")
    if i_t is None and (i_tow is None or i_week is None):
        raise InputError(f"{p}, line {header_line}: need a t_s/time column or 'GPS TOW' + 'GPS Week' columns")
    t, pos, q, nums = [], [], [], []
    scale = "GPST" if i_t is None else "UTC"
    for n, text in lines[1:]:
        f = split_csv(text, delimiter)
        if len(f) < len(header):
            raise InputError(f"{p}, line {n}: expected {len(header)} fields, got {len(f)}")
        if i_t is not None:
            t.append(_time_value(f[i_t], p, n))
        else:
            t.append(GPS_EPOCH_POSIX_S + 604800.0 * to_float(f[i_week], p, n, "week") + to_float(f[i_tow], p, n, "tow"))
        lon, lat = to_float(f[i_lon], p, n, header[i_lon]), to_float(f[i_lat], p, n, header[i_lat])
        if abs(lat) > 90 or abs(lon) > 180:
            raise InputError(f"{p}, line {n}: latitude/longitude ({lat}, {lon}) out of range")
        pos.append((lon, lat, to_float(f[i_h], p, n, header[i_h])))
        q.append(POS_QUALITY.get(int(to_float(f[i_q], p, n, "quality")), "unknown") if i_q is not None else "unknown")
        nums.append(n)
    if not pos:
        raise InputError(f"{p}: no data rows after the header")
    return GnssLog(source=str(p), t_s=np.asarray(t), time_scale=scale, lonlath=np.asarray(pos),
                   quality=np.asarray(q), n_sats=np.full(len(pos), -1), sigma_enu_m=np.full((len(pos), 3), np.nan),
                   line=np.asarray(nums), skipped={})


def gpx_track_names(gpx) -> list[str]:
    """The names of a parsed GPX's tracks (``track <k>`` for an unnamed one), then its routes'."""
    names = [trk.name or f"track {k + 1}" for k, trk in enumerate(gpx.tracks)]
    return names + [rte.name or f"route {k + 1}" for k, rte in enumerate(gpx.routes)]


def read_gpx(path: str | Path, track: str | None = None) -> GnssLog:
    """Read the points of one track of a GPX file (gpxpy). GPX elevations are taken as ellipsoidal heights (the
    format does not state a datum); points without time are skipped with a count.

    Principle: each ``<trk>`` (or ``<rte>``) is one logger; a file holding several (a MEVA file holds 4-87) is
    several logs, never one merged in time. ``track`` names the one to read; with several and none named,
    InputError lists them. A point whose time does not increase is named by its track and point number.
    """
    p = Path(path)
    lines = read_lines(p, "GPX")
    try:
        gpx = gpxpy.parse("\n".join(t for _, t in lines))
    except (gpxpy.gpx.GPXException, ValueError) as exc:
        raise InputError(f"{p}: not a readable GPX file ({' '.join(str(exc).split())})") from exc
    names = gpx_track_names(gpx)
    groups = [[pt for seg in trk.segments for pt in seg.points] for trk in gpx.tracks]
    groups += [list(rte.points) for rte in gpx.routes]
    if track is None and len(groups) > 1:
        listed = ", ".join(repr(n) for n in names[:12]) + (f" and {len(names) - 12} more" if len(names) > 12 else "")
        raise InputError(f"{p}: {len(groups)} GPX tracks (one per logger: {listed}); choose one with --gpx-track "
                         "NAME ([gnss] gpx_track)")
    if track is not None and track not in names:
        raise InputError(f"{p}: no GPX track {track!r}; the tracks are {names}")
    k_track = names.index(track) if track is not None else 0
    pts = groups[k_track] if groups else []
    label = names[k_track] if names else "track"
    timed = [(k + 1, pt) for k, pt in enumerate(pts) if pt.time is not None]
    if not timed:
        raise InputError(f"{p}: no GPX track points with time")
    for (_, a), (n, b) in zip(timed, timed[1:]):
        if _as_utc(b.time) <= _as_utc(a.time):
            raise InputError(f"{p}: GPX track {label!r}, point {n}: time {b.time.isoformat()} does not increase; "
                             "fix the logger's clock or remove the point")
    number = np.array([n for n, _ in timed])
    timed = [pt for _, pt in timed]
    t = np.array([_as_utc(pt.time).timestamp() for pt in timed])
    pos = np.array([(pt.longitude, pt.latitude, np.nan if pt.elevation is None else pt.elevation) for pt in timed])
    return GnssLog(source=str(p), t_s=t, time_scale="UTC", lonlath=pos, quality=np.full(len(t), "unknown"),
                   n_sats=np.array([pt.satellites if pt.satellites is not None else -1 for pt in timed]),
                   sigma_enu_m=np.full((len(t), 3), np.nan), line=number,
                   skipped={"no-time": len(pts) - len(timed)})


def _time_value(text: str, p: Path, n: int) -> float:
    try:
        return float(text)
    except ValueError:
        pass
    try:
        return _as_utc(dt.datetime.fromisoformat(text.replace("Z", "+00:00"))).timestamp()
    except ValueError as exc:
        raise InputError(f"{p}, line {n}: time {text!r} is neither seconds nor ISO 8601") from exc


def _as_utc(stamp: dt.datetime) -> dt.datetime:
    return stamp.replace(tzinfo=dt.UTC) if stamp.tzinfo is None else stamp.astimezone(dt.UTC)
