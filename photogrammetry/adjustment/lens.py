"""The k3 (and higher-order) lens terms that GTSAM's Cal3DS2 lacks, removed from the observations.

GTSAM's ``Cal3DS2`` is OpenCV's model with ``(k1, k2, p1, p2)`` only. A measured pixel ``u`` of a camera with
the full OpenCV model ``D`` is replaced by ``u' = D4(D⁻¹(u))``: undistorted with the full model, then
re-distorted with the four-coefficient model. The true point projects onto ``u'`` through ``Cal3DS2``
exactly, so the adjustment is exact for fixed k3; the 2x2 covariance is propagated with the Jacobian of
that map (``Σ' = J Σ Jᵀ``). Self-calibration then adjusts (fx, fy, cx, cy, k1, k2, p1, p2) with k3 frozen.
"""

from __future__ import annotations

import cv2
import gtsam
import numpy as np

from photogrammetry.camera import CameraModel

_STEP = 1e-6  # normalised-coordinate step of the central differences


def four_coefficient_model(camera: CameraModel) -> CameraModel:
    """The camera with only (k1, k2, p1, p2) kept: the model Cal3DS2 represents."""
    return camera.with_distortion(np.array([camera.distortion(n) for n in ("k1", "k2", "p1", "p2")]))


def has_extra_terms(camera: CameraModel) -> bool:
    """True when the model has non-zero coefficients beyond (k1, k2, p1, p2)."""
    return bool(camera.dist.shape[0] > 4 and np.any(camera.dist[4:] != 0))


def cal3ds2(camera: CameraModel) -> gtsam.Cal3DS2:
    """``gtsam.Cal3DS2`` of the four-coefficient part of a camera."""
    d = [camera.distortion(n) for n in ("k1", "k2", "p1", "p2")]
    return gtsam.Cal3DS2(camera.fx, camera.fy, camera.skew, camera.cx, camera.cy, *d)


def _distort(camera: CameraModel, xy: np.ndarray) -> np.ndarray:
    pts = np.column_stack([xy, np.ones(len(xy))]).reshape(-1, 1, 3)
    uv, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), camera.K, camera.dist)
    return uv.reshape(-1, 2)


def _jacobian(camera: CameraModel, xy: np.ndarray) -> np.ndarray:
    """(N, 2, 2) d(uv)/d(xy) of the camera's distortion + K by central differences."""
    J = np.empty((len(xy), 2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = _STEP
        J[:, :, k] = (_distort(camera, xy + e) - _distort(camera, xy - e)) / (2 * _STEP)
    return J


def remove_extra_terms(camera: CameraModel, uv_px: np.ndarray, cov_px2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 2) pixels and (N, 2, 2) px² covariances → their Cal3DS2-equivalent values (unchanged without k3+)."""
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    cov = np.asarray(cov_px2, dtype=float).reshape(-1, 2, 2)
    if not has_extra_terms(camera) or len(uv) == 0:
        return uv.copy(), cov.copy()
    model4 = four_coefficient_model(camera)
    xy = camera.normalized_from_pixels(uv)
    uv4 = _distort(model4, xy)
    J = _jacobian(model4, xy) @ np.linalg.inv(_jacobian(camera, xy))
    return uv4, J @ cov @ np.swapaxes(J, 1, 2)
