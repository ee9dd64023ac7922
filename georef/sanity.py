"""Sanity checks on control points before they constrain an adjustment.

Each check returns :class:`Finding` records (``error`` = the job cannot be right, ``warning`` = look at it);
:func:`raise_on_errors` turns errors into one InputError line. Checked: duplicate ids and coincident points,
swapped latitude/longitude (or easting/northing), points far from the rest, too few or collinear controls,
and the agreement of two coordinate lists of the same points (e.g. WGS84 vs a local frame).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from georef.alignment import fit_similarity
from georef.crs import LOCAL_ENU, WGS84_3D, make_transform, parse_crs
from georef.local_frame import LocalFrame
from photogrammetry.errors import InputError
from photogrammetry.points import ControlPoint


@dataclass(frozen=True)
class Finding:
    """One sanity-check result: severity ``error``/``warning``, a short code, a message, the point ids."""

    severity: str
    code: str
    message: str
    ids: tuple[str, ...] = ()


def enu_of_points(points: Sequence[ControlPoint], frame: LocalFrame | None = None) -> tuple[np.ndarray, LocalFrame]:
    """(N, 3) local ENU of ``points`` (one CRS for all) and the frame used (anchored at their mean if None)."""
    crs = {p.crs for p in points}
    if len(crs) != 1:
        raise InputError(f"control points mix CRSs {sorted(crs)}; convert them to one CRS")
    name = crs.pop()
    xyz = np.array([p.coords for p in points])
    if name == LOCAL_ENU:
        return xyz, frame if frame is not None else LocalFrame(0.0, 0.0, 0.0)
    if frame is None:
        frame = LocalFrame.from_geodetic_points(make_transform(parse_crs(name), WGS84_3D).forward(xyz))
    return frame.enu_from_crs(name, xyz, "control points"), frame


def check_control_points(points: Sequence[ControlPoint], frame: LocalFrame | None = None, *,
                         far_factor: float = 10.0, min_far_m: float = 200.0, coincident_m: float = 1e-3,
                         min_controls: int = 3) -> list[Finding]:
    """Run every single-list check on ``points`` (all in one CRS). Returns the findings, errors first."""
    if not points:
        return [Finding("error", "empty", "no control points")]
    findings = check_duplicates(points)
    findings += check_swapped_axes(points)
    enu, _ = enu_of_points(points, frame)
    findings += check_far_points(points, enu, far_factor=far_factor, min_far_m=min_far_m)
    findings += check_coincident(points, enu, coincident_m)
    findings += check_geometry(points, enu, min_controls)
    return sorted(findings, key=lambda f: f.severity != "error")


def check_duplicates(points: Sequence[ControlPoint]) -> list[Finding]:
    """An id used twice is an error."""
    dup = sorted(k for k, c in Counter(p.id for p in points).items() if c > 1)
    return [Finding("error", "duplicate-id", f"point id(s) used more than once: {', '.join(dup)}", tuple(dup))] \
        if dup else []


def check_coincident(points: Sequence[ControlPoint], enu: np.ndarray, tol_m: float) -> list[Finding]:
    """Two different ids within ``tol_m`` of each other (a copy-paste error) are a warning."""
    out = []
    d = np.linalg.norm(enu[:, None, :] - enu[None, :, :], axis=2)
    i, j = np.nonzero(np.triu(d < tol_m, k=1))
    for a, b in zip(i, j):
        if points[a].id != points[b].id:
            out.append(Finding("warning", "coincident", f"points {points[a].id} and {points[b].id} are "
                                                        f"{d[a, b] * 1000:.1f} mm apart", (points[a].id, points[b].id)))
    return out


def check_swapped_axes(points: Sequence[ControlPoint]) -> list[Finding]:
    """Flag points whose two horizontal coordinates seem exchanged (lat/lon or E/N typed the wrong way).

    A point is suspect when swapping its two horizontal values brings it within 1 % of the spread of the
    others (or 1 km) while as given it lies more than 100× farther away. Works in the file's CRS units.
    """
    if len(points) < 3:
        return []
    xy = np.array([p.coords[:2] for p in points])
    out = []
    for k in range(len(points)):
        rest = np.delete(xy, k, axis=0)
        centre = np.median(rest, axis=0)
        spread = max(float(np.max(np.linalg.norm(rest - centre, axis=1))), 1e-9)
        as_given = float(np.linalg.norm(xy[k] - centre))
        swapped = float(np.linalg.norm(xy[k, ::-1] - centre))
        tol = max(spread, 1e-2 if _is_geographic(points[k].crs) else 1e3)
        if swapped <= tol and as_given > 100 * tol:
            out.append(Finding("error", "swapped-axes",
                               f"point {points[k].id}: its first two coordinates look swapped (lat/lon or E/N)",
                               (points[k].id,)))
    return out


def check_far_points(points: Sequence[ControlPoint], enu: np.ndarray, *, far_factor: float,
                     min_far_m: float) -> list[Finding]:
    """Points farther from the median than ``far_factor`` × the median distance (and ``min_far_m``)."""
    if len(points) < 3:
        return []
    centre = np.median(enu, axis=0)
    d = np.linalg.norm(enu - centre, axis=1)
    limit = max(far_factor * float(np.median(d)), min_far_m)
    far = np.nonzero(d > limit)[0]
    return [Finding("warning", "far-point", f"point {points[k].id} is {d[k]:.0f} m from the others' centre "
                                            f"(limit {limit:.0f} m): typo or wrong CRS?", (points[k].id,))
            for k in far]


def check_geometry(points: Sequence[ControlPoint], enu: np.ndarray, min_controls: int = 3) -> list[Finding]:
    """Too few control points (role ``control``), or controls on one line (rotation about it undetermined)."""
    ctrl = [k for k, p in enumerate(points) if p.role == "control"]
    if len(ctrl) < min_controls:
        return [Finding("error", "too-few", f"{len(ctrl)} control point(s); at least {min_controls} needed")]
    a = enu[ctrl] - enu[ctrl].mean(axis=0)
    s = np.linalg.svd(a, compute_uv=False)
    if s[0] <= 0 or s[1] / s[0] < 0.02:
        return [Finding("error", "collinear", f"the {len(ctrl)} control points lie on a line "
                                               f"(spread ratio {s[1] / max(s[0], 1e-12):.3f}); add points off it")]
    if len(ctrl) == 3:
        return [Finding("warning", "no-redundancy", "only 3 control points: no redundancy to detect a bad one")]
    return []


def check_agreement(points_a: Sequence[ControlPoint], enu_a: np.ndarray, enu_b: np.ndarray, *,
                    n_sigma: float = 3.0) -> list[Finding]:
    """Compare two (N, 3) ENU coordinate lists of the same points (e.g. WGS84 converted vs a local list).

    Reports a mean offset larger than ``n_sigma`` × the points' σ (different origin?), and the residual RMS
    after a fitted similarity larger than ``n_sigma`` × σ (inconsistent coordinates).
    """
    sigma = float(np.sqrt(np.mean([np.sum(p.sigma_m**2) for p in points_a])))
    diff = enu_b - enu_a
    offset = diff.mean(axis=0)
    sim = fit_similarity(enu_a, enu_b) if len(points_a) >= 3 else None
    fitted = (f"; after a fitted similarity (scale {sim.scale:.5f}, rotation {sim.rotation_deg:.2f} deg) the "
              f"residual RMS is {sim.rms_m:.2f} m") if sim is not None else ""
    out = []
    if np.linalg.norm(offset) > n_sigma * sigma:
        out.append(Finding("error", "offset", "the two coordinate lists of the same points differ by a near-constant "
                           f"offset (second - first: dE {offset[0]:+.2f}, dN {offset[1]:+.2f}, dU {offset[2]:+.2f} m, "
                           f"spread {np.linalg.norm(diff - offset, axis=1).max():.2f} m){fitted}: different origin "
                           "or datum?"))
    elif sim is not None and sim.rms_m > n_sigma * sigma / np.sqrt(3):
        out.append(Finding("warning", "inconsistent", f"the two coordinate lists disagree{fitted} "
                           f"(> {n_sigma:g} sigma with sigma = {sigma:.3f} m)"))
    return out


def raise_on_errors(findings: Sequence[Finding], source: str) -> None:
    """Raise one InputError listing the error findings (warnings pass)."""
    errors = [f for f in findings if f.severity == "error"]
    if errors:
        raise InputError(f"{source}: " + "; ".join(f.message for f in errors))


def _is_geographic(crs: str) -> bool:
    if crs == LOCAL_ENU:
        return False
    c = parse_crs(crs)
    return (c.sub_crs_list[0] if c.is_compound else c).is_geographic


# --- the site against independent evidence: a GNSS log, the heights' datum, the cameras ----------------------

SITE_FAR_M = 2000.0  # a walk logged this far from every control point is not of this site
ANTENNA_MAX_M = 3.0  # a carried GNSS antenna is at most this far above the ground it walks on
HEIGHT_SLACK_M = 3.0  # terrain between control points, antenna height and GNSS height noise together


def _lonlat_of(points: Sequence[ControlPoint], crs: str) -> np.ndarray | None:
    """(N, 3) WGS84 lon, lat, h of the points' coordinates read as ``crs``; None when they are invalid there."""
    try:
        xyz = np.array([p.coords for p in points], dtype=float)
        out = make_transform(parse_crs(crs), WGS84_3D).forward(xyz)
    except InputError:
        return None
    return out if np.all(np.isfinite(out)) else None


