"""Stage 2: the target landmarks (one per epoch and track), with frozen cameras or jointly with the network.

Frozen cameras (two-stage mode): projection factors through the stage-1 cameras, optional motion and height
priors; each epoch's covariance is its marginal plus the propagated camera-pose covariance
``A Σ_cam Aᵀ`` with ``A = −H⁻¹ H_pc`` (first order; H is block diagonal without a motion prior, and one sparse
solve over all epochs with it).
Joint mode: the same target factors on free camera poses in one graph with the network; marginals are exact.
With a motion prior, the cameras of that graph without the prior, then the frozen-camera solution with it through
them (``solve_joint`` says why).

Silhouette-centroid offsets (``settings.offset_sigma_m``, ``offset_tau_s``): each camera's measurement images the
target plus a time-correlated offset (``photogrammetry.observe.centroid_offset``: an isotropic first-order
Gauss–Markov process per camera). Where the epochs are independent the offset's marginal ``σ² J Jᵀ``
(J = ∂uv/∂X) is added to the pixel covariance, which is exact. Where a motion prior couples them, the estimate is
the white-noise one (states for the offsets would let a slowly varying offset and the depth trade off, measured:
2–4x larger errors on rendered scenes), but its covariance is the sandwich under the correlated model:
``H⁻¹ + Cov(H⁻¹ Σ_c G_c δ_c)`` with ``G_c = Jᵀ W J`` per epoch and δ_c the offset sequence, the second term by
Monte Carlo over ``OFFSET_DRAWS`` simulated offset sequences (one sparse solve with that many right-hand sides).
Without it the prior averages a correlated error as if it were white and the stated σ shrinks far below the
error. Joint mode with a motion prior takes the frozen-camera path for its trajectory, sandwich included.

Reference-point bias (``settings.reference_bias_sigma_m``): a horizontal offset of each camera's measured point,
constant over a track (for the head: hair and head shape are not symmetric front to back, and each camera sees
the asymmetry from its own side). The epipolar disagreement that fits the offset process sees only its component
across the epipolar lines, so this share is stated, not fitted; it enters the marginal and the sandwich like
the offset, as one draw per track.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import gtsam
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import splu

from photogrammetry.adjustment import factors, keys
from photogrammetry.adjustment.epochs import information, robust_weight, solve_epochs
from photogrammetry.adjustment.network import NetworkResult, marginals, network_graph, optimize
from photogrammetry.adjustment.problem import Problem
from photogrammetry.adjustment.track_heights import (
    epoch_heights,
    height_prior,
    held_tracks,
    initial_heights,
    insert_track_heights,
    track_height_estimates,
    track_heights_on,
    track_index,
)
from photogrammetry.poses import T_world_cam_from_pose3, invert, pose3_from_T_world_cam
from photogrammetry.triangulation import project_with_jacobian, refine_points

_POSE_STEP = 1e-6
OFFSET_DRAWS = 256  # Monte Carlo draws of the offset sequences: σ of a stated variance ≈ √(2/256) ≈ 9 %


@dataclass(frozen=True)
class TargetData:
    """Target rows arranged per epoch: (C, E, 2) pixels, (C, E, 2, 2) covariances (working space), masks."""

    uv: np.ndarray
    cov: np.ndarray
    seen: np.ndarray
    rows: np.ndarray
    epoch_of_row: np.ndarray


@dataclass(frozen=True)
class TrajectorySolution:
    """Solved epochs (index into problem.epochs): xyz (m), covariances (m²), tests, σ0 and what was left out."""

    included: np.ndarray
    xyz_m: np.ndarray
    cov_m2: np.ndarray
    test: np.ndarray
    dof: np.ndarray
    sigma0: float
    redundancy: int
    iterations: int
    T_cam_world: np.ndarray
    pose_cov: np.ndarray
    values: gtsam.Values | None
    warnings: tuple[str, ...] = ()
    track_heights: dict | None = None  # track id → (height m, σ m) of the track height variables


def target_data(problem: Problem) -> TargetData:
    obs = problem.observations
    rows = np.flatnonzero(obs.kind == "target")
    pos = {p: i for i, p in enumerate(problem.epochs.point_id.tolist())}
    e = np.array([pos[p] for p in obs.point_id[rows].tolist()], dtype=np.int64)
    C, E = len(problem.camera_names), len(problem.epochs.point_id)
    uv = np.full((C, E, 2), np.nan)
    cov = np.broadcast_to(np.eye(2), (C, E, 2, 2)).copy()
    uv[obs.camera[rows], e] = obs.uv_px[rows]
    cov[obs.camera[rows], e] = obs.cov_px2[rows]
    return TargetData(uv, cov, np.all(np.isfinite(uv), axis=2), rows, e)


def select_epochs(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """(E,) bool included and (E,) bool height-prior-applied per epoch.

    Multi-view epochs are always solved; single-view epochs only with a height prior or track heights (and a
    ground plane: the ray is cut at a height), or with a motion prior on a stretch of their track that holds
    >= 2 multi-view epochs, a stretch being epochs linked by gaps of at most ``motion_max_gap_s`` (the prior's
    chain). One camera's rays along a stretch without
    two multi-view epochs fix the positions only up to a scale about that camera's centre (constant velocity is
    kept by scaling), and an epoch outside any chain has nothing along its ray at all. The rest are left out.
    """
    s, ep = problem.settings, problem.epochs
    height_on = s.height_prior_m is not None and problem.ground_plane is not None
    multi = ep.n_views >= 2
    single = ep.n_views == 1
    ok_motion = np.zeros_like(single)
    if s.motion_prior_sigma_a_m_s2 is not None:
        for tr in np.unique(ep.track_id):
            idx = np.flatnonzero(ep.track_id == tr)
            idx = idx[np.argsort(ep.t_s[idx], kind="stable")]
            stretch = np.concatenate([[0], np.cumsum(np.diff(ep.t_s[idx]) > s.motion_max_gap_s)])
            for k in np.unique(stretch):
                members = idx[stretch == k]
                if np.sum(multi[members]) >= 2:
                    ok_motion[members] = True
    included = multi | (single & (height_on | ok_motion | track_heights_on(problem)))
    height = np.zeros_like(included)
    if height_on and not track_heights_on(problem):
        height = included & (single if s.height_prior_on == "single" else np.ones_like(single))
    return included, height


def initial_targets(problem: Problem, T: np.ndarray, td: TargetData, included: np.ndarray) -> np.ndarray:
    """(E, 3) initial positions: N-view refinement; single views on their ray (height plane or a neighbour's depth)."""
    ref = refine_points(problem.models, T, td.uv, td.cov)
    X = ref.xyz_m.copy()
    ep = problem.epochs
    todo = np.flatnonzero(included & ~np.all(np.isfinite(X), axis=1))
    solved = np.flatnonzero(np.all(np.isfinite(ref.xyz_m), axis=1))
    for c, model in enumerate(problem.models):
        js = todo[td.seen[c, todo]]
        if len(js) == 0:
            continue
        xy = model.normalized_from_pixels(td.uv[c, js])
        T_wc = invert(T[c])
        origin = T_wc[:3, 3]
        ray = np.column_stack([xy, np.ones(len(js))]) @ T_wc[:3, :3].T
        depth = np.full(len(js), np.nan)
        h0 = initial_heights(problem, ref.xyz_m)
        if problem.ground_plane is not None and h0 is not None:
            n, d = factors.height_row(problem.ground_plane, 0.0)
            d = d + h0[js]
            denom = ray @ n
            with np.errstate(divide="ignore", invalid="ignore"):
                lam = (d - n @ origin) / denom
            depth = np.where((np.abs(denom) > 1e-9) & (lam > 0), lam, np.nan)
        for k in np.flatnonzero(~np.isfinite(depth)):  # the nearest solved epoch of the same track
            same = solved[ep.track_id[solved] == ep.track_id[js[k]]]
            if len(same):
                near = same[np.argmin(np.abs(ep.t_s[same] - ep.t_s[js[k]]))]
                depth[k] = np.linalg.norm(ref.xyz_m[near] - origin) / np.linalg.norm(ray[k])
        X[js] = origin + np.where(np.isfinite(depth), depth, 10.0)[:, None] * ray
    return X


def with_offset_marginal(problem: Problem, T: np.ndarray, td: TargetData, X: np.ndarray) -> TargetData:
    """``td`` with the centroid offset's marginal ``σ² J Jᵀ`` (px², J = ∂uv/∂X at ``X``) added to every seen
    epoch's covariance; ``td`` itself without offsets."""
    sigma = problem.settings.offset_sigma_m or 0.0
    bias = problem.settings.reference_bias_sigma_m or 0.0
    if not (sigma or bias):
        return td
    cov = td.cov.copy()
    finite = np.all(np.isfinite(X), axis=1)
    Xs = np.where(finite[:, None], X, 0.0)
    S = np.diag([sigma**2 + bias**2, sigma**2 + bias**2, sigma**2])  # the bias is horizontal
    for c, model in enumerate(problem.models):
        _, J = project_with_jacobian(model, T[c], Xs)
        m = td.seen[c] & finite
        cov[c, m] += J[m] @ S @ np.swapaxes(J[m], 1, 2)
    return TargetData(td.uv, cov, td.seen, td.rows, td.epoch_of_row)


def bias_draws(track_id: np.ndarray, sigma_m: float, draws: int, rng: np.random.Generator) -> np.ndarray:
    """(E, 3, draws) simulated reference-point biases (m) of one camera: per track one horizontal offset, constant
    over its epochs, N(0, σ²) per horizontal axis (``AdjustmentSettings.reference_bias_sigma_m``)."""
    out = np.zeros((len(track_id), 3, draws))
    for tr in np.unique(track_id):
        out[track_id == tr, :2] = sigma_m * rng.standard_normal((2, draws))
    return out


def offset_sequences(t_s: np.ndarray, track_id: np.ndarray, sigma_m: float, tau_s: float, draws: int,
                     rng: np.random.Generator) -> np.ndarray:
    """(E, 3, draws) simulated offsets (m) of one camera: per track (epochs in time order) a stationary
    first-order Gauss–Markov sequence ``δ_k = φ δ_{k−1} + σ √(1 − φ²) ε``, ``φ = exp(−Δt/τ)``, δ₁ ~ N(0, σ²)."""
    out = np.zeros((len(t_s), 3, draws))
    for tr in np.unique(track_id):
        idx = np.flatnonzero(track_id == tr)
        idx = idx[np.argsort(t_s[idx], kind="stable")]
        prev = None
        for j in idx:
            eps = rng.standard_normal((3, draws))
            if prev is None:
                out[j] = sigma_m * eps
            else:
                phi = float(np.exp(-max(t_s[j] - t_s[prev], 0.0) / tau_s))
                out[j] = phi * out[prev] + sigma_m * np.sqrt(1.0 - phi * phi) * eps
            prev = j
    return out


def _offset_sandwich(problem: Problem, idx: np.ndarray, parts: list, Hpp: np.ndarray) -> np.ndarray:
    """(E', 3, 3) covariance the correlated centroid offsets add to the coupled white-noise estimate of the
    included epochs ``idx`` (module docstring): Monte Carlo of ``H⁻¹ Σ_c G_c δ_c``."""
    s, ep = problem.settings, problem.epochs
    rng = np.random.default_rng(0)  # a fixed seed: the same inputs state the same σ
    rhs = np.zeros((len(idx), 3, OFFSET_DRAWS))
    for m, J, W in parts:
        G = np.where(m[idx][:, None, None], np.swapaxes(J[idx], 1, 2) @ W[idx] @ J[idx], 0.0)
        delta = np.zeros((len(idx), 3, OFFSET_DRAWS))
        if s.offset_sigma_m:
            delta += offset_sequences(ep.t_s[idx], ep.track_id[idx], s.offset_sigma_m, s.offset_tau_s, OFFSET_DRAWS,
                                      rng)
        if s.reference_bias_sigma_m:
            delta += bias_draws(ep.track_id[idx], s.reference_bias_sigma_m, OFFSET_DRAWS, rng)
        rhs += G @ delta
    dx = _solve_coupled(problem, idx, Hpp, rhs).reshape(len(idx), 3, OFFSET_DRAWS)
    return dx @ np.swapaxes(dx, 1, 2) / OFFSET_DRAWS


def _graph(problem: Problem, T: np.ndarray | None, td: TargetData, included: np.ndarray, height: np.ndarray,
           robust: str, graph: gtsam.NonlinearFactorGraph) -> None:
    """Add the target factors of included epochs: frozen projections (T given) or projections on pose keys."""
    s, ep = problem.settings, problem.epochs
    obs = problem.observations
    sel = included[td.epoch_of_row]
    rows, e = td.rows[sel], td.epoch_of_row[sel]
    noise = factors.NoiseModels(robust, s.robust_k)
    if T is not None:
        factors.add_frozen_projections(graph, problem.models, T, obs.camera[rows], obs.uv_px[rows],
                                       obs.cov_px2[rows], [keys.target(int(j)) for j in e], noise)
    else:
        key_of_row = dict(zip(rows.tolist(), e.tolist()))
        factors.add_projections(graph, problem, rows, lambda r: keys.target(key_of_row[r]), noise)
    if s.motion_prior_sigma_a_m_s2 is not None:
        for tr in np.unique(ep.track_id):
            idx = np.flatnonzero((ep.track_id == tr) & included)
            idx = idx[np.argsort(ep.t_s[idx], kind="stable")]
            factors.add_motion_prior(graph, [keys.target(int(j)) for j in idx], ep.t_s[idx],
                                     s.motion_prior_sigma_a_m_s2, s.motion_max_gap_s)
    if height.any():
        factors.add_height_prior(graph, [keys.target(int(j)) for j in np.flatnonzero(height)],
                                 problem.ground_plane, s.height_prior_m, s.height_prior_sigma_m)
    if track_heights_on(problem):
        held = held_tracks(problem, included)
        for tr, i in track_index(problem).items():
            idx = np.flatnonzero((ep.track_id == tr) & included)
            if len(idx):
                factors.add_track_heights(graph, keys.track_height(i), [keys.target(int(j)) for j in idx],
                                          problem.ground_plane, height_prior(problem, tr, held),
                                          s.track_height_epoch_sigma_m)


def pose_jacobians(model, T_cam_world: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(N, 2, 6) d(uv)/d(δ) for GTSAM's Pose3 tangent δ of T_world_cam (central differences)."""
    pose = pose3_from_T_world_cam(invert(T_cam_world))
    J = np.empty((len(X), 2, 6))
    for k in range(6):
        d = np.zeros(6)
        d[k] = _POSE_STEP
        up = project_with_jacobian(model, invert(T_world_cam_from_pose3(pose.retract(d))), X)[0]
        dn = project_with_jacobian(model, invert(T_world_cam_from_pose3(pose.retract(-d))), X)[0]
        J[:, :, k] = (up - dn) / (2 * _POSE_STEP)
    return J


def _residual_tests(problem: Problem, T: np.ndarray, td: TargetData, X: np.ndarray, included: np.ndarray,
                    height: np.ndarray, heights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, list]:
    """Per epoch Σ whitened residual², dof (2n − 3 + height, + 1 for its track-height residual) and per-camera
    (mask, J_p, reweighted W). ``heights``: (E,) the solved height of each epoch's track (track heights on)."""
    E = X.shape[0]
    wsq = np.zeros(E)
    parts = []
    Xs = np.where(np.isfinite(X), X, 0.0)
    for c, model in enumerate(problem.models):
        proj, J = project_with_jacobian(model, T[c], Xs)
        m = td.seen[c] & included
        r = np.where(m[:, None], td.uv[c] - proj, 0.0)
        W = np.linalg.inv(td.cov[c])
        sq = np.einsum("ni,nij,nj->n", r, W, r)
        wsq += np.where(m, sq, 0.0)
        weight = robust_weight(np.sqrt(sq), problem.settings.robust, problem.settings.robust_k)
        parts.append((m, J, W * weight[:, None, None]))  # robustly reweighted, as the solution's information
    n = np.sum(td.seen & included[None], axis=0)
    dof = np.where(included, 2 * n - 3 + height.astype(int), 0)
    if track_heights_on(problem) and heights is not None:  # each epoch's height residual: one more observation
        a, b, c = problem.ground_plane
        r = (Xs[:, 2] - (a * Xs[:, 0] + b * Xs[:, 1] + c) - heights) / problem.settings.track_height_epoch_sigma_m
        wsq += np.where(included, r**2, 0.0)
        dof = np.where(included, dof + 1, 0)
    return wsq, dof, parts


def _start(problem: Problem, net: NetworkResult):
    """The stage-1 camera poses ``T_cam_world`` (C, 4, 4), the target data, which epochs are solved (and
    which get a height prior), and the targets' initial positions (E, 3) in the world frame (m)."""
    C = len(problem.camera_names)
    T = np.stack([invert(T_world_cam_from_pose3(net.values.atPose3(keys.camera(i)))) for i in range(C)])
    td = target_data(problem)
    included, height = select_epochs(problem)
    return T, td, included, height, initial_targets(problem, T, td, included)


def solve_frozen(problem: Problem, net: NetworkResult, vectorised: bool | None = None) -> TrajectorySolution:
    """Two-stage mode: targets with the stage-1 cameras frozen, camera covariance propagated.

    Independent epochs (no motion prior) are solved by ``epochs.solve_epochs`` (the same cost, all epochs at
    once); with a motion prior the coupled epochs go through GTSAM. ``vectorised`` overrides the choice.
    """
    s = problem.settings
    C = len(problem.camera_names)
    T, td, included, height, X0 = _start(problem, net)
    td_marginal = with_offset_marginal(problem, T, td, X0)
    if vectorised is None:
        vectorised = s.motion_prior_sigma_a_m_s2 is None and not track_heights_on(problem)
    iters = 0
    marg = None
    X = np.full_like(X0, np.nan)
    cov = np.full((len(X0), 3, 3), np.nan)
    values = None
    idx = np.flatnonzero(included)
    if included.any() and vectorised:
        hrow = None
        if height.any():
            n, d = factors.height_row(problem.ground_plane, s.height_prior_m)
            hrow = (n, d, s.height_prior_sigma_m)
        X[idx], cov[idx], iters = solve_epochs(problem.models, T, td.uv[:, idx], td_marginal.cov[:, idx],
                                               td.seen[:, idx], X0[idx], hrow, height[idx], s.robust, s.robust_k,
                                               max_iterations=s.max_iterations)
        td = td_marginal
    elif included.any():
        values = gtsam.Values()
        for j in idx:
            values.insert(keys.target(int(j)), gtsam.Point3(*X0[j]))
        insert_track_heights(problem, values, X0, included)
        graph = gtsam.NonlinearFactorGraph()
        _graph(problem, T, td, included, height, s.robust, graph)
        values, iters = optimize(graph, values, problem, "trajectory", gauss_newton_first=True)
        X[idx] = np.array([values.atPoint3(keys.target(int(j))) for j in idx])
        if s.covariances:
            marg = marginals(graph, values, "trajectory")
            cov[idx] = np.array([marg.marginalCovariance(keys.target(int(j))) for j in idx])
    heights = track_height_estimates(problem, values, marg, held_tracks(problem, included))
    h_epoch = epoch_heights(problem, heights)
    wsq, dof, parts = _residual_tests(problem, T, td, X, included, height, h_epoch)
    pose_cov = _pose_cov(net, C)
    if s.covariances and included.any() and not vectorised and (s.offset_sigma_m or s.reference_bias_sigma_m):
        Hpp = sum(np.where(m[idx][:, None, None], np.swapaxes(J[idx], 1, 2) @ W[idx] @ J[idx], 0.0)
                  for m, J, W in parts)
        cov[idx] = cov[idx] + _offset_sandwich(problem, idx, parts, Hpp)
        wsq, dof, _ = _residual_tests(problem, T, with_offset_marginal(problem, T, td, X), X, included, height,
                                      h_epoch)
    if s.covariances and included.any() and net.marginals is not None:
        cov = _propagate_cameras(problem, T, X, cov, included, parts, pose_cov)
    good = dof > 0
    red = int(dof[good].sum())
    sigma0 = float(np.sqrt(wsq[good].sum() / red)) if red > 0 else float("nan")
    return TrajectorySolution(included, X, cov, wsq, dof, sigma0, red, iters, T, pose_cov, values,
                              cheirality_warnings(problem, T, td, X, included), heights)


def cheirality_warnings(problem: Problem, T: np.ndarray, td: TargetData, X: np.ndarray,
                        included: np.ndarray) -> tuple[str, ...]:
    """A warning per camera that sees solved epochs behind it (depth <= 0): a wrong association or pose."""
    out = []
    for c, name in enumerate(problem.camera_names):
        m = td.seen[c] & included
        depth = X[m] @ T[c][2, :3] + T[c][2, 3]
        bad = int(np.sum(depth <= 0))
        if bad:
            out.append(f"{bad} target epoch(s) solved behind camera {name!r} (check the association and poses)")
    return tuple(out)


def _pose_cov(net: NetworkResult, C: int) -> np.ndarray:
    """(6C, 6C) joint covariance of the camera poses from the network marginals (zeros without marginals)."""
    if net.marginals is None:
        return np.zeros((6 * C, 6 * C))
    kv = gtsam.KeyVector([keys.camera(i) for i in range(C)])
    joint = net.marginals.jointMarginalCovariance(kv)
    out = np.zeros((6 * C, 6 * C))
    for a in range(C):
        for b in range(C):
            out[6 * a:6 * a + 6, 6 * b:6 * b + 6] = joint.at(keys.camera(a), keys.camera(b))
    return out


def _propagate_cameras(problem, T, X, cov, included, parts, pose_cov) -> np.ndarray:
    """Add ``A Σ_cam Aᵀ`` to each epoch's covariance, ``A = −H⁻¹ H_pc`` (first-order sensitivity to the cameras).

    Without a motion prior H is block diagonal and ``H⁻¹`` is each epoch's own covariance; with it, H (the
    targets' information: projections, motion and height priors) is sparse and A is solved exactly.
    """
    C = len(problem.models)
    idx = np.flatnonzero(included)
    Xs = X[idx]
    B = np.zeros((len(idx), 3, 6 * C))
    Hpp = np.zeros((len(idx), 3, 3))
    for c, (m, J, W) in enumerate(parts):
        Jd = pose_jacobians(problem.models[c], T[c], Xs)
        JtW = np.where(m[idx][:, None, None], np.swapaxes(J[idx], 1, 2) @ W[idx], 0.0)
        B[:, :, 6 * c:6 * c + 6] = JtW @ Jd
        Hpp += JtW @ J[idx]
    s = problem.settings
    if s.motion_prior_sigma_a_m_s2 is None and not track_heights_on(problem):
        A = -cov[idx] @ B
    else:
        A = -_solve_coupled(problem, idx, Hpp, B).reshape(len(idx), 3, 6 * C)
    out = cov.copy()
    out[idx] = cov[idx] + A @ pose_cov @ np.swapaxes(A, 1, 2)
    return out


def _solve_coupled(problem: Problem, idx: np.ndarray, Hpp: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(3E', k) point rows of the solution of ``H Y = B`` with H the sparse information of the included epochs
    ``idx`` (projections, height and motion priors, and the track height variables when on; B is zero in the
    height variables' rows)."""
    s, ep = problem.settings, problem.epochs
    n = len(idx)
    pos = np.full(len(ep.point_id), -1)
    pos[idx] = np.arange(n)
    blk = np.arange(3)

    def blocks(k: np.ndarray, l_: np.ndarray, v: np.ndarray):  # 3x3 blocks (k, l) with values v (m, 3, 3)
        rows.append(np.broadcast_to(3 * k[:, None, None] + blk[None, :, None], v.shape).ravel())
        cols.append(np.broadcast_to(3 * l_[:, None, None] + blk[None, None, :], v.shape).ravel())
        vals.append(v.ravel())

    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    blocks(np.arange(n), np.arange(n), Hpp)
    if s.height_prior_m is not None and problem.ground_plane is not None:
        _, height = select_epochs(problem)
        nrow, _ = factors.height_row(problem.ground_plane, s.height_prior_m)
        hk = np.flatnonzero(height[idx])
        blocks(hk, hk, np.broadcast_to(np.outer(nrow, nrow) / s.height_prior_sigma_m**2, (len(hk), 3, 3)))
    n_h = 0
    if track_heights_on(problem):  # the track height variables follow the 3n point unknowns
        nrow, _ = factors.height_row(problem.ground_plane, 0.0)
        w_e = 1.0 / s.track_height_epoch_sigma_m**2
        tracks = track_index(problem)
        hcol = np.array([3 * n + tracks[int(t)] for t in ep.track_id[idx]])
        n_h = len(tracks)
        blocks(np.arange(n), np.arange(n), np.broadcast_to(np.outer(nrow, nrow) * w_e, (n, 3, 3)))
        for u in range(3):
            rows.append(3 * np.arange(n) + u)
            cols.append(hcol)
            vals.append(np.full(n, -nrow[u] * w_e))
            rows.append(hcol)
            cols.append(3 * np.arange(n) + u)
            vals.append(np.full(n, -nrow[u] * w_e))
        rows.append(hcol)
        cols.append(hcol)
        vals.append(np.full(n, w_e))
        included = np.zeros(len(ep.track_id), bool)
        included[idx] = True
        held = held_tracks(problem, included)
        rows.append(3 * n + np.arange(n_h))
        cols.append(3 * n + np.arange(n_h))
        vals.append(np.array([height_prior(problem, t, held)[1] ** -2.0 for t in tracks]))
    triples, coefs = [], []
    for tr in np.unique(ep.track_id) if s.motion_prior_sigma_a_m_s2 is not None else ():
        sel = idx[ep.track_id[idx] == tr]
        sel = sel[np.argsort(ep.t_s[sel], kind="stable")]
        for a, b, c, coef in factors.motion_prior_rows(ep.t_s[sel], s.motion_max_gap_s):
            triples.append(pos[[sel[a], sel[b], sel[c]]])
            coefs.append(coef)
    if triples:
        K, Cf = np.array(triples), np.array(coefs) / s.motion_prior_sigma_a_m_s2
        for u in range(3):
            for v in range(3):
                blocks(K[:, u], K[:, v], (Cf[:, u] * Cf[:, v])[:, None, None] * np.eye(3))
    m = 3 * n + n_h
    H = coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(m, m))
    b = B.reshape(3 * n, -1)
    rhs = np.zeros((m, b.shape[1]))
    rhs[:3 * n] = b
    return splu(H.tocsc()).solve(rhs)[:3 * n]


def solve_joint(problem: Problem, net: NetworkResult) -> TrajectorySolution:
    """Joint mode: the cleaned network and every target epoch in one graph with free camera poses.

    With a motion prior the cameras come from that graph without the prior (``_joint_cameras``), and the
    trajectory is then solved with the prior through them, their joint covariance propagated (``solve_frozen``).
    The prior is a model of the person, not of the cameras: in one graph with free cameras its joint maximum a
    posteriori moves them towards poses where the images fit their noise better (the incidental-parameter bias
    of a smoother: its effective number of parameters depends on the cameras), which no initialisation or
    ordering removes. Measured on the synthetic rig at 10 000 epochs (bench_adjustment): the cameras moved by 13 σ
    of the network, 100 mm RMSE against 14 mm now; along straight constant-velocity lines, where the prior is
    exact, both still pitched by 1.6 mrad, 23 mm against 12 mm now. Without the prior every epoch has its own three
    coordinates and the images' information on the cameras is the epipolar part of each epoch, independent of
    the point part the prior then smooths, so the propagated covariance is first-order exact.
    """
    if problem.settings.motion_prior_sigma_a_m_s2 is not None:
        free = replace(problem, settings=replace(problem.settings, motion_prior_sigma_a_m_s2=None))
        joint, iters, moved = _joint_cameras(free, net, *_start(free, net)[1:])
        sol = solve_frozen(problem, joint)
        # each optimisation's own count: the caller asks whether one of them stopped at the iteration limit
        return replace(sol, iterations=max(iters, sol.iterations), warnings=moved + sol.warnings)
    s = problem.settings
    C = len(problem.camera_names)
    T1, td, included, height, X0 = _start(problem, net)
    joint, iters, moved = _joint_cameras(problem, net, td, included, height, X0)
    values, marg = joint.values, joint.marginals
    idx = np.flatnonzero(included)
    T = np.stack([invert(T_world_cam_from_pose3(values.atPose3(keys.camera(i)))) for i in range(C)])
    td = with_offset_marginal(problem, T1, td, X0)
    X = np.full_like(X0, np.nan)
    cov = np.full((len(X0), 3, 3), np.nan)
    X[idx] = np.array([values.atPoint3(keys.target(int(j))) for j in idx]).reshape(-1, 3)
    pose_cov = np.zeros((6 * C, 6 * C))
    heights = track_height_estimates(problem, values, marg, held_tracks(problem, included))
    wsq, dof, parts = _residual_tests(problem, T, td, X, included, height, epoch_heights(problem, heights))
    if s.covariances:
        pose_cov = _pose_cov(joint, C)
        if s.intrinsics == "fixed" and not track_heights_on(problem):
            # a target connects only to the cameras: Σ_p = H_pp⁻¹ + A Σ_cam Aᵀ exactly (Schur complement)
            hrow = None
            if height.any():
                n, d = factors.height_row(problem.ground_plane, s.height_prior_m)
                hrow = (n, d, s.height_prior_sigma_m)
            cov[idx] = np.linalg.inv(information(problem.models, T, td.uv[:, idx], td.cov[:, idx], td.seen[:, idx],
                                                 X[idx], hrow, height[idx], s.robust, s.robust_k))
            cov = _propagate_cameras(problem, T, X, cov, included, parts, pose_cov)
        elif len(idx):
            cov[idx] = np.array([marg.marginalCovariance(keys.target(int(j))) for j in idx])
    good = dof > 0
    red = int(dof[good].sum())
    sigma0 = float(np.sqrt(wsq[good].sum() / red)) if red > 0 else float("nan")
    return TrajectorySolution(included, X, cov, wsq, dof, sigma0, red, iters, T, pose_cov, values,
                              moved + cheirality_warnings(problem, T, td, X, included), heights)


def _joint_cameras(problem: Problem, net: NetworkResult, td: TargetData, included: np.ndarray, height: np.ndarray,
                   X0: np.ndarray) -> tuple[NetworkResult, int, tuple[str, ...]]:
    """The network and the included target epochs (``problem``'s own priors) in one graph with free cameras,
    started from the network solution and the targets' initial positions ``X0`` (E, 3; m, world frame; the rest
    as ``_start`` returns them). Returns the solution as a ``NetworkResult`` (values of every key, marginals when
    ``settings.covariances``), the iterations and the camera-shift warnings."""
    s = problem.settings
    graph, values, _ = network_graph(problem, net.rows, net.landmarks, s.robust, net.values)
    _graph(problem, None, td, included, height, s.robust, graph)
    for j in np.flatnonzero(included):
        values.insert(keys.target(int(j)), gtsam.Point3(*X0[j]))
    insert_track_heights(problem, values, X0, included)
    values, iters = optimize(graph, values, problem, "joint adjustment")
    marg = marginals(graph, values, "joint adjustment") if s.covariances else None
    joint = NetworkResult(values, net.landmarks, net.rows, net.flagged_rows, net.flagged_test, net.stats,
                          net.iterations, marg, net.final_iterations)
    return joint, iters, _camera_shift_warnings(problem, net, values)


def _camera_shift_warnings(problem: Problem, net: NetworkResult, values: gtsam.Values) -> tuple[str, ...]:
    """Warn when the joint solution moved a camera far beyond its network uncertainty (χ²₆ at 0.1 %).

    The targets' own models in the graph (height priors, track heights) or wrong associations can pull the free
    cameras; the motion prior stays out of it (``solve_joint``: it pulled them by 13 σ at 10 000 epochs).
    """
    if net.marginals is None:
        return ()
    out = []
    for i, name in enumerate(problem.camera_names):
        k = keys.camera(i)
        d = net.values.atPose3(k).localCoordinates(values.atPose3(k))
        m = float(d @ np.linalg.solve(net.marginals.marginalCovariance(k), d))
        if m > 22.46:
            out.append(f"joint adjustment moved camera {name!r} by {np.sqrt(m):.1f} sigma of the network solution: "
                       "the targets (association, height priors?) conflict with the network; use mode='two-stage'")
    return tuple(out)
