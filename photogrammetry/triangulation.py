"""Triangulation of image points from calibrated, oriented cameras, vectorised over points (epochs).

Three methods:
- ``triangulate_dlt``: the linear (DLT) method after undistortion, the thesis's method. Pixels are undistorted
  back into pixel units (``cv2.undistortPoints(..., P=K)``) and triangulated with ``P = K [R | t]``, on
  Hartley-normalised coordinates (unit-independent); the plain system (``normalised=False``) is, for two views,
  exactly ``cv2.triangulatePoints``, for any number of views and NaN for missing views.
- ``triangulate_optimal_two_view``: Hartley–Sturm optimal correction (``cv2.correctMatches``) of the
  undistorted pixels to the epipolar constraint, then DLT.
- ``refine_points``: N-view nonlinear refinement (Gauss–Newton on the Mahalanobis reprojection error with the
  full distortion model), returning the per-point 3x3 covariance (frozen cameras, exact information matrix).

Cameras are given as ``CameraModel`` + ``T_cam_world`` (4x4, maps world points into the camera frame).
Pixel arrays are (C, N, 2): camera, point, (u, v), with NaN where a camera did not see a point.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from photogrammetry._validate import as_float_array
from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError


@dataclass(frozen=True)
class RefinedPoints:
    """Result of ``refine_points``.

    Attributes:
        xyz_m: (N, 3) refined world points (NaN where fewer than 2 views and no prior).
        cov_m2: (N, 3, 3) covariance from the inverse Gauss–Newton information (m²), frozen cameras.
        residual_px: (C, N, 2) reprojection residuals observed − projected (NaN for missing views).
        n_views: (N,) number of cameras that saw each point.
        iterations: Gauss–Newton iterations taken.
    """

    xyz_m: np.ndarray
    cov_m2: np.ndarray
    residual_px: np.ndarray
    n_views: np.ndarray
    iterations: int


def _check_views(cameras: Sequence[CameraModel], T_cam_world: Sequence[np.ndarray], uv_px: np.ndarray) -> np.ndarray:
    if len(cameras) != len(T_cam_world):
        raise InputError(f"triangulation: {len(cameras)} cameras but {len(T_cam_world)} poses")
    uv = as_float_array(uv_px, "uv_px", (len(cameras), None, 2), allow_nan=True)
    return uv


def undistort_to_pixels(camera: CameraModel, uv_px: np.ndarray) -> np.ndarray:
    """(N, 2) distorted pixels → (N, 2) ideal (undistorted) pixels of the same K; NaN rows stay NaN."""
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    out = np.full(uv.shape, np.nan)
    ok = np.all(np.isfinite(uv), axis=1)
    if ok.any():
        xy = camera.normalized_from_pixels(uv[ok])
        out[ok] = xy @ camera.K[:2, :2].T + camera.K[:2, 2]
    return out


def projection_matrices(cameras: Sequence[CameraModel], T_cam_world: Sequence[np.ndarray]) -> np.ndarray:
    """(C, 3, 4) pixel projection matrices ``K [R | t]`` of the cameras."""
    return np.stack([c.K @ np.asarray(T, dtype=float)[:3, :] for c, T in zip(cameras, T_cam_world)])


def dlt_from_ideal(P: np.ndarray, uv: np.ndarray, normalised: bool = True) -> np.ndarray:
    """Linear N-view triangulation: (C, 3, 4) matrices and (C, N, 2) ideal points (NaN = missing) → (N, 3).

    Solves the homogeneous system of ``cv2.triangulatePoints`` (rows ``u P3 − P1``, ``v P3 − P2`` per view) by
    SVD for every point at once. Points with fewer than 2 views come back NaN.

    ``normalised`` (Hartley & Zisserman §4.4): the SVD minimises an algebraic error whose weights depend on the
    coordinates' scale, so the plain DLT's points change with the units (a 63 cm grid moves by 0.14 mm between
    m and mm). Each camera's points are moved to zero mean and √2 RMS distance, and the world to the cameras'
    centroid with their mean distance from it as unit; the answer is mapped back, the same in any unit.
    ``False``: the plain system (the thesis's own computation).
    """
    if normalised:
        return _dlt_normalised(P, uv)
    seen = np.all(np.isfinite(uv), axis=2)  # (C, N)
    u = np.where(seen, uv[..., 0], 0.0)
    v = np.where(seen, uv[..., 1], 0.0)
    rows_u = u[..., None] * P[:, None, 2, :] - P[:, None, 0, :]  # (C, N, 4)
    rows_v = v[..., None] * P[:, None, 2, :] - P[:, None, 1, :]
    A = np.concatenate([rows_u, rows_v], axis=0) * np.concatenate([seen, seen], axis=0)[..., None]
    A = np.transpose(A, (1, 0, 2))  # (N, 2C, 4)
    _, _, vt = np.linalg.svd(A)
    Xh = vt[:, -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):  # a point seen once has w = 0: it is NaN below
        out = Xh[:, :3] / Xh[:, 3:4]
    out[seen.sum(axis=0) < 2] = np.nan
    return out


def _dlt_normalised(P: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``dlt_from_ideal`` on Hartley-normalised image and world coordinates (see there)."""
    Pn = np.empty_like(P)
    uvn = np.full_like(uv, np.nan)
    for c in range(len(P)):
        pts = uv[c][np.all(np.isfinite(uv[c]), axis=1)]
        mean = pts.mean(axis=0) if len(pts) else np.zeros(2)
        rms = float(np.sqrt(np.mean(np.sum((pts - mean) ** 2, axis=1)))) if len(pts) else 0.0
        k = np.sqrt(2.0) / rms if rms > 0 else 1.0
        Ti = np.array([[k, 0.0, -k * mean[0]], [0.0, k, -k * mean[1]], [0.0, 0.0, 1.0]])
        Pn[c] = Ti @ P[c]
        uvn[c] = (uv[c] - mean) * k
    centres = np.array([-np.linalg.solve(p[:, :3], p[:, 3]) for p in P])  # camera centres, world frame
    origin = centres.mean(axis=0)
    scale = float(np.mean(np.linalg.norm(centres - origin, axis=1))) or 1.0
    S_inv = np.eye(4)
    S_inv[:3, :3] *= scale
    S_inv[:3, 3] = origin  # X = S⁻¹ X'
    X = dlt_from_ideal(Pn @ S_inv, uvn, normalised=False)
    return X * scale + origin


def triangulate_dlt(cameras: Sequence[CameraModel], T_cam_world: Sequence[np.ndarray], uv_px: np.ndarray,
                    normalised: bool = True) -> np.ndarray:
    """DLT after undistortion (the thesis's method, Hartley-normalised unless ``normalised=False``; see
    ``dlt_from_ideal``): (C, N, 2) distorted px → (N, 3) world points (m).

    NaN pixels mark missing views; points seen by fewer than two cameras are NaN.
    """
    uv = _check_views(cameras, T_cam_world, uv_px)
    ideal = np.stack([undistort_to_pixels(c, uv[i]) for i, c in enumerate(cameras)])
    return dlt_from_ideal(projection_matrices(cameras, T_cam_world), ideal, normalised)


def fundamental_from_poses(cam0: CameraModel, cam1: CameraModel, T0: np.ndarray, T1: np.ndarray) -> np.ndarray:
    """(3, 3) fundamental matrix of ideal pixels, ``x1ᵀ F x0 = 0``, from two ``T_cam_world`` poses."""
    T10 = np.asarray(T1, float) @ np.linalg.inv(np.asarray(T0, float))
    R, t = T10[:3, :3], T10[:3, 3]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    F = np.linalg.inv(cam1.K).T @ tx @ R @ np.linalg.inv(cam0.K)
    return F / np.linalg.norm(F)


def triangulate_optimal_two_view(
    cameras: Sequence[CameraModel], T_cam_world: Sequence[np.ndarray], uv_px: np.ndarray
) -> np.ndarray:
    """Hartley–Sturm optimal two-view triangulation: (2, N, 2) distorted px → (N, 3) world points (m).

    Undistorts, corrects both points to the epipolar constraint with ``cv2.correctMatches`` (the minimum of the
    geometric error), then triangulates linearly. Missing views give NaN.
    """
    uv = _check_views(cameras, T_cam_world, uv_px)
    if len(cameras) != 2:
        raise InputError(f"optimal two-view triangulation needs exactly 2 cameras, got {len(cameras)}")
    ideal = np.stack([undistort_to_pixels(c, uv[i]) for i, c in enumerate(cameras)])
    ok = np.all(np.isfinite(ideal), axis=(0, 2))
    out = np.full((uv.shape[1], 3), np.nan)
    if ok.any():
        F = fundamental_from_poses(cameras[0], cameras[1], T_cam_world[0], T_cam_world[1])
        a, b = cv2.correctMatches(F, ideal[0, ok][None], ideal[1, ok][None])
        corrected = np.stack([a.reshape(-1, 2), b.reshape(-1, 2)])
        out[ok] = dlt_from_ideal(projection_matrices(cameras, T_cam_world), corrected)
    return out


def project_with_jacobian(
    camera: CameraModel, T_cam_world: np.ndarray, xyz_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Project (N, 3) world points: (N, 2) distorted pixels and (N, 2, 3) Jacobian d(uv)/d(xyz_world)."""
    T = np.asarray(T_cam_world, dtype=float)
    pts = np.ascontiguousarray(np.asarray(xyz_m, dtype=float).reshape(-1, 1, 3))
    rvec, _ = cv2.Rodrigues(T[:3, :3])
    uv, jac = cv2.projectPoints(pts, rvec, T[:3, 3].copy(), camera.K, camera.dist)
    J_cam = jac[:, 3:6].reshape(-1, 2, 3)  # d uv / d tvec = d uv / d X_cam
    return uv.reshape(-1, 2), J_cam @ T[:3, :3]


def refine_points(
    cameras: Sequence[CameraModel],
    T_cam_world: Sequence[np.ndarray],
    uv_px: np.ndarray,
    cov_px2: np.ndarray | None = None,
    xyz0_m: np.ndarray | None = None,
    max_iterations: int = 10,
    tolerance_m: float = 1e-9,
) -> RefinedPoints:
    """N-view nonlinear triangulation with frozen cameras, vectorised over points.

    Args:
        cameras, T_cam_world: C camera models and their (4, 4) ``T_cam_world`` poses.
        uv_px: (C, N, 2) distorted pixels, NaN for missing views.
        cov_px2: (C, N, 2, 2) pixel covariances (px²); identity when None.
        xyz0_m: (N, 3) initial points; DLT when None.
    Returns RefinedPoints; points with fewer than 2 views are NaN.
    """
    uv = _check_views(cameras, T_cam_world, uv_px)
    C, N = uv.shape[:2]
    seen = np.all(np.isfinite(uv), axis=2)
    cov = np.broadcast_to(np.eye(2), (C, N, 2, 2)) if cov_px2 is None else np.asarray(cov_px2, dtype=float)
    W = np.where(seen[..., None, None], np.linalg.inv(np.where(seen[..., None, None], cov, np.eye(2))), 0.0)
    X = triangulate_dlt(cameras, T_cam_world, uv) if xyz0_m is None else np.array(xyz0_m, dtype=float)
    ok = (seen.sum(axis=0) >= 2) & np.all(np.isfinite(X), axis=1)
    X[~ok] = np.nan
    Xs = X[ok]
    iterations = 0
    H = np.zeros((Xs.shape[0], 3, 3))
    while iterations < max_iterations:
        iterations += 1
        H = np.zeros((Xs.shape[0], 3, 3))
        g = np.zeros((Xs.shape[0], 3))
        for c in range(C):
            proj, J = project_with_jacobian(cameras[c], T_cam_world[c], Xs)
            r = np.where(seen[c, ok][:, None], uv[c, ok] - proj, 0.0)
            JtW = np.swapaxes(J, 1, 2) @ W[c, ok]
            H += JtW @ J
            g += (JtW @ r[..., None])[..., 0]
        step = np.linalg.solve(H, g[..., None])[..., 0]
        Xs = Xs + step
        if not np.any(np.abs(step) > tolerance_m):
            break
    cov_out = np.full((N, 3, 3), np.nan)
    X[ok] = Xs
    if ok.any():
        cov_out[ok] = np.linalg.inv(H)
    residual = np.full((C, N, 2), np.nan)
    for c in range(C):
        proj, _ = project_with_jacobian(cameras[c], T_cam_world[c], Xs)
        residual[c, ok] = np.where(seen[c, ok][:, None], uv[c, ok] - proj, np.nan)
    return RefinedPoints(X, cov_out, residual, seen.sum(axis=0), iterations)
