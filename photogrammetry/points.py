"""Surveyed control points and estimated trajectories (shared by photogrammetry and georef)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry._validate import as_float_array, as_int_array, check_covariances
from photogrammetry.errors import InputError

ROLES = ("control", "check")


@dataclass(frozen=True)
class ControlPoint:
    """A surveyed point.

    Attributes:
        id: point name, as used in the pixel-marks file.
        coords: (3,) coordinates in ``crs``, axis order as pyproj's ``always_xy``: geographic CRS →
            (lon_deg, lat_deg, h_m); projected → (easting_m, northing_m, h_m); local ENU → (e_m, n_m, u_m).
        crs: CRS string (``"EPSG:4979"``, ``"EPSG:2100+..."``) or ``"local-enu"``.
        sigma_m: (3,) 1-σ of (east, north, up) in metres, whatever the CRS.
        role: ``"control"`` (constrains the adjustment) or ``"check"`` (only compared afterwards).
    """

    id: str
    coords: np.ndarray
    crs: str
    sigma_m: np.ndarray
    role: str = "control"

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not self.id.strip():
            raise InputError(f"control point id must be a non-empty string, got {self.id!r}")
        object.__setattr__(self, "coords", as_float_array(np.ravel(self.coords), f"point {self.id} coords", (3,)))
        sigma = as_float_array(np.broadcast_to(np.ravel(self.sigma_m), (3,)), f"point {self.id} sigma_m", (3,))
        if np.any(sigma <= 0):
            raise InputError(f"point {self.id}: sigma_m must be > 0 m, got {sigma.tolist()}")
        object.__setattr__(self, "sigma_m", sigma)
        if self.role not in ROLES:
            raise InputError(f"point {self.id}: role must be one of {ROLES}, got {self.role!r}")
        if not isinstance(self.crs, str) or not self.crs:
            raise InputError(f"point {self.id}: crs must be a non-empty string")


@dataclass(frozen=True)
class Trajectory:
    """Positions of one tracked object over time, with their precision.

    Attributes:
        track_id: identity of the tracked object.
        t_s: (N,) epoch times on the video clock, seconds, strictly increasing.
        frame: (N,) frame numbers of the epochs.
        xyz_m: (N, 3) positions in ``frame_label``'s Cartesian frame (metres), e.g. local ENU.
        cov_m2: (N, 3, 3) position covariances in m², same frame.
        n_views: (N,) number of cameras that observed each epoch.
        frame_label: which frame ``xyz_m`` is in (``"local-enu"`` when georeferenced,
            ``"stereo-left"`` when only the stereo calibration fixes the gauge).
    """

    track_id: int
    t_s: np.ndarray
    frame: np.ndarray
    xyz_m: np.ndarray
    cov_m2: np.ndarray
    n_views: np.ndarray
    frame_label: str = "local-enu"

    def __post_init__(self) -> None:
        t = as_float_array(np.ravel(self.t_s), "Trajectory.t_s", (None,))
        n = t.shape[0]
        if n > 1 and np.any(np.diff(t) <= 0):
            raise InputError("Trajectory.t_s must be strictly increasing")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "frame", as_int_array(self.frame, "Trajectory.frame", n))
        object.__setattr__(self, "xyz_m", as_float_array(self.xyz_m, "Trajectory.xyz_m", (n, 3)))
        cov = as_float_array(self.cov_m2, "Trajectory.cov_m2", (n, 3, 3))
        check_covariances(cov, "Trajectory.cov_m2")
        object.__setattr__(self, "cov_m2", cov)
        object.__setattr__(self, "n_views", as_int_array(self.n_views, "Trajectory.n_views", n))
        object.__setattr__(self, "track_id", int(self.track_id))

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def sigma_m(self) -> np.ndarray:
        """(N, 3) 1-σ per axis (m)."""
        return np.sqrt(np.clip(np.diagonal(self.cov_m2, axis1=1, axis2=2), 0.0, None))
