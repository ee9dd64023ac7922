"""The head as the reference point: a sphere's silhouette top moved to the image of its centre, and the
person's height as a variable of each track (one-camera epochs cut at it, with honest σ).

Synthetic ground truth: heads are exact spheres imaged by the synthetic rig (their silhouette top found by
sampling the sphere's surface); tracks walk at a constant height with pixel noise only.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.adjustment.build import build_problem
from photogrammetry.adjustment.network import solve_network
from photogrammetry.adjustment.problem import AdjustmentSettings
from photogrammetry.adjustment.trajectory import _residual_tests, _solve_coupled, solve_frozen, target_data
from photogrammetry.association import target_id
from photogrammetry.observations import Observations
from photogrammetry.observe.head import head_centre_observations
from photogrammetry.observe.one_person import rays_meet

sys.path.insert(0, str(Path(__file__).parent))
from _adjustment_helpers import solve  # noqa: E402
from _synthetic_rig import CAMERAS, make_rig, observe  # noqa: E402

RADIUS = 0.09


def _sphere_top_px(rig, camera: str, centre: np.ndarray, radius: float) -> np.ndarray:
    """(u, v) of the topmost image point of a sphere: the image of its centre's column, min v over its surface."""
    g = np.random.default_rng(0).normal(size=(20000, 3))
    surface = centre + radius * g / np.linalg.norm(g, axis=1, keepdims=True)
    uv, _ = rig.project(camera, surface)
    c, _ = rig.project(camera, centre[None])
    return np.array([c[0, 0], np.min(uv[:, 1])])


def test_silhouette_top_moved_to_the_image_of_the_head_centre():
    rig = make_rig(n_epochs=20, seed=1)
    rows, centres = [], {}
    for tr in rig.tracks:
        for j in range(0, 20, 4):
            centre = tr.xyz_m[j] + np.array([0.0, 0.0, 0.6])  # a head centre 1.6 m above the ground
            pid = target_id(tr.track_id, tr.t_s[j])
            centres[pid] = centre
            for cam in CAMERAS:
                u, v = _sphere_top_px(rig, cam, centre, RADIUS)
                rows.append((cam, int(tr.frame[j]), float(tr.t_s[j]), pid, "target", u, v, 0.5))
    obs = Observations.from_rows(CAMERAS, rows)
    out, info = head_centre_observations(obs, rig.stereo, radius_m=RADIUS)
    assert info["depth_from"] == {"pair": len(obs)}
    T_left = rig.T_cam_world["left"]
    for cam_i, cam in enumerate(CAMERAS):
        sel = out.camera == cam_i
        truth = np.array([rig.project(cam, centres[p][None])[0][0] for p in out.point_id[sel]])
        raw = obs.uv_px[sel]
        assert np.max(np.abs(raw[:, 1] - truth[:, 1])) > 8.0  # the top is far from the centre's image
        assert np.max(np.abs(out.uv_px[sel] - truth)) < 0.3  # moved onto it
    left, right = out.of_camera("left"), out.of_camera("right")
    X = rays_meet(rig.stereo, rig.calibrations["left"].camera.normalized_from_pixels(left.uv_px),
                  rig.calibrations["right"].camera.normalized_from_pixels(right.uv_px))
    world = (X - T_left[:3, 3]) @ T_left[:3, :3]
    err = world - np.array([centres[p] for p in left.point_id])
    assert np.max(np.linalg.norm(err, axis=1)) < 0.02
    assert np.all(out.cov_px2[:, 1, 1] > obs.cov_px2[:, 1, 1])  # the radius' spread is in the σ


