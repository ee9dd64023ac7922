"""Validate the inputs of an adjustment and state the problem: gauge, working pixels, initial poses, epochs."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from photogrammetry.adjustment.lens import four_coefficient_model, remove_extra_terms
from photogrammetry.adjustment.problem import AdjustmentSettings, Problem, parse_epochs
from photogrammetry.camera import Calibration, StereoCalibration
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint
from photogrammetry.poses import invert
from photogrammetry.resection import MIN_POINTS, resect

LOCAL_CRS = "local-enu"


def control_spread_m(xyz_m: np.ndarray) -> float:
    """Second principal spread of points (m): ~0 for collinear (or fewer than 3) points."""
    if len(xyz_m) < 3:
        return 0.0
    s = np.linalg.svd(xyz_m - xyz_m.mean(axis=0), compute_uv=False)
    return float(s[1] / np.sqrt(len(xyz_m)))


def fit_ground_plane(xyz_m: np.ndarray, tolerance_m: float = 0.2) -> tuple[float, float, float] | None:
    """Plane ``u = a e + b n + c`` through the points near the median height (iterated); None if < 3 usable."""
    if len(xyz_m) < 3 or control_spread_m(xyz_m[:, :2]) <= 0:
        return None
    coef = np.array([0.0, 0.0, float(np.median(xyz_m[:, 2]))])
    A = np.column_stack([xyz_m[:, 0], xyz_m[:, 1], np.ones(len(xyz_m))])
    for _ in range(5):
        keep = np.abs(A @ coef - xyz_m[:, 2]) < tolerance_m
        if keep.sum() < 3 or control_spread_m(xyz_m[keep]) <= 1e-6:
            break
        coef = np.linalg.lstsq(A[keep], xyz_m[keep, 2], rcond=None)[0]
    return float(coef[0]), float(coef[1]), float(coef[2])


def build_problem(
    observations: Observations,
    calibrations: Mapping[str, Calibration],
    control_points: Sequence[ControlPoint],
    settings: AdjustmentSettings,
    stereo: StereoCalibration | None = None,
    initial_poses: Mapping[str, np.ndarray] | None = None,
) -> Problem:
    """Check inputs and build the Problem. Raises InputError with one line naming what is wrong and the fix."""
    names = observations.camera_names
    missing = [n for n in names if n not in calibrations]
    if missing:
        raise InputError(f"adjustment: no calibration for camera(s) {missing}; calibrate them or drop their rows")
    warnings: list[str] = []
    obs = observations
    for cp in control_points:
        if cp.crs != LOCAL_CRS:
            raise InputError(f"control point {cp.id}: crs {cp.crs!r}; convert to local ENU (georef) before adjusting")
    tgt = obs.of_kind("target")
    pairs = tgt.camera.astype(str).astype(object) + "|" + tgt.point_id.astype(object)
    if len(set(pairs.tolist())) != len(pairs):
        raise InputError("adjustment: a camera measured the same target epoch twice (check the association)")
    left, right = _stereo_indices(names, stereo)
    if settings.stereo_baseline_prior and left is None:
        raise InputError("AdjustmentSettings.stereo_baseline_prior needs a StereoCalibration of two observed cameras")
    # control points: drop unseen ones and marks of unknown points
    seen_ids = set(obs.point_id[obs.kind == "control"].tolist())
    cps = []
    for cp in control_points:
        if cp.id in seen_ids:
            cps.append(cp)
        else:
            warnings.append(f"control point {cp.id} is seen by no camera; ignored")
    known = {cp.id for cp in cps}
    unknown = sorted(seen_ids - known)
    if unknown:
        warnings.append(f"control marks of unknown point(s) {unknown} used as tie points")
        kind = np.where((obs.kind == "control") & ~np.isin(obs.point_id, list(known)), "tie", obs.kind)
        obs = Observations(names, obs.camera, obs.frame, obs.t_s, obs.point_id, kind, obs.uv_px, obs.cov_px2)
    ctrl_xyz = np.array([cp.coords for cp in cps if cp.role == "control"]).reshape(-1, 3)
    if len(ctrl_xyz) >= 3 and control_spread_m(ctrl_xyz) > settings.min_control_spread_m:
        gauge, frame_label = "control", "local-enu"
    elif left is not None:
        gauge, frame_label = "stereo", "stereo-left"
        warnings.append(
            f"{len(ctrl_xyz)} control point(s), fewer than 3 non-collinear: the frame stays local (stereo-left, "
            "not georeferenced); mark at least 3 non-collinear control points to georeference"
        )
        kind = np.where(obs.kind == "control", "tie", obs.kind)
        obs = Observations(names, obs.camera, obs.frame, obs.t_s, obs.point_id, kind, obs.uv_px, obs.cov_px2)
        cps = []
    else:
        raise InputError(
            f"adjustment: {len(ctrl_xyz)} usable control point(s) and no stereo calibration; mark at least 3 "
            "non-collinear control points in the images or give a stereo calibration"
        )
    calib = tuple(calibrations[n] for n in names)
    models = tuple(four_coefficient_model(c.camera) for c in calib)
    uv = np.array(obs.uv_px, dtype=float)
    cov = np.array(obs.cov_px2, dtype=float)
    for i, c in enumerate(calib):
        rows = obs.camera == i
        uv[rows], cov[rows] = remove_extra_terms(c.camera, obs.uv_px[rows], obs.cov_px2[rows])
    cov = 0.5 * (cov + np.swapaxes(cov, 1, 2))
    work = Observations(names, obs.camera, obs.frame, obs.t_s, obs.point_id, obs.kind, uv, cov)
    T0 = _initial_poses(obs, calib, cps, gauge, stereo, left, right, initial_poses)
    plane = fit_ground_plane(np.array([cp.coords for cp in cps]).reshape(-1, 3)) if gauge == "control" else None
    if settings.height_prior_m is not None and plane is None:
        warnings.append("height prior disabled: no ground surface (needs >= 3 non-collinear control points)")
    return Problem(names, models, calib, work, tuple(cps), T0, gauge, frame_label, plane, parse_epochs(work),
                   settings, stereo, tuple(warnings))


def _stereo_indices(names: tuple[str, ...], stereo: StereoCalibration | None) -> tuple[int | None, int | None]:
    if stereo is None:
        return None, None
    ln, rn = stereo.left.camera.name, stereo.right.camera.name
    if ln not in names or rn not in names:
        raise InputError(f"stereo calibration cameras ({ln!r}, {rn!r}) are not among the observed cameras {names}")
    return names.index(ln), names.index(rn)


def _initial_poses(obs, calib, cps, gauge, stereo, left, right, initial_poses) -> np.ndarray:
    names = obs.camera_names
    T0: list[np.ndarray | None] = [None] * len(names)
    if initial_poses is not None:
        for i, n in enumerate(names):
            if n in initial_poses:
                T0[i] = np.asarray(initial_poses[n], dtype=float)
    if gauge == "stereo":
        T0[left] = np.eye(4)
        T0[right] = stereo.T_right_left
    coords = {cp.id: cp.coords for cp in cps}
    for i in range(len(names)):
        if T0[i] is not None:
            continue
        rows = (obs.camera == i) & (obs.kind == "control")
        ids = obs.point_id[rows].tolist()
        if len(ids) >= MIN_POINTS:
            T0[i] = resect(calib[i].camera, np.array([coords[p] for p in ids]), obs.uv_px[rows])[0]
    if left is not None:
        if T0[right] is None and T0[left] is not None:
            T0[right] = stereo.T_right_left @ T0[left]
        if T0[left] is None and T0[right] is not None:
            T0[left] = invert(stereo.T_right_left) @ T0[right]
    for i, T in enumerate(T0):
        if T is None:
            raise InputError(
                f"camera {names[i]!r}: no initial pose; mark >= {MIN_POINTS} control points in it, give a stereo "
                "calibration or an initial pose"
            )
    return np.stack(T0)
