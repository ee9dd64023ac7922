"""N-view triangulation with σ and one-view points on a plane, against synthetic truth."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.multiview import Plane, triangulate_points
from photogrammetry.observations import Observations

sys.path.insert(0, str(Path(__file__).parent))
from _posed_cameras import ring, scene_points  # noqa: E402

CAMS = ring(4)
NAMES = [c.name for c in CAMS]


def _observe(X, sigma_px, seed=0, views=(2, 4)):
    """Each point seen by a random subset of ``views`` cameras, Gaussian pixel noise of ``sigma_px``."""
    rng = np.random.default_rng(seed)
    rows = []
    for j, x in enumerate(X):
        for c in rng.choice(len(CAMS), rng.integers(views[0], views[1] + 1), replace=False):
            uv = CAMS[c].project(x[None])[0] + rng.normal(0, sigma_px, 2) * (sigma_px > 0)
            rows.append((NAMES[c], -1, 0.0, f"p{j}", "tie", uv[0], uv[1], max(sigma_px, 0.5)))
    return Observations.from_rows(NAMES, rows)


def _nees(res, X, dims=(0, 1, 2)):
    e = (res.xyz - X)[:, dims]
    C = res.cov[:, dims][:, :, dims]
    return np.einsum("ni,nij,nj->n", e, np.linalg.inv(C), e)


def test_exact_pixels_give_exact_points():
    X = scene_points(40)
    res = triangulate_points(CAMS, _observe(X, 0.0))
    assert set(res.status) == {"multi-view"}
    np.testing.assert_allclose(res.xyz, X, atol=1e-8)
    assert np.nanmax(res.rms_px) < 1e-6


def test_stated_sigma_is_honest_over_many_trials():
    """NEES ≈ 3 (dof) over 1500 random points and noise draws; errors at the size σ predicts; the whitened
    residuals match the injected noise (χ² with 2k − 3 dof per point)."""
    X = scene_points(1500, seed=7)
    sigma = 0.8
    obs = _observe(X, sigma, seed=11)
    res = triangulate_points(CAMS, obs)
    nees = _nees(res, X)
    assert 2.75 < nees.mean() < 3.25 and 0.95 < np.mean(nees < 7.81) / 0.95 < 1.03  # χ²₃ 95 % quantile 7.81
    chi2 = np.sum(res.residual_px**2) / sigma**2
    assert abs(chi2 / np.sum(2 * res.n_views - 3) - 1) < 0.05
    assert np.sqrt(np.mean(np.sum((res.xyz - X) ** 2, axis=1))) < 0.05  # m, at 20 m with 0.8 px


def test_one_view_points_on_a_plane_with_honest_sigma():
    X = scene_points(1500, seed=3)
    X[:, 2] = 0.0
    sigma = 0.8
    res = triangulate_points(CAMS, _observe(X, sigma, seed=2, views=(1, 1)), Plane.parse("z=0"))
    assert set(res.status) == {"on-plane"} and np.all(res.n_views == 1)
    np.testing.assert_array_equal(res.xyz[:, 2], 0.0)
    assert np.all(res.cov[:, 2] == 0)
    nees = _nees(res, X, (0, 1))
    assert 1.8 < nees.mean() < 2.2
    exact = triangulate_points(CAMS, _observe(X[:20], 0.0, views=(1, 1)), Plane.parse("z = 0"))
    np.testing.assert_allclose(exact.xyz, X[:20], atol=1e-7)


def test_unsolved_points_are_reported_with_the_reason():
    X = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 0.5]])
    obs = _observe(X, 0.0, views=(1, 1))
    res = triangulate_points(CAMS, obs)
    assert list(res.status) == ["one view", "one view"] and np.all(np.isnan(res.xyz))
    assert not res.solved.any() and np.all(np.isnan(res.rms_px))
    # a plane above every camera is met behind them
    res = triangulate_points(CAMS, obs, Plane.parse("z=100"))
    assert all("behind the camera" in s for s in res.status)


@pytest.mark.parametrize("text", ["z", "w=0", "z=abc", "z=1=2", ""])
def test_bad_plane_text(text):
    with pytest.raises(InputError, match="AXIS=VALUE"):
        Plane.parse(text)


def test_cameras_must_match_the_observations():
    obs = _observe(scene_points(3), 0.0)
    with pytest.raises(InputError, match="are not"):
        triangulate_points(CAMS[:3], obs)


def test_no_observations_no_points():
    res = triangulate_points(CAMS, Observations.empty(NAMES))
    assert res.xyz.shape == (0, 3) and len(res.status) == 0