def _second_half_left_only(obs: Observations, rig, track_id: int) -> Observations:
    tr = next(t for t in rig.tracks if t.track_id == track_id)
    late = {target_id(track_id, t) for t in tr.t_s[len(tr.t_s) // 2:]}
    drop = (obs.kind == "target") & (obs.camera == CAMERAS.index("right")) & np.isin(obs.point_id, list(late))
    return obs.select(~drop)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_one_camera_epochs_cut_at_the_tracks_estimated_height_are_honest(seed):
    rig = make_rig(n_epochs=80, seed=seed, smooth_turns=True)  # walkers that turn, not reverse instantly
    rng = np.random.default_rng(100 + seed)
    obs = _second_half_left_only(observe(rig, rng, sigma_target_px=0.5), rig, 1)
    cps = [cp for cp in rig.control_points() if cp.coords[2] == 0.0]  # the ground people walk on
    res = solve(rig, obs, cps, motion_prior_sigma_a_m_s2=0.5, track_height_prior_m=(1.6, 0.3),
                track_height_epoch_sigma_m=0.01)
    tr = res.trajectory(1)
    truth = next(t for t in rig.tracks if t.track_id == 1)
    pos = {int(f): i for i, f in enumerate(truth.frame)}
    err = tr.xyz_m - truth.xyz_m[[pos[int(f)] for f in tr.frame]]
    one = tr.n_views == 1
    assert one.sum() >= 35  # every one-camera epoch of the second half is solved
    assert res.qc["track_heights_m"]["1"]["height_m"] == pytest.approx(1.0, abs=0.02)  # the prior said 1.6
    h = np.hypot(err[one, 0], err[one, 1])
    sigma_h = np.sqrt(tr.cov_m2[one, 0, 0] + tr.cov_m2[one, 1, 1])
    # the ray from 3 m up meets the 1 m plane at 11°: 1 cm of height is 5 cm of range; the errors are what σ says
    assert np.sqrt(np.mean(h**2)) < min(0.08, 1.5 * np.sqrt(np.mean(sigma_h**2)))
    nees = np.einsum("ni,nij,nj->n", err[one], np.linalg.inv(tr.cov_m2[one]), err[one]) / 3
    assert 0.2 < np.mean(nees) < 2.5


@pytest.mark.parametrize("motion_sigma", [0.5, None])
def test_sparse_information_with_track_heights_matches_gtsam_marginals(motion_sigma):
    """The sparse solve that propagates camera and offset covariances (``_solve_coupled``) must hold the same
    information as the graph: its inverse's point blocks are GTSAM's marginals (frozen cameras), with the motion
    prior and without it (then no motion rows at all)."""
    rig = make_rig(n_epochs=30, seed=5, smooth_turns=True)
    obs = _second_half_left_only(observe(rig, np.random.default_rng(7)), rig, 1)
    cps = [cp for cp in rig.control_points() if cp.coords[2] == 0.0]
    settings = AdjustmentSettings(motion_prior_sigma_a_m_s2=motion_sigma, track_height_prior_m=(1.6, 0.3),
                                  track_height_epoch_sigma_m=0.02, robust="none")
    problem = build_problem(obs, rig.calibrations, cps, settings)
    net, _ = solve_network(problem)
    net = type(net)(net.values, net.landmarks, net.rows, net.flagged_rows, net.flagged_test, net.stats,
                    net.iterations, None)  # no camera covariance: the marginals alone
    sol = solve_frozen(problem, net)
    td = target_data(problem)
    idx = np.flatnonzero(sol.included)
    _, _, parts = _residual_tests(problem, sol.T_cam_world, td, sol.xyz_m, sol.included, np.zeros_like(sol.included))
    Hpp = sum(np.where(m[idx][:, None, None], np.swapaxes(J[idx], 1, 2) @ W[idx] @ J[idx], 0.0) for m, J, W in parts)
    eye = np.broadcast_to(np.eye(3 * len(idx)).reshape(len(idx), 3, -1), (len(idx), 3, 3 * len(idx)))
    inv = _solve_coupled(problem, idx, Hpp, np.ascontiguousarray(eye))
    blocks = np.array([inv[3 * k:3 * k + 3, 3 * k:3 * k + 3] for k in range(len(idx))])
    assert np.allclose(blocks, sol.cov_m2[idx], rtol=0.02, atol=1e-7)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_track_only_one_camera_sees_is_held_at_the_prior_height_with_the_priors_sigma(seed):
    """One view does not observe a height: the track's height is the prior's mean (not what the motion prior
    would make of it) and the prior's σ, one error for the whole track, is in every epoch's covariance."""
    from photogrammetry.adjustment.single_view import solve_with_single_views

    rig = make_rig(n_epochs=60, seed=seed, smooth_turns=True)
    rng = np.random.default_rng(200 + seed)
    obs = observe(rig, rng, sigma_target_px=0.5)
    lone = (obs.kind == "target") & (obs.camera == CAMERAS.index("right")) & np.char.startswith(
        obs.point_id.astype(str), "trk1@")
    obs = obs.select(~lone)
    cps = [cp for cp in rig.control_points() if cp.coords[2] == 0.0]
    prior = (1.0 + rng.normal(0, 0.1), 0.1)  # the walkers' true point is 1.0 m up: the prior errs by its σ
    settings = AdjustmentSettings(motion_prior_sigma_a_m_s2=0.5, track_height_prior_m=prior,
                                  track_height_epoch_sigma_m=0.01)
    sol = solve_with_single_views(obs, rig.calibrations, cps, settings, None, True, None, None, None)
    assert sol.result.qc["track_heights_m"]["1"]["height_m"] == pytest.approx(prior[0], abs=1e-3)
    assert sol.result.qc["track_heights_m"]["1"]["sigma_m"] == pytest.approx(0.1)
    tr = next(t for t in sol.trajectories if t.track_id == 1)
    truth = next(t for t in rig.tracks if t.track_id == 1)
    pos = {int(f): i for i, f in enumerate(truth.frame)}
    err = tr.xyz_m - truth.xyz_m[[pos[int(f)] for f in tr.frame]]
    seen = (obs.kind == "target") & np.char.startswith(obs.point_id.astype(str), "trk1@")
    assert np.all(tr.n_views == 1) and len(tr) == seen.sum() > 30  # every epoch the left camera saw
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(tr.cov_m2), err) / 3
    assert 0.05 < np.mean(nees) < 3.0  # one common height error: NEES/dof about (δ/σ)², honest in the mean
    z = err[:, 2] / np.sqrt(tr.cov_m2[:, 2, 2])
    assert np.all(np.abs(z) < 4.0)
