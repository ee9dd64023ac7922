"""Per ground cell: which cameras see a standing person wholly, and the predicted covariance of the tracked point.

The person (``Person``): the tracked point ``point_height_m`` above the ground plane (the head centre the
adjustment estimates, ``photogrammetry.observe.head``), and a standing body as a box ``width_m`` square and
``height_m`` tall on the ground. A camera sees the person wholly when all eight corners of the box lie in front of
it and project inside the image (the tracker measures a person clipped by the border or hidden behind the camera
plane badly or not at all; no occluders are modelled). A projection counts only where the lens model maps the
pixel back to the same ray (``FOLD_TOLERANCE``): far outside the field of view the distortion polynomial folds
rays back into the image, at pixels no such ray reaches in the real lens.

The covariance is ``precision.point_covariance`` with the cameras that see the person wholly, each with its white
pixel covariance ``diag(σ², σ² + (f_y σ_r / z)²)``: the tracker's σ in both axes and, in v, the head-radius term
the observe stage adds when it moves the crown to the head centre (``observe.head``: f σ_r / z at depth z). The
same σ_r is added to the vertical variance: the head centre lies one unknown radius below the crown, a constant
of the person that no number of epochs averages down (``adjustment.coverage.add_point_definition_sigma``).

Units: metres (world frame of the site), px.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from photogrammetry.adjustment.factors import height_row
from photogrammetry.errors import InputError
from photogrammetry.planning.precision import CameraTerm, TrackModel, point_and_height_covariance, pose_jacobian
from photogrammetry.planning.site import Site
from photogrammetry.triangulation import project_with_jacobian

FOLD_TOLERANCE = 1e-4
"""Largest difference (normalised image units, about 0.1 px at f = 1000 px) between a ray and the ray its
projected pixel undistorts to, for the projection to count as inside the lens' field of view."""


@dataclass(frozen=True)
class Person:
    """The tracked point's height and the standing body's box (m)."""

    point_height_m: float = 1.60
    height_m: float = 1.75
    width_m: float = 0.5

    def __post_init__(self) -> None:
        if not (0 < self.point_height_m <= self.height_m and self.width_m > 0):
            raise InputError(f"person: point height {self.point_height_m} m must be in (0, height {self.height_m} m]"
                             f" and the width {self.width_m} m > 0")


@dataclass(frozen=True)
class PixelNoise:
    """White pixel noise per camera: ``sigma_px`` (px) where the site has none measured; the head-radius σ (m)
    whose image ``f_y σ_r / z`` adds to v (0: none)."""

    sigma_px: float
    head_radius_sigma_m: float

    def __post_init__(self) -> None:
        if not (self.sigma_px > 0 and self.head_radius_sigma_m >= 0):
            raise InputError(f"pixel sigma {self.sigma_px} px must be > 0 and the head-radius sigma >= 0 m")


@dataclass(frozen=True)
class PlanGrid:
    """The prediction on a grid: ``e_m`` (Ne,), ``n_m`` (Nn,) cell centres; ``cov`` and ``cov_motion`` (Nn, Ne, 3, 3)
    (m², NaN where no camera sees the person); ``cov_lone_motion`` the same for a lone walker at the one-camera
    cells (NaN elsewhere); ``cameras`` (Nn, Ne) tuples of the names that see it wholly; ``known_height_sigma_m``
    the height σ (m; without, with the prior) the one-camera cells were given, None when there was none."""

    e_m: np.ndarray
    n_m: np.ndarray
    cov: np.ndarray
    cov_motion: np.ndarray
    cov_lone_motion: np.ndarray
    cameras: np.ndarray
    known_height_sigma_m: tuple[float, float] | None = None


def ground_point(site: Site, e_m: float, n_m: float, height_m: float = 0.0) -> np.ndarray:
    """(3,) the point ``height_m`` above the ground plane at (e, n) (m, world frame)."""
    a, b, c = site.ground_plane
    return np.array([e_m, n_m, a * e_m + b * n_m + c + height_m])


def wholly_visible(site: Site, e_m: float, n_m: float, person: Person) -> tuple[str, ...]:
    """Names of the cameras that see the person's box at (e, n) wholly (module docstring)."""
    half = person.width_m / 2
    corners = np.array([ground_point(site, e_m + de, n_m + dn, h) for de in (-half, half) for dn in (-half, half)
                        for h in (0.0, person.height_m)])
    return tuple(cam.name for cam in site.cameras if sees(cam, corners))


def sees(cam, points: np.ndarray) -> bool:
    """Whether all (N, 3) world points lie in front of ``cam`` (a ``PosedCamera``), project inside its image and
    undistort back to their own rays (``FOLD_TOLERANCE``)."""
    X_cam = points @ cam.T_cam_world[:3, :3].T + cam.T_cam_world[:3, 3]
    if np.any(X_cam[:, 2] <= 0):
        return False
    uv = cam.project(points)
    w, h = cam.camera.width_px, cam.camera.height_px
    if not np.all((uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= h - 0.5)):
        return False
    back = cam.camera.normalized_from_pixels(uv)
    return bool(np.all(np.abs(back - X_cam[:, :2] / X_cam[:, 2:3]) <= FOLD_TOLERANCE))


