"""Shared helpers of the adjustment tests: solve the synthetic rig and score a result against truth."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from photogrammetry.adjustment import AdjustmentSettings, adjust

sys.path.insert(0, str(Path(__file__).parent))
from _synthetic_rig import SyntheticRig  # noqa: E402


def solve(rig: SyntheticRig, obs, cps, stereo=None, **settings):
    """adjust() with the rig's calibrations, warnings silenced."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return adjust(obs, rig.calibrations, cps, AdjustmentSettings(**settings), stereo=stereo)


def score(rig: SyntheticRig, result, track_id: int, min_views: int = 1) -> dict:
    """RMSE (m), predicted RMS σ (m), NEES/3 and horizontal RMSE of one track's epochs seen by >= min_views."""
    tr = result.trajectory(track_id)
    keep = tr.n_views >= min_views
    tr = type(tr)(tr.track_id, tr.t_s[keep], tr.frame[keep], tr.xyz_m[keep], tr.cov_m2[keep], tr.n_views[keep])
    truth = next(t for t in rig.tracks if t.track_id == track_id)
    pos = {int(f): i for i, f in enumerate(truth.frame)}
    err = tr.xyz_m - truth.xyz_m[[pos[int(f)] for f in tr.frame]]  # the epoch's frame is its first camera's
    nees = np.einsum("ni,nij,nj->n", err, np.linalg.inv(tr.cov_m2), err)
    return {
        "rmse": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
        "rmse_h": float(np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1)))),
        "pred": float(np.sqrt(np.mean(np.trace(tr.cov_m2, axis1=1, axis2=2)))),
        "nees": float(np.mean(nees) / 3),
        "n": len(tr),
        "err": err,
    }
