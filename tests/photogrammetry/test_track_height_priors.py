"""Per-track height priors (``AdjustmentSettings.track_height_priors_m``): a track one camera sees, its height
measured in that view, is cut at that height and carries that height's σ; a track two cameras see gets it as one
more prior."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.adjustment.problem import AdjustmentSettings
from photogrammetry.adjustment.single_view import solve_with_single_views
from photogrammetry.errors import InputError

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import CAMERAS, make_rig, observe  # noqa: E402

GLOBAL = (1.6, 0.12)  # the population's head-centre prior; the rig's walkers' point is 1.0 m up


def _left_only(obs, track: int):
    lone = (obs.kind == "target") & (obs.camera == CAMERAS.index("right")) & np.char.startswith(
        obs.point_id.astype(str), f"trk{track}@")
    return obs.select(~lone)


def _solve(rig, obs, priors):
    cps = [cp for cp in rig.control_points() if cp.coords[2] == 0.0]
    settings = AdjustmentSettings(motion_prior_sigma_a_m_s2=0.5, track_height_prior_m=GLOBAL,
                                  track_height_epoch_sigma_m=0.01, track_height_priors_m=priors)
    return solve_with_single_views(obs, rig.calibrations, cps, settings, None, True, None, None, None)


def _errors(rig, sol, track: int):
    tr = next(t for t in sol.trajectories if t.track_id == track)
    truth = next(t for t in rig.tracks if t.track_id == track)
    pos = {int(f): i for i, f in enumerate(truth.frame)}
    return tr, tr.xyz_m - truth.xyz_m[[pos[int(f)] for f in tr.frame]]


def test_a_lone_track_with_a_measured_height_is_cut_there_and_its_errors_are_what_sigma_says():
    """Monte Carlo over measured heights (truth + N(0, σ)) and pixel noise: a walker the left camera alone sees
    is held at its measured height, every epoch's covariance carries the measured σ once (NEES/dof ≈ 1 over the
    draws), and its horizontal errors are those of that σ, far below the population prior's."""
    sigma = 0.03
    nees, err_h, sig_h, sig_h_global = [], [], [], []
    for seed in range(10):
        rig = make_rig(n_epochs=40, seed=seed, smooth_turns=True)
        rng = np.random.default_rng(300 + seed)
        obs = _left_only(observe(rig, rng, sigma_target_px=0.5), 1)
        measured = 1.0 + rng.normal(0, sigma)
        sol = _solve(rig, obs, {1: (measured, sigma)})
        assert sol.result.qc["track_heights_m"]["1"]["height_m"] == pytest.approx(measured, abs=2e-3)
        assert sol.result.qc["track_heights_m"]["1"]["sigma_m"] == pytest.approx(sigma)
        tr, err = _errors(rig, sol, 1)
        seen = (obs.kind == "target") & np.char.startswith(obs.point_id.astype(str), "trk1@")
        assert np.all(tr.n_views == 1) and len(tr) == seen.sum() > 15  # every epoch the left camera saw
        nees.append(np.einsum("ni,nij,nj->n", err, np.linalg.inv(tr.cov_m2), err) / 3)
        err_h.append(np.hypot(err[:, 0], err[:, 1]))
        sig_h.append(np.sqrt(tr.cov_m2[:, 0, 0] + tr.cov_m2[:, 1, 1]))
        if seed < 2:  # the population prior held instead: its σ hardly depends on the draw
            tr_global, _ = _errors(rig, _solve(rig, obs, None), 1)
            sig_h_global.append(np.sqrt(tr_global.cov_m2[:, 0, 0] + tr_global.cov_m2[:, 1, 1]))
    nees, err_h, sig_h = np.concatenate(nees), np.concatenate(err_h), np.concatenate(sig_h)
    assert 0.5 < np.mean(nees) < 2.0
    assert np.sqrt(np.mean(err_h**2)) < 1.5 * np.sqrt(np.mean(sig_h**2))
    assert np.median(sig_h) < 0.5 * np.median(np.concatenate(sig_h_global))  # 3 cm of height, not 12 cm


def test_a_track_two_cameras_see_gets_its_measured_height_as_one_more_prior():
    rig = make_rig(n_epochs=40, seed=4, smooth_turns=True)
    obs = observe(rig, np.random.default_rng(9), sigma_target_px=0.5)
    free = _solve(rig, obs, None).result.qc["track_heights_m"]["1"]
    sol = _solve(rig, obs, {1: (1.0, 0.01)})
    both = sol.result.qc["track_heights_m"]["1"]
    assert both["sigma_m"] < min(free["sigma_m"], 0.01)  # the images and the measurement together
    assert both["height_m"] == pytest.approx(1.0, abs=0.01)
    assert sol.result.qc["track_heights_m"]["2"] == pytest.approx(_solve(rig, obs, None).result.qc[
        "track_heights_m"]["2"])  # the other track keeps the global prior


@pytest.mark.parametrize("priors, message", [({1: (1.6, 0.0)}, "sigma > 0"), ({1: (1.6,)}, "expected"),
                                             ({"x": (1.6, 0.1)}, "expected")])
def test_bad_track_height_priors_are_refused_with_the_entry(priors, message):
    with pytest.raises(InputError, match=message):
        AdjustmentSettings(track_height_prior_m=GLOBAL, track_height_priors_m=priors)
    with pytest.raises(InputError, match="needs track_height_prior_m"):
        AdjustmentSettings(track_height_priors_m={1: (1.6, 0.1)})