def camera_terms(site: Site, X: np.ndarray, names: tuple[str, ...], noise: PixelNoise) -> list[CameraTerm]:
    """The ``CameraTerm`` of each named camera at world point ``X`` (3,)."""
    terms = []
    for cam in site.cameras:
        if cam.name not in names:
            continue
        _, J = project_with_jacobian(cam.camera, cam.T_cam_world, X[None])
        z = float(X @ cam.T_cam_world[2, :3] + cam.T_cam_world[2, 3])
        s = site.sigma_px.get(cam.name, noise.sigma_px)
        R = np.diag([s**2, s**2 + (cam.camera.fy * noise.head_radius_sigma_m / z) ** 2])
        cov = site.pose_cov.get(cam.name)
        J_pose = pose_jacobian(cam.camera, cam.T_cam_world, X) if cov is not None else None
        terms.append(CameraTerm(J[0], R, J_pose, cov))
    return terms


def predict(site: Site, X: np.ndarray, names: tuple[str, ...], noise: PixelNoise, track: TrackModel,
            known_height_sigma_m: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) covariances (m²) at ``X`` seen by ``names``: without and with the motion prior (the same when the
    track has none). NaN when no camera sees it. ``known_height_sigma_m``: (without, with the prior) σ (m) of the
    person's height as the two-camera part of the walk measured it, for a cell one camera sees (``plan_grid``);
    None: the track model's prior."""
    white, motion = predict_with_height(site, X, names, noise, track, known_height_sigma_m)
    return white[:3, :3], motion[:3, :3]


def predict_with_height(site: Site, X: np.ndarray, names: tuple[str, ...], noise: PixelNoise, track: TrackModel,
                        known_height_sigma_m: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """As ``predict``, the (4, 4) joint covariances of the point and the track's height (m², last row)."""
    if not names:
        nan = np.full((4, 4), np.nan)
        return nan, nan
    up, _ = height_row(site.ground_plane, 0.0)
    terms = camera_terms(site, X, names, noise)
    definition = np.diag([0.0, 0.0, noise.head_radius_sigma_m**2, 0.0])
    tracks = [track, track]
    if known_height_sigma_m is not None and len(names) == 1:
        tracks = [replace(track, height_prior_m=(track.height_prior_m[0], s)) for s in known_height_sigma_m]
    white = point_and_height_covariance(terms, up, tracks[0], motion=False) + definition
    if track.motion_sigma_a_m_s2 is None:
        return white, white
    return white, point_and_height_covariance(terms, up, tracks[1], motion=True) + definition


def plan_grid(site: Site, e_m: np.ndarray, n_m: np.ndarray, person: Person, noise: PixelNoise,
              track: TrackModel, known_height_sigma_m: tuple[float, float] | None = None) -> PlanGrid:
    """The prediction at every cell centre (``e_m`` × ``n_m``, m).

    A cell one camera sees is predicted twice: for a walker whose height the two-camera cells measure
    (``known_height_sigma_m``, default the median over the grid's two-camera cells of the track-height σ they
    predict, with their biases and camera errors: ``cov`` and ``cov_motion``) and for a lone walker no two cameras
    see, the height held at the track model's prior (``cov_lone_motion``). Without two-camera cells both are the
    lone walker's."""
    shape = (len(n_m), len(e_m))
    full = np.full(shape + (2, 4, 4), np.nan)
    lone = np.full(shape + (3, 3), np.nan)
    cams = np.empty(shape, dtype=object)
    points = {}
    for i, n in enumerate(n_m):
        for j, e in enumerate(e_m):
            cams[i, j] = wholly_visible(site, float(e), float(n), person)
            points[i, j] = ground_point(site, float(e), float(n), person.point_height_m)
            if len(cams[i, j]) >= 2:
                full[i, j] = predict_with_height(site, points[i, j], cams[i, j], noise, track)
    two = np.vectorize(len, otypes=[int])(cams) >= 2
    if known_height_sigma_m is None and two.any():
        known_height_sigma_m = tuple(float(np.median(np.sqrt(full[two][:, k, 3, 3]))) for k in (0, 1))
    for (i, j), X in points.items():
        if len(cams[i, j]) == 1:
            full[i, j] = predict_with_height(site, X, cams[i, j], noise, track, known_height_sigma_m)
            lone[i, j] = predict(site, X, cams[i, j], noise, track)[1]
    return PlanGrid(np.asarray(e_m, float), np.asarray(n_m, float), full[..., 0, :3, :3], full[..., 1, :3, :3],
                    lone, cams, known_height_sigma_m)
