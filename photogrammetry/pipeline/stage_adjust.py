"""Stage ``adjust``: the GTSAM bundle adjustment of every epoch with the control points.

Load, solve, save: the one-camera epochs and their height prior are handled by
``photogrammetry.adjustment.single_view`` (kept within ``[adjustment] single_view_max_s`` of a two-camera epoch,
cut at a measured or given height, dropped by σ with ``single_view_max_sigma_m``).

The silhouette-centroid offset process that the observe stage fitted (``association.json``) enters the settings
(``offset_sigma_m``, ``offset_tau_s``), and so do the track heights it measured in one view (its optional
``track_heights``: the priors of those tracks' height variables, ``track_height_priors_m``).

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
from scipy.stats import chi2

from georef.sanity import check_camera_geometry
from photogrammetry.adjustment.coverage import DEFAULT_HEIGHTS_M
from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings
from photogrammetry.adjustment.single_view import FIRST_SOLVE_SINGLE_VIEW_S, solve_with_single_views
from photogrammetry.atomic import atomic_write_text
from photogrammetry.cameras_io.stereotrack_json import write_poses_json
from photogrammetry.config import AdjustmentSection, ProjectConfig
from photogrammetry.observe.head import HEAD_ASYMMETRY_SIGMA_M
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.poses import camera_centre_m
from photogrammetry.table_io import write_trajectories

log = logging.getLogger("stereotrack.adjust")


def settings(config: ProjectConfig) -> dict:
    return config.adjustment.__dict__


def adjustment_settings(section: AdjustmentSection) -> AdjustmentSettings:
    return AdjustmentSettings(mode=section.mode, robust=section.robust, robust_k=section.robust_k,
                              intrinsics=section.intrinsics, motion_prior_sigma_a_m_s2=section.motion_sigma_mps2)


def trajectory_settings(section: AdjustmentSection, offset: dict | None, point: str,
                        track_heights: dict[int, tuple[float, float]]) -> AdjustmentSettings:
    """The adjustment's settings from the project's section and what the observe stage found: the fitted offset
    process (``offset``), the target point, and each track's height measured in one view (``track_heights``,
    track id → (mean m, σ m): the priors of those tracks' height variables)."""
    base = adjustment_settings(section)
    if offset is not None:  # the time-correlated share of the model error (the white share is in obs)
        base = replace(base, offset_sigma_m=offset["sigma_m"], offset_tau_s=offset["tau_s"])
    if point == "head" and section.height_prior:  # the person's height as a variable of each track
        prior = DEFAULT_HEIGHTS_M["head"] if section.height_m is None else (section.height_m, 0.05)
        base = replace(base, track_height_prior_m=prior, track_height_priors_m=track_heights or None)
    if point == "head":
        base = replace(base, reference_bias_sigma_m=HEAD_ASYMMETRY_SIGMA_M)
    return base


