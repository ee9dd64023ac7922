"""The plan against an adjusted trajectory: the prediction at each epoch's position and camera set over the σ the
adjustment states there (and, given the truth, over the errors made there).

An epoch's cameras are those with a target row of its point id (``association.target_id``) in the project's
``observe/observations.csv``; its position the adjusted one (``adjust/trajectory_local.csv``, local ENU, m). The
prediction is the plan's steady state (``precision``): a cell walked through with the same cameras for the whole
track, so the first and last epochs of a track or a stretch (which the adjustment's prior constrains from one
side only) and the one-camera epochs next to two-camera ones (whose height the adjustment knows from the track's
two-camera epochs) differ by construction; the summary keeps them apart (``interior``: at least
``edge_s`` from a track's ends and gaps). A one-camera epoch is predicted with its track's height known as the
plan predicts the track's two-camera epochs measure it (the median of their track-height σ, ``grid.plan_grid``'s
rule for one-camera cells); a track without two-camera epochs with the track model's prior. Where the run scaled
its covariances by σ0 (``adjust/qc.json`` ``variance_factor``: an a-posteriori factor of the data no plan can
know), ``sigma0_factor`` says by how much; the stated σ are as written.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from photogrammetry.association import target_id
from photogrammetry.errors import InputError
from photogrammetry.planning.grid import PixelNoise, predict_with_height
from photogrammetry.planning.precision import TrackModel
from photogrammetry.planning.site import Site
from photogrammetry.table_io import read_observations, read_trajectories


@dataclass(frozen=True)
class EpochComparison:
    """Per epoch (N,): track, time (s), cameras (tuple of names), position (N, 3), the stated σ and the plan's with
    the motion prior and without (``_white``) (N, 3: E, N, U; m), their σH = √(σE² + σN²), interior (bool)."""

    track_id: np.ndarray
    t_s: np.ndarray
    cameras: np.ndarray
    xyz_m: np.ndarray
    sigma_stated_m: np.ndarray
    sigma_plan_m: np.ndarray
    sigma_plan_white_m: np.ndarray
    sigma_h_stated_m: np.ndarray
    sigma_h_plan_m: np.ndarray
    sigma_h_plan_white_m: np.ndarray
    interior: np.ndarray
    sigma0_factor: float = 1.0


def compare_with_trajectory(site: Site, folder: Path, noise: PixelNoise, track: TrackModel, edge_s: float = 1.0
                            ) -> EpochComparison:
    """The plan's σ at every epoch of the project ``folder``'s trajectory (module docstring). Raises InputError
    when the trajectory or observations are missing."""
    folder = Path(folder)
    traj_path = folder / "adjust" / "trajectory_local.csv"
    obs_path = folder / "observe" / "observations.csv"
    for path in (traj_path, obs_path):
        if not path.is_file():
            raise InputError(f"{path}: missing; give the output folder of a finished 'stereotrack run'")
    obs = read_observations(obs_path)
    seen: dict[str, set[str]] = {}
    for pid, c in zip(obs.point_id[obs.kind == "target"].tolist(), obs.camera[obs.kind == "target"].tolist()):
        seen.setdefault(pid, set()).add(obs.camera_names[c])
    order = [c.name for c in site.cameras]
    rows = []
    trajectories = read_trajectories(traj_path)
    if not trajectories:
        raise InputError(f"{traj_path}: no epoch; the run solved no trajectory to compare with")
    for trj in trajectories:
        gaps = np.flatnonzero(np.diff(trj.t_s) > 1.5 / track.fps)
        starts = np.concatenate([[trj.t_s[0]], trj.t_s[gaps + 1]])
        ends = np.concatenate([trj.t_s[gaps], [trj.t_s[-1]]])
        names = [tuple(n for n in order if n in seen.get(target_id(trj.track_id, float(t)), set())) for t in trj.t_s]
        preds = {k: predict_with_height(site, trj.xyz_m[k], names[k], noise, track) for k in range(len(names))
                 if len(names[k]) >= 2}
        known = None
        if preds:
            known = tuple(float(np.median([np.sqrt(p[m][3, 3]) for p in preds.values()])) for m in (0, 1))
        for k in range(len(trj.t_s)):
            if not names[k]:
                continue
            if k not in preds:
                preds[k] = predict_with_height(site, trj.xyz_m[k], names[k], noise, track, known)
            white, prior = (np.sqrt(np.diag(c)[:3]) for c in preds[k])
            t = float(trj.t_s[k])
            stated = np.sqrt(np.diag(trj.cov_m2[k]))
            seg = int(np.searchsorted(starts, t, side="right")) - 1  # the stretch holding t
            inner = bool(t - starts[seg] >= edge_s and ends[seg] - t >= edge_s)
            rows.append((trj.track_id, t, names[k], trj.xyz_m[k], stated, prior, white, np.hypot(*stated[:2]),
                         np.hypot(*prior[:2]), np.hypot(*white[:2]), inner))
    if not rows:
        raise InputError(f"{traj_path}: no epoch whose cameras {obs_path} names; is it the same run?")
    cols = list(zip(*rows))
    cams = np.empty(len(rows), dtype=object)
    cams[:] = cols[2]
    qc_path = folder / "adjust" / "qc.json"
    variance = json.loads(qc_path.read_text(encoding="utf-8")).get("variance_factor") if qc_path.is_file() else None
    factor = float(variance["factor"]) if variance and variance.get("applied") else 1.0
    return EpochComparison(np.array(cols[0]), np.array(cols[1]), cams, *(np.array(c) for c in cols[3:]), factor)


def ratio_summary(plan: np.ndarray, other: np.ndarray) -> dict:
    """Median and 5 / 95 % of ``plan / other`` over the finite pairs, and their count."""
    r = plan / other
    r = r[np.isfinite(r)]
    if not len(r):
        return {"n": 0}
    p5, p50, p95 = np.percentile(r, [5, 50, 95])
    return {"n": int(len(r)), "median": float(p50), "p5": float(p5), "p95": float(p95),
            "within_20pct": float(np.mean(np.abs(r - 1) <= 0.2))}
