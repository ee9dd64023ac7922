"""The simulated RTK log of the antenna person: sampled, noised, and written as NMEA 0183 (GGA + RMC per
epoch, fix quality 4 = RTK fixed).

Clock: receiver epoch k is at UTC ``start_utc + k / rate_hz``, which is video time
``k / rate_hz - offset_s`` (``GnssSpec.offset_s`` = receiver clock minus video clock).

GGA altitude is orthometric: ``altitude = h_ell - geoid_sep_m`` with the geoid separation written in the
GGA separation field, so ``h_ell = altitude + separation`` exactly (to the 4 decimals written).
"""

from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.scene.spec import GnssSpec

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


def write_rtk_log(path: Path, antenna_site, gnss: GnssSpec, T_world_site: np.ndarray, frame: LocalFrame,
                  seconds: float, start_utc: datetime, rng: np.random.Generator) -> None:
    """Write the log of an antenna whose site position (3,) at video time t is ``antenna_site(t)`` (m).

    Epochs cover video time ``-offset_s .. seconds``; each position gets N(0, σ) noise per axis (σ_h east
    and north, σ_v up) in the local ENU frame, then goes to WGS84 through ``frame``; speed and course
    are the true horizontal velocity (finite differences).
    """
    rate = float(gnss.rate_hz)
    n = int(np.floor((seconds + gnss.offset_s) * rate)) + 1
    t_video = np.arange(n) / rate - gnss.offset_s
    ant = np.array([antenna_site(t) for t in t_video])
    enu = ant @ T_world_site[:3, :3].T + T_world_site[:3, 3]
    vel = np.gradient(enu[:, :2], 1.0 / rate, axis=0) if n > 1 else np.zeros((n, 2))
    noisy = enu + rng.normal(0.0, 1.0, (n, 3)) * [gnss.sigma_h_m, gnss.sigma_h_m, gnss.sigma_v_m]
    speed = np.linalg.norm(vel, axis=1)
    course = np.degrees(np.arctan2(vel[:, 0], vel[:, 1]))
    lines = nmea_lines(utc_epochs(start_utc, rate, n), frame.geodetic_from_enu(noisy), speed, course)
    path.write_text("\r\n".join(lines) + "\r\n", encoding="ascii")
