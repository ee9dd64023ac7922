"""7-parameter similarity (Umeyama 1991) between two 3D frames, with residuals.

Used for initial values (the stereo frame → local ENU), for a post-hoc check of an adjustment against
control points, and for the consistency of two coordinate lists of the same points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry._validate import as_float_array
from photogrammetry.errors import InputError


@dataclass(frozen=True)
class Similarity:
    """``x_dst = scale · R_dst_src · x_src + t_dst_m``.

    Attributes:
        scale: unitless scale factor.
        R_dst_src: (3, 3) rotation.
        t_dst_m: (3,) translation (metres, dst frame).
        residuals_m: (N, 3) ``dst - transform(src)`` at the fitted points.
        rms_m: RMS of the 3D residual lengths.
        dof: redundancy (3N − 7, or 3N − 6 without scale).
    """

    scale: float
    R_dst_src: np.ndarray
    t_dst_m: np.ndarray
    residuals_m: np.ndarray
    rms_m: float
    dof: int

    def apply(self, xyz_src: np.ndarray) -> np.ndarray:
        """(N, 3) src → (N, 3) dst."""
        return self.scale * np.asarray(xyz_src, dtype=np.float64) @ self.R_dst_src.T + self.t_dst_m

    def inverse(self) -> Similarity:
        """The dst → src similarity (residuals not recomputed: zero-length)."""
        R = self.R_dst_src.T
        return Similarity(1.0 / self.scale, R, -(R @ self.t_dst_m) / self.scale, np.zeros((0, 3)), self.rms_m,
                          self.dof)

    @property
    def rotation_deg(self) -> float:
        """Rotation angle of ``R_dst_src`` (degrees)."""
        return float(np.degrees(np.arccos(np.clip((np.trace(self.R_dst_src) - 1) / 2, -1.0, 1.0))))


def fit_similarity(xyz_src: np.ndarray, xyz_dst: np.ndarray, *, with_scale: bool = True,
                   weights: np.ndarray | None = None) -> Similarity:
    """Least-squares similarity mapping (N, 3) ``xyz_src`` onto (N, 3) ``xyz_dst`` (Umeyama's SVD solution).

    ``weights``: optional (N,) non-negative point weights. Raises InputError for fewer than 3 points,
    mismatched shapes or a degenerate (collinear) configuration.
    """
    src = as_float_array(xyz_src, "fit_similarity xyz_src", (None, 3))
    dst = as_float_array(xyz_dst, "fit_similarity xyz_dst", (src.shape[0], 3))
    n = src.shape[0]
    if n < 3:
        raise InputError(f"fit_similarity: need at least 3 points, got {n}")
    w = np.ones(n) if weights is None else as_float_array(weights, "fit_similarity weights", (n,))
    if np.any(w < 0) or w.sum() <= 0:
        raise InputError("fit_similarity: weights must be non-negative and not all zero")
    w = w / w.sum()
    mu_s, mu_d = w @ src, w @ dst
    a, b = src - mu_s, dst - mu_d
    cov = (b * w[:, None]).T @ a
    U, S, Vt = np.linalg.svd(cov)
    sv = np.linalg.svd(a * np.sqrt(w)[:, None], compute_uv=False)
    if sv[1] <= 1e-9 * max(sv[0], 1e-12):
        raise InputError("fit_similarity: points are collinear (or coincident); the rotation is undetermined")
    D = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        D[2, 2] = -1.0
    R = U @ D @ Vt
    var_s = float(np.sum(w * np.sum(a * a, axis=1)))
    scale = float(np.trace(np.diag(S) @ D) / var_s) if with_scale else 1.0
    t = mu_d - scale * R @ mu_s
    res = dst - (scale * src @ R.T + t)
    rms = float(np.sqrt(np.mean(np.sum(res * res, axis=1))))
    res.setflags(write=False)
    return Similarity(scale=scale, R_dst_src=R, t_dst_m=t, residuals_m=res, rms_m=rms,
                      dof=3 * n - (7 if with_scale else 6))
