"""The plan's information is the adjustment's: its covariance equals GTSAM's marginal of the same factors
(``adjustment.factors``: frozen projections, track heights, constant-velocity prior) on the synthetic track."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from photogrammetry.adjustment import factors, keys
from photogrammetry.planning.grid import PixelNoise, camera_terms, ground_point
from photogrammetry.planning.precision import TrackModel, point_covariance
from tests.planning._rig import rig_site


@pytest.mark.parametrize("names", [("left", "right"), ("left",)])
@pytest.mark.parametrize("motion", [False, True])
def test_plan_covariance_equals_the_graphs_marginal(tmp_path, names, motion):
    site = rig_site(tmp_path)
    X = ground_point(site, 0.4, 10.0, 1.6)
    model = TrackModel(10.0, 21, 0.5, (1.6, 0.12), 0.03)
    terms = camera_terms(site, X, names, PixelNoise(1.0, 0.015))
    planned = point_covariance(terms, np.array([0.0, 0.0, 1.0]), model, motion)

    cams = [c for c in site.cameras if c.name in names]
    N = model.n_epochs
    point_keys = [keys.target(k) for k in range(N)]
    graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
    noise = factors.NoiseModels("none", 1.0)
    for cam, term in zip(cams, terms):
        uv = np.repeat(cam.project(X[None]), N, axis=0)
        factors.add_frozen_projections(graph, [cam.camera], cam.T_cam_world[None], np.zeros(N, int), uv,
                                       np.repeat(term.R[None], N, axis=0), point_keys, noise)
    factors.add_track_heights(graph, keys.track_height(0), point_keys, site.ground_plane, model.height_prior_m,
                              model.height_epoch_sigma_m)
    if motion:
        factors.add_motion_prior(graph, point_keys, np.arange(N) / model.fps, model.motion_sigma_a_m_s2, 1.0)
    for k in point_keys:
        values.insert(k, gtsam.Point3(*X))
    values.insert(keys.track_height(0), np.array([1.6]))
    marginal = gtsam.Marginals(graph, values).marginalCovariance(point_keys[N // 2])
    np.testing.assert_allclose(planned, marginal, rtol=1e-6, atol=1e-12)
