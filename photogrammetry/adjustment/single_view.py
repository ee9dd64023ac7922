"""One-camera epochs: which to solve, and the height above the ground at which their rays are cut.

A first solve takes the two-camera epochs and the one-camera epochs within ``FIRST_SOLVE_SINGLE_VIEW_S`` of one
(they interpolate). When one-camera epochs exist and a ground plane is known, the height prior is a given height
or measured on the two-camera epochs of that first solve (``measured_height``), else the body model's
(``coverage.DEFAULT_HEIGHTS_M`` of the tracked point), and the
adjustment is repeated with it; the one-camera covariances then carry the prior's track-wide error
(``coverage.add_height_systematic``) and epochs whose σ says they are useless are dropped
(``coverage.drop_useless``).

With track height variables (``AdjustmentSettings.track_height_prior_m``: the head-centre reference point) there
is no such two-pass: one solve holds every epoch to its track's estimated height, and a one-camera epoch's
covariance carries that height's error through the graph's marginals. A track no epoch sees in two views has
its height held at the prior's mean (``track_heights.HELD_SIGMA_M``); the prior's σ is added to its epochs as
a track-wide systematic, as in the two-pass case. A track whose height was measured beforehand
(``AdjustmentSettings.track_height_priors_m``: one view's metrology, ``observe.track_height``) is held at its
measured mean and carries its measured σ instead (``track_heights`` says why held, not free); where it also has
two-view epochs its measured prior is one more prior in the graph, whose marginals carry it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.adjustment.coverage import (
    DEFAULT_HEIGHTS_M,
    add_height_systematic,
    add_point_definition_sigma,
    drop_useless,
)
from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings, parse_epochs
from photogrammetry.adjustment.solve import adjust
from photogrammetry.adjustment.track_heights import track_prior
from photogrammetry.observations import Observations
from photogrammetry.observe.head import HEAD_RADIUS_SIGMA_M
from photogrammetry.points import ControlPoint, Trajectory

FIRST_SOLVE_SINGLE_VIEW_S = 0.5  # one-camera epochs in the solve that measures the height prior (interpolated)


@dataclass
class SingleViewSolution:
    """The adjustment with its one-camera epochs handled: the result, the trajectories to write (height
    systematic added, useless epochs dropped), the height prior used (m, σ m) or None, what was left out and
    the warnings caught while solving."""

    result: AdjustmentResult
    trajectories: list[Trajectory]
    height: tuple[float, float] | None
    far_single: list[str] = field(default_factory=list)
    useless: list[dict] = field(default_factory=list)
    caught: list[str] = field(default_factory=list)


def solve_with_single_views(obs: Observations, calibrations: dict, control: list[ControlPoint],
                            base: AdjustmentSettings, stereo, height_prior: bool, height_m: float | None,
                            single_view_max_s: float | None, single_view_max_sigma_m: float | None,
                            log=None, point: str = "centroid") -> SingleViewSolution:
    """The module docstring's procedure. ``single_view_max_s`` None keeps every one-camera epoch (then
    ``single_view_max_sigma_m`` decides); ``height_m`` None measures the height; ``point`` (``"head"`` or
    ``"centroid"``) is what the targets are of, for the height when nothing measures it."""
    if base.track_height_prior_m is not None:  # the track heights in the graph cut every one-camera ray
        keep_obs, far_single = drop_far_single_view(obs, single_view_max_s, set(base.track_height_priors_m or {}))
        result, caught = solve(keep_obs, calibrations, control, base, stereo, log)
        trajectories = list(result.trajectories)
        plane = fit_ground_plane(np.array([cp.coords for cp in control])) if control else None
        held = [k for k, tr in enumerate(trajectories) if not np.any(tr.n_views >= 2)]
        cameras = one_view_cameras(keep_obs) if held else {}
        for k in held if plane is not None else ():  # each with its own prior's σ (measured or global)
            sigma = track_prior(base, trajectories[k].track_id)[1]
            trajectories[k] = add_height_systematic([trajectories[k]], cameras, result.T_cam_world, plane, sigma)[0]
        trajectories, useless = drop_useless(trajectories, single_view_max_sigma_m)
        if point == "head":
            trajectories = add_point_definition_sigma(trajectories, HEAD_RADIUS_SIGMA_M)
        return SingleViewSolution(result, trajectories, None, far_single, useless, caught)
    first_obs, far_single = drop_far_single_view(obs, single_view_max_s or FIRST_SOLVE_SINGLE_VIEW_S)
    result, caught = solve(first_obs, calibrations, control, base, stereo, log)
    height = None
    ep = parse_epochs(obs)
    single = int(np.sum(ep.n_views == 1))
    plane = fit_ground_plane(np.array([cp.coords for cp in control])) if control else None
    if height_prior and single and plane is not None:
        height = ((height_m, 0.05) if height_m is not None
                  else measured_height(result, control, first_obs, calibrations))
        if height is None:  # no two-camera epoch to measure it on: the body model's height
            height = DEFAULT_HEIGHTS_M[point]
        keep_obs = obs if single_view_max_s is None else first_obs
        far_single = [] if single_view_max_s is None else far_single
        if log:
            log.info("%d single-camera epochs: re-solving with a height prior of %.3f m", single, height[0])
        prior = replace(base, height_prior_m=height[0], height_prior_sigma_m=height[1])
        result, caught = solve(keep_obs, calibrations, control, prior, stereo, log)
        trajectories = add_height_systematic(list(result.trajectories), one_view_cameras(keep_obs),
                                             result.T_cam_world, plane, height[1])
    else:
        trajectories = list(result.trajectories)
    trajectories, useless = drop_useless(trajectories, single_view_max_sigma_m)
    return SingleViewSolution(result, trajectories, height, far_single, useless, caught)


def solve(obs, calibrations, control, settings_, stereo, log=None) -> tuple[AdjustmentResult, list[str]]:
    """``adjust`` with its UserWarnings caught (returned, and logged when ``log`` is given)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        result = adjust(obs, calibrations, control, settings_, stereo=stereo)
    messages = [str(w.message) for w in caught if str(w.message) not in result.warnings]
    if log:
        for m in list(result.warnings) + messages:
            log.warning("%s", m)
    return result, messages


