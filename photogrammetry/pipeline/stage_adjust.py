"""Stage ``adjust``: the GTSAM bundle adjustment of every epoch with the control points.

Load, solve, save: the one-camera epochs and their height prior are handled by
``photogrammetry.adjustment.single_view`` (kept within ``[adjustment] single_view_max_s`` of a two-camera epoch,
cut at a measured or given height, dropped by σ with ``single_view_max_sigma_m``).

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
from dataclasses import replace
from pathlib import Path

import numpy as np

from photogrammetry.adjustment.coverage import DEFAULT_HEIGHTS_M
from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings
from photogrammetry.adjustment.single_view import FIRST_SOLVE_SINGLE_VIEW_S, solve_with_single_views
from photogrammetry.atomic import atomic_write_text
from photogrammetry.config import AdjustmentSection, ProjectConfig
from photogrammetry.observe.head import HEAD_ASYMMETRY_SIGMA_M
from photogrammetry.pipeline import stage_calibrate, stage_observe
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.poses import camera_centre_m
from photogrammetry.table_io import read_trajectories, write_trajectories

log = logging.getLogger("stereotrack.adjust")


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
    point = stage_observe.load_target_point(ctx)
    if point == "head" and section.height_prior:  # the person's height as a variable of each track
        prior = DEFAULT_HEIGHTS_M["head"] if section.height_m is None else (section.height_m, 0.05)
        base = replace(base, track_height_prior_m=prior)
    if point == "head":
        base = replace(base, reference_bias_sigma_m=HEAD_ASYMMETRY_SIGMA_M)
    sol = solve_with_single_views(obs, calibrations, control, base, stereo, section.height_prior, section.height_m,
                                  section.single_view_max_s, section.single_view_max_sigma_m, log, point)
    result = sol.result
    if sol.far_single:
        log.info("%d single-camera epochs more than %.2f s from a two-camera epoch left out", len(sol.far_single),
                 section.single_view_max_s or FIRST_SOLVE_SINGLE_VIEW_S)
    if sol.useless:
        log.info("%d one-camera epochs left out: horizontal sigma > %s m", len(sol.useless),
                 section.single_view_max_sigma_m)
    write_trajectories(out / "trajectory_local.csv", sol.trajectories)
    _write_poses(out / "poses.json", result)
    _write_points(out / "points.csv", result)
    height = sol.height
    qc = {**result.qc, "warnings": list(result.warnings) + sol.caught, "flagged": list(result.flagged),
          "epochs_left_out": list(result.epochs_left_out), "frame_label": result.frame_label,
          "single_view_left_out": sol.far_single, "single_view_max_s": section.single_view_max_s,
          "single_view_useless": sol.useless, "single_view_max_sigma_m": section.single_view_max_sigma_m,
          "height_prior_m": None if height is None else {"height_m": height[0], "sigma_m": height[1]},
          "centroid_offset": offset, "target_point": point}
    atomic_write_text(out / "qc.json", json.dumps(qc, indent=1, default=_json_default))
    return {"epochs": int(sum(len(t) for t in sol.trajectories)), "tracks": len(sol.trajectories),
            "left_out": len(result.epochs_left_out), "flagged": len(result.flagged),
            "frame": result.frame_label}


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
