"""Stage 1: the fixed network (camera poses, control, check and tie points) with iterative data snooping.

A robust solve first, then rounds of (test every observation, remove the flagged ones, re-solve), and a final
Gaussian solve whose marginals give honest covariances.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np

from photogrammetry.adjustment import factors, keys
from photogrammetry.adjustment.problem import Problem
from photogrammetry.adjustment.qc import SnoopingStats, critical_value, snooping_stats
from photogrammetry.errors import OptimizationError
from photogrammetry.poses import invert, pose3_from_T_world_cam
from photogrammetry.triangulation import triangulate_dlt


@dataclass(frozen=True)
class Landmarks:
    """Static landmarks of the network: ids, kind (control/check/tie), key and initial xyz (m)."""

    ids: tuple[str, ...]
    role: tuple[str, ...]
    key: tuple[int, ...]
    xyz0_m: np.ndarray


@dataclass(frozen=True)
class NetworkResult:
    """Stage-1 output: the solved values, the graph pieces and the QC of the network."""

    values: gtsam.Values
    landmarks: Landmarks
    rows: np.ndarray
    flagged_rows: np.ndarray
    flagged_test: np.ndarray
    stats: SnoopingStats | None
    iterations: int
    marginals: gtsam.Marginals | None
    final_iterations: int = 0  # of the last optimisation (the solution kept): at the limit it did not converge


def optimize(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, problem: Problem,
             what: str, gauss_newton_first: bool = False) -> tuple[gtsam.Values, int]:
    """Levenberg–Marquardt; OptimizationError (naming the key where GTSAM says) on failure or a non-finite cost.

    ``gauss_newton_first``: try Gauss–Newton first (2x faster on the nearly linear frozen-camera trajectory,
    measured), keeping it only when it lowered the cost and converged; LM otherwise (also when an undamped
    step left the system singular: a point stepped behind a camera).
    """
    s = problem.settings
    if gauss_newton_first:
        try:
            gn = gtsam.GaussNewtonParams()
            gn.setMaxIterations(min(s.max_iterations, 20))
            gn.setRelativeErrorTol(s.relative_tolerance)
            gn.setAbsoluteErrorTol(1e-12)
            opt_gn = gtsam.GaussNewtonOptimizer(graph, values, gn)
            result = opt_gn.optimize()
            err = graph.error(result)
            if np.isfinite(err) and err <= graph.error(values) and opt_gn.iterations() < gn.getMaxIterations():
                return result, int(opt_gn.iterations())
        except RuntimeError:
            pass
    try:
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(s.max_iterations)
        params.setRelativeErrorTol(s.relative_tolerance)
        params.setAbsoluteErrorTol(1e-12)
        opt = gtsam.LevenbergMarquardtOptimizer(graph, values, params)
        result = opt.optimize()
    except RuntimeError as exc:
        raise OptimizationError(f"{what}: GTSAM failed: {_first_lines(exc)}") from exc
    err = graph.error(result)
    if not np.isfinite(err):
        raise OptimizationError(f"{what}: the cost is not finite after optimisation (bad initial values?)")
    return result, int(opt.iterations())


def _first_lines(exc: Exception) -> str:
    return " ".join(str(exc).strip().splitlines()[:2])


def marginals(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, what: str) -> gtsam.Marginals:
    """``gtsam.Marginals``; OptimizationError naming the under-determined key when the system is singular."""
    try:
        return gtsam.Marginals(graph, values)
    except RuntimeError as exc:
        raise OptimizationError(
            f"{what}: covariance failed (gauge not fixed or a point under-determined): {_first_lines(exc)}"
        ) from exc


def network_landmarks(problem: Problem, rows: np.ndarray) -> tuple[Landmarks, list[str]]:
    """Landmarks seen by enough cameras: control points by >= 1, check and tie points by >= 2."""
    obs = problem.observations
    warnings = []
    role_of = {cp.id: cp.role for cp in problem.control_points}
    coords = {cp.id: cp.coords for cp in problem.control_points}
    ids, roles, kkeys, xyz = [], [], [], []
    sel = obs.select(rows)
    dense, pids = sel.dense()
    n_views = np.sum(np.all(np.isfinite(dense), axis=2), axis=0)
    tri = triangulate_dlt(problem.models, problem.T_cam_world0, dense)
    for j, pid in enumerate(pids.tolist()):
        role = role_of.get(pid, "tie")
        need = 1 if role == "control" else 2
        if n_views[j] < need:
            warnings.append(f"{role} point {pid} seen by {n_views[j]} camera(s) after snooping; left out")
            continue
        ids.append(pid)
        roles.append(role)
        kkeys.append(keys.control(len(ids) - 1) if role != "tie" else keys.tie(len(ids) - 1))
        xyz.append(coords[pid] if role == "control" else tri[j])
    return Landmarks(tuple(ids), tuple(roles), tuple(kkeys), np.array(xyz).reshape(-1, 3)), warnings


def network_graph(problem: Problem, rows: np.ndarray, lm: Landmarks, robust: str,
                  values0: gtsam.Values | None = None) -> tuple[gtsam.NonlinearFactorGraph, gtsam.Values, np.ndarray]:
    """Graph and initial values of the network; returns the rows actually used (landmark known)."""
    obs = problem.observations
    s = problem.settings
    graph = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    key_of = dict(zip(lm.ids, lm.key))
    used = np.array([r for r in rows.tolist() if obs.point_id[r] in key_of], dtype=np.int64)
    noise = factors.NoiseModels(robust, s.robust_k)
    factors.add_projections(graph, problem, used, lambda r: key_of[obs.point_id[r]], noise)
    factors.add_control_priors(graph, problem, {cp_id: _index(k) for cp_id, k in key_of.items()})
    left, right = _stereo_pair(problem)
    if problem.gauge == "stereo":
        factors.add_stereo_gauge(graph, problem, left, right)
    elif s.stereo_baseline_prior:
        factors.add_stereo_prior(graph, problem, left, right)
    if s.intrinsics == "prior":
        factors.add_intrinsic_priors(graph, values, problem)
    for i, T in enumerate(problem.T_cam_world0):
        k = keys.camera(i)
        values.insert(k, values0.atPose3(k) if values0 is not None else pose3_from_T_world_cam(invert(T)))
    for k, p in zip(lm.key, lm.xyz0_m):
        values.insert(k, values0.atPoint3(k) if values0 is not None and values0.exists(k) else gtsam.Point3(*p))
    if values0 is not None and s.intrinsics == "prior":
        for i in range(len(problem.models)):
            values.update(keys.calibration(i), values0.atCal3DS2(keys.calibration(i)))
    return graph, values, used


def _index(key: int) -> int:
    return int(gtsam.Symbol(key).index())


def _stereo_pair(problem: Problem) -> tuple[int | None, int | None]:
    if problem.stereo is None:
        return None, None
    names = problem.camera_names
    return names.index(problem.stereo.left.camera.name), names.index(problem.stereo.right.camera.name)


def _worst_per_point(point_ids: np.ndarray, test: np.ndarray, crit: np.ndarray) -> np.ndarray:
    """Mask of the observations to reject this round: the worst of each point (those within 1 % of its largest
    test: a two-view point's observations share one test, both go) among the tests above their critical value
    and above a quarter of this round's largest test (a blunder smears into good observations; the next round,
    without it, tests them again)."""
    bad = np.zeros(len(test), dtype=bool)
    over = (test > crit) & (test >= 0.25 * (test.max() if len(test) else 0.0))
    for pid in np.unique(point_ids[over]):
        m = point_ids == pid
        top = test[m].max()
        bad |= m & (test >= 0.99 * top) & over
    return bad


def solve_network(problem: Problem) -> tuple[NetworkResult, list[str]]:
    """Stage 1 with iterative data snooping; returns the result and warnings."""
    obs = problem.observations
    s = problem.settings
    rows = np.flatnonzero(obs.kind != "target")
    warnings: list[str] = []
    flagged, flagged_test = [], []
    lm, w = network_landmarks(problem, rows)
    warnings += w
    graph, values, used = network_graph(problem, rows, lm, s.robust)
    result, iters = optimize(graph, values, problem, "network adjustment")
    for round_ in range(s.max_snooping_rounds):
        gauss, values, used = network_graph(problem, rows, lm, "none", result)
        if round_ > 0:  # the first round tests the robust solution, the least smeared by blunders
            result, more = optimize(gauss, values, problem, "network adjustment (Gaussian)")
            iters += more
        stats = snooping_stats(gauss, result)
        bad = _worst_per_point(obs.point_id[used], stats.test[: len(used)],
                               critical_value(s.snooping_alpha, stats.dof[: len(used)]))
        if not bad.any():
            break
        flagged += used[bad].tolist()
        flagged_test += stats.test[: len(used)][bad].tolist()
        rows = np.setdiff1d(rows, used[bad])
        lm2, w = network_landmarks(problem, rows)
        warnings += w
        orphan = rows[~np.isin(obs.point_id[rows], lm2.ids)]  # views left alone by a rejection go with it
        flagged += orphan.tolist()
        flagged_test += [float("nan")] * len(orphan)
        rows = np.setdiff1d(rows, orphan)
        old_key = dict(zip(lm.ids, lm.key))
        lm = Landmarks(lm2.ids, lm2.role, tuple(old_key[pid] for pid in lm2.ids), lm2.xyz0_m)
    gauss, _, used = network_graph(problem, rows, lm, "none", result)
    result, more = optimize(gauss, result, problem, "network adjustment (Gaussian)")
    stats = snooping_stats(gauss, result)
    marg = marginals(gauss, result, "network adjustment") if s.covariances else None
    return NetworkResult(result, lm, used, np.array(flagged, dtype=np.int64), np.array(flagged_test), stats,
                         iters + more, marg, more), list(dict.fromkeys(warnings))
