"""Synthetic ground truth for the georef tests: a walking trajectory, and NMEA logs made with pynmea2."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pynmea2

from georef.local_frame import LocalFrame
from photogrammetry.points import Trajectory

ATHENS = LocalFrame(lat_deg=37.9780, lon_deg=23.7830, h_ell_m=182.0)


def walk_enu(t_s: np.ndarray) -> np.ndarray:
    """(N, 3) a walker wandering on a 20 m patch with turns (speed ~1.3 m/s), body point 1 m above ground."""
    t = np.asarray(t_s, dtype=np.float64)
    e = 8.0 * np.sin(0.11 * t) + 2.0 * np.sin(0.37 * t + 0.4)
    n = 6.0 * np.sin(0.07 * t + 1.0) + 1.5 * np.cos(0.29 * t)
    u = 1.0 + 0.02 * np.sin(2 * np.pi * 1.8 * t)
    return np.column_stack([e, n, u])


def synthetic_trajectory(n: int = 1500, fps: float = 25.0, noise_m: float = 0.01, seed: int = 1,
                         track_id: int = 1) -> tuple[Trajectory, np.ndarray]:
    """A noisy local-ENU trajectory and its (N, 3) truth."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    truth = walk_enu(t)
    cov = np.tile(np.diag([noise_m**2, noise_m**2, (2 * noise_m) ** 2]), (n, 1, 1))
    xyz = truth + rng.normal(0, 1, (n, 3)) * np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
    return Trajectory(track_id=track_id, t_s=t, frame=np.arange(n), xyz_m=xyz, cov_m2=cov,
                      n_views=np.full(n, 2)), truth


def nmea_lines(t_utc: np.ndarray, lonlath: np.ndarray, quality: int | np.ndarray = 4, geoid_sep_m: float = 40.0,
               rmc: bool = True) -> list[str]:
    """GGA (+ RMC) sentences with valid checksums for epochs at POSIX times ``t_utc`` (10 decimals of minutes)."""
    q = np.broadcast_to(np.asarray(quality), (len(t_utc),))
    out = []
    for k, ts in enumerate(t_utc):
        stamp = dt.datetime(1970, 1, 1, tzinfo=dt.UTC) + dt.timedelta(microseconds=round(float(ts) * 1e6))
        hms = stamp.strftime("%H%M%S") + f".{round(stamp.microsecond / 10000):02d}"
        lon, lat, h = lonlath[k]
        lat_f = f"{int(abs(lat)):02d}{(abs(lat) % 1) * 60:013.10f}"
        lon_f = f"{int(abs(lon)):03d}{(abs(lon) % 1) * 60:013.10f}"
        ns, ew = ("N" if lat >= 0 else "S"), ("E" if lon >= 0 else "W")
        gga = pynmea2.GGA("GN", "GGA", (hms, lat_f, ns, lon_f, ew, str(int(q[k])), "18", "0.7",
                                        f"{h - geoid_sep_m:.4f}", "M", f"{geoid_sep_m:.3f}", "M", "1.0", "0002"))
        out.append(str(gga))
        if rmc:
            r = pynmea2.RMC("GN", "RMC", (hms, "A", lat_f, ns, lon_f, ew, "0.5", "90.0", stamp.strftime("%d%m%y"),
                                          "", "", "D"))
            out.append(str(r))
    return out


def write_lines(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path
