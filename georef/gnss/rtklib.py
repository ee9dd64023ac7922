"""RTKLIB solution (``.pos``) reader: both time formats (``yyyy/mm/dd hh:mm:ss.sss`` and GPS week + TOW).

Written by hand: no kept library reads RTKLIB output, and the format is a plain whitespace table. Handles
lat/lon/height (degrees) and ECEF x/y/z solutions (converted with pyproj), the ``Q`` quality column and
the receiver's σ (sdn, sde, sdu). Time scale (GPST/UTC) from the column header; no leap seconds applied.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np

from georef._text import read_lines
from georef.crs import WGS84_3D, make_transform
from georef.gnss.log import GPS_EPOCH_POSIX_S, GnssLog
from photogrammetry.errors import InputError

POS_QUALITY = {1: "rtk-fixed", 2: "rtk-float", 3: "sbas", 4: "dgps", 5: "single", 6: "ppp"}


def read_pos(path: str | Path) -> GnssLog:
    """Read an RTKLIB ``.pos`` file. Raises InputError naming file and line for malformed data lines."""
    p = Path(path)
    lines = read_lines(p, "RTKLIB .pos")  # keeps the '%' header lines
    header = [t for _, t in lines if t.startswith("%")]
    data = [(n, t) for n, t in lines if not t.startswith("%")]
    if not data:
        raise InputError(f"{p}: no solution lines in RTKLIB .pos file")
    colhead = next((h for h in reversed(header) if "GPST" in h or "UTC" in h or "JST" in h), "")
    scale = "GPST" if "GPST" in colhead else ("UTC" if "UTC" in colhead else ("JST" if "JST" in colhead else "GPST"))
    ecef = "x-ecef" in colhead
    t, xyz, q, ns, sd, line_nos = [], [], [], [], [], []
    for n, text in data:
        f = text.split()
        try:
            if "/" in f[0]:
                stamp = dt.datetime.strptime(f"{f[0]} {f[1]}", "%Y/%m/%d %H:%M:%S.%f").replace(tzinfo=dt.UTC)
                t.append(stamp.timestamp())
            else:
                t.append(GPS_EPOCH_POSIX_S + int(f[0]) * 604800.0 + float(f[1]))
            values = [float(v) for v in f[2:]]
            xyz.append(values[0:3])
            q.append(POS_QUALITY.get(int(values[3]), "unknown"))
            ns.append(int(values[4]))
            sd.append(values[5:8] if len(values) >= 8 else [np.nan] * 3)
        except (ValueError, IndexError) as exc:
            raise InputError(f"{p}, line {n}: not an RTKLIB solution line "
                             "(expected 'date time lat lon h Q ns ...' or 'week tow lat lon h Q ns ...')") from exc
        line_nos.append(n)
    pos = np.asarray(xyz, dtype=np.float64)
    if not np.all(np.isfinite(pos)):
        raise InputError(f"{p}, line {line_nos[int(np.argwhere(~np.isfinite(pos))[0][0])]}: NaN position")
    sd_arr = np.abs(np.asarray(sd, dtype=np.float64))
    if ecef:
        pos = make_transform(WGS84_3D, "EPSG:4978", str(p)).inverse(pos, str(p))
    else:
        pos = pos[:, [1, 0, 2]]
        bad = (np.abs(pos[:, 0]) > 180) | (np.abs(pos[:, 1]) > 90)
        if bad.any():
            raise InputError(f"{p}, line {line_nos[int(np.argmax(bad))]}: latitude/longitude out of range")
    # RTKLIB writes sdn, sde, sdu; GnssLog wants east, north, up
    sigma = sd_arr[:, [1, 0, 2]] if not ecef else np.full_like(sd_arr, np.nan)
    return GnssLog(source=str(p), t_s=np.asarray(t), time_scale=scale, lonlath=pos, quality=np.asarray(q),
                   n_sats=np.asarray(ns), sigma_enu_m=sigma, line=np.asarray(line_nos), skipped={})

