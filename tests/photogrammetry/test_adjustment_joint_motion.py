"""Joint mode with the constant-velocity prior: the cameras of the joint graph without the prior, the trajectory
with it through them (``trajectory.solve_joint``), as accurate as two-stage and with honest σ."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _adjustment_helpers import score, solve  # noqa: E402
from _synthetic_rig import make_rig, observe  # noqa: E402

SEEDS = (0, 1, 2, 3)
SIGMA_A_M_S2 = 1.0  # the rig's smooth turns reach 0.8 m/s²


def _two_view(rig, res):
    """Errors (m) and NEES of both tracks' two-view epochs."""
    s = [score(rig, res, t, min_views=2) for t in (1, 2)]
    err = np.concatenate([x["err"] for x in s])
    cov = np.concatenate([res.trajectory(t).cov_m2[res.trajectory(t).n_views >= 2] for t in (1, 2)])
    return err, np.einsum("ni,nij,nj->n", err, np.linalg.inv(cov), err)


def test_joint_motion_matches_two_stage_accuracy_with_honest_nees():
    """Pooled over four seeds (a seed's camera error is common to all its epochs, so one seed's NEES is one
    draw of it): RMSE within 1.25x of two-stage's on the same data, NEES/dof in [0.5, 2]."""
    err = {"two-stage": [], "joint": []}
    nees = {"two-stage": [], "joint": []}
    for seed in SEEDS:
        rig = make_rig(n_epochs=200, seed=seed, smooth_turns=True)
        rng = np.random.default_rng(100 + seed)
        obs, cps = observe(rig, rng), rig.control_points(rng)
        for mode in err:
            e, n = _two_view(rig, solve(rig, obs, cps, mode=mode, motion_prior_sigma_a_m_s2=SIGMA_A_M_S2))
            err[mode].append(e)
            nees[mode].append(n)
    rmse = {m: float(np.sqrt(np.mean(np.sum(np.concatenate(e) ** 2, axis=1)))) for m, e in err.items()}
    assert rmse["joint"] < 1.25 * rmse["two-stage"], rmse
    assert 0.5 < np.mean(np.concatenate(nees["joint"])) / 3 < 2.0


def test_motion_prior_leaves_the_joint_cameras_alone():
    """The prior models the person: the joint cameras are those of the same graph without it."""
    rig = make_rig(n_epochs=120, seed=5, smooth_turns=True)
    rng = np.random.default_rng(6)
    obs, cps = observe(rig, rng), rig.control_points(rng)
    free = solve(rig, obs, cps, mode="joint")
    motion = solve(rig, obs, cps, mode="joint", motion_prior_sigma_a_m_s2=SIGMA_A_M_S2)
    np.testing.assert_allclose(motion.T_cam_world, free.T_cam_world, atol=1e-12)
    np.testing.assert_allclose(motion.pose_cov, free.pose_cov, rtol=1e-9, atol=1e-15)
    assert not any("moved camera" in w for w in motion.warnings)