def build(ctx: StageContext, out: Path) -> dict:
    obs, control, _ = artifacts.observations(ctx)
    calibrations, stereo = artifacts.calibrations(ctx)
    section = ctx.config.adjustment
    offset = artifacts.centroid_offset(ctx)
    point = artifacts.target_point(ctx)
    base = trajectory_settings(section, offset, point, artifacts.track_heights(ctx))
    sol = solve_with_single_views(obs, calibrations, control, base, stereo, section.height_prior, section.height_m,
                                  section.single_view_max_s, section.single_view_max_sigma_m, log, point)
    result = sol.result
    if sol.far_single:
        log.info("%d single-camera epochs more than %.2f s from a two-camera epoch left out", len(sol.far_single),
                 section.single_view_max_s or FIRST_SOLVE_SINGLE_VIEW_S)
    if sol.useless:
        log.info("%d one-camera epochs left out: horizontal sigma > %s m", len(sol.useless),
                 section.single_view_max_sigma_m)
    variance = variance_factor_test(result.qc.get("trajectory") or {}, base.snooping_alpha, section.scale_by_sigma0)
    trajectories = sol.trajectories
    if variance["applied"]:
        log.warning("trajectory sigma0 = %.2f fails its chi-square test: covariances scaled by sigma0^2 "
                    "([adjustment] scale_by_sigma0 = true)", variance["sigma0"])
        trajectories = [replace(t, cov_m2=t.cov_m2 * variance["factor"] ** 2) for t in trajectories]
    write_trajectories(out / artifacts.TRAJECTORY_LOCAL, trajectories)
    _write_poses(out / artifacts.POSES, result)
    _write_points(out / artifacts.POINTS, result)
    height = sol.height
    qc = {**result.qc, "warnings": list(result.warnings) + sol.caught, "flagged": list(result.flagged),
          "epochs_left_out": list(result.epochs_left_out), "frame_label": result.frame_label,
          "single_view_left_out": sol.far_single, "single_view_max_s": section.single_view_max_s,
          "single_view_useless": sol.useless, "single_view_max_sigma_m": section.single_view_max_sigma_m,
          "height_prior_m": None if height is None else {"height_m": height[0], "sigma_m": height[1]},
          "centroid_offset": offset, "target_point": point, "variance_factor": variance}
    atomic_write_text(out / artifacts.QC, json.dumps(qc, indent=1, default=_json_default))
    findings = []
    if result.frame_label == "local-enu" and len(control) >= 3:
        centres = np.array([camera_centre_m(T) for T in result.T_cam_world])
        findings = check_camera_geometry(centres, result.camera_names, np.array([cp.coords for cp in control]))
        for f in findings:
            log.warning("%s", f.message)
    artifacts.write_findings(out / artifacts.SANITY, findings)
    return {"epochs": int(sum(len(t) for t in trajectories)), "tracks": len(trajectories),
            "left_out": len(result.epochs_left_out), "flagged": len(result.flagged),
            "frame": result.frame_label}


def variance_factor_test(trajectory_qc: dict, alpha: float, scale: bool) -> dict:
    """The global test of the trajectory's a-posteriori variance factor, and the covariance scaling it implies.

    Principle: under the stated σ, ``σ0² r`` is χ²_r (r the redundancy). Beyond its α or (1 − α) quantile
    (each side at the adjustment's ``snooping_alpha``, as the warning of the solve) the stated σ are wrong by
    about σ0, so the honest covariance is the a-posteriori one, ``σ0² Σ``
    (scaled only when σ0 is too large: a σ0 below the interval is reported, never used to shrink σ). The
    scaling is on by default; ``[adjustment] scale_by_sigma0 = false`` keeps the covariances as solved, the
    failure still reported on the first screen. Measured: with the centroid model the demo presets failed the
    test (σ0 1.7, 2.5) while their NEES/dof was already 0.29 / 0.39, and scaling took it to 0.10 / 0.06; with
    the head model both pass (σ0 1.01, 0.88: nothing is scaled), while test-split members fail with σ0 1.4–3.3
    where their stated σ are too small (two-view NEES/dof up to 37, docs/accuracy.md). Returns a JSON-able dict:
    sigma0, redundancy, the interval of σ0, status (passed/failed/untested), applied and factor.
    """
    sigma0, r = trajectory_qc.get("sigma0"), int(trajectory_qc.get("redundancy") or 0)
    out = {"sigma0": sigma0, "redundancy": r, "alpha": alpha, "interval": None, "status": "untested",
           "applied": False, "factor": 1.0, "opted_out": not scale}
    if sigma0 is None or not np.isfinite(sigma0) or r <= 0:
        return out
    lo, hi = (float(np.sqrt(chi2.ppf(q, r) / r)) for q in (alpha, 1 - alpha))  # each side tested at alpha
    out["interval"] = [lo, hi]
    out["status"] = "passed" if lo <= sigma0 <= hi else ("too large" if sigma0 > hi else "too small")
    if out["status"] == "too large" and scale:
        out["applied"], out["factor"] = True, float(sigma0)
    return out


def _write_poses(path: Path, result: AdjustmentResult) -> None:
    write_poses_json(path, result.camera_names, result.T_cam_world, result.frame_label, result.pose_cov)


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
