"""NMEA 0183 writer for the simulated RTK log (GGA + RMC per epoch, fix quality 4 = RTK fixed).

GGA altitude is orthometric: ``altitude = h_ell - geoid_sep_m`` with the geoid separation written in the
GGA separation field, so ``h_ell = altitude + separation`` exactly (to the 4 decimals written).
"""

from __future__ import annotations

from datetime import datetime, timedelta

import numpy as np

GEOID_SEPARATION_M = 36.0
"""Geoid separation written into GGA (approximate value at Athens; only the sum with altitude matters)."""


def _checksum(body: str) -> str:
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"{c:02X}"


def _sentence(body: str) -> str:
    return f"${body}*{_checksum(body)}"


def _lat(lat: float) -> tuple[str, str]:
    a = abs(lat)
    d = int(a)
    return f"{d:02d}{(a - d) * 60:011.8f}", "N" if lat >= 0 else "S"


def _lon(lon: float) -> tuple[str, str]:
    a = abs(lon)
    d = int(a)
    return f"{d:03d}{(a - d) * 60:011.8f}", "E" if lon >= 0 else "W"


def nmea_lines(utc: list[datetime], lonlath: np.ndarray, speed_mps: np.ndarray, course_deg: np.ndarray,
               n_sats: int = 14, hdop: float = 0.7) -> list[str]:
    """GGA + RMC sentences for epochs ``utc`` at (N, 3) WGS84 (lon_deg, lat_deg, h_ell_m) positions."""
    lines = []
    for k, when in enumerate(utc):
        lon, lat, h = (float(x) for x in lonlath[k])
        hhmmss = when.strftime("%H%M%S") + f".{when.microsecond // 10000:02d}"
        la, ns = _lat(lat)
        lo, ew = _lon(lon)
        gga = (f"GPGGA,{hhmmss},{la},{ns},{lo},{ew},4,{n_sats:02d},{hdop:.1f},{h - GEOID_SEPARATION_M:.4f},M,"
               f"{GEOID_SEPARATION_M:.4f},M,1.0,0001")
        knots = float(speed_mps[k]) / 0.514444
        rmc = (f"GPRMC,{hhmmss},A,{la},{ns},{lo},{ew},{knots:.3f},{float(course_deg[k]) % 360:.2f},"
               f"{when.strftime('%d%m%y')},,,R")
        lines += [_sentence(gga), _sentence(rmc)]
    return lines


def utc_epochs(start: datetime, rate_hz: float, n: int) -> list[datetime]:
    """``n`` epochs from ``start`` at ``rate_hz``."""
    return [start + timedelta(seconds=k / rate_hz) for k in range(n)]
