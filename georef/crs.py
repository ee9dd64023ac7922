"""Coordinate reference systems: parsing, 3D promotion, checked transforms, plausibility of coordinates.

Every transform here uses ``always_xy=True`` (geographic axes are lon, lat) and ``errcheck=True`` (pyproj
otherwise returns inf silently). A transform whose best operation needs a grid that is not installed
(geoid models such as EGM2008, datum grids) is refused with an :class:`InputError` naming the grid, instead
of silently returning the height unchanged.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pyproj
from pyproj.exceptions import CRSError, ProjError
from pyproj.transformer import TransformerGroup

from photogrammetry.errors import InputError

WGS84_3D = "EPSG:4979"
LOCAL_ENU = "local-enu"


def parse_crs(text: str, source: str = "CRS") -> pyproj.CRS:
    """Return the 3D version of the CRS named by ``text`` (``EPSG:2100``, ``WGS84``, a WKT or PROJ string).

    Geographic and projected 2D CRSs are promoted with ``to_3d()`` (the height becomes ellipsoidal);
    compound CRSs (horizontal + vertical) are kept. Raises InputError naming ``source`` when unknown.
    """
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{source}: empty CRS; give e.g. EPSG:4979 (WGS84 lat/lon/ellipsoidal h) or EPSG:2100")
    name = text.strip()
    if name.upper() in ("WGS84", "WGS 84"):
        name = WGS84_3D
    if name.lower() == LOCAL_ENU:
        raise InputError(f"{source}: '{LOCAL_ENU}' is the job's local frame, not a pyproj CRS")
    return _parse_cached(name, source)


@lru_cache(maxsize=64)
def _parse_cached(name: str, source: str) -> pyproj.CRS:
    try:
        crs = pyproj.CRS.from_user_input(name)
    except CRSError as exc:
        raise InputError(f"{source}: unknown CRS {name!r}; give an EPSG code such as EPSG:4979 or EPSG:2100") from exc
    if crs.is_compound or len(crs.axis_info) >= 3:
        return crs
    if crs.is_geographic or crs.is_projected:
        return crs.to_3d()
    raise InputError(f"{source}: CRS {name!r} is neither geographic nor projected; give a 2D/3D EPSG code")


def vertical_datum(crs: pyproj.CRS) -> str:
    """Name of the height reference of a 3D CRS: the vertical CRS of a compound CRS, else the ellipsoid."""
    if crs.is_compound:
        for sub in crs.sub_crs_list:
            if sub.is_vertical:
                return sub.name
    return f"ellipsoidal height ({crs.ellipsoid.name if crs.ellipsoid else 'unknown ellipsoid'})"


@dataclass(frozen=True)
class CrsTransform:
    """A checked 3D transform ``src → dst`` (axis order always x=lon/easting, y=lat/northing, z=height).

    Attributes:
        src, dst: the 3D CRSs.
        transformer: the pyproj Transformer (``always_xy=True``).
        description: pyproj's description of the operation used (for metadata).
    """

    src: pyproj.CRS
    dst: pyproj.CRS
    transformer: pyproj.Transformer
    description: str

    def forward(self, xyz: np.ndarray, source: str = "coordinates") -> np.ndarray:
        """(N, 3) in ``src`` → (N, 3) in ``dst``; raises InputError naming ``source`` on failure."""
        return self._run(xyz, "FORWARD", source)

    def inverse(self, xyz: np.ndarray, source: str = "coordinates") -> np.ndarray:
        """(N, 3) in ``dst`` → (N, 3) in ``src``; raises InputError naming ``source`` on failure."""
        return self._run(xyz, "INVERSE", source)

    def _run(self, xyz: np.ndarray, direction: str, source: str) -> np.ndarray:
        return transform_points(self.transformer, xyz, direction, source,
                                f"cannot transform {self.src.name} -> {self.dst.name}")


def transform_points(transformer: pyproj.Transformer, xyz: np.ndarray, direction: str, source: str,
                     failure: str) -> np.ndarray:
    """(N, 3) points through ``transformer`` (``"FORWARD"``/``"INVERSE"``) with ``errcheck=True``.

    Raises InputError naming ``source`` for NaN/inf input (with the row) or, prefixed by ``failure``, when
    PROJ fails (the default would return inf silently).
    """
    pts = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        row = int(np.argwhere(~np.isfinite(pts))[0][0])
        raise InputError(f"{source}: NaN/inf coordinate at row {row}")
    try:
        out = transformer.transform(pts[:, 0], pts[:, 1], pts[:, 2], direction=direction, errcheck=True)
    except ProjError as exc:
        raise InputError(f"{source}: {failure}: {exc}") from exc
    return np.column_stack([np.asarray(c, dtype=np.float64).ravel() for c in out])


def make_transform(src: str | pyproj.CRS, dst: str | pyproj.CRS, source: str = "CRS") -> CrsTransform:
    """Build a checked 3D transform between two CRSs (names or pyproj CRS objects).

    Raises InputError when a CRS is unknown or when the best operation needs a grid that is not installed
    (e.g. a geoid model for orthometric heights): the message names the missing grid.
    """
    s = src if isinstance(src, pyproj.CRS) else parse_crs(src, source)
    d = dst if isinstance(dst, pyproj.CRS) else parse_crs(dst, source)
    return _make_cached(s, d, source)


@lru_cache(maxsize=64)
def _make_cached(s: pyproj.CRS, d: pyproj.CRS, source: str) -> CrsTransform:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        group = TransformerGroup(s, d, always_xy=True)
    if not group.best_available:
        grids = sorted({g.short_name for op in group.unavailable_operations for g in op.grids if not g.available})
        raise InputError(
            f"{source}: the accurate transform {s.name} -> {d.name} needs grid file(s) {', '.join(grids) or '?'} "
            "that are not installed (offline); install them with `projsync` or use ellipsoidal heights "
            "(e.g. EPSG:4979, or a projected CRS with ellipsoidal height)"
        )
    if not group.transformers:
        raise InputError(f"{source}: no transformation from {s.name} to {d.name}")
    tr = group.transformers[0]
    return CrsTransform(src=s, dst=d, transformer=tr, description=tr.description)


def check_plausible(crs: pyproj.CRS, xyz: np.ndarray, source: str = "coordinates",
                    line_numbers: Sequence[int] | None = None) -> None:
    """Raise InputError when coordinates cannot be right for ``crs`` (axis order as ``always_xy``).

    Checks: finite values; a geographic CRS with projected-looking numbers (|x| > 180 or |y| > 90);
    projected coordinates that fall far outside the CRS's area of use; heights outside -500..9000 m.
    ``line_numbers`` are the file lines of the rows (for the message; default row index + 1).
    """
    pts = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    lines = list(line_numbers) if line_numbers is not None else list(range(1, pts.shape[0] + 1))
    bad = ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        raise InputError(f"{source}, line {lines[int(np.argmax(bad))]}: NaN or missing coordinate")
    geographic = _horizontal(crs).is_geographic
    if geographic:
        wrong = (np.abs(pts[:, 0]) > 180) | (np.abs(pts[:, 1]) > 90)
        if wrong.any():
            i = int(np.argmax(wrong))
            raise InputError(
                f"{source}, line {lines[i]}: ({pts[i, 0]:.3f}, {pts[i, 1]:.3f}) is not a longitude/latitude "
                f"but {crs.name} is geographic; these look like projected coordinates: give their EPSG code"
            )
        lonlat = pts[:, :2]
    else:
        geo = make_transform(crs, WGS84_3D, source)
        try:
            lonlat = geo.forward(pts, source)[:, :2]
        except InputError as exc:
            raise InputError(f"{source}: coordinates are not valid in {crs.name}: {exc}") from exc
    area = crs.area_of_use
    if area is not None and not geographic:
        margin = 5.0
        outside = ((lonlat[:, 0] < area.west - margin) | (lonlat[:, 0] > area.east + margin)
                   | (lonlat[:, 1] < area.south - margin) | (lonlat[:, 1] > area.north + margin))
        if outside.any():
            i = int(np.argmax(outside))
            raise InputError(
                f"{source}, line {lines[i]}: ({pts[i, 0]:.3f}, {pts[i, 1]:.3f}) lies at lon {lonlat[i, 0]:.3f} "
                f"lat {lonlat[i, 1]:.3f}, far outside the area of {crs.name} ({area.name}); wrong CRS or swapped axes?"
            )
    high = (pts[:, 2] < -500) | (pts[:, 2] > 9000)
    if high.any():
        i = int(np.argmax(high))
        raise InputError(f"{source}, line {lines[i]}: height {pts[i, 2]:.3f} m is outside -500..9000 m")


def _horizontal(crs: pyproj.CRS) -> pyproj.CRS:
    if crs.is_compound:
        return crs.sub_crs_list[0]
    return crs
