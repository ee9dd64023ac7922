"""Factor-level checks: k3 removal (the choice for Cal3DS2), Jacobians vs numerical differentiation, keys."""

from __future__ import annotations

import sys
from pathlib import Path

import gtsam
import numpy as np
import pytest

from photogrammetry.adjustment import AdjustmentSettings, factors, keys
from photogrammetry.adjustment.build import build_problem
from photogrammetry.adjustment.lens import _jacobian, cal3ds2, four_coefficient_model, remove_extra_terms
from photogrammetry.adjustment.network import marginals, solve_network
from photogrammetry.adjustment.trajectory import solve_frozen
from photogrammetry.errors import OptimizationError
from photogrammetry.poses import invert, pose3_from_T_world_cam

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import make_rig, observe  # noqa: E402


def _grid_points(rig, cam):
    u, v = np.meshgrid(np.linspace(5, 1018, 9), np.linspace(5, 762, 7))
    uv = np.column_stack([u.ravel(), v.ravel()])
    model = rig.calibrations[cam].camera
    xy = model.normalized_from_pixels(uv)
    Xc = np.column_stack([xy, np.ones(len(xy))]) * 8.0
    T_wc = invert(rig.T_cam_world[cam])
    return uv, Xc @ T_wc[:3, :3].T + T_wc[:3, 3]


def test_k3_removed_observations_project_exactly_through_cal3ds2():
    rig = make_rig(n_epochs=2, k3=-0.05)
    uv, X = _grid_points(rig, "left")
    model = rig.calibrations["left"].camera
    uv4, cov4 = remove_extra_terms(model, uv, np.broadcast_to(0.25 * np.eye(2), (len(uv), 2, 2)))
    cam = gtsam.PinholeCameraCal3DS2(pose3_from_T_world_cam(invert(rig.T_cam_world["left"])), cal3ds2(model))
    proj = np.array([cam.project(gtsam.Point3(*p)) for p in X])
    np.testing.assert_allclose(proj, uv4, atol=1e-6)
    # ignoring k3 (−0.05) would be wrong by ≈ 0.5 px at the image corners: the choice matters
    assert np.max(np.linalg.norm(proj - uv, axis=1)) > 0.3
    # covariance propagated: still ≈ isotropic 0.25 px² near the centre, positive definite everywhere
    assert np.all(np.linalg.eigvalsh(cov4) > 0)


def test_lens_jacobian_matches_numerical_map():
    rig = make_rig(n_epochs=2, k3=-0.05)
    model = rig.calibrations["right"].camera
    uv, _ = _grid_points(rig, "right")
    _, cov = remove_extra_terms(model, uv, np.broadcast_to(np.eye(2), (len(uv), 2, 2)))
    h = 1e-3
    J = np.empty((len(uv), 2, 2))
    for k in range(2):
        d = np.zeros(2)
        d[k] = h
        J[:, :, k] = (remove_extra_terms(model, uv + d, np.broadcast_to(np.eye(2), (len(uv), 2, 2)))[0]
                      - remove_extra_terms(model, uv - d, np.broadcast_to(np.eye(2), (len(uv), 2, 2)))[0]) / (2 * h)
    np.testing.assert_allclose(cov, J @ np.swapaxes(J, 1, 2), rtol=1e-4, atol=1e-6)
    xy = model.normalized_from_pixels(uv[:3])
    assert _jacobian(four_coefficient_model(model), xy).shape == (3, 2, 2)


def _numerical_check(factor, values: gtsam.Values, point_keys, pose_keys=()):
    """Compare the linearised factor's Jacobian with central differences of its whitened residual."""
    lin = gtsam.JacobianFactor(factor.linearize(values))
    A, b = lin.jacobian()
    ordering = list(lin.keys())
    h = 1e-6
    cols = []
    for k in ordering:
        dim = 6 if k in pose_keys else 3
        for i in range(dim):
            d = np.zeros(dim)
            d[i] = h
            plus, minus = gtsam.Values(values), gtsam.Values(values)
            if k in pose_keys:
                plus.update(k, values.atPose3(k).retract(d))
                minus.update(k, values.atPose3(k).retract(-d))
            else:
                plus.update(k, values.atPoint3(k) + d)
                minus.update(k, values.atPoint3(k) - d)
            bp = gtsam.JacobianFactor(factor.linearize(plus)).jacobian()[1]
            bm = gtsam.JacobianFactor(factor.linearize(minus)).jacobian()[1]
            cols.append(-(bp - bm) / (2 * h))  # b = −whitened residual
    np.testing.assert_allclose(A, np.column_stack(cols), rtol=1e-5, atol=1e-6)


