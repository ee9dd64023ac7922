"""Bundle adjustment on the synthetic paper rig: accuracy vs prediction, NEES, modes, priors, blunders."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import photogrammetry.adjustment.trajectory as trajectory
from photogrammetry.adjustment import AdjustmentSettings

sys.path.insert(0, str(Path(__file__).parent))
from _adjustment_helpers import score, solve  # noqa: E402
from _synthetic_rig import make_rig, observe  # noqa: E402


@pytest.fixture(scope="module")
def rig():
    return make_rig(n_epochs=150, seed=3)


@pytest.fixture(scope="module")
def clean(rig):
    rng = np.random.default_rng(11)
    return observe(rig, rng), rig.control_points(rng, check_ids=("C01", "C02"))


@pytest.mark.parametrize("mode", ["two-stage", "joint"])
def test_true_pixels_with_noise_match_prediction(rig, clean, mode):
    obs, cps = clean
    res = solve(rig, obs, cps, mode=mode)
    assert res.frame_label == "local-enu"
    for track_id in (1, 2):
        s = score(rig, res, track_id)
        assert s["rmse"] < 1.3 * s["pred"], s
        assert 0.5 < s["nees"] < 2.0, s
    assert 0.7 < res.qc["network"]["sigma0"] < 1.3
    assert res.qc["network"]["check_rmse_m"] < 0.15
    json.dumps(res.qc)


def test_poses_close_to_truth(rig, clean):
    obs, cps = clean
    res = solve(rig, obs, cps)
    for i, name in enumerate(res.camera_names):
        d = res.T_cam_world[i] @ np.linalg.inv(rig.T_cam_world[name])
        sig_rot = np.sqrt(np.trace(res.pose_cov[i][:3, :3]))
        assert np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1)) < 4 * sig_rot
        centre = np.linalg.inv(res.T_cam_world[i])[:3, 3] - np.linalg.inv(rig.T_cam_world[name])[:3, 3]
        assert np.linalg.norm(centre) < 4 * np.sqrt(np.trace(res.pose_cov[i][3:, 3:]))
        assert np.all(np.linalg.eigvalsh(res.pose_cov[i]) > 0)


def test_single_camera_epochs_left_out_or_solved_with_priors(rig, clean):
    obs, cps = clean
    plain = solve(rig, obs, cps)
    assert plain.epochs_left_out and plain.qc["trajectory"]["epochs_left_out"] == len(plain.epochs_left_out)
    assert np.all(plain.trajectory(1).n_views >= 2)
    prior = solve(rig, obs, cps, height_prior_m=1.0, height_prior_sigma_m=0.02, motion_prior_sigma_a_m_s2=1.0)
    assert not prior.epochs_left_out
    tr = prior.trajectory(1)
    single = tr.n_views == 1
    assert single.any()
    s = score(rig, prior, 1)
    nees = np.einsum("ni,nij,nj->n", s["err"], np.linalg.inv(tr.cov_m2), s["err"])
    assert 0.3 < np.mean(nees[single]) / 3 < 2.5  # honest covariance on one-camera epochs
    assert np.sqrt(np.mean(np.sum(s["err"][single] ** 2, axis=1))) < 0.25


def test_motion_prior_reduces_jitter_with_frozen_cameras(rig, clean):
    obs, cps = clean
    plain = score(rig, solve(rig, obs, cps), 1)
    smooth = score(rig, solve(rig, obs, cps, motion_prior_sigma_a_m_s2=1.0), 1, min_views=2)
    assert smooth["rmse"] < plain["rmse"]
    assert 0.3 < smooth["nees"] < 2.0


def _with_blunders(obs):
    """10 % of the tie and control marks moved by 8–25 px; returns the table and the rows moved."""
    rng = np.random.default_rng(5)
    static = np.flatnonzero(obs.kind != "target")
    bad = rng.choice(static, size=int(0.1 * len(static)), replace=False)
    uv = np.array(obs.uv_px)
    uv[bad] += rng.choice([-1, 1], (len(bad), 2)) * rng.uniform(8, 25, (len(bad), 2))
    return type(obs)(obs.camera_names, obs.camera, obs.frame, obs.t_s, obs.point_id, obs.kind, uv, obs.cov_px2), bad


def test_gross_errors_in_tie_and_control_marks_are_flagged(rig, clean):
    obs, cps = clean
    dirty, bad = _with_blunders(obs)
    ref = solve(rig, obs, cps)
    res = solve(rig, dirty, cps)
    flagged = {(f["camera"], f["point_id"]) for f in res.flagged if f["kind"] != "target"}
    injected = {(obs.camera_names[obs.camera[r]], obs.point_id[r]) for r in bad}
    assert len(injected & flagged) >= 0.9 * len(injected)
    for track_id in (1, 2):
        assert score(rig, res, track_id)["rmse"] < 1.1 * score(rig, ref, track_id)["rmse"]


def test_rounds_of_snooping_that_each_converge_are_not_called_unconverged(rig, clean):
    """Each round of data snooping restarts the optimiser; their iterations add up past the limit (107 at the
    default 100, measured) while every round converged: no "not converged" warning (it was given). One iteration
    allowed does stop short, and says so."""
    obs, cps = clean
    dirty, _ = _with_blunders(obs)
    res = solve(rig, dirty, cps)
    assert res.qc["network"]["iterations"] > AdjustmentSettings().max_iterations
    assert not [w for w in res.qc["warnings"] if "not converged" in w]
    short = solve(rig, dirty, cps, max_iterations=1)
    assert [w for w in short.qc["warnings"] if "not converged" in w]


def test_robust_kernels_and_self_calibration_run(rig, clean):
    obs, cps = clean
    for kw in ({"robust": "cauchy"}, {"robust": "none"}, {"intrinsics": "prior"}):
        res = solve(rig, obs, cps, **kw)
        s = score(rig, res, 2)
        assert s["rmse"] < 1.3 * s["pred"], (kw, s)


def test_one_camera_epoch_outside_any_motion_chain_is_left_out_not_a_crash(rig):
    """A one-camera epoch more than motion_max_gap_s from its track's other epochs has nothing along its ray:
    it is left out (before: an indeterminate system in the covariance)."""
    obs = observe(rig, np.random.default_rng(3), tracks=(1,))
    t1 = rig.tracks[0].t_s
    lone = float(t1[np.argmin(np.abs(t1 - 3.8))])
    cut = (obs.kind == "target") & (obs.t_s > 2.5) & (obs.t_s < 5.0)
    keep_lone = cut & np.isclose(obs.t_s, lone) & (obs.camera == 0)
    obs = obs.select(~cut | keep_lone)
    res = solve(rig, obs, rig.control_points(), motion_prior_sigma_a_m_s2=1.0)
    tr = res.trajectory(1)
    assert not np.any(np.isclose(tr.t_s, lone))
    assert any(f"{lone:.3f}" in str(p) for p in res.epochs_left_out)


def test_joint_mode_with_a_motion_prior_is_not_called_unconverged_for_two_converged_solves(rig, clean, monkeypatch):
    """With a motion prior the joint mode solves the cameras, then the trajectory through them: two optimisations,
    each converged; their iterations added up past the limit and were called "not converged"."""
    counts = []
    joint_cameras, frozen = trajectory._joint_cameras, trajectory.solve_frozen

    def counted_joint(*args, **kwargs):
        out = joint_cameras(*args, **kwargs)
        counts.append(out[1])
        return out

    def counted_frozen(*args, **kwargs):
        out = frozen(*args, **kwargs)
        counts.append(out.iterations)
        return out

    monkeypatch.setattr(trajectory, "_joint_cameras", counted_joint)
    monkeypatch.setattr(trajectory, "solve_frozen", counted_frozen)
    obs, cps = clean
    solve(rig, obs, cps, mode="joint", motion_prior_sigma_a_m_s2=1.0)
    limit = max(counts) + 1
    assert len(counts) == 2 and sum(counts) >= limit
    res = solve(rig, obs, cps, mode="joint", motion_prior_sigma_a_m_s2=1.0, max_iterations=limit)
    assert not [w for w in res.qc["warnings"] if "not converged" in w]