def _utm_alternatives(crs: str) -> list[tuple[str, str]]:
    """(EPSG name, why) of the UTM zones next to ``crs`` and of the other hemisphere, when ``crs`` is UTM/WGS84."""
    code = crs.upper().removeprefix("EPSG:")
    if not code.isdigit() or not (32601 <= int(code) <= 32660 or 32701 <= int(code) <= 32760):
        return []
    n = int(code)
    zone, south = n % 100, n >= 32701
    base = 32700 if south else 32600
    out = [(f"EPSG:{base + z}", f"UTM zone {z}{'S' if south else 'N'} (the zone next to the declared one)")
           for z in (zone - 1, zone + 1) if 1 <= z <= 60]
    out.append((f"EPSG:{(32600 if south else 32700) + zone}",
                f"UTM zone {zone}{'N' if south else 'S'} (the other hemisphere)"))
    return out


def _distance_m(lonlat_a: np.ndarray, lonlat_b: np.ndarray) -> float:
    """Great-circle distance (m) between two (lon, lat) in degrees (spherical Earth: enough to say 'far')."""
    lon1, lat1, lon2, lat2 = np.radians([lonlat_a[0], lonlat_a[1], lonlat_b[0], lonlat_b[1]])
    a = np.sin((lat2 - lat1) / 2) ** 2 + np.cos(lat1) * np.cos(lat2) * np.sin((lon2 - lon1) / 2) ** 2
    return float(2 * 6371000.0 * np.arcsin(np.sqrt(min(1.0, a))))


