"""The job's local ENU frame: a topocentric frame on the WGS84 ellipsoid anchored near the site.

Defined by pyproj's ``cart`` + ``topocentric`` pipeline (see docs/formats.md). Geodetic coordinates never
enter the adjustment; everything inside it is in this frame, and results are converted back at export.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pyproj

from georef.crs import LOCAL_ENU, WGS84_3D, make_transform, transform_points
from photogrammetry.errors import InputError
from photogrammetry.points import ControlPoint


@dataclass(frozen=True)
class LocalFrame:
    """Topocentric east/north/up frame (metres) with its origin at WGS84 (lat_deg, lon_deg, h_ell_m)."""

    lat_deg: float
    lon_deg: float
    h_ell_m: float

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "h_ell_m"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise InputError(f"LocalFrame.{name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        if abs(self.lat_deg) > 90 or abs(self.lon_deg) > 180:
            raise InputError(f"LocalFrame origin ({self.lat_deg}, {self.lon_deg}) is not a latitude/longitude")

    @classmethod
    def from_geodetic_points(cls, lonlath: np.ndarray) -> LocalFrame:
        """Frame anchored at the mean of (N, 3) WGS84 points (lon_deg, lat_deg, h_ell_m), via ECEF."""
        pts = np.asarray(lonlath, dtype=np.float64).reshape(-1, 3)
        if pts.shape[0] == 0:
            raise InputError("LocalFrame.from_geodetic_points: no points")
        ecef = make_transform(WGS84_3D, "EPSG:4978", "local frame origin")
        centre = ecef.inverse(ecef.forward(pts).mean(axis=0, keepdims=True))[0]
        return cls(lat_deg=centre[1], lon_deg=centre[0], h_ell_m=centre[2])

    @property
    def pipeline(self) -> str:
        """The PROJ pipeline string mapping WGS84 (lon, lat, h_ell) to local (e, n, u)."""
        return (
            "+proj=pipeline +step +proj=cart +ellps=WGS84 +step +proj=topocentric +ellps=WGS84 "
            f"+lat_0={self.lat_deg!r} +lon_0={self.lon_deg!r} +h_0={self.h_ell_m!r}"
        )

    @cached_property
    def _transformer(self) -> pyproj.Transformer:
        return pyproj.Transformer.from_pipeline(self.pipeline)

    def enu_from_geodetic(self, lonlath: np.ndarray) -> np.ndarray:
        """(N, 3) WGS84 (lon_deg, lat_deg, h_ell_m) → (N, 3) local (e_m, n_m, u_m)."""
        return self._run(lonlath, "FORWARD")

    def geodetic_from_enu(self, enu_m: np.ndarray) -> np.ndarray:
        """(N, 3) local (e_m, n_m, u_m) → (N, 3) WGS84 (lon_deg, lat_deg, h_ell_m)."""
        return self._run(enu_m, "INVERSE")

    def enu_from_crs(self, crs: str | pyproj.CRS, xyz: np.ndarray, source: str = "coordinates") -> np.ndarray:
        """(N, 3) coordinates in ``crs`` (always_xy order, 3D) → (N, 3) local ENU (m)."""
        return self.enu_from_geodetic(make_transform(crs, WGS84_3D, source).forward(xyz, source))

    def crs_from_enu(self, crs: str | pyproj.CRS, enu_m: np.ndarray, source: str = "coordinates") -> np.ndarray:
        """(N, 3) local ENU (m) → (N, 3) coordinates in ``crs`` (always_xy order, 3D)."""
        return make_transform(crs, WGS84_3D, source).inverse(self.geodetic_from_enu(enu_m), source)

    def to_dict(self) -> dict:
        """JSON-ready description (origin and the pipeline)."""
        return {"lat_deg": self.lat_deg, "lon_deg": self.lon_deg, "h_ell_m": self.h_ell_m,
                "ellipsoid": "WGS84", "definition": self.pipeline}

    @classmethod
    def from_dict(cls, data: dict) -> LocalFrame:
        """Inverse of :meth:`to_dict`; raises InputError on missing keys."""
        try:
            return cls(lat_deg=data["lat_deg"], lon_deg=data["lon_deg"], h_ell_m=data["h_ell_m"])
        except (KeyError, TypeError) as exc:
            raise InputError(f"local frame: expected lat_deg, lon_deg, h_ell_m, got {data!r}") from exc

    def _run(self, xyz: np.ndarray, direction: str) -> np.ndarray:
        return transform_points(self._transformer, xyz, direction, "local frame", "transform failed")


def local_control_points(points: Sequence[ControlPoint], frame: LocalFrame) -> list[ControlPoint]:
    """Control points converted into ``frame`` (CRS ``local-enu``), ready to become priors in the adjustment.

    Points already in ``local-enu`` are returned unchanged; σ (E, N, U) is kept. Raises InputError when a
    CRS is unknown or a transform fails (the message names the point).
    """
    out = []
    for p in points:
        if p.crs == LOCAL_ENU:
            out.append(p)
            continue
        enu = frame.enu_from_crs(p.crs, p.coords[None, :], f"control point {p.id}")[0]
        out.append(ControlPoint(id=p.id, coords=enu, crs=LOCAL_ENU, sigma_m=p.sigma_m, role=p.role))
    return out
