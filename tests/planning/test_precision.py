"""The plan's covariance against closed forms and Monte Carlo re-solves on a rig of known geometry."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from photogrammetry.adjustment.trajectory import offset_sequences
from photogrammetry.planning.grid import PixelNoise, camera_terms, ground_point, predict
from photogrammetry.planning.precision import CameraTerm, TrackModel, information, point_covariance, pose_jacobian
from photogrammetry.poses import T_world_cam_from_pose3, invert, pose3_from_T_world_cam
from photogrammetry.triangulation import project_with_jacobian
from tests.planning._rig import rig_site

UP = np.array([0.0, 0.0, 1.0])
# a track model whose height terms are loose enough to leave the two views alone (σ 1 km)
LOOSE = TrackModel(fps=10.0, n_epochs=3, motion_sigma_a_m_s2=None, height_prior_m=(1.6, 1e3), height_epoch_sigma_m=1e3)


def _triangulate(cams, uv):
    """Linear least-squares point from the pixels of undistorted cameras (DLT over the views)."""
    A = []
    for cam, (u, v) in zip(cams, uv):
        P = cam.camera.K @ cam.T_cam_world[:3]
        A += [u * P[2] - P[0], v * P[2] - P[1]]
    X = np.linalg.svd(np.array(A))[2][-1]
    return X[:3] / X[3]


def test_two_view_covariance_matches_monte_carlo_triangulation(tmp_path):
    site = rig_site(tmp_path)
    X = ground_point(site, 0.5, 10.0, 1.6)
    sigma = 0.7
    terms = [CameraTerm(project_with_jacobian(c.camera, c.T_cam_world, X[None])[1][0], sigma**2 * np.eye(2))
             for c in site.cameras]
    predicted = point_covariance(terms, UP, LOOSE, motion=False)
    rng = np.random.default_rng(1)
    clean = [c.project(X[None])[0] for c in site.cameras]
    draws = np.array([_triangulate(site.cameras, [p + sigma * rng.standard_normal(2) for p in clean])
                      for _ in range(4000)])
    empirical = np.cov(draws.T)
    # 4000 draws: σ of a sample variance ≈ √(2/4000) ≈ 2.2 %; 8 % is 3.5 of those
    np.testing.assert_allclose(np.sqrt(np.diag(predicted)), np.sqrt(np.diag(empirical)), rtol=0.08)
    assert np.linalg.norm(draws.mean(axis=0) - X) < 3 * np.sqrt(np.trace(predicted) / len(draws)) + 1e-3


def test_depth_sigma_of_a_parallel_pair_is_the_textbook_closed_form(tmp_path):
    """σZ = √2 Z² σ / (B f) for a point midway between two parallel cameras (docs: the rule of thumb)."""
    text = """
[cameras.a]
size_px = [1024, 768]
f_px = 1300.0
position_m = [-1.0, 0.0, 1.6]
yaw_deg = 0.0
pitch_deg = 0.0
[cameras.b]
size_px = [1024, 768]
f_px = 1300.0
position_m = [1.0, 0.0, 1.6]
yaw_deg = 0.0
pitch_deg = 0.0
"""
    from photogrammetry.planning.rig import read_rig
    from tests.planning._rig import write_rig

    site = read_rig(write_rig(tmp_path, text))
    Z, sigma = 12.0, 0.5
    X = np.array([0.0, Z, 1.6])
    terms = [CameraTerm(project_with_jacobian(c.camera, c.T_cam_world, X[None])[1][0], sigma**2 * np.eye(2))
             for c in site.cameras]
    cov = point_covariance(terms, UP, LOOSE, motion=False)
    assert np.sqrt(cov[1, 1]) == pytest.approx(np.sqrt(2) * Z**2 * sigma / (2.0 * 1300.0), rel=1e-3)


def test_one_view_cell_is_the_ray_cut_at_the_height_with_the_heights_error(tmp_path):
    """One camera, exact pixels: the error is the height's along the ray, a = d / (n · d) per metre of height
    (``coverage.add_height_systematic``); one view observes no height, so the track's height stays at its prior
    and the epoch's own bob adds to it."""
    site = rig_site(tmp_path)
    cam = site.cameras[0]
    X = ground_point(site, 0.0, 9.0, 1.6)
    J = project_with_jacobian(cam.camera, cam.T_cam_world, X[None])[1][0]
    model = TrackModel(10.0, 21, None, (1.6, 0.10), 0.03)
    cov = point_covariance([CameraTerm(J, 1e-8 * np.eye(2))], UP, model, motion=False)
    h_var = 0.03**2 + 0.10**2
    d = X - (-cam.T_cam_world[:3, :3].T @ cam.T_cam_world[:3, 3])
    a = d / d[2]
    np.testing.assert_allclose(cov, h_var * np.outer(a, a), rtol=1e-4, atol=1e-9)


