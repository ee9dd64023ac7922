"""The public entry point: adjust all epochs and return poses, points, trajectories and QC."""

from __future__ import annotations

import time
import warnings as _warnings
from collections.abc import Mapping, Sequence

import numpy as np

from photogrammetry.adjustment import keys
from photogrammetry.adjustment.build import build_problem
from photogrammetry.adjustment.network import NetworkResult, solve_network
from photogrammetry.adjustment.problem import AdjustmentResult, AdjustmentSettings, Problem
from photogrammetry.adjustment.qc import critical_value, summary
from photogrammetry.adjustment.trajectory import TrajectorySolution, solve_frozen, solve_joint
from photogrammetry.camera import Calibration, StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint, Trajectory


def adjust(
    observations: Observations,
    calibrations: Mapping[str, Calibration],
    control_points: Sequence[ControlPoint] = (),
    settings: AdjustmentSettings | None = None,
    stereo: StereoCalibration | None = None,
    initial_poses: Mapping[str, np.ndarray] | None = None,
) -> AdjustmentResult:
    """Bundle-adjust cameras, static points and every target epoch.

    Args:
        observations: image measurements (target rows ``trk<id>@...``, tie rows, control marks), distorted px.
        calibrations: a Calibration per camera name (intrinsics; k3+ handled by ``lens``).
        control_points: surveyed points in local ENU (``crs == "local-enu"``); role control or check.
        settings: AdjustmentSettings (default: two-stage, Huber, intrinsics fixed, no priors).
        stereo: optional StereoCalibration (gauge without control points, baseline prior, initial poses).
        initial_poses: optional ``T_cam_world`` (4, 4) per camera name; else PnP on the control marks.
    Returns AdjustmentResult. Raises InputError on bad input and OptimizationError when GTSAM fails; warns
    (``UserWarning``, also listed in the result) when the frame stays local or epochs are left out.
    """
    settings = settings or AdjustmentSettings()
    t0 = time.perf_counter()
    problem = build_problem(observations, calibrations, control_points, settings, stereo, initial_poses)
    t1 = time.perf_counter()
    net, warns = solve_network(problem)
    t2 = time.perf_counter()
    sol = solve_frozen(problem, net) if settings.mode == "two-stage" else solve_joint(problem, net)
    t3 = time.perf_counter()
    warns = list(problem.warnings) + warns + list(sol.warnings)
    left_out = problem.epochs.point_id[~sol.included]
    if len(left_out):
        warns.append(
            f"{len(left_out)} target epoch(s) seen by one camera left out (enable the height or motion prior)"
        )
    variance = trajectory_variance_warning(sol.sigma0, sol.redundancy, settings.snooping_alpha)
    if variance:
        warns.append(variance)
    # the network's rounds of data snooping each restart the optimiser: only the last one's count says whether the
    # solution kept converged (their sum is reported as network_iterations)
    if net.final_iterations >= settings.max_iterations or sol.iterations >= settings.max_iterations:
        warns.append(f"Levenberg-Marquardt stopped at the iteration limit ({settings.max_iterations}): not converged")
    for w in warns:
        _warnings.warn(w, UserWarning, stacklevel=2)
    return _result(problem, observations, net, sol, tuple(warns), {"build": t1 - t0, "network": t2 - t1,
                                                                    "trajectory": t3 - t2})


def trajectory_variance_warning(sigma0: float, redundancy: int, alpha: float) -> str | None:
    """The global test of the trajectory's variance factor: under the stated model the weighted residual sum
    ``σ0² · r`` is χ²_r; beyond its (1 − α) quantile the residuals are larger than the stated σ allow, and the
    positions' σ are then likely too small by about σ0 (a warning, not a rescaling: a few wrong-person epochs
    inflate σ0 without saying which σ are wrong). None when the test passes or cannot be made."""
    if not redundancy > 0 or not np.isfinite(sigma0):
        return None
    crit = float(critical_value(alpha, np.array([redundancy]))[0])
    if sigma0**2 * redundancy <= crit:
        return None
    return (f"trajectory: a-posteriori sigma0 = {sigma0:.2f} over {redundancy} redundant observations fails the "
            f"chi-square test at {alpha:g} (limit {np.sqrt(crit / redundancy):.2f}): the residuals are larger than "
            f"the stated sigma allow, so the positions' sigma are likely about {sigma0:.1f}x too small (wrong-person "
            "rows or merged silhouettes; see the flagged epochs in qc.json)")


