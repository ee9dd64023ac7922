"""Independent target epochs through frozen cameras, solved for all epochs at once (numpy).

Without a motion prior the epochs of the trajectory stage do not interact, so the robust Gauss–Newton
(iteratively reweighted least squares) of each epoch is a 3x3 problem: it is run for every epoch at once.
It minimises the same cost as GTSAM's robust LM on the same factors (projection through the frozen
Cal3DS2-equivalent cameras with the robust kernel on the whitened 2D error norm, plus the linear height
prior) and returns the inverse of the reweighted information matrix as the covariance, as ``gtsam.Marginals``
does for a robust graph.
"""

from __future__ import annotations

import numpy as np

from photogrammetry.camera import CameraModel
from photogrammetry.triangulation import project_with_jacobian


def robust_weight(norm: np.ndarray, robust: str, k: float) -> np.ndarray:
    """Weights of whitened residual norms: Huber ``min(1, k/|r|)``, Cauchy ``1/(1 + (r/k)²)``, or 1."""
    if robust == "huber":
        return np.minimum(1.0, k / np.maximum(norm, 1e-300))
    if robust == "cauchy":
        return 1.0 / (1.0 + (norm / k) ** 2)
    return np.ones_like(norm)


def solve_epochs(
    models: tuple[CameraModel, ...],
    T_cam_world: np.ndarray,
    uv_px: np.ndarray,
    cov_px2: np.ndarray,
    seen: np.ndarray,
    xyz0_m: np.ndarray,
    height_row: tuple[np.ndarray, float, float] | None,
    height_mask: np.ndarray,
    robust: str,
    robust_k: float,
    max_iterations: int = 50,
    tolerance_m: float = 1e-7,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Robust Gauss–Newton of E independent points.

    Args:
        models, T_cam_world: C working camera models and (C, 4, 4) frozen poses.
        uv_px, cov_px2, seen: (C, E, 2) working pixels, (C, E, 2, 2) covariances, (C, E) bool.
        xyz0_m: (E, 3) initial points.
        height_row: (n (3,), d, σ) of the prior ``n · p = d ± σ`` or None; height_mask: (E,) where it applies.
    Returns ``(xyz_m (E, 3), cov_m2 (E, 3, 3), iterations)``.
    """
    X = np.array(xyz0_m, dtype=float)
    L = np.linalg.cholesky(np.linalg.inv(np.where(seen[..., None, None], cov_px2, np.eye(2))))  # W = L Lᵀ
    active = np.arange(X.shape[0])  # epochs still moving: converged ones stop iterating
    it = 0
    while it < max_iterations and len(active):
        it += 1
        H, g = _normal_equations(models, T_cam_world, uv_px[:, active], L[:, active], seen[:, active], X[active],
                                 height_row, height_mask[active], robust, robust_k)
        step = np.linalg.solve(H, g[..., None])[..., 0]
        X[active] += step
        active = active[np.any(np.abs(step) > tolerance_m, axis=1)]
    H, _ = _normal_equations(models, T_cam_world, uv_px, L, seen, X, height_row, height_mask, robust, robust_k)
    return X, np.linalg.inv(H), it


def information(models, T_cam_world, uv_px, cov_px2, seen, xyz_m, height_row, height_mask, robust, robust_k):
    """(E, 3, 3) (robustly reweighted) information matrix of each point at ``xyz_m``; arguments as ``solve_epochs``."""
    L = np.linalg.cholesky(np.linalg.inv(np.where(seen[..., None, None], cov_px2, np.eye(2))))
    return _normal_equations(models, T_cam_world, uv_px, L, seen, xyz_m, height_row, height_mask, robust, robust_k)[0]


def _normal_equations(models, T, uv, L, seen, X, height_row, height_mask, robust, k):
    E = X.shape[0]
    H = np.zeros((E, 3, 3))
    g = np.zeros((E, 3))
    for c, model in enumerate(models):
        proj, J = project_with_jacobian(model, T[c], X)
        r = np.where(seen[c][:, None], uv[c] - proj, 0.0)
        Lt = np.swapaxes(L[c], 1, 2)
        rw = (Lt @ r[..., None])[..., 0]  # whitened residual
        Jw = Lt @ J
        w = np.where(seen[c], robust_weight(np.linalg.norm(rw, axis=1), robust, k), 0.0)
        H += w[:, None, None] * (np.swapaxes(Jw, 1, 2) @ Jw)
        g += w[:, None] * (np.swapaxes(Jw, 1, 2) @ rw[..., None])[..., 0]
    if height_row is not None:
        n, d, sigma = height_row
        m = height_mask.astype(float) / sigma**2
        H += m[:, None, None] * np.outer(n, n)
        g += (m * (d - X @ n))[:, None] * n
    return H, g
