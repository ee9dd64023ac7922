"""Geodesy of the demo site: local ENU <-> WGS84 (EPSG:4979) <-> Greek Grid (EPSG:2100, 3D), via pyproj.

The local ENU frame is the topocentric frame of docs/formats.md (pyproj ``cart`` + ``topocentric`` on the
WGS84 ellipsoid) anchored at ``GeoOrigin``. Greek Grid coordinates use the 3D CRS, so their height is the
ellipsoidal height on GGRS87's GRS80 ellipsoid. Every transform uses ``always_xy=True`` and ``errcheck=True``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pyproj

WGS84_3D = "EPSG:4979"
GREEK_GRID = "EPSG:2100"


@dataclass(frozen=True)
class GeoOrigin:
    """WGS84 origin of the local ENU frame (degrees, ellipsoidal height in metres)."""

    lat_deg: float = 37.97805
    lon_deg: float = 23.78300
    h_ell_m: float = 236.0

    @property
    def pipeline(self) -> str:
        return ("+proj=pipeline +step +proj=cart +ellps=WGS84 +step +proj=topocentric +ellps=WGS84 "
                f"+lat_0={self.lat_deg!r} +lon_0={self.lon_deg!r} +h_0={self.h_ell_m!r}")


@lru_cache(maxsize=8)
def _enu_transformer(pipeline: str) -> pyproj.Transformer:
    return pyproj.Transformer.from_pipeline(pipeline)


@lru_cache(maxsize=2)
def _grid_transformer() -> pyproj.Transformer:
    return pyproj.Transformer.from_crs(pyproj.CRS(WGS84_3D), pyproj.CRS(GREEK_GRID).to_3d(), always_xy=True)


def _run(tr: pyproj.Transformer, xyz: np.ndarray, direction: str = "FORWARD") -> np.ndarray:
    pts = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    a, b, c = tr.transform(pts[:, 0], pts[:, 1], pts[:, 2], direction=direction, errcheck=True)
    return np.stack([np.asarray(a), np.asarray(b), np.asarray(c)], axis=1)


def wgs84_from_enu(origin: GeoOrigin, enu_m: np.ndarray) -> np.ndarray:
    """(N, 3) local ENU (m) -> (N, 3) WGS84 (lon_deg, lat_deg, h_ell_m)."""
    return _run(_enu_transformer(origin.pipeline), enu_m, "INVERSE")


def enu_from_wgs84(origin: GeoOrigin, lonlath: np.ndarray) -> np.ndarray:
    """(N, 3) WGS84 (lon_deg, lat_deg, h_ell_m) -> (N, 3) local ENU (m)."""
    return _run(_enu_transformer(origin.pipeline), lonlath)


def grid_from_wgs84(lonlath: np.ndarray) -> np.ndarray:
    """(N, 3) WGS84 (lon_deg, lat_deg, h_ell_m) -> (N, 3) Greek Grid (E_m, N_m, h_ell_GGRS87_m)."""
    return _run(_grid_transformer(), lonlath)


def wgs84_from_grid(enh: np.ndarray) -> np.ndarray:
    """(N, 3) Greek Grid (E_m, N_m, h_ell_GGRS87_m) -> (N, 3) WGS84 (lon_deg, lat_deg, h_ell_m)."""
    return _run(_grid_transformer(), enh, "INVERSE")
