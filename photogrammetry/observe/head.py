"""The head as the target's reference point: the top of the head measured, the head centre observed.

A target measurement must image one 3D point, the same in every view, or the two cameras triangulate a point
that belongs to neither (the silhouette centroid is not one: shadows, the feet's spread in the gait and lower
occluders move it differently in each view). The tracker measures the top of each silhouette's head
(``tracking.human.detections.measure_head``): the body part that none of those reach.

The top edge itself is a different point of the head for each camera: modelled as a sphere of radius r
(``HEAD_RADIUS_M``), a head seen at depression angle θ shows its top edge where the tangent ray touches it,
r sin θ from the vertex towards the far side (4.5 cm at 30°). Under a pinhole camera a sphere at depth z
(camera frame) images as a near-circle of radius about f r / z around the image of its centre: the silhouette
top lies about ``f_y r / z`` px above the image of the head centre (``centre_pixels`` computes it exactly through
the camera model). Moving each camera's measurement there turns it into one of the same point, the head centre;
the trajectory is of that point.

Depth z: the two rays' meeting point where both cameras measured the epoch; else that of the nearest epoch of
the track both measured (the person moves ``v Δt`` in between: its error enters the σ at
``WALK_SPEED_MPS``); else the ray cut at the nominal head-centre height above the control points' ground plane;
else the median depth of the paired epochs. σ added to v: the spread of adult head radii ``HEAD_RADIUS_SIGMA_M``
(f σ_r / z) and the depth's error (f r σ_z / z²).
"""

from __future__ import annotations

import numpy as np

from photogrammetry.association import paired_rows
from photogrammetry.camera import StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.observe.one_person import PersonGeometry, rays_meet
from photogrammetry.poses import invert

HEAD_RADIUS_M = 0.09
"""Radius (m) of the sphere fitted to the top of an adult head: half the mean head breadth (about 15 cm) and
length (about 19.5 cm) of adults, 0.075–0.098 m."""
HEAD_RADIUS_SIGMA_M = 0.015
"""Spread (m) of that radius over adults and hair: covers half-breadth to half-length."""
HEAD_CENTRE_HEIGHT_M = 1.60
"""Nominal height (m) of the head centre above the ground (an adult 1.70 m tall, less r), for the depth of a
track no two cameras measured."""
WALK_SPEED_MPS = 1.4
"""Typical walking speed (m/s): how far the person may have moved between an epoch and the paired epoch whose
depth it borrows."""

HEAD_ASYMMETRY_SIGMA_M = 0.015
"""σ (m, per horizontal axis) of the offset between the head centre and the centre found from the crown of the
silhouette, constant for a person and a camera: hair is fuller at the back or the front, a ponytail, a cap's
peak; each camera sees that asymmetry from its own side (``AdjustmentSettings.reference_bias_sigma_m``)."""

HEAD_CENTRE_BAND_M = (0.9, 2.2)
"""Plausible height (m) of the head centre above the ground, for the one-person tests: the body heights those
tests accept (1.0–2.3 m) less the head radius."""


def head_centre_observations(obs: Observations, stereo: StereoCalibration, geometry: PersonGeometry | None = None,
                             radius_m: float = HEAD_RADIUS_M, radius_sigma_m: float = HEAD_RADIUS_SIGMA_M
                             ) -> tuple[Observations, dict]:
    """The target rows of ``obs`` (silhouette head tops of the left and right cameras) moved to the image of the
    head centre (module docstring), their v variance grown by the correction's σ; and a summary (how each row's
    depth was found, the median correction in px)."""
    if len(obs) == 0:
        return obs, {"rows": 0}
    names = (stereo.left.camera.name, stereo.right.camera.name)
    T_cam_left = {names[0]: np.eye(4), names[1]: stereo.T_right_left}
    depth, sigma_z, how = _depths(obs, stereo, geometry, T_cam_left)
    cameras = {names[0]: stereo.left.camera, names[1]: stereo.right.camera}
    return _moved_to_centre(obs, cameras, depth, sigma_z, how, radius_m, radius_sigma_m)