def check_gnss_near_site(points: Sequence[ControlPoint], log_lonlath: np.ndarray, log_name: str, *,
                         alternatives: Sequence[str] = (), far_m: float = SITE_FAR_M) -> list[Finding]:
    """The GNSS log must have been recorded at the site of the control points.

    Principle: the log and the control points are independent measurements of one place; a log whose median
    position is more than ``far_m`` (2 km, thousands of times any control σ) from the control points means
    one of the two is in the wrong CRS. The likely cause is named by reading the control coordinates in the
    alternatives (their two horizontal columns exchanged, the neighbouring UTM zones, the other hemisphere, the
    ``alternatives`` given, e.g. the [output] crs) and naming the one that brings them to the log. Error
    ``gnss-far``.
    """
    lonlath = np.asarray(log_lonlath, dtype=float).reshape(-1, 3)
    lonlath = lonlath[np.all(np.isfinite(lonlath[:, :2]), axis=1)]
    if not len(points) or not len(lonlath):
        return []
    declared = points[0].crs
    if declared == LOCAL_ENU:
        return []
    site = _lonlat_of(points, declared)
    if site is None:
        return []
    log_centre = np.median(lonlath[:, :2], axis=0)
    dist = _distance_m(np.median(site[:, :2], axis=0), log_centre)
    if dist <= far_m:
        return []
    swapped = [ControlPoint(p.id, [p.coords[1], p.coords[0], p.coords[2]], p.crs, p.sigma_m, p.role) for p in points]
    readings = [(swapped, declared, "the coordinates fit the log with their first two columns exchanged: are the "
                                    "lat/lon (E/N) columns swapped?")]
    for alt, why in [*_utm_alternatives(declared), *((a, "the [output] crs") for a in alternatives if a != declared)]:
        readings.append((points, alt, f"the coordinates fit the log when read as {alt}, {why}: is [control] crs "
                                      f"{declared} wrong?"))
    cause = "a wrong [control] crs, or a log of another place or day"
    for pts, crs, why in readings:
        other = _lonlat_of(pts, crs)
        if other is not None and _distance_m(np.median(other[:, :2], axis=0), log_centre) <= far_m:
            cause = why
            break
    return [Finding("error", "gnss-far", f"the GNSS log {log_name} was recorded {dist / 1000:.1f} km from the "
                                         f"control points (lat {site[:, 1].mean():.4f}, lon {site[:, 0].mean():.4f}"
                                         f" in {declared}); {cause}")]


