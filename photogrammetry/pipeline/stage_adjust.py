"""Stage ``adjust``: the GTSAM bundle adjustment of every epoch with the control points.

Epochs seen by one camera are kept only within ``[adjustment] single_view_max_s`` of a two-camera epoch of
their track (they interpolate; further out a single ray extrapolates). When such epochs exist and
``height_prior`` is on, the height above the ground surface at which their rays are cut is taken from
``height_m`` or measured on the two-camera epochs of a first solve (see ``_measured_height``), and the
adjustment is repeated with that height prior. The defaults were chosen by measurement on the demo scene
(docs/accuracy.md).

The silhouette-centroid offset process that the observe stage fitted (``association.json``) enters the settings
(``offset_sigma_m``, ``offset_tau_s``).

Artifacts: ``trajectory_local.csv`` (local frame, full covariances), ``poses.json``, ``points.csv``,
``qc.json`` (quality control, warnings, flagged observations, epochs left out).
"""

from __future__ import annotations

import csv
import io
import json
import logging
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.adjustment.coverage import (
    BODY_CENTRE_HEIGHT_M,
    BODY_CENTRE_HEIGHT_SIGMA_M,
    add_height_systematic,
    drop_useless,
)
from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings, parse_epochs
from photogrammetry.adjustment.solve import adjust
from photogrammetry.atomic import atomic_write_text
from photogrammetry.config import AdjustmentSection, ProjectConfig
from photogrammetry.observations import Observations
from photogrammetry.pipeline import stage_calibrate, stage_observe
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.points import ControlPoint
from photogrammetry.poses import camera_centre_m
from photogrammetry.table_io import read_trajectories, write_trajectories

log = logging.getLogger("stereotrack.adjust")
FIRST_SOLVE_SINGLE_VIEW_S = 0.5  # one-camera epochs in the solve that measures the height prior (interpolated)


def settings(config: ProjectConfig) -> dict:
    return config.adjustment.__dict__


def adjustment_settings(section: AdjustmentSection) -> AdjustmentSettings:
    return AdjustmentSettings(mode=section.mode, robust=section.robust, robust_k=section.robust_k,
                              intrinsics=section.intrinsics, motion_prior_sigma_a_m_s2=section.motion_sigma_mps2)


def build(ctx: StageContext, out: Path) -> dict:
    obs, control, _ = stage_observe.load(ctx)
    calibrations, stereo = stage_calibrate.load(ctx)
    section = ctx.config.adjustment
    base = adjustment_settings(section)
    offset = stage_observe.load_centroid_offset(ctx)
    if offset is not None:  # the time-correlated share of the model error (the white share is in obs)
        base = replace(base, offset_sigma_m=offset["sigma_m"], offset_tau_s=offset["tau_s"])
    # a first solve on the two-camera epochs and the one-camera epochs near them measures the height prior
    first_obs, far_single = _drop_far_single_view(obs, section.single_view_max_s or FIRST_SOLVE_SINGLE_VIEW_S)
    result, caught = _solve(first_obs, calibrations, control, base, stereo)
    height = None
    ep = parse_epochs(obs)
    single = int(np.sum(ep.n_views == 1))
    plane = fit_ground_plane(np.array([cp.coords for cp in control])) if control else None
    if section.height_prior and single and plane is not None:
        height = ((section.height_m, 0.05) if section.height_m is not None
                  else _measured_height(result, control, first_obs, calibrations))
        if height is None:  # no two-camera epoch to measure it on: the body model's height
            height = (BODY_CENTRE_HEIGHT_M, BODY_CENTRE_HEIGHT_SIGMA_M)
        keep_obs = obs if section.single_view_max_s is None else first_obs
        far_single = [] if section.single_view_max_s is None else far_single
        log.info("%d single-camera epochs: re-solving with a height prior of %.3f m", single, height[0])
        prior = replace(base, height_prior_m=height[0], height_prior_sigma_m=height[1])
        result, caught = _solve(keep_obs, calibrations, control, prior, stereo)
        one = keep_obs.of_kind("target")
        one = one.select(np.isin(one.point_id, ep.point_id[ep.n_views == 1]))
        camera_of = {(int(tr), round(float(t), 3)): int(c) for tr, t, c in
                     zip(parse_epochs(one).track_id, parse_epochs(one).t_s, _camera_per_epoch(one))}
        trajectories = add_height_systematic(list(result.trajectories), camera_of, result.T_cam_world, plane,
                                             height[1])
    else:
        trajectories = list(result.trajectories)
    if far_single:
        log.info("%d single-camera epochs more than %.2f s from a two-camera epoch left out", len(far_single),
                 section.single_view_max_s or FIRST_SOLVE_SINGLE_VIEW_S)
    trajectories, useless = drop_useless(trajectories, section.single_view_max_sigma_m)
    if useless:
        log.info("%d one-camera epochs left out: horizontal sigma > %s m", len(useless),
                 section.single_view_max_sigma_m)
    write_trajectories(out / "trajectory_local.csv", trajectories)
    _write_poses(out / "poses.json", result)
    _write_points(out / "points.csv", result)
    qc = {**result.qc, "warnings": list(result.warnings) + caught, "flagged": list(result.flagged),
          "epochs_left_out": list(result.epochs_left_out), "frame_label": result.frame_label,
          "single_view_left_out": far_single, "single_view_max_s": section.single_view_max_s,
          "single_view_useless": useless, "single_view_max_sigma_m": section.single_view_max_sigma_m,
          "height_prior_m": None if height is None else {"height_m": height[0], "sigma_m": height[1]},
          "centroid_offset": offset}
    atomic_write_text(out / "qc.json", json.dumps(qc, indent=1, default=_json_default))
    return {"epochs": int(sum(len(t) for t in trajectories)), "tracks": len(trajectories),
            "left_out": len(result.epochs_left_out), "flagged": len(result.flagged),
            "frame": result.frame_label}