def head_centre_single_view(obs: Observations, camera, geometry: PersonGeometry,
                            radius_m: float = HEAD_RADIUS_M, radius_sigma_m: float = HEAD_RADIUS_SIGMA_M
                            ) -> tuple[Observations, dict]:
    """As ``head_centre_observations`` for the rows of one camera with no second view (``obs``'s only
    camera, ``camera`` its model; world = ``geometry``'s, the camera at ``geometry.T_world_left``): every row's
    depth is the ground depth of ``_depths`` (σ 15 % of it), else the median of those depths (σ 50 %)."""
    if len(obs) == 0:
        return obs, {"rows": 0}
    depth = ground_depths(camera, geometry.T_world_left, geometry.ground_plane, obs.uv_px)
    ok = np.isfinite(depth)
    how = np.where(ok, "ground", "median")
    depth = np.where(ok, depth, float(np.median(depth[ok])) if ok.any() else 10.0)
    sigma_z = np.where(ok, 0.15, 0.5) * depth
    return _moved_to_centre(obs, {camera.name: camera}, depth, sigma_z, how, radius_m, radius_sigma_m)


def _moved_to_centre(obs: Observations, cameras: dict, depth: np.ndarray, sigma_z: np.ndarray, how: np.ndarray,
                     radius_m: float, radius_sigma_m: float) -> tuple[Observations, dict]:
    """The rows moved to the head centre's image at their depth (``centre_pixels``, ``cameras``: name → model),
    the v variance grown by the correction's σ (the radius's spread and the depth's σ), and the summary."""
    uv = obs.uv_px.copy()
    for c, name in enumerate(obs.camera_names):
        rows = np.flatnonzero(obs.camera == c)
        if len(rows):
            uv[rows] = centre_pixels(cameras[name], obs.uv_px[rows], depth[rows], radius_m)
    shift = uv[:, 1] - obs.uv_px[:, 1]
    cov = obs.cov_px2.copy()
    cov[:, 1, 1] += (shift * radius_sigma_m / radius_m) ** 2 + (shift * sigma_z / depth) ** 2
    out = Observations(obs.camera_names, obs.camera, obs.frame, obs.t_s, obs.point_id, obs.kind, uv, cov)
    kinds, counts = np.unique(how, return_counts=True)
    return out, {"rows": int(len(obs)), "radius_m": radius_m, "radius_sigma_m": radius_sigma_m,
                 "median_shift_px": float(np.median(shift)), "depth_from": dict(zip(kinds.tolist(),
                                                                                    counts.astype(int).tolist()))}


