"""Camera models and calibration results (the intrinsic and stereo-extrinsic core types).

Conventions (OpenCV's): pixel coordinates ``(u, v)`` in px with (0, 0) at the *centre* of the top-left
pixel, u to the right, v down; camera frame x right, y down, z forward (optical axis), metres.
Distortion coefficients in OpenCV order ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1, s2, s3, s4[, tx, ty]]]])``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from photogrammetry._validate import as_float_array
from photogrammetry.errors import InputError

DISTORTION_NAMES = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6", "s1", "s2", "s3", "s4", "tx", "ty")
VALID_DISTORTION_LENGTHS = (0, 4, 5, 8, 12, 14)
INTRINSIC_NAMES = ("fx", "fy", "cx", "cy")


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with OpenCV lens distortion.

    Attributes:
        name: camera label (e.g. ``"left"``).
        width_px, height_px: image size in pixels.
        K: (3, 3) camera matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in px.
        dist: (n,) distortion coefficients, n in {0, 4, 5, 8, 12, 14}, OpenCV order (unitless).
    Raises InputError on a malformed matrix, a non-positive focal length or image size.
    """

    name: str
    width_px: int
    height_px: int
    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError(f"camera name must be a non-empty string, got {self.name!r}")
        for attr in ("width_px", "height_px"):
            value = getattr(self, attr)
            if int(value) != value or value <= 0:
                raise InputError(f"camera {self.name!r}: {attr} must be a positive integer, got {value!r}")
            object.__setattr__(self, attr, int(value))
        K = as_float_array(self.K, f"camera {self.name!r} K", (3, 3))
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[1, 0] != 0 or K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1:
            raise InputError(f"camera {self.name!r}: K must be [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx,fy>0")
        dist = as_float_array(np.ravel(self.dist), f"camera {self.name!r} dist", (None,))
        if dist.shape[0] not in VALID_DISTORTION_LENGTHS:
            raise InputError(
                f"camera {self.name!r}: {dist.shape[0]} distortion coefficients; "
                f"OpenCV accepts {VALID_DISTORTION_LENGTHS}"
            )
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)

    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def skew(self) -> float:
        return float(self.K[0, 1])

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in px, as OpenCV's ``imageSize``."""
        return (self.width_px, self.height_px)

    def distortion(self, name: str) -> float:
        """One distortion coefficient by its OpenCV name (0.0 when the model does not have it)."""
        index = DISTORTION_NAMES.index(name)
        return float(self.dist[index]) if index < self.dist.shape[0] else 0.0

    def project(self, points_cam_m: np.ndarray) -> np.ndarray:
        """Project (N, 3) points in the camera frame (m, z > 0) to (N, 2) distorted pixels."""
        pts = as_float_array(points_cam_m, "points_cam_m", (None, 3))
        if pts.shape[0] == 0:
            return np.zeros((0, 2))
        uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K, self.dist)
        return uv.reshape(-1, 2)

    def normalized_from_pixels(self, uv_px: np.ndarray) -> np.ndarray:
        """Undistort (N, 2) pixels to (N, 2) normalised image coordinates (x/z, y/z), iterating to 1e-12."""
        uv = as_float_array(uv_px, "uv_px", (None, 2))
        if uv.shape[0] == 0:
            return np.zeros((0, 2))
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), self.K, self.dist, None, None, None, criteria)
        return xy.reshape(-1, 2)

    def with_distortion(self, dist: np.ndarray) -> CameraModel:
        """A copy with other distortion coefficients."""
        return CameraModel(self.name, self.width_px, self.height_px, self.K, dist)


