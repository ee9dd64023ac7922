"""The silhouette-centroid offset: its Gauss–Markov model, its estimation, and honest σ under a motion prior.

Synthetic ground truth: offsets drawn from the model itself are imaged by the synthetic rig; the white-noise
adjustment then states σ far below its error (the constant-velocity prior averages a correlated error as if it
were white), while the sandwich covariance with the offset process is honest and the estimate is unchanged.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.adjustment.trajectory import offset_sequences
from photogrammetry.observe.centroid_offset import fit_exponential, lag_correlation

sys.path.insert(0, str(Path(__file__).parent))
from _adjustment_helpers import score, solve  # noqa: E402
from _synthetic_rig import CAMERAS, make_rig, observe  # noqa: E402


def test_offset_sequences_are_stationary_with_exponential_correlation():
    t = np.arange(400) * 0.04
    d = offset_sequences(t, np.zeros(400, int), 0.03, 0.5, 400, np.random.default_rng(1))
    assert d.shape == (400, 3, 400)
    assert np.std(d[0]) == pytest.approx(0.03, rel=0.1)
    assert np.std(d[-1]) == pytest.approx(0.03, rel=0.1)
    lag = 12  # 0.48 s
    rho = np.mean(d[lag:] * d[:-lag]) / np.mean(d * d)
    assert rho == pytest.approx(np.exp(-0.48 / 0.5), abs=0.05)


def test_lag_fit_recovers_correlated_share_and_time():
    rng = np.random.default_rng(4)
    t = np.arange(150) * 0.04
    sigma_b, sigma_w, tau = 0.03, 0.02, 0.6
    series = []
    for _pair in range(8):  # eight track pairs
        gm = offset_sequences(t, np.zeros(150, int), sigma_b, tau, 1, rng)[:, 0, 0]
        series.append((t, gm + rng.normal(0, sigma_w, 150)))
    lags, rho, count = lag_correlation(series, 0.04)
    share, tau_fit = fit_exponential(lags, rho, count)
    assert share == pytest.approx(sigma_b**2 / (sigma_b**2 + sigma_w**2), abs=0.12)
    assert tau_fit == pytest.approx(tau, rel=0.4)


def test_too_few_products_give_no_fit():
    lags, rho, count = lag_correlation([(np.arange(4) * 0.1, np.ones(4))], 0.1)
    assert fit_exponential(lags, rho, count) is None


@pytest.fixture(scope="module")
def offset_scene():
    rig = make_rig(n_epochs=150, seed=3)
    rng = np.random.default_rng(21)
    sigma, tau = 0.02, 1.0
    offsets = {}
    for tr in rig.tracks:
        for cam in CAMERAS:
            offsets[(cam, tr.track_id)] = offset_sequences(tr.t_s, np.zeros(len(tr.t_s), int), sigma, tau, 1,
                                                           rng)[:, :, 0]
    obs = observe(rig, rng, target_offsets_m=offsets)
    return rig, obs, rig.control_points(rng), sigma, tau


def test_sandwich_covariance_is_honest_where_white_noise_is_not(offset_scene):
    rig, obs, cps, sigma, tau = offset_scene
    white = solve(rig, obs, cps, motion_prior_sigma_a_m_s2=1.0)
    honest = solve(rig, obs, cps, motion_prior_sigma_a_m_s2=1.0, offset_sigma_m=sigma, offset_tau_s=tau)
    for track_id in (1, 2):
        w, h = score(rig, white, track_id, min_views=2), score(rig, honest, track_id, min_views=2)
        assert h["rmse"] == pytest.approx(w["rmse"], rel=1e-6)  # the estimate is the white-noise one
        assert w["nees"] > 3.0, w  # σ far too small without the offset
        assert 0.4 < h["nees"] < 2.0, h


def test_independent_epochs_take_the_offset_marginal(offset_scene):
    rig, obs, cps, sigma, tau = offset_scene
    res = solve(rig, obs, cps, offset_sigma_m=sigma, offset_tau_s=tau)
    s = score(rig, res, 1, min_views=2)
    assert 0.4 < s["nees"] < 2.0, s


def test_a_constant_horizontal_bias_per_camera_and_track_is_in_the_sigma():
    """Each camera's measured point off the body point by a constant horizontal offset over a track (the head's
    asymmetry seen from that camera's side): without the bias model the motion prior averages the white noise
    away and the stated σ ignores the bias; with it (one draw per track in the sandwich) the NEES is honest over
    many tracks, the estimate unchanged."""
    sigma = 0.02
    white, honest = [], []
    for seed in range(6):
        rig = make_rig(n_epochs=80, seed=40 + seed, smooth_turns=True)
        rng = np.random.default_rng(seed)
        bias = {(cam, tr.track_id): np.broadcast_to(np.r_[sigma * rng.standard_normal(2), 0.0], tr.xyz_m.shape)
                for tr in rig.tracks for cam in CAMERAS}
        obs = observe(rig, rng, sigma_target_px=0.3, target_offsets_m=bias)
        cps = rig.control_points(rng)
        w = solve(rig, obs, cps, motion_prior_sigma_a_m_s2=0.5)
        h = solve(rig, obs, cps, motion_prior_sigma_a_m_s2=0.5, reference_bias_sigma_m=sigma)
        for track_id in (1, 2):
            sw, sh = score(rig, w, track_id, min_views=2), score(rig, h, track_id, min_views=2)
            assert sh["rmse"] == pytest.approx(sw["rmse"], rel=1e-6)
            white.append(sw["nees"])
            honest.append(sh["nees"])
    assert np.mean(white) > 3.0, white
    assert 0.4 < np.mean(honest) < 2.0, honest