def test_motion_and_height_prior_jacobians_match_numerical():
    rng = np.random.default_rng(0)
    ks = [keys.target(i) for i in range(3)]
    values = gtsam.Values()
    for k in ks:
        values.insert(k, gtsam.Point3(*rng.normal(0, 3, 3)))
    graph = gtsam.NonlinearFactorGraph()
    assert factors.add_motion_prior(graph, ks, np.array([0.0, 0.1, 0.25]), 1.0, 1.0) == 1
    factors.add_height_prior(graph, ks[:1], (0.01, -0.02, 0.3), 1.0, 0.05)
    for i in range(graph.size()):
        _numerical_check(graph.at(i), values, ks)
    # the motion prior is exact: a constant-velocity track has zero error, any acceleration costs
    const = gtsam.Values()
    for k, t in zip(ks, (0.0, 0.1, 0.25)):
        const.insert(k, gtsam.Point3(1.0 + 2 * t, -t, 0.5))
    assert graph.at(0).error(const) < 1e-20


def test_projection_factor_jacobians_match_numerical():
    rig = make_rig(n_epochs=2)
    model = rig.calibrations["left"].camera
    pose = pose3_from_T_world_cam(invert(rig.T_cam_world["left"]))
    values = gtsam.Values()
    values.insert(keys.camera(0), pose)
    values.insert(keys.target(0), gtsam.Point3(0.3, 7.0, 1.1))
    noise = factors.NoiseModels("none", 1.345)  # a robust weight would change with the residual
    f = gtsam.GenericProjectionFactorCal3DS2(np.array([500.0, 400.0]), noise.pixel(0.25 * np.eye(2)), keys.camera(0),
                                             keys.target(0), cal3ds2(model))
    _numerical_check(f, values, [keys.target(0)], pose_keys=[keys.camera(0)])


def test_keys_and_singular_marginals_raise_optimization_error():
    assert keys.describe(keys.camera(1)) == "x1" and keys.describe(keys.target(12)) == "p12"
    graph = gtsam.NonlinearFactorGraph()  # one ray: the point's depth and the pose are free
    graph.add(gtsam.GenericProjectionFactorCal3DS2(np.array([1.0, 2.0]), gtsam.noiseModel.Isotropic.Sigma(2, 1.0),
                                                   keys.camera(0), keys.target(0), gtsam.Cal3DS2()))
    values = gtsam.Values()
    values.insert(keys.camera(0), gtsam.Pose3())
    values.insert(keys.target(0), gtsam.Point3(0, 0, 5))
    with pytest.raises(OptimizationError, match="x0|p0"):
        marginals(graph, values, "test")


@pytest.mark.parametrize("robust", ["huber", "cauchy"])
def test_vectorised_epochs_equal_gtsam_on_the_same_factors(robust):
    rig = make_rig(n_epochs=40, seed=2)
    rng = np.random.default_rng(3)
    obs = observe(rig, rng)
    uv = np.array(obs.uv_px)
    uv[np.flatnonzero(obs.kind == "target")[::9]] += 6.0  # some outliers for the kernel to act on
    obs = type(obs)(obs.camera_names, obs.camera, obs.frame, obs.t_s, obs.point_id, obs.kind, uv, obs.cov_px2)
    settings = AdjustmentSettings(robust=robust, height_prior_m=1.0, height_prior_sigma_m=0.05,
                                  relative_tolerance=1e-12)
    problem = build_problem(obs, rig.calibrations, rig.control_points(rng), settings)
    net, _ = solve_network(problem)
    a = solve_frozen(problem, net, vectorised=True)
    b = solve_frozen(problem, net, vectorised=False)
    ok = a.included
    assert np.sum(ok & (problem.epochs.n_views == 1)) > 0
    np.testing.assert_allclose(a.xyz_m[ok], b.xyz_m[ok], atol=1e-6)
    np.testing.assert_allclose(a.cov_m2[ok], b.cov_m2[ok], rtol=1e-2, atol=1e-7)  # m², σ ≈ 1e-2 m


def test_joint_epoch_covariances_equal_gtsam_marginals():
    """The Schur-complement covariances of the joint mode equal gtsam.Marginals on the same graph."""
    from photogrammetry.adjustment import trajectory as tj
    from photogrammetry.adjustment.network import network_graph

    rig = make_rig(n_epochs=40, seed=2)
    rng = np.random.default_rng(3)
    obs = observe(rig, rng)
    problem = build_problem(obs, rig.calibrations, rig.control_points(rng),
                            AdjustmentSettings(mode="joint", height_prior_m=1.0))
    net, _ = solve_network(problem)
    sol = tj.solve_joint(problem, net)
    td = tj.target_data(problem)
    included, height = tj.select_epochs(problem)
    graph, _, _ = network_graph(problem, net.rows, net.landmarks, problem.settings.robust, net.values)
    tj._graph(problem, None, td, included, height, problem.settings.robust, graph)
    marg = gtsam.Marginals(graph, sol.values)
    idx = np.flatnonzero(included)
    ref = np.array([marg.marginalCovariance(keys.target(int(j))) for j in idx])
    np.testing.assert_allclose(sol.cov_m2[idx], ref, rtol=1e-6, atol=1e-12)