def drop_far_single_view(obs: Observations, max_s: float | None, measured: set[int] = frozenset()
                         ) -> tuple[Observations, list[str]]:
    """Leave out target epochs seen by one camera that lie more than ``max_s`` from any two-camera epoch
    of their track: there a single ray plus the motion prior extrapolates (measured: 8-20 cm at 6-10 m,
    against 2 cm for two-camera epochs), while between two-camera epochs it interpolates. None keeps all.

    ``measured``: ids of tracks whose height was measured in their one view (``observe.track_height``; the
    adjustment's ``track_height_priors_m``): their one-camera epochs are all kept. The window stands for a
    height that nothing measures away from the two-camera epochs; a measured height carries its σ into each
    epoch's covariance, so σ decides for them (``coverage.drop_useless``)."""
    if max_s is None:
        return obs, []
    ep = parse_epochs(obs)
    drop = []
    for track in np.unique(ep.track_id):
        if int(track) in measured:
            continue
        mine = ep.track_id == track
        two = ep.t_s[mine & (ep.n_views >= 2)]
        single = mine & (ep.n_views == 1)
        for pid, t in zip(ep.point_id[single].tolist(), ep.t_s[single]):
            if len(two) == 0 or np.min(np.abs(two - t)) > max_s:
                drop.append(pid)
    if not drop:
        return obs, []
    return obs.select(~np.isin(obs.point_id, drop)), sorted(drop)


def one_view_cameras(obs: Observations) -> dict[tuple[int, float], int]:
    """(track id, t_s to ms) → camera index of every epoch of ``obs`` that one camera sees."""
    ep = parse_epochs(obs)
    one = obs.of_kind("target")
    one = one.select(np.isin(one.point_id, ep.point_id[ep.n_views == 1]))
    e1 = parse_epochs(one)
    return {(int(tr), round(float(t), 3)): int(c) for tr, t, c in zip(e1.track_id, e1.t_s, camera_per_epoch(one))}


def camera_per_epoch(one_view: Observations) -> np.ndarray:
    """Camera index of each epoch of ``parse_epochs(one_view)`` (one row per epoch)."""
    ep = parse_epochs(one_view)
    cam = dict(zip(one_view.point_id.tolist(), one_view.camera.tolist()))
    return np.array([cam[p] for p in ep.point_id.tolist()], dtype=int)


def measured_height(result: AdjustmentResult, control: list[ControlPoint], obs: Observations,
                     calibrations: dict) -> tuple[float, float] | None:
    """Height (m) above the ground plane at which single-camera rays should be cut, with an honest σ.

    For every two-camera epoch and each of its cameras, the camera's ray is followed to where it passes
    horizontally closest to the adjusted two-camera position; the ray's height above the plane fitted to the
    control points there is one sample. A silhouette centroid is not the image of one 3D point, so these
    heights differ between cameras and epochs: the median of all samples is the prior and their robust
    spread (1.4826 MAD, pooled over both cameras) its σ. Returns None with fewer than 5 samples.
    """
    plane = fit_ground_plane(np.array([cp.coords for cp in control]))
    if plane is None:
        return None
    two_view = {(tr.track_id, float(tr.t_s[k])): tr.xyz_m[k] for tr in result.trajectories
                for k in np.flatnonzero(tr.n_views >= 2)}
    ep = parse_epochs(obs)
    position = {pid: two_view.get((int(track), float(t)))
                for pid, track, t in zip(ep.point_id.tolist(), ep.track_id, ep.t_s)}
    targets = obs.of_kind("target")
    heights = []
    for i, name in enumerate(result.camera_names):
        rows = targets.select(targets.camera == targets.camera_names.index(name))
        if len(rows) == 0:
            continue
        T_world_cam = np.linalg.inv(result.T_cam_world[i])
        xy = calibrations[name].camera.normalized_from_pixels(rows.uv_px)
        dirs = np.column_stack([xy, np.ones(len(xy))]) @ T_world_cam[:3, :3].T
        centre = T_world_cam[:3, 3]
        for pid, d in zip(rows.point_id.tolist(), dirs):
            p = position.get(pid)
            if p is None:
                continue
            s = float(np.dot(p[:2] - centre[:2], d[:2]) / np.dot(d[:2], d[:2]))
            q = centre + s * d
            heights.append(q[2] - (plane[0] * q[0] + plane[1] * q[1] + plane[2]))
    if len(heights) < 5:
        return None
    h = np.array(heights)
    median = float(np.median(h))
    sigma = max(1.4826 * float(np.median(np.abs(h - median))), 0.01)
    return median, sigma
