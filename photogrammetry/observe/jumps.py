"""Jumps inside one camera's track: cut a track where its rows cannot be one walker.

A tracker that loses a person in a crowd can carry the track over to someone else, or to a merged blob, in a single
frame. In two views the pair's epipolar and one-person tests catch that (``switches``); a stretch seen by one
camera has no second view to test it, and the adjustment's motion prior then joins two people into one path (on one
camera's rays, by pulling the whole stretch towards the camera, where a jump costs least: metres off with
centimetre σ).

One view still measures a walker's ground position once the tracked point's height is known: the ray through the
point cut at the height prior above the ground plane of the control points (single-view metrology). Two rows of one
person ``dt`` apart lie at most ``WALKER_MAX_SPEED_M_S · dt`` apart on the ground, give or take the rows' pixel
noise carried to the ground (the height's own error is common to the track, and moves consecutive points by nearly
the same amount, so it is left out). A step beyond that bound at χ²₂ ``ALPHA`` is a jump: the track is cut half-way
between the two rows, and the rows after the cut get a fresh id, unless the track comes back within reach of the
row before the jump within ``MAX_OUTLIER_ROWS`` rows: then the walker was still there and the rows in between are
glitches (a silhouette merged with a passer-by's head, a raised arm), dropped. Pieces are associated and tested
like any other track. Rows whose ray does not reach that height in front of the camera test nothing.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from photogrammetry.association import CameraTracks
from photogrammetry.camera import CameraModel
from photogrammetry.observe.switches import Cut, cut_tracks

WALKER_MAX_SPEED_M_S = 2.5  # a brisk walk (normal walking 1.2-1.5 m/s); a runner is cut into pieces, not lost
ALPHA = 0.999
MAX_OUTLIER_ROWS = 2  # a jump that comes back within this many rows is a glitch of those rows, not a new person
_PX_STEP = 0.5  # finite-difference step of the ground position's pixel Jacobian (px)


def ground_points(camera: CameraModel, T_world_cam: np.ndarray, plane: tuple[float, float, float],
                  uv_px: np.ndarray, height_m: float) -> np.ndarray:
    """(N, 2) horizontal position (m, the plane's frame: local ENU) where the ray through each pixel (distorted
    px) is ``height_m`` above the plane ``u = a e + b n + c``; NaN where it does not get there in front."""
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    xy = camera.normalized_from_pixels(uv)
    R, C = T_world_cam[:3, :3], T_world_cam[:3, 3]
    d = np.column_stack([xy, np.ones(len(xy))]) @ R.T
    a, b, c = plane
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (a * C[0] + b * C[1] + c + height_m - C[2]) / (d[:, 2] - a * d[:, 0] - b * d[:, 1])
    P = C[:2] + s[:, None] * d[:, :2]
    return np.where((s > 0)[:, None], P, np.nan)


def ground_covariance(camera: CameraModel, T_world_cam: np.ndarray, plane: tuple[float, float, float],
                      uv_px: np.ndarray, cov_px2: np.ndarray, height_m: float) -> np.ndarray:
    """(N, 2, 2) covariance (m²) of ``ground_points`` from each row's pixel covariance (px²), J C Jᵀ with a
    central-difference Jacobian."""
    uv = np.asarray(uv_px, dtype=float).reshape(-1, 2)
    J = np.empty((len(uv), 2, 2))
    for k in range(2):
        step = np.zeros(2)
        step[k] = _PX_STEP
        up = ground_points(camera, T_world_cam, plane, uv + step, height_m)
        dn = ground_points(camera, T_world_cam, plane, uv - step, height_m)
        J[:, :, k] = (up - dn) / (2 * _PX_STEP)
    return J @ np.asarray(cov_px2, dtype=float) @ np.transpose(J, (0, 2, 1))


def _within_reach(t_s: np.ndarray, ground_m: np.ndarray, cov_m2: np.ndarray, i: int, j: int,
                  max_speed_m_s: float, k2: float) -> bool:
    """Whether rows i and j can be one walker: their distance, less ``max_speed_m_s`` times their time apart,
    inside the χ²₂ bound ``k2`` of their summed covariance (along the step)."""
    step = ground_m[j] - ground_m[i]
    dist = float(np.hypot(*step))
    excess = max(dist - max_speed_m_s * abs(t_s[j] - t_s[i]), 0.0)
    if excess == 0.0:
        return True
    u = step / dist
    return excess**2 / max(float(u @ (cov_m2[i] + cov_m2[j]) @ u), 1e-12) <= k2


def jump_cuts_and_outliers(t_s: np.ndarray, ground_m: np.ndarray, cov_m2: np.ndarray,
                           max_speed_m_s: float = WALKER_MAX_SPEED_M_S, alpha: float = ALPHA,
                           max_outliers: int = MAX_OUTLIER_ROWS) -> tuple[list[float], np.ndarray]:
    """Cut times (s) and (N,) outlier flags of one track from its rows sorted by time: ground positions (N, 2)
    m with covariances (N, 2, 2) m² (NaN rows test nothing). Each row is tested against the last accepted row
    (``_within_reach``); a row out of reach is an outlier when one of the next ``max_outliers`` rows is within
    reach of the last accepted one again (a glitch: the walker is still there), else the track is cut half-way
    before it and it starts the next piece (module docstring)."""
    t = np.asarray(t_s, dtype=float)
    k2 = chi2.ppf(alpha, 2)
    usable = np.all(np.isfinite(ground_m), axis=1)
    outlier = np.zeros(len(t), bool)
    cuts: list[float] = []
    last = None
    k = 0
    while k < len(t):
        if not usable[k]:
            k += 1
            continue
        if last is None or _within_reach(t, ground_m, cov_m2, last, k, max_speed_m_s, k2):
            last = k
            k += 1
            continue
        ahead = [j for j in range(k + 1, min(k + 1 + max_outliers, len(t))) if usable[j]]
        back = next((j for j in ahead if _within_reach(t, ground_m, cov_m2, last, j, max_speed_m_s, k2)), None)
        if back is not None:
            outlier[k:back] = usable[k:back]
            last, k = back, back + 1
            continue
        cuts.append(0.5 * (t[last] + t[k]))
        last = k
        k += 1
    return cuts, outlier


def cut_jumps(tracks: CameraTracks, camera: CameraModel, T_world_cam: np.ndarray,
              plane: tuple[float, float, float], height_m: float) -> tuple[CameraTracks, list[Cut], int]:
    """``tracks`` with every track cut at its jumps and without its glitch rows (module docstring; the pieces
    after a cut get fresh ids above every id of the camera), the cuts, and the number of glitch rows dropped."""
    G = ground_points(camera, T_world_cam, plane, tracks.uv_px, height_m)
    S = ground_covariance(camera, T_world_cam, plane, tracks.uv_px, tracks.cov_px2, height_m)
    drop = np.zeros(len(tracks.t_s), bool)
    cuts_of: dict[int, list[float]] = {}
    for tid in np.unique(tracks.track_id).tolist():
        rows = np.flatnonzero(tracks.track_id == tid)
        rows = rows[np.argsort(tracks.t_s[rows], kind="stable")]
        cuts, outlier = jump_cuts_and_outliers(tracks.t_s[rows], G[rows], S[rows])
        drop[rows[outlier]] = True
        if cuts:
            cuts_of[int(tid)] = cuts
    cut, done = cut_tracks(tracks.select(~drop), cuts_of)
    return cut, done, int(drop.sum())