def _drop_far_single_view(obs: Observations, max_s: float | None) -> tuple[Observations, list[str]]:
    """Leave out target epochs seen by one camera that lie more than ``max_s`` from any two-camera epoch
    of their track: there a single ray plus the motion prior extrapolates (measured: 8-20 cm at 6-10 m,
    against 2 cm for two-camera epochs), while between two-camera epochs it interpolates. None keeps all."""
    if max_s is None:
        return obs, []
    ep = parse_epochs(obs)
    drop = []
    for track in np.unique(ep.track_id):
        mine = ep.track_id == track
        two = ep.t_s[mine & (ep.n_views >= 2)]
        single = mine & (ep.n_views == 1)
        for pid, t in zip(ep.point_id[single].tolist(), ep.t_s[single]):
            if len(two) == 0 or np.min(np.abs(two - t)) > max_s:
                drop.append(pid)
    if not drop:
        return obs, []
    return obs.select(~np.isin(obs.point_id, drop)), sorted(drop)


def _camera_per_epoch(one_view: Observations) -> np.ndarray:
    """Camera index of each epoch of ``parse_epochs(one_view)`` (one row per epoch)."""
    ep = parse_epochs(one_view)
    cam = dict(zip(one_view.point_id.tolist(), one_view.camera.tolist()))
    return np.array([cam[p] for p in ep.point_id.tolist()], dtype=int)


def _solve(obs, calibrations, control, settings_, stereo) -> tuple[AdjustmentResult, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UserWarning)
        result = adjust(obs, calibrations, control, settings_, stereo=stereo)
    messages = [str(w.message) for w in caught if str(w.message) not in result.warnings]
    for m in list(result.warnings) + messages:
        log.warning("%s", m)
    return result, messages


def _measured_height(result: AdjustmentResult, control: list[ControlPoint], obs: Observations,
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


def _write_poses(path: Path, result: AdjustmentResult) -> None:
    data = {name: {"T_cam_world": result.T_cam_world[i].tolist(), "pose_cov": result.pose_cov[i].tolist(),
                   "centre_m": camera_centre_m(result.T_cam_world[i]).tolist()}
            for i, name in enumerate(result.camera_names)}
    atomic_write_text(path, json.dumps({"frame": result.frame_label, "cameras": data}, indent=1))


def _write_points(path: Path, result: AdjustmentResult) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["id", "role", "e_m", "n_m", "u_m", "sigma_e_m", "sigma_n_m", "sigma_u_m", "de_m", "dn_m", "du_m"])
    sig = np.sqrt(np.clip(np.diagonal(result.point_cov_m2, axis1=1, axis2=2), 0, None))
    for k, pid in enumerate(result.point_ids.tolist()):
        w.writerow([pid, result.point_role[k], *(repr(float(v)) for v in result.point_xyz_m[k]),
                    *(repr(float(v)) for v in sig[k]), *(repr(float(v)) for v in result.point_residual_m[k])])
    atomic_write_text(path, buf.getvalue())


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def load_trajectories(ctx: StageContext):
    return read_trajectories(ctx.artifact("adjust", "trajectory_local.csv"))


def load_points(ctx: StageContext) -> list[dict]:
    with ctx.artifact("adjust", "points.csv").open(encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def load_qc(ctx: StageContext) -> dict:
    return json.loads(ctx.artifact("adjust", "qc.json").read_text())
