"""Which one-camera epochs to keep: by their stated σ, not by their distance in time to a two-camera epoch.

A one-camera epoch is one ray cut by the height prior (the ray meeting point's height above the ground surface
of the control points) and tied to its neighbours by the motion prior; its covariance says how well that
fixes it. It is useless when its horizontal 1-σ (the root of the larger eigenvalue of the horizontal block)
exceeds ``max_sigma_m``: there is then nothing the position says that the σ does not swamp. Every drop is
recorded with its σ.

Without any two-camera epoch the height cannot be measured; the body model gives it instead
(``BODY_CENTRE_HEIGHT_M`` ± ``BODY_CENTRE_HEIGHT_SIGMA_M``): adults 1.5–2.0 m tall have their silhouette
centroid at 0.55 of the height, the two rays' meeting point 12–14 cm lower (docs/accuracy.md), 0.70–0.97 m;
partly clipped or hidden silhouettes widen that to ± 0.15 m.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from photogrammetry.points import Trajectory

BODY_CENTRE_HEIGHT_M = 0.85
BODY_CENTRE_HEIGHT_SIGMA_M = 0.15


def horizontal_sigma_m(cov_m2: np.ndarray) -> np.ndarray:
    """(N,) root of the larger eigenvalue of each (N, 3, 3) covariance's horizontal 2×2 block (m)."""
    if len(cov_m2) == 0:
        return np.zeros(0)
    return np.sqrt(np.clip(np.linalg.eigvalsh(cov_m2[:, :2, :2])[:, -1], 0, None))


def drop_useless(trajectories: list[Trajectory], max_sigma_m: float | None
                 ) -> tuple[list[Trajectory], list[dict]]:
    """Leave out one-camera epochs whose horizontal σ exceeds ``max_sigma_m`` (None keeps all).

    Returns the trajectories (tracks left empty removed) and one record per dropped epoch
    (track, t_s, sigma_h_m, why)."""
    if max_sigma_m is None:
        return trajectories, []
    out, dropped = [], []
    for tr in trajectories:
        sig = horizontal_sigma_m(tr.cov_m2)
        bad = (tr.n_views < 2) & ~(sig <= max_sigma_m)
        for k in np.flatnonzero(bad):
            dropped.append({"track": int(tr.track_id), "t_s": float(tr.t_s[k]), "sigma_h_m": float(sig[k]),
                            "why": f"one-camera epoch with horizontal sigma > {max_sigma_m} m"})
        keep = ~bad
        if keep.any():
            out.append(replace(tr, t_s=tr.t_s[keep], frame=tr.frame[keep], xyz_m=tr.xyz_m[keep],
                               cov_m2=tr.cov_m2[keep], n_views=tr.n_views[keep]))
    return out, dropped


def add_height_systematic(trajectories: list[Trajectory], camera_of_epoch: dict[tuple[int, float], int],
                          T_cam_world: np.ndarray, plane: tuple[float, float, float], sigma_h_m: float
                          ) -> list[Trajectory]:
    """Add the covariance of a height error common to a whole track to its one-camera epochs.

    The height prior's error is one number for a track (one body, one reference-point height), not an
    independent draw per epoch, so the motion prior must not average it down. A height error δ moves a
    one-camera epoch along its ray ``d`` (camera centre → position) by ``a δ`` with ``a = d / (n·d)``
    (``n = (−a, −b, 1)`` of the ground plane ``u = a e + b n + c``); its covariance is ``σ_h² a aᵀ``
    (first order, added to the marginal, which already holds the independent part: slightly conservative).

    ``camera_of_epoch``: (track id, t_s) → camera index for the one-camera epochs.
    """
    normal = np.array([-plane[0], -plane[1], 1.0])
    out = []
    for tr in trajectories:
        cov = tr.cov_m2.copy()
        for k in np.flatnonzero(tr.n_views < 2):
            c = camera_of_epoch.get((int(tr.track_id), round(float(tr.t_s[k]), 3)))
            if c is None:
                continue
            T = T_cam_world[c]
            centre = -T[:3, :3].T @ T[:3, 3]
            d = tr.xyz_m[k] - centre
            nd = float(normal @ d)
            if abs(nd) < 1e-9:
                continue
            a = d / nd
            cov[k] = cov[k] + sigma_h_m**2 * np.outer(a, a)
        out.append(replace(tr, cov_m2=cov))
    return out


TRACKED_POINTS = {
    "head": ("the centre of the head (the sphere that the silhouette tops seen by the cameras belong to, "
             "photogrammetry.observe.head): about 0.1 m below the top of the head, above the body's centre when "
             "the person stands upright; heights are of this point"),
    "centroid": ("the point where the cameras' silhouette-centroid rays meet: near the body's centre, about half "
                 "the body height above the ground (not the feet, not the head); heights are of this point"),
}
DEFAULT_HEIGHTS_M = {"head": (1.60, 0.12), "centroid": (BODY_CENTRE_HEIGHT_M, BODY_CENTRE_HEIGHT_SIGMA_M)}
"""Height (m) of the tracked point above the ground, and its σ, when no two-camera epoch measures it: the head
centre of adults 1.5–1.95 m tall (σ of adult stature about 0.09 m, plus children and hats), or the body model's
centroid height (module docstring)."""


def tracked_point_height(trajectories: list[Trajectory], plane: tuple[float, float, float] | None,
                         point: str = "centroid") -> dict:
    """What the trajectory's point is (``point``: ``"head"`` or ``"centroid"``) and how high it lies above the
    ground surface ``u = a e + b n + c`` (local ENU, m) of the control points: median and robust spread (1.4826
    MAD) over the two-camera epochs, which measure it (one-camera epochs are cut at a prior height). Heights in
    the exports are of this point."""
    out: dict = {"point": point, "definition": TRACKED_POINTS[point]}
    if plane is None:
        return out
    xyz = np.concatenate([t.xyz_m[t.n_views >= 2] for t in trajectories] or [np.zeros((0, 3))])
    if len(xyz) < 5:
        return out
    h = xyz[:, 2] - (plane[0] * xyz[:, 0] + plane[1] * xyz[:, 1] + plane[2])
    median = float(np.median(h))
    out.update(height_above_ground_m=median, height_spread_m=float(1.4826 * np.median(np.abs(h - median))),
               ground="plane fitted to the control points", epochs=int(len(h)))
    return out


def add_point_definition_sigma(trajectories: list[Trajectory], sigma_up_m: float) -> list[Trajectory]:
    """Add ``sigma_up_m²`` to every epoch's vertical variance: the tracked point is defined only to that
    height (the head centre lies the head's radius below the top the cameras see, and that radius is one
    unknown number per person, ``observe.head.HEAD_RADIUS_SIGMA_M``): a constant of the track that no
    number of epochs averages down. The horizontal position does not depend on it."""
    out = []
    for tr in trajectories:
        cov = tr.cov_m2.copy()
        cov[:, 2, 2] += sigma_up_m**2
        out.append(replace(tr, cov_m2=cov))
    return out
