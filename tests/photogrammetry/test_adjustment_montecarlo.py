"""Monte-Carlo check of the predicted epoch covariances: 100 re-solves with fresh pixel and survey noise."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _adjustment_helpers import solve  # noqa: E402
from _synthetic_rig import make_rig, observe  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("mode,motion", [("two-stage", None), ("joint", None), ("two-stage", 1.0), ("joint", 1.0)])
def test_empirical_epoch_covariance_matches_prediction(mode, motion):
    rig = make_rig(n_epochs=40, seed=7, smooth_turns=motion is not None)
    runs = 100
    errors, predicted = {1: [], 2: []}, {1: [], 2: []}
    for k in range(runs):
        rng = np.random.default_rng(1000 + k)
        res = solve(rig, observe(rig, rng), rig.control_points(rng), mode=mode, robust="none",
                    motion_prior_sigma_a_m_s2=motion)
        for track_id in (1, 2):
            tr = res.trajectory(track_id)
            truth = next(t for t in rig.tracks if t.track_id == track_id)
            two = tr.n_views >= 2  # the same epochs in every run
            errors[track_id].append(tr.xyz_m[two] - truth.xyz_m[np.isin(truth.frame, tr.frame[two])])
            predicted[track_id].append(tr.cov_m2[two])
    for track_id in (1, 2):
        err = np.array(errors[track_id])  # (runs, E, 3)
        pred = np.mean(predicted[track_id], axis=0)  # (E, 3, 3)
        emp = np.einsum("rei,rej->eij", err, err) / runs
        w, V = np.linalg.eigh(pred)  # compare along the predicted principal axes (depth first)
        ratio = np.einsum("eik,eij,ejk->ek", V, emp, V) / w
        assert 0.75 < np.mean(ratio[:, -1]) < 1.25, (track_id, np.mean(ratio, axis=0))
        assert 0.75 < np.mean(ratio) < 1.25, (track_id, np.mean(ratio, axis=0))
        assert 0.75 < np.trace(emp.sum(0)) / np.trace(pred.sum(0)) < 1.25