@dataclass(frozen=True)
class Calibration:
    """A camera calibration with its uncertainty and what produced it.

    Attributes:
        camera: the calibrated CameraModel.
        std: 1-σ standard deviation per parameter name (``fx, fy, cx, cy`` in px; distortion names
            from ``DISTORTION_NAMES`` unitless); parameters held fixed have σ 0.
        rms_px: overall RMS reprojection error (px).
        per_view_rms_px: RMS reprojection error of each view used (px), same order as ``views``.
        views: names (file names or ``video#frame``) of the views used.
        board: board spec string (e.g. ``"chessboard:9x6:25mm"``).
        rejected_views: (view, reason) pairs for views dropped as unusable or outliers.
        pixel_pitch_mm: sensor pixel pitch (mm/px) when known, for photogrammetric units.
        provenance: JSON-serialisable extra facts (flags, corner arrays, software version, ...).
    """

    camera: CameraModel
    std: dict[str, float]
    rms_px: float
    per_view_rms_px: tuple[float, ...] = ()
    views: tuple[str, ...] = ()
    board: str = ""
    rejected_views: tuple[tuple[str, str], ...] = ()
    pixel_pitch_mm: float | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.camera, CameraModel):
            raise InputError(f"Calibration.camera must be a CameraModel, got {type(self.camera).__name__}")
        allowed = set(INTRINSIC_NAMES) | set(DISTORTION_NAMES) | {"skew"}
        unknown = sorted(set(self.std) - allowed)
        if unknown:
            raise InputError(f"Calibration.std: unknown parameter name(s) {unknown}; expected {sorted(allowed)}")
        std = {k: float(v) for k, v in self.std.items()}
        if any(not np.isfinite(v) or v < 0 for v in std.values()):
            raise InputError(f"Calibration.std: standard deviations must be finite and >= 0, got {std}")
        object.__setattr__(self, "std", std)
        if not np.isfinite(self.rms_px) or self.rms_px < 0:
            raise InputError(f"Calibration.rms_px must be finite and >= 0, got {self.rms_px}")
        object.__setattr__(self, "rms_px", float(self.rms_px))
        object.__setattr__(self, "per_view_rms_px", tuple(float(x) for x in self.per_view_rms_px))
        object.__setattr__(self, "views", tuple(str(v) for v in self.views))
        if self.per_view_rms_px and self.views and len(self.per_view_rms_px) != len(self.views):
            raise InputError(
                f"Calibration: {len(self.per_view_rms_px)} per-view RMS values for {len(self.views)} views"
            )
        object.__setattr__(self, "rejected_views", tuple((str(a), str(b)) for a, b in self.rejected_views))
        if self.pixel_pitch_mm is not None and not (self.pixel_pitch_mm > 0):
            raise InputError(f"Calibration.pixel_pitch_mm must be > 0, got {self.pixel_pitch_mm}")


@dataclass(frozen=True)
class StereoCalibration:
    """Two calibrated cameras and the rigid transform between them.

    Attributes:
        left, right: the two cameras' calibrations.
        R_right_left: (3, 3) rotation taking left-camera coordinates to right-camera coordinates
            (OpenCV ``stereoCalibrate``'s R).
        t_right_left_m: (3,) translation of the same transform in metres (OpenCV's T), i.e.
            ``X_right = R_right_left @ X_left + t_right_left_m``.
        rms_px: stereo RMS reprojection error (px).
        epipolar_error_px: RMS distance of corners to their epipolar lines (px).
        pairs: names of the synchronized pairs used.
        std: optional 1-σ of the extrinsics (``rx, ry, rz`` in rad, ``tx, ty, tz`` in m).
    """

    left: Calibration
    right: Calibration
    R_right_left: np.ndarray
    t_right_left_m: np.ndarray
    rms_px: float
    epipolar_error_px: float = float("nan")
    pairs: tuple[str, ...] = ()
    std: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        R = as_float_array(self.R_right_left, "R_right_left", (3, 3))
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise InputError("R_right_left must be a proper rotation matrix (orthonormal, det +1)")
        object.__setattr__(self, "R_right_left", R)
        object.__setattr__(self, "t_right_left_m", as_float_array(np.ravel(self.t_right_left_m), "t", (3,)))
        object.__setattr__(self, "rms_px", float(self.rms_px))
        object.__setattr__(self, "epipolar_error_px", float(self.epipolar_error_px))
        object.__setattr__(self, "pairs", tuple(str(p) for p in self.pairs))

    @property
    def baseline_m(self) -> float:
        """Distance between the two projection centres (m)."""
        return float(np.linalg.norm(self.t_right_left_m))

    @property
    def T_right_left(self) -> np.ndarray:
        """(4, 4) homogeneous transform mapping left-camera points to right-camera points."""
        T = np.eye(4)
        T[:3, :3] = self.R_right_left
        T[:3, 3] = self.t_right_left_m
        return T
