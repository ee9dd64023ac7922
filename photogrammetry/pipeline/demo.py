"""The demo: render the embedded scene (cached), run the job on it like a user's project, score it against truth.

Scoring reads only the pipeline's exported ``georef/trajectory.csv`` (WGS84) and the scene's ``truth/``: the
exported positions are converted into the scene's own ENU frame (pyproj, through ``georef.LocalFrame``)
and compared with the true body centroid at each epoch's time (linear interpolation of the truth of both
cameras' frame epochs). NEES (normalised estimation error squared, divided by the dimension: 1 for honest
covariances) uses the exported covariances, in 3D and horizontally.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError
from photogrammetry.pipeline.evaluation.estimates import GEOREF, read_estimates
from photogrammetry.pipeline.evaluation.member import person_heights, rtk_clock, stated_point
from photogrammetry.pipeline.evaluation.trajectory_score import (
    REFERENCE_POINT,
    epoch_errors,
    error_stats,
    head_centre_paths,
    truth_paths,
)
from photogrammetry.pipeline.runner import RunSummary
from photogrammetry.pipeline.stages import run_project_file
from photogrammetry.scene import cached_render, load_truth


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
    """Errors of ``output``'s exported trajectory against the scene truth (see the module docstring); the
    scoring is ``photogrammetry.pipeline.evaluation``'s, in this function's long-standing key names."""
    truth = load_truth(scene_root)
    path = Path(output) / GEOREF
    if not path.exists():
        raise InputError(f"{path}: no georeferenced trajectory to score (see georef/georef.json)")
    o = truth.origin
    est = read_estimates(output, LocalFrame(o.lat_deg, o.lon_deg, o.h_ell_m))
    if not len(est):
        return {"n_epochs": 0}
    point = stated_point(Path(output))
    paths = (head_centre_paths(truth.trajectory, person_heights(Path(scene_root))) if point == "head"
             else truth_paths(truth.trajectory, REFERENCE_POINT))
    e = epoch_errors(est, paths)
    e = e.select(e.person >= 0)
    out: dict = {"reference_point": paths.point, "n_epochs": len(est), "tracks": {}}
    out["overall"] = _legacy(error_stats(e))
    for views in (1, 2):
        if np.any(e.n_views == views):
            out[f"seen_by_{views}"] = _legacy(error_stats(e.select(e.n_views == views)))
    for est_id in np.unique(e.track_id):
        out["tracks"][str(est_id)] = _legacy(error_stats(e.select(e.track_id == est_id)))
    clock = rtk_clock(Path(output), truth)
    if clock is not None:
        out["rtk_clock_offset"] = {k: clock[k] for k in ("estimated_s", "true_s", "error_s", "sigma_s")}
    return out


_LEGACY_KEYS = {"n": "n", "rmse_h_m": "rmse_horizontal_m", "p95_h_m": "p95_horizontal_m",
                "rmse_v_m": "rmse_vertical_m", "rmse_3d_m": "rmse_3d_m", "mean_enu_m": "mean_enu_m",
                "nees_dof_3d": "nees_per_dof_3d", "nees_dof_h": "nees_per_dof_horizontal",
                "sigma_h_median_m": "predicted_sigma_h_median_m"}


def _legacy(stats: dict) -> dict:
    return {old: stats[new] for new, old in _LEGACY_KEYS.items()}
