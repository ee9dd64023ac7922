"""What the cameras of a scene spec see: whole people, common ground, unobstructed control plates.

Pinhole visibility tests used to draw ensemble members (site frame, metres; pixels with OpenCV centres).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.scene import raycast
from photogrammetry.scene.cameras import T_cam_site
from photogrammetry.scene.paths import itinerary_from_spec
from photogrammetry.scene.spec import BoxSpec, CameraSpec, PersonSpec, PoleSpec

PERSON_H_M = 1.8
"""Height used to test whether a walker is wholly in a view (the tallest members are 2.0 m; the margin
``VIEW_MARGIN`` covers the rest)."""
VIEW_MARGIN = 0.04
"""Fraction of the image size kept clear at the border when testing visibility (pinhole, no distortion:
barrel distortion only widens the real view, so the test is conservative)."""
@dataclass(frozen=True)
class View:
    """Pinhole view of a camera for the visibility tests (site frame)."""

    R_cam_site: np.ndarray
    centre: np.ndarray
    f_px: float
    c_px: tuple[float, float]
    size: tuple[int, int]

    def inside(self, pts: np.ndarray) -> np.ndarray:
        """(N,) True where site points (N, 3) project inside the image (with ``VIEW_MARGIN``)."""
        pc = (pts - self.centre) @ self.R_cam_site.T
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.f_px * pc[:, 0] / z + self.c_px[0]
            v = self.f_px * pc[:, 1] / z + self.c_px[1]
        w, h = self.size
        mu, mv = VIEW_MARGIN * w, VIEW_MARGIN * h
        return (z > 0.5) & (u > mu) & (u < w - 1 - mu) & (v > mv) & (v < h - 1 - mv)


def view_of(c: CameraSpec) -> View:
    return View(T_cam_site(c)[:3, :3], np.asarray(c.centre_site_m, float), c.f_px, c.principal_px, c.size_px)


def person_visible(views: list[View], xy: np.ndarray, height_m: float = PERSON_H_M) -> np.ndarray:
    """(N, len(views)) True where a person standing at site ``xy`` (N, 2) is wholly inside each view
    (feet and head, both sides of a 0.3 m wide body)."""
    out = np.ones((xy.shape[0], len(views)), dtype=bool)
    for dx in (-0.3, 0.3):
        for z in (0.0, height_m):
            p = np.column_stack([xy[:, 0] + dx, xy[:, 1], np.full(xy.shape[0], z)])
            out &= np.stack([v.inside(p) for v in views], axis=1)
    return out


def ground_grid(reach_m: float, step_m: float = 0.25) -> np.ndarray:
    xs = np.arange(-reach_m, reach_m + 1e-9, step_m)
    ys = np.arange(1.0, reach_m + 1e-9, step_m)
    gx, gy = np.meshgrid(xs, ys)
    return np.column_stack([gx.ravel(), gy.ravel()])


def common_region(cams: tuple[CameraSpec, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(points wholly seen by every camera (N, 2), points wholly seen by at least one (M, 2)), site xy."""
    views = [view_of(c) for c in cams]
    reach = 8.0 + 3.0 * max(c.centre_site_m[2] for c in cams)
    grid = ground_grid(min(reach, 60.0))
    vis = person_visible(views, grid)
    return grid[vis.all(axis=1)], grid[vis.any(axis=1)]


MIN_SEEN_S = 1.0
"""A walker is wholly in both views for at least this long (s), or their path is shortened to pass there."""


def seen_long_enough(person: PersonSpec, views: list[View], seconds: float) -> bool:
    """Whether ``person`` stands wholly inside every view for ≥ ``MIN_SEEN_S`` of the clip (10 Hz samples)."""
    route = itinerary_from_spec(person, seconds)
    t = np.arange(0.0, seconds, 0.1)
    xy = np.array([route.state(float(x)).xy for x in t])
    return float(person_visible(views, xy, person.look.height_m).all(axis=1).sum()) * 0.1 >= MIN_SEEN_S


def unobstructed(xy: np.ndarray, cams: tuple[CameraSpec, ...], boxes: list[BoxSpec], poles: list[PoleSpec]
                  ) -> np.ndarray:
    """The ground points ``xy`` (N, 2) that every camera sees directly (no box or pole on the line of sight):
    a surveyor puts control plates where the cameras can see them, not under a parked car."""
    pts = np.column_stack([xy, np.zeros(len(xy))])
    ok = np.ones(len(xy), dtype=bool)
    lo = np.array([b.lo_m for b in boxes]).reshape(-1, 3)
    hi = np.array([b.hi_m for b in boxes]).reshape(-1, 3)
    for c in cams:
        centre = np.asarray(c.centre_site_m, dtype=float)
        d = pts - centre
        dist = np.linalg.norm(d, axis=1)
        dirs = d / dist[:, None]
        t_box, _ = raycast.boxes(centre, dirs, lo, hi) if len(boxes) else (np.full(len(xy), np.inf), None)
        if poles:
            t_pole, _ = raycast.vertical_cylinders(centre, dirs, np.array([p.xy_m for p in poles]),
                                                   np.array([p.radius_m for p in poles]),
                                                   np.array([p.top_m for p in poles]))
        else:
            t_pole = np.full(len(xy), np.inf)
        ok &= np.minimum(t_box, t_pole) > dist - 0.05
    return xy[ok]
