"""Points from image measurements in oriented, frozen cameras: N-view triangulation with σ, and one view on a plane.

Each point (an id measured by one or more cameras) is solved on its own, in the cameras' world frame and unit:
- seen by ≥ 2 cameras: linear triangulation (Hartley-normalised DLT after undistortion,
  ``triangulation.triangulate_dlt``) as the start, then the minimum of the whitened reprojection error through
  the full OpenCV distortion model (``cv2.projectPoints`` and its Jacobian). Solver: scipy's
  ``least_squares`` (MINPACK Levenberg–Marquardt) per point. Why not GTSAM projection factors: the cameras are
  frozen, so the points are independent 3-parameter problems with no graph to exploit, and GTSAM's Cal3DS2
  holds only k1 k2 p1 p2 (k3..k6, thin prism and tilt would need an approximate conversion of the pixels).
  Covariance: the inverse of the Gauss–Newton information ``Jᵀ Σ⁻¹ J`` at the solution (Σ the pixel
  covariances), i.e. under the stated pixel σ, not rescaled by the residuals (``rms_px`` shows those).
- seen by one camera, with a plane ``axis = value`` (``"z=0"``): the ray through the undistorted pixel meets the
  plane; the covariance is the pixel covariance through the inverse of d(u, v)/d(the plane's two free axes)
  (rank 2: nothing varies along the plane's normal axis).
- otherwise (one view and no plane, behind a camera, a failed solve) the point is unsolved with the reason.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from photogrammetry.cameras_io import PosedCamera
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.triangulation import project_with_jacobian, triangulate_dlt

AXES = "xyz"
SOLVED = ("multi-view", "on-plane")


@dataclass(frozen=True)
class Plane:
    """The plane ``xyz[axis] = value`` (world frame and unit), for one-view points."""

    axis: int
    value: float

    @classmethod
    def parse(cls, text: str) -> Plane:
        """``"z=0"``, ``"z=1.5"``, ``"x=-3"`` → Plane; InputError otherwise."""
        m = re.fullmatch(r"\s*([xyzXYZ])\s*=\s*([-+0-9.eE]+)\s*", text or "")
        try:
            value = float(m.group(2)) if m else float("nan")
        except ValueError:
            value = float("nan")
        if m is None or not np.isfinite(value):
            raise InputError(f"--on-plane {text!r}: expected AXIS=VALUE with AXIS x, y or z (e.g. z=0), in the "
                             "cameras' world unit")
        return cls(AXES.index(m.group(1).lower()), value)

    def __str__(self) -> str:
        return f"{AXES[self.axis]}={self.value:g}"


@dataclass(frozen=True)
class TriangulatedPoints:
    """Solved points, one per id, in the cameras' world frame and unit.

    Attributes:
        point_id: (N,) ids in first-appearance order of the observations.
        xyz: (N, 3) positions (NaN where unsolved).
        cov: (N, 3, 3) covariances (unit²; NaN where unsolved).
        n_views: (N,) cameras that measured the point.
        rms_px: (N,) RMS over its views of the reprojection residual's length (px; 0 for a one-view point).
        status: (N,) ``"multi-view"``, ``"on-plane"`` or why it is unsolved (``"one view"``, ...).
        residual_px: (M, 2) observed − projected per observation row (NaN for unsolved points).
    """

    point_id: np.ndarray
    xyz: np.ndarray
    cov: np.ndarray
    n_views: np.ndarray
    rms_px: np.ndarray
    status: np.ndarray
    residual_px: np.ndarray

    @property
    def solved(self) -> np.ndarray:
        """(N,) bool: the point has a position."""
        return np.isin(self.status, SOLVED)


def triangulate_points(cameras: Sequence[PosedCamera], observations: Observations,
                       plane: Plane | None = None) -> TriangulatedPoints:
    """Solve every point of ``observations`` (its ``camera_names`` index ``cameras``, in order; distorted px
    with covariances in px²). Raises InputError when the names differ or a camera measured a point twice."""
    names = tuple(c.name for c in cameras)
    if names != observations.camera_names:
        raise InputError(f"triangulate: the observations' cameras {observations.camera_names} are not {names}")
    uv, ids = observations.dense()
    col = {pid: j for j, pid in enumerate(ids.tolist())}
    point_of_row = np.array([col[p] for p in observations.point_id.tolist()], dtype=np.int64)
    n_views = np.bincount(point_of_row, minlength=len(ids))
    models = [c.camera for c in cameras]
    Ts = [c.T_cam_world for c in cameras]
    xyz = np.full((len(ids), 3), np.nan)
    cov = np.full((len(ids), 3, 3), np.nan)
    status = np.full(len(ids), "one view", dtype=object)
    x0 = triangulate_dlt(models, Ts, uv) if len(ids) else np.zeros((0, 3))
    order = np.argsort(point_of_row, kind="stable")
    for j, rows in enumerate(np.split(order, np.cumsum(n_views)[:-1]) if len(ids) else []):
        if len(rows) >= 2:
            xyz[j], cov[j], status[j] = _refine(cameras, observations, rows, x0[j])
        elif plane is not None:
            xyz[j], cov[j], status[j] = _on_plane(cameras[observations.camera[rows[0]]], observations.uv_px[rows[0]],
                                                  observations.cov_px2[rows[0]], plane)
    residual = np.full((len(observations), 2), np.nan)
    solved = np.isin(status, SOLVED)
    for c, cam in enumerate(cameras):
        rows = np.flatnonzero((observations.camera == c) & solved[point_of_row])
        if len(rows):
            residual[rows] = observations.uv_px[rows] - cam.project(xyz[point_of_row[rows]])
    sq = np.where(np.isfinite(residual[:, 0]), np.sum(residual**2, axis=1), 0.0)
    rms = np.sqrt(np.bincount(point_of_row, weights=sq, minlength=len(ids)) / np.maximum(n_views, 1))
    rms[~solved] = np.nan
    return TriangulatedPoints(ids, xyz, cov, n_views, rms, status.astype(str), residual)


def _refine(cameras: Sequence[PosedCamera], obs: Observations, rows: np.ndarray,
            x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Least-squares point of observation ``rows``: (xyz, covariance, status)."""
    if not np.all(np.isfinite(x0)):
        return np.full(3, np.nan), np.full((3, 3), np.nan), "no linear solution (rays parallel?)"
    cams = [cameras[c] for c in obs.camera[rows]]
    # whitening: W = L⁻¹ with Σ = L Lᵀ, so |W r|² = rᵀ Σ⁻¹ r
    W = np.linalg.inv(np.linalg.cholesky(obs.cov_px2[rows]))
    uv = obs.uv_px[rows]

    def parts(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        proj, jac = zip(*(project_with_jacobian(c.camera, c.T_cam_world, x[None]) for c in cams))
        r = uv - np.concatenate(proj)
        J = -np.concatenate(jac)  # d r / d x, (k, 2, 3)
        return (W @ r[..., None])[..., 0].ravel(), (W @ J).reshape(-1, 3)

    sol = least_squares(lambda x: parts(x)[0], x0, jac=lambda x: parts(x)[1], method="lm", xtol=1e-12,
                        ftol=1e-12, gtol=1e-12)
    x = sol.x
    depth = np.array([(c.T_cam_world[:3, :3] @ x + c.T_cam_world[:3, 3])[2] for c in cams])
    if not sol.success or np.any(depth <= 0):
        why = "behind a camera" if np.any(depth <= 0) else f"refinement failed ({sol.message})"
        return np.full(3, np.nan), np.full((3, 3), np.nan), why
    J = parts(x)[1]
    H = J.T @ J
    if np.linalg.cond(H) > 1e12:
        return np.full(3, np.nan), np.full((3, 3), np.nan), "rays nearly parallel (no depth)"
    return x, np.linalg.inv(H), "multi-view"


def _on_plane(cam: PosedCamera, uv_px: np.ndarray, cov_px2: np.ndarray,
              plane: Plane) -> tuple[np.ndarray, np.ndarray, str]:
    """Ray–plane intersection of one measurement: (xyz, rank-2 covariance, status)."""
    R, t = cam.T_cam_world[:3, :3], cam.T_cam_world[:3, 3]
    xy = cam.camera.normalized_from_pixels(np.asarray(uv_px)[None])[0]
    d = R.T @ np.array([xy[0], xy[1], 1.0])  # ray direction, world
    centre = -R.T @ t
    a = plane.axis
    if abs(d[a]) < 1e-12 * np.linalg.norm(d):
        return np.full(3, np.nan), np.full((3, 3), np.nan), f"ray parallel to the plane {plane}"
    lam = (plane.value - centre[a]) / d[a]
    if lam <= 0:
        return np.full(3, np.nan), np.full((3, 3), np.nan), f"the plane {plane} is behind the camera on this ray"
    x = centre + lam * d
    x[a] = plane.value
    _, jac = project_with_jacobian(cam.camera, cam.T_cam_world, x[None])
    free = [k for k in range(3) if k != a]
    A_inv = np.linalg.inv(jac[0][:, free])  # d(free axes)/d(u, v)
    cov = np.zeros((3, 3))
    cov[np.ix_(free, free)] = A_inv @ cov_px2 @ A_inv.T
    return x, cov, "on-plane"