def _points(problem: Problem, net: NetworkResult):
    lm = net.landmarks
    surveyed = {cp.id: cp.coords for cp in problem.control_points}
    xyz = np.array([net.values.atPoint3(k) for k in lm.key]).reshape(-1, 3)
    if net.marginals is not None:
        cov = np.array([net.marginals.marginalCovariance(k) for k in lm.key]).reshape(-1, 3, 3)
    else:
        cov = np.full((len(lm.key), 3, 3), np.nan)
    ref = np.array([surveyed.get(pid, np.full(3, np.nan)) for pid in lm.ids]).reshape(-1, 3)
    return np.array(lm.ids, dtype=str), np.array(lm.role, dtype=str), xyz, cov, xyz - ref


def _rmse(res: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.sum(res**2, axis=1)))) if len(res) else None


def _result(problem: Problem, original: Observations, net: NetworkResult, sol: TrajectorySolution,
            warns: tuple[str, ...], timings: dict[str, float]) -> AdjustmentResult:
    ep = problem.epochs
    s = problem.settings
    ids, roles, xyz, cov, res = _points(problem, net)
    flagged = []
    for r, test in zip(net.flagged_rows.tolist(), net.flagged_test.tolist()):
        flagged.append({"camera": original.camera_names[original.camera[r]], "point_id": str(original.point_id[r]),
                        "kind": str(problem.observations.kind[r]), "frame": int(original.frame[r]),
                        "u_px": float(original.uv_px[r, 0]), "v_px": float(original.uv_px[r, 1]),
                        "test": test if np.isfinite(test) else None,
                        "reason": "data snooping" if np.isfinite(test) else "its point lost its other views"})
    crit = critical_value(s.snooping_alpha, sol.dof)
    bad_epochs = np.flatnonzero(sol.included & (sol.test > crit))
    for j in bad_epochs.tolist():
        flagged.append({"camera": "", "point_id": str(ep.point_id[j]), "kind": "target", "frame": int(ep.frame[j]),
                        "test": float(sol.test[j]), "dof": int(sol.dof[j])})
    trajectories = []
    for tr in np.unique(ep.track_id):
        idx = np.flatnonzero((ep.track_id == tr) & sol.included)
        idx = idx[np.argsort(ep.t_s[idx], kind="stable")]
        cov_t = sol.cov_m2[idx] if s.covariances else np.zeros((len(idx), 3, 3))
        trajectories.append(Trajectory(int(tr), ep.t_s[idx], ep.frame[idx], sol.xyz_m[idx],
                                       0.5 * (cov_t + np.swapaxes(cov_t, 1, 2)), ep.n_views[idx], problem.frame_label))
    C = len(problem.camera_names)
    pose_cov = np.stack([sol.pose_cov[6 * i:6 * i + 6, 6 * i:6 * i + 6] for i in range(C)])
    qc = summary(
        mode=s.mode, frame_label=problem.frame_label, network=net.stats, network_iterations=net.iterations,
        n_flagged_network=len(net.flagged_rows), trajectory_sigma0=sol.sigma0, trajectory_redundancy=sol.redundancy,
        n_epochs=int(sol.included.sum()), n_left_out=int((~sol.included).sum()),
        n_single_view=int(np.sum(sol.included & (ep.n_views == 1))), n_flagged_epochs=len(bad_epochs),
        check_rmse_m=_rmse(res[roles == "check"]), control_rmse_m=_rmse(res[roles == "control"]),
        timings_s=timings, warnings=warns,
    )
    if sol.track_heights:
        qc["track_heights_m"] = {str(t): {"height_m": h, "sigma_m": sg} for t, (h, sg) in sol.track_heights.items()}
    qc["cameras"] = {n: {"key": keys.describe(keys.camera(i)),
                         "sigma_rot_rad": np.sqrt(np.diag(pose_cov[i])[:3]).tolist(),
                         "sigma_pos_m": np.sqrt(np.diag(pose_cov[i])[3:]).tolist()}
                     for i, n in enumerate(problem.camera_names)}
    return AdjustmentResult(problem.camera_names, sol.T_cam_world, pose_cov, ids, roles, xyz, cov, res,
                            tuple(trajectories), tuple(ep.point_id[~sol.included].tolist()), tuple(flagged), qc,
                            problem.frame_label, warns)
