"""Predicted covariance of the tracked point at one place, seen by a given set of cameras (the plan's math).

The prediction is the adjustment's own first-order covariance (``photogrammetry.adjustment.trajectory``) for a
person walking through the place, evaluated on a synthetic track instead of measured rows:

- the track: ``n_epochs`` epochs ``1/fps`` apart, all at the same point ``X`` (m, world frame) and seen by the same
  cameras: the steady state of a walk through the cell, the geometry taken constant over the track. The cell's
  value is the middle epoch's covariance. Under an isotropic constant-velocity prior and the same information at
  every epoch the covariance does not depend on the walking speed or direction (the prior acts on the second
  differences of each axis alone), so no walk is simulated;
- per camera and epoch: the white pixel noise ``W = R⁻¹`` (R (2, 2) px², the tracker's σ and the head-radius
  term in v) through the projection Jacobian ``J = ∂uv/∂X`` (``cv2.projectPoints``), ``G = Jᵀ W J``;
- the track's height variable (prior ``(mean, σ)`` above the ground plane) and every epoch's point held at it to
  ``height_epoch_sigma_m`` (``factors.add_track_heights``): a cell one camera sees is its ray cut at that height;
- with the motion prior: the constant-velocity rows ``[1, −2, 1]/dt²`` ± σa on every axis
  (``factors.motion_prior_rows`` at a uniform dt);
- the estimate weights only the white noise; its covariance is the sandwich
  ``H⁻¹ + Σ_c Cov(H⁻¹ G_c δ_c)`` under each camera's time-correlated offset δ_c (first-order Gauss–Markov, σ_b per
  axis, correlation ``exp(−Δt/τ)``) and its constant horizontal reference bias over the track (σ per axis). The
  adjustment draws these by Monte Carlo; here the covariance of δ_c is known in closed form and used exactly;
- the cameras' pose covariance (6x6 per camera, GTSAM ``Pose3`` tangent of ``T_world_cam``: rad then m) through
  ``A = −H⁻¹ B``, ``B = Σ_epochs Jᵀ W J_pose`` (``trajectory._propagate_cameras``), cameras independent of each
  other (the cross-covariances between cameras are not in ``poses.json``).

All lengths in metres, pixels in px, covariances in m² (world frame of the cameras).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import splu

from photogrammetry.errors import InputError
from photogrammetry.poses import T_world_cam_from_pose3, invert, pose3_from_T_world_cam
from photogrammetry.triangulation import project_with_jacobian

_POSE_STEP = 1e-6  # rad / m: central-difference step of the pose Jacobian (exact to ~1e-9 px on these scales)


@dataclass(frozen=True)
class TrackModel:
    """What the adjustment assumes of a person's track through a cell (units in the names).

    Attributes:
        fps: epochs per second (the video frame rate).
        n_epochs: epochs of the synthetic track (odd; the middle one is reported).
        motion_sigma_a_m_s2: σ of the constant-velocity prior's mean acceleration, or None (no prior).
        height_prior_m: (mean, σ) of the tracked point's height above the ground plane (m).
        height_epoch_sigma_m: how far one epoch's point may sit from its track's height (m).
        offset_sigma_m, offset_tau_s: each camera's time-correlated offset (σ per axis, m; correlation time, s).
        bias_sigma_m: each camera's constant horizontal reference bias over a track (σ per axis, m).
    """

    fps: float
    n_epochs: int
    motion_sigma_a_m_s2: float | None
    height_prior_m: tuple[float, float]
    height_epoch_sigma_m: float
    offset_sigma_m: float = 0.0
    offset_tau_s: float = 1.0
    bias_sigma_m: float = 0.0

    def __post_init__(self) -> None:
        if not self.fps > 0:
            raise InputError(f"frame rate {self.fps!r}: must be > 0 frames per second")
        if self.n_epochs < 3 or self.n_epochs % 2 == 0:
            raise InputError(f"track of {self.n_epochs} epochs: must be odd and >= 3 (the middle one is reported)")
        if self.motion_sigma_a_m_s2 is not None and not self.motion_sigma_a_m_s2 > 0:
            raise InputError(f"motion prior sigma {self.motion_sigma_a_m_s2!r} m/s^2: must be > 0")
        if not (self.height_prior_m[1] > 0 and self.height_epoch_sigma_m > 0):
            raise InputError("height sigmas must be > 0 m")
        if self.offset_sigma_m < 0 or self.bias_sigma_m < 0 or not self.offset_tau_s > 0:
            raise InputError("offset and bias sigmas must be >= 0 m and the correlation time > 0 s")


@dataclass(frozen=True)
class CameraTerm:
    """One camera seeing the point: Jacobians and noise at the point (shapes in the names' comments)."""

    J: np.ndarray  # (2, 3) px/m, ∂uv/∂X
    R: np.ndarray  # (2, 2) px², white pixel covariance
    J_pose: np.ndarray | None = None  # (2, 6) px per tangent unit of the pose, None: pose taken as exact
    pose_cov: np.ndarray | None = None  # (6, 6) tangent covariance of T_world_cam


def pose_jacobian(camera, T_cam_world: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(2, 6) ∂uv/∂δ at world point ``X`` (3,), δ the GTSAM ``Pose3`` tangent of ``T_world_cam`` (rad, m)."""
    pose = pose3_from_T_world_cam(invert(T_cam_world))
    J = np.empty((2, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = _POSE_STEP
        up = project_with_jacobian(camera, invert(T_world_cam_from_pose3(pose.retract(d))), X[None])[0][0]
        dn = project_with_jacobian(camera, invert(T_world_cam_from_pose3(pose.retract(-d))), X[None])[0][0]
        J[:, k] = (up - dn) / (2 * _POSE_STEP)
    return J


def information(terms: list[CameraTerm], up: np.ndarray, model: TrackModel, motion: bool):
    """Sparse information matrix H ((3N + 1)², point unknowns then the track height) of the synthetic track.

    ``up``: (3,) the ground plane's height row n (``n · X − h = c``; ``factors.height_row``)."""
    N = model.n_epochs
    n = 3 * N + 1
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    G = sum(t.J.T @ np.linalg.inv(t.R) @ t.J for t in terms) if terms else np.zeros((3, 3))
    w_e = model.height_epoch_sigma_m ** -2
    block = G + w_e * np.outer(up, up)
    i3 = np.arange(3)
    for k in range(N):
        rows.append(np.repeat(3 * k + i3, 3))
        cols.append(np.tile(3 * k + i3, 3))
        vals.append(block.ravel())
        for r, c in ((3 * k + i3, np.full(3, n - 1)), (np.full(3, n - 1), 3 * k + i3)):
            rows.append(r)
            cols.append(c)
            vals.append(-w_e * up)
    rows.append(np.array([n - 1]))
    cols.append(np.array([n - 1]))
    vals.append(np.array([N * w_e + model.height_prior_m[1] ** -2]))
    if motion and model.motion_sigma_a_m_s2 is not None:
        dt = 1.0 / model.fps
        coef = np.array([1.0, -2.0, 1.0]) / dt**2 / model.motion_sigma_a_m_s2
        for k in range(1, N - 1):
            for a in range(3):
                for b in range(3):
                    rows.append(3 * (k - 1 + a) + i3)
                    cols.append(3 * (k - 1 + b) + i3)
                    vals.append(np.full(3, coef[a] * coef[b]))
    H = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return H.tocsc()


def point_covariance(terms: list[CameraTerm], up: np.ndarray, model: TrackModel, motion: bool) -> np.ndarray:
    """(3, 3) covariance (m², world frame) of the track's middle epoch (module docstring)."""
    return point_and_height_covariance(terms, up, model, motion)[:3, :3]


def point_and_height_covariance(terms: list[CameraTerm], up: np.ndarray, model: TrackModel, motion: bool
                                ) -> np.ndarray:
    """(4, 4) joint covariance of the middle epoch's point (m², world frame) and the track's height (m²; last row
    and column), every term of the module docstring included."""
    N = model.n_epochs
    mid = N // 2
    H = information(terms, up, model, motion)
    sel = np.r_[3 * mid:3 * mid + 3, 3 * N]
    e = np.zeros((3 * N + 1, 4))
    e[sel, np.arange(4)] = 1.0
    try:
        r = splu(H).solve(e)  # H symmetric: r = H⁻¹ e, its columns the rows of H⁻¹ of the point and the height
    except RuntimeError as exc:
        raise InputError("the point is not determined by these cameras (singular information)") from exc
    cov = r[sel].copy()
    rp = r[:3 * N].T.reshape(4, N, 3)  # (4, N, 3): ∂(X_mid, h)/∂(rhs of epoch i)
    lags = np.abs(np.arange(N)[:, None] - np.arange(N)[None, :]) / model.fps
    phi = np.exp(-lags / model.offset_tau_s)
    horizontal = np.diag([1.0, 1.0, 0.0])
    for t in terms:
        g = t.J.T @ np.linalg.inv(t.R) @ t.J
        m = rp @ g  # (4, N, 3): ∂(X_mid, h)/∂δ_i
        if model.offset_sigma_m:
            cov += model.offset_sigma_m**2 * np.einsum("aik,ij,bjk->ab", m, phi, m)
        if model.bias_sigma_m:
            s = m.sum(axis=1)
            cov += model.bias_sigma_m**2 * s @ horizontal @ s.T
        if t.J_pose is not None and t.pose_cov is not None:
            A = -rp.sum(axis=1) @ (t.J.T @ np.linalg.inv(t.R) @ t.J_pose)
            cov += A @ t.pose_cov @ A.T
    return 0.5 * (cov + cov.T)
