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