def check_height_datum(points: Sequence[ControlPoint], log_lonlath: np.ndarray, log_name: str,
                       geoid_separation_m: float | None) -> list[Finding]:
    """The GNSS log's ellipsoidal heights against the control points' heights: the same vertical datum?

    Principle: a carried antenna is 0 to ``ANTENNA_MAX_M`` above the ground that the control points survey
    (the ground is the plane fitted to them, evaluated under each logged position within the site). When the
    log sits ``N`` (the geoid separation) above that band, the control heights are orthometric (above the
    geoid) although the [control] crs says ellipsoidal: error ``height-datum``. Any other offset beyond
    ``HEIGHT_SLACK_M`` of the band is a warning ``height-offset``. ``N`` comes from the log's own GGA
    separation field or from pyproj's geoid grid when installed; without it only the warning is possible.
    """
    lonlath = np.asarray(log_lonlath, dtype=float).reshape(-1, 3)
    lonlath = lonlath[np.all(np.isfinite(lonlath), axis=1)]
    if len(points) < 3 or not len(lonlath) or points[0].crs == LOCAL_ENU:
        return []
    site = _lonlat_of(points, points[0].crs)
    if site is None:
        return []
    frame = LocalFrame.from_geodetic_points(site)
    ctrl = frame.enu_from_crs(WGS84_3D, site, "control points")
    walk = frame.enu_from_crs(WGS84_3D, lonlath, log_name)
    radius = max(float(np.max(np.linalg.norm(ctrl[:, :2] - ctrl[:, :2].mean(0), axis=1))), 50.0)
    near = np.linalg.norm(walk[:, :2] - ctrl[:, :2].mean(0), axis=1) <= 2 * radius
    if not near.any():
        return []
    a = np.column_stack([ctrl[:, 0], ctrl[:, 1], np.ones(len(ctrl))])
    coef = np.linalg.lstsq(a, ctrl[:, 2], rcond=None)[0]
    above = float(np.median(walk[near, 2] - (walk[near, 0] * coef[0] + walk[near, 1] * coef[1] + coef[2])))
    if -HEIGHT_SLACK_M <= above <= ANTENNA_MAX_M + HEIGHT_SLACK_M:
        return []
    n = geoid_separation_m
    if n is not None and abs(n) > 2 * HEIGHT_SLACK_M and abs(above - n) <= ANTENNA_MAX_M + HEIGHT_SLACK_M:
        return [Finding("error", "height-datum", f"the GNSS log {log_name} (ellipsoidal heights) runs {above:.1f} m "
                        f"above the control points' ground, about the geoid separation N = {n:.1f} m there: the "
                        "control heights look orthometric (above sea level) but [control] crs "
                        f"{points[0].crs} says ellipsoidal; convert them (h = H + N) or declare the height datum")]
    return [Finding("warning", "height-offset", f"the GNSS log {log_name} runs {above:.1f} m above the control "
                    f"points' ground (a carried antenna is 0-{ANTENNA_MAX_M:g} m): heights in another datum?")]


def check_camera_geometry(centres_enu: np.ndarray, names: Sequence[str], control_enu: np.ndarray, *,
                          max_distance_m: float = 2000.0, min_height_m: float = 0.3,
                          max_height_m: float = 500.0) -> list[Finding]:
    """Resected cameras must stand where surveillance cameras stand: above the ground, near the points.

    Principle: a fixed camera that sees the control points is above the ground they lie on (not below it: a
    mirrored solution, or heights with the wrong sign/datum mix) and within ``max_distance_m`` of them (a
    unit or CRS error scales or moves the network); the height above the control points' fitted ground
    plane outside ``min_height_m``..``max_height_m`` or a distance beyond ``max_distance_m`` is an error
    ``camera-geometry`` shown on the report's first screen.
    """
    c = np.asarray(control_enu, dtype=float).reshape(-1, 3)
    if len(c) < 3:
        return []
    a = np.column_stack([c[:, 0], c[:, 1], np.ones(len(c))])
    coef = np.linalg.lstsq(a, c[:, 2], rcond=None)[0]
    out = []
    for name, x in zip(names, np.asarray(centres_enu, dtype=float).reshape(-1, 3)):
        height = float(x[2] - (coef[0] * x[0] + coef[1] * x[1] + coef[2]))
        dist = float(np.min(np.linalg.norm(c - x, axis=1)))
        if not min_height_m <= height <= max_height_m or dist > max_distance_m:
            out.append(Finding("error", "camera-geometry", f"camera {name} resected {height:.1f} m above the control "
                               f"points' ground and {dist:.0f} m from the nearest point (expected "
                               f"{min_height_m:g}-{max_height_m:g} m up, within {max_distance_m:g} m): check the "
                               "control heights' sign and datum, the units and the marks", (name,)))
    return out


def geoid_separation_m(lon_deg: float, lat_deg: float) -> float | None:
    """Geoid height N (m) at a point from pyproj's EGM2008 grid (WGS84 → WGS84 + EGM2008 height), or None when
    the grid is not installed (offline: no guess is made)."""
    try:
        tr = make_transform(WGS84_3D, "EPSG:9518")  # WGS 84 + EGM2008 height
    except InputError:
        return None
    out = tr.forward(np.array([[lon_deg, lat_deg, 0.0]]))
    return float(-out[0, 2]) if np.isfinite(out[0, 2]) else None
