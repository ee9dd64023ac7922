"""The demo: render the embedded scene (cached), run the job on it like a user's project, score it against truth.

Scoring reads only the pipeline's exported ``georef/trajectory.csv`` (WGS84) and the scene's ``truth/``: the
exported positions are converted into the scene's own ENU frame (pyproj, through ``georef.LocalFrame``)
and compared with the true body centroid at each epoch's time (linear interpolation of the truth of both
cameras' frame epochs). NEES (normalised estimation error squared, divided by the dimension: 1 for honest
covariances) uses the exported covariances, in 3D and horizontally.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError
from photogrammetry.pipeline.runner import RunSummary
from photogrammetry.pipeline.stages import run_project_file
from photogrammetry.scene import cached_render, load_truth

REFERENCE_POINT = "centroid"


@dataclass(frozen=True)
class DemoResult:
    scene: Path
    output: Path
    run: RunSummary
    accuracy: dict


def run_demo(preset: str, seed: int, seconds: float, output: Path, supersample: int = 2,
             progress=None) -> DemoResult:
    """Render (or reuse) the scene, run every stage into ``output``, write ``demo_accuracy.json`` there."""
    scene = cached_render(preset, seed, seconds, supersample=supersample, progress=progress)
    output = Path(output).resolve()
    run = run_project_file(scene.root / "project.toml", output=output)
    accuracy = score_against_truth(scene.root, output)
    atomic_write_text(output / "demo_accuracy.json", json.dumps(accuracy, indent=1))
    return DemoResult(scene.root, output, run, accuracy)


def score_against_truth(scene_root: Path, output: Path) -> dict:
    """Errors of ``output``'s exported trajectory against the scene truth (see the module docstring)."""
    truth = load_truth(scene_root)
    path = Path(output) / "georef" / "trajectory.csv"
    if not path.exists():
        raise InputError(f"{path}: no georeferenced trajectory to score (see georef/georef.json)")
    with path.open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        return {"n_epochs": 0}
    o = truth.origin
    frame = LocalFrame(o.lat_deg, o.lon_deg, o.h_ell_m)
    llh = np.array([[float(r["lon_deg"]), float(r["lat_deg"]), float(r["h_ell_m"])] for r in rows])
    est = frame.enu_from_geodetic(llh)
    t = np.array([float(r["t_s"]) for r in rows])
    track = np.array([int(r["track_id"]) for r in rows])
    n_views = np.array([int(r["n_views"]) for r in rows])
    cov = _covariances(rows)
    tr = truth.trajectory
    out: dict = {"reference_point": REFERENCE_POINT, "n_epochs": len(rows), "tracks": {}}
    errors = np.full((len(rows), 3), np.nan)
    for true_id in np.unique(tr["track_id"]):
        order = np.argsort(tr["t_s"][tr["track_id"] == true_id])
        tt = tr["t_s"][tr["track_id"] == true_id][order]
        xyz = np.stack([tr[f"{REFERENCE_POINT}_{a}"][tr["track_id"] == true_id][order] for a in "enu"], axis=1)
        for est_id in np.unique(track):
            sel = (track == est_id) & (t >= tt[0]) & (t <= tt[-1])
            if not sel.any():
                continue
            ref = np.stack([np.interp(t[sel], tt, xyz[:, k]) for k in range(3)], axis=1)
            d = est[sel] - ref
            # an estimated track belongs to the true person it is closest to
            closer = ~np.isfinite(errors[sel, 0]) | (np.linalg.norm(d[:, :2], axis=1)
                                                     < np.linalg.norm(errors[sel, :2], axis=1))
            idx = np.flatnonzero(sel)[closer]
            errors[idx] = d[closer]
    ok = np.isfinite(errors[:, 0])
    out["overall"] = _stats(errors[ok], cov[ok])
    for views in (1, 2):
        sel = ok & (n_views == views)
        if sel.any():
            out[f"seen_by_{views}"] = _stats(errors[sel], cov[sel])
    for est_id in np.unique(track):
        sel = ok & (track == est_id)
        if sel.any():
            out["tracks"][str(est_id)] = _stats(errors[sel], cov[sel])
    rtk_path = Path(output) / "georef" / "rtk" / "rtk_comparison.json"
    if rtk_path.exists():
        rtk = json.loads(rtk_path.read_text())
        true_offset = _true_clock_offset(truth)
        out["rtk_clock_offset"] = {"estimated_s": rtk["clock_offset_s"], "true_s": true_offset,
                                   "error_s": rtk["clock_offset_s"] - true_offset}
    return out


def _true_clock_offset(truth) -> float:
    """``t_log − t_video`` of the scene: the log's UTC (POSIX s) at video time 0."""
    start = dt.datetime.fromisoformat(truth.video_start_utc.replace("Z", "+00:00")).timestamp()
    return start + truth.gnss_offset_s


def _covariances(rows: list[dict]) -> np.ndarray:
    cov = np.zeros((len(rows), 3, 3))
    for k, r in enumerate(rows):
        s = [float(r["sigma_e_m"]), float(r["sigma_n_m"]), float(r["sigma_u_m"])]
        cov[k] = np.diag(np.square(s))
        for (i, j), key in (((0, 1), "cov_en_m2"), ((0, 2), "cov_eu_m2"), ((1, 2), "cov_nu_m2")):
            if r.get(key) not in (None, ""):
                cov[k, i, j] = cov[k, j, i] = float(r[key])
    return cov


def _stats(d: np.ndarray, cov: np.ndarray) -> dict:
    horiz = np.hypot(d[:, 0], d[:, 1])
    nees = np.array([float(e @ np.linalg.solve(c, e)) if np.linalg.det(c) > 0 else np.nan for e, c in zip(d, cov)])
    h = d[:, :2]
    nees_h = np.array([float(e @ np.linalg.solve(c[:2, :2], e)) if np.linalg.det(c[:2, :2]) > 0 else np.nan
                       for e, c in zip(h, cov)])
    return {"n": int(len(d)), "rmse_horizontal_m": float(np.sqrt(np.mean(horiz**2))),
            "p95_horizontal_m": float(np.percentile(horiz, 95)), "rmse_vertical_m": float(np.sqrt(np.mean(d[:, 2]**2))),
            "rmse_3d_m": float(np.sqrt(np.mean(np.sum(d**2, axis=1)))), "mean_enu_m": d.mean(axis=0).tolist(),
            "nees_per_dof_3d": float(np.nanmean(nees) / 3), "nees_per_dof_horizontal": float(np.nanmean(nees_h) / 2),
            "predicted_sigma_h_median_m":
            float(np.median(np.sqrt(cov[:, 0, 0] + cov[:, 1, 1])))}
