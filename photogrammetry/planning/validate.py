"""The plan against an adjusted trajectory: the prediction at each epoch's position and camera set over the σ the
adjustment states there (and, given the truth, over the errors made there).

An epoch's cameras are those with a target row of its point id (``association.target_id``) in the project's
``observe/observations.csv``; its position the adjusted one (``adjust/trajectory_local.csv``, local ENU, m). The
prediction is the plan's steady state (``precision``): a cell walked through with the same cameras for the whole
track, so the first and last epochs of a track or a stretch (which the adjustment's prior constrains from one
side only) and the one-camera epochs next to two-camera ones (whose height the adjustment knows from the track's
two-camera epochs) differ by construction; the summary keeps them apart (``interior``: at least
``edge_s`` from a track's ends and gaps). A one-camera epoch is predicted with its track's height known as well as
the adjustment knew it (``adjust/qc.json`` ``track_heights_m``: the σ its two-camera epochs gave), the plan's
``--height-sigma-m`` for a cell next to two-camera ones; without that entry, with the track model's prior.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from photogrammetry.association import target_id
from photogrammetry.errors import InputError
from photogrammetry.planning.grid import PixelNoise, predict
from photogrammetry.planning.precision import TrackModel
from photogrammetry.planning.site import Site
from photogrammetry.table_io import read_observations, read_trajectories


@dataclass(frozen=True)
class EpochComparison:
    """Per epoch (N,): track, time (s), cameras (tuple of names), stated and predicted σ (N, 3) (E, N, U; m),
    interior (bool)."""

    track_id: np.ndarray
    t_s: np.ndarray
    cameras: np.ndarray
    xyz_m: np.ndarray
    sigma_stated_m: np.ndarray
    sigma_plan_m: np.ndarray
    sigma_h_stated_m: np.ndarray
    sigma_h_plan_m: np.ndarray
    interior: np.ndarray


def compare_with_trajectory(site: Site, folder: Path, noise: PixelNoise, track: TrackModel, edge_s: float = 1.0,
                            motion: bool = True) -> EpochComparison:
    """The plan's σ at every epoch of the project ``folder``'s trajectory (module docstring).

    ``sigma_h_*`` is √(σE² + σN²) (m). Raises InputError when the trajectory or observations are missing."""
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
    qc_path = folder / "adjust" / "qc.json"
    heights = json.loads(qc_path.read_text(encoding="utf-8")).get("track_heights_m") or {} if qc_path.is_file() else {}
    rows = []
    for trj in read_trajectories(traj_path):
        gaps = np.flatnonzero(np.diff(trj.t_s) > 1.5 / track.fps)
        starts = np.concatenate([[trj.t_s[0]], trj.t_s[gaps + 1]])
        ends = np.concatenate([trj.t_s[gaps], [trj.t_s[-1]]])
        for k in range(len(trj.t_s)):
            t = float(trj.t_s[k])
            names = tuple(n for n in order if n in seen.get(target_id(trj.track_id, t), set()))
            if not names:
                continue
            model = track
            if len(names) == 1 and str(trj.track_id) in heights:
                model = replace(track, height_prior_m=(track.height_prior_m[0],
                                                       float(heights[str(trj.track_id)]["sigma_m"])))
            white, with_motion = predict(site, trj.xyz_m[k], names, noise, model)
            cov = with_motion if motion else white
            s = trj.cov_m2[k]
            seg = int(np.searchsorted(starts, t, side="right")) - 1  # the stretch holding t
            inner = bool(t - starts[seg] >= edge_s and ends[seg] - t >= edge_s)
            rows.append((trj.track_id, t, names, trj.xyz_m[k], np.sqrt(np.diag(s)), np.sqrt(np.diag(cov)),
                         np.sqrt(s[0, 0] + s[1, 1]), np.sqrt(cov[0, 0] + cov[1, 1]), inner))
    if not rows:
        raise InputError(f"{traj_path}: no epoch whose cameras {obs_path} names; is it the same run?")
    cols = list(zip(*rows))
    cams = np.empty(len(rows), dtype=object)
    cams[:] = cols[2]
    return EpochComparison(np.array(cols[0]), np.array(cols[1]), cams, np.array(cols[3]), np.array(cols[4]),
                           np.array(cols[5]), np.array(cols[6]), np.array(cols[7]), np.array(cols[8]))


def ratio_summary(plan: np.ndarray, other: np.ndarray) -> dict:
    """Median and 5 / 95 % of ``plan / other`` over the finite pairs, and their count."""
    r = plan / other
    r = r[np.isfinite(r)]
    if not len(r):
        return {"n": 0}
    p5, p50, p95 = np.percentile(r, [5, 50, 95])
    return {"n": int(len(r)), "median": float(p50), "p5": float(p5), "p95": float(p95),
            "within_20pct": float(np.mean(np.abs(r - 1) <= 0.2))}