def ground_depths(camera, T_world_cam: np.ndarray, plane: tuple[float, float, float], uv_px: np.ndarray
                  ) -> np.ndarray:
    """(N,) depth (camera frame, m) at which each pixel's ray is ``HEAD_CENTRE_HEIGHT_M`` above the ground plane
    ``u = a e + b n + c`` (world = the control points' frame), NaN where it never is in front of the camera."""
    xy = camera.normalized_from_pixels(np.asarray(uv_px, float).reshape(-1, 2))
    d = np.column_stack([xy, np.ones(len(xy))]) @ T_world_cam[:3, :3].T  # ray direction per unit depth (world)
    a, b, c = plane
    nrm = np.array([-a, -b, 1.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (c + HEAD_CENTRE_HEIGHT_M - float(nrm @ T_world_cam[:3, 3])) / (d @ nrm)
    return np.where(np.isfinite(lam) & (lam > 0), lam, np.nan)


def centre_pixels(camera, top_px: np.ndarray, depth_m: np.ndarray, radius_m: float) -> np.ndarray:
    """(N, 2) image of the centre of a sphere of ``radius_m`` whose silhouette top is at ``top_px`` (distorted
    px), the centre at ``depth_m`` (camera frame).

    The top of the silhouette is the image of the tangent point T = P + r m, m the unit vector perpendicular to
    the viewing ray in the plane of the ray and the image's up direction (−y of the camera); so P = T − r m with
    T on the top pixel's ray at the sphere's depth (exact to O(r²/d); off-axis scale and distortion are in the
    camera model)."""
    xy = camera.normalized_from_pixels(top_px)
    ray = np.column_stack([xy, np.ones(len(xy))])
    unit = ray / np.linalg.norm(ray, axis=1, keepdims=True)
    up = np.array([0.0, -1.0, 0.0])
    m = up - (unit @ up)[:, None] * unit
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    P = depth_m[:, None] * ray - radius_m * m
    return camera.project(P)


def _depths(obs: Observations, stereo: StereoCalibration, geometry: PersonGeometry | None,
            T_cam_left: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N,) depth (m, camera frame) of every row, its σ (m) and where it came from."""
    n = len(obs)
    depth, sigma, how = np.full(n, np.nan), np.full(n, np.inf), np.full(n, "", dtype=object)
    left, right, il, ir = paired_rows(obs, stereo)
    X_left = rays_meet(stereo, stereo.left.camera.normalized_from_pixels(left.uv_px[il]),
                       stereo.right.camera.normalized_from_pixels(right.uv_px[ir])) if len(il) else np.zeros((0, 3))
    good = np.all(np.isfinite(X_left), axis=1) & (X_left[:, 2] > 0)
    meet = {pid: X for pid, X, g in zip(left.point_id[il].tolist(), X_left, good) if g}
    track = np.array([p.split("@", 1)[0] for p in obs.point_id.tolist()])
    paired_t = {pid: t for pid, t in zip(left.point_id[il].tolist(), left.t_s[il].tolist())}
    by_track: dict[str, tuple[list, list]] = {}
    for pid, X in meet.items():
        times, points = by_track.setdefault(pid.split("@", 1)[0], ([], []))
        times.append(paired_t[pid])
        points.append(X)
    by_track = {k: (np.array(t), np.array(X)) for k, (t, X) in by_track.items()}
    for i in range(n):
        T = T_cam_left[obs.camera_names[obs.camera[i]]]
        pid = obs.point_id[i]
        if pid in meet:
            depth[i], sigma[i], how[i] = (T[:3, :3] @ meet[pid] + T[:3, 3])[2], 0.0, "pair"
        elif track[i] in by_track:
            t, X = by_track[track[i]]
            k = int(np.argmin(np.abs(t - obs.t_s[i])))
            depth[i] = (T[:3, :3] @ X[k] + T[:3, 3])[2]
            sigma[i], how[i] = WALK_SPEED_MPS * abs(t[k] - obs.t_s[i]), "track"
    todo = np.flatnonzero(~np.isfinite(depth))
    if len(todo) and geometry is not None and geometry.T_world_left is not None:
        for i in todo:
            z = _ground_depth(obs, i, stereo, geometry, T_cam_left)
            if np.isfinite(z):
                depth[i], sigma[i], how[i] = z, 0.15 * z, "ground"  # ± 0.25 m of head height at 10 m, 6 m up
    todo = np.flatnonzero(~np.isfinite(depth))
    if len(todo):
        fallback = float(np.median(depth[np.isfinite(depth)])) if np.isfinite(depth).any() else 10.0
        depth[todo], sigma[todo], how[todo] = fallback, 0.5 * fallback, "median"
    return depth, sigma, how.astype(str)


def _ground_depth(obs: Observations, i: int, stereo: StereoCalibration, geometry: PersonGeometry,
                  T_cam_left: dict) -> float:
    """Depth (camera frame, m) at which row ``i``'s ray is ``HEAD_CENTRE_HEIGHT_M`` above the ground plane."""
    name = obs.camera_names[obs.camera[i]]
    cam = stereo.left.camera if name == stereo.left.camera.name else stereo.right.camera
    T_world_cam = geometry.T_world_left @ invert(T_cam_left[name])
    return float(ground_depths(cam, T_world_cam, geometry.ground_plane, obs.uv_px[i:i + 1])[0])