def test_offset_sandwich_equals_monte_carlo_of_the_adjustments_offset_model(tmp_path):
    """The closed-form Cov(H⁻¹ G δ) against draws of ``trajectory.offset_sequences`` (the adjustment's generator)."""
    site = rig_site(tmp_path)
    X = ground_point(site, 0.0, 10.0, 1.6)
    model = TrackModel(10.0, 31, 0.5, (1.6, 0.12), 0.03, offset_sigma_m=0.02, offset_tau_s=0.5)
    terms = camera_terms(site, X, ("left", "right"), PixelNoise(1.0, 0.0))
    white = point_covariance(terms, UP, replace(model, offset_sigma_m=0.0), motion=True)
    full = point_covariance(terms, UP, model, motion=True)
    H = information(terms, UP, model, motion=True).toarray()
    N, mid, draws = model.n_epochs, model.n_epochs // 2, 6000
    rng = np.random.default_rng(3)
    t = np.arange(N) / model.fps
    rhs = np.zeros((3 * N + 1, draws))
    for term in terms:
        G = term.J.T @ np.linalg.inv(term.R) @ term.J
        delta = offset_sequences(t, np.zeros(N, int), 0.02, 0.5, draws, rng)  # (N, 3, draws)
        rhs[:3 * N] += np.einsum("ij,njd->nid", G, delta).reshape(3 * N, draws)
    dx = np.linalg.solve(H, rhs)[3 * mid:3 * mid + 3]
    mc = dx @ dx.T / draws
    np.testing.assert_allclose(np.diag(full - white), np.diag(mc), rtol=0.1)  # σ of a variance ≈ 1.8 %


def test_camera_term_matches_monte_carlo_of_perturbed_poses(tmp_path):
    """Exact pixels, cameras drawn from their pose covariance: the triangulated point's spread is A Σ Aᵀ."""
    site = rig_site(tmp_path)
    rng = np.random.default_rng(5)
    L = rng.standard_normal((6, 6)) * np.array([1e-3] * 3 + [1e-2] * 3)
    cov6 = L @ L.T / 6 + np.diag([1e-7] * 3 + [1e-5] * 3)
    site = replace(site, pose_cov={c.name: cov6 for c in site.cameras})
    X = ground_point(site, 0.3, 10.0, 1.6)
    terms = camera_terms(site, X, ("left", "right"), PixelNoise(0.5, 0.0))
    pose_only = point_covariance(terms, UP, LOOSE, motion=False) - point_covariance(
        [CameraTerm(t.J, t.R) for t in terms], UP, LOOSE, motion=False)
    clean = [c.project(X[None])[0] for c in site.cameras]
    chol = np.linalg.cholesky(cov6)
    draws = []
    for _ in range(3000):
        moved = []
        for c in site.cameras:
            pose = pose3_from_T_world_cam(invert(c.T_cam_world)).retract(chol @ rng.standard_normal(6))
            moved.append(replace(c, T_cam_world=invert(T_world_cam_from_pose3(pose))))
        draws.append(_triangulate(moved, clean))
    np.testing.assert_allclose(np.sqrt(np.diag(pose_only)), np.std(np.array(draws), axis=0), rtol=0.08)


def test_pose_jacobian_matches_the_projection_of_a_moved_camera(tmp_path):
    site = rig_site(tmp_path)
    cam = site.cameras[1]
    X = ground_point(site, 0.0, 10.0, 1.6)
    J = pose_jacobian(cam.camera, cam.T_cam_world, X)
    d = np.array([2e-4, -1e-4, 3e-4, 1e-3, -2e-3, 5e-4])
    pose = pose3_from_T_world_cam(invert(cam.T_cam_world)).retract(d)
    moved = project_with_jacobian(cam.camera, invert(T_world_cam_from_pose3(pose)), X[None])[0][0]
    np.testing.assert_allclose(moved - cam.project(X[None])[0], J @ d, atol=2e-3)  # second order: ~1e-3 px


def test_motion_prior_shrinks_white_noise_but_not_a_constant_bias(tmp_path):
    site = rig_site(tmp_path)
    X = ground_point(site, 0.0, 10.0, 1.6)
    model = TrackModel(10.0, 61, 0.5, (1.6, 0.12), 0.03)
    names = ("left", "right")
    white, motion = predict(site, X, names, PixelNoise(2.0, 0.0), model)
    assert motion[0, 0] < 0.7 * white[0, 0] and motion[1, 1] < 0.7 * white[1, 1]
    # a bias constant over the track has zero second differences: the prior passes it through unchanged
    white_b, motion_b = predict(site, X, names, PixelNoise(2.0, 0.0), replace(model, bias_sigma_m=0.05))
    np.testing.assert_allclose(np.diag(motion_b - motion)[:2], np.diag(white_b - white)[:2], rtol=0.05)
    assert np.diag(motion_b - motion)[:2].min() > 0.05**2 / 4


def test_bad_track_model_is_refused():
    with pytest.raises(ValueError, match="odd"):
        TrackModel(10.0, 10, None, (1.6, 0.1), 0.03)
    with pytest.raises(ValueError, match="frame rate"):
        TrackModel(0.0, 11, None, (1.6, 0.1), 0.03)
