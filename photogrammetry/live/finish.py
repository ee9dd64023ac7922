"""When live mode stops: the run's artifacts from the live estimates, and the comparison with a batch re-run.

The live output folder is a workspace like a run's: ``calibrate`` and ``observe`` as the finished run had them
(the live estimates rest on them), ``adjust`` with the live trajectories (``trajectory_local.csv``; the network's
``poses.json``, ``points.csv``, ``qc.json`` of the run), then the ``georef`` and ``report`` stages themselves on
it: the same exports (CSV, GeoJSON, KML, GPX, map), accuracy tables and report as ``stereotrack run``. Each stage
folder is published atomically (``Workspace.write_stage``).

The batch re-run is ``stereotrack run`` on the frames live mode received (``recorded/<camera>.avi``, lossless),
into ``batch/``, with the run's calibration; the comparison pairs each live epoch with the batch epoch of the
same time nearest to it and tests the horizontal difference against the batch's horizontal σ
(``sqrt(trace Σ_EN)``).
"""

from __future__ import annotations

import json
import logging
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np

from photogrammetry.adjustment.coverage import add_point_definition_sigma
from photogrammetry.atomic import atomic_write_text
from photogrammetry.config import ProjectConfig
from photogrammetry.live.estimator import LiveEpoch
from photogrammetry.live.site import LiveSite
from photogrammetry.observe.head import HEAD_RADIUS_SIGMA_M
from photogrammetry.pipeline import artifacts
from photogrammetry.pipeline.runner import StageContext
from photogrammetry.points import Trajectory
from photogrammetry.table_io import write_trajectories
from photogrammetry.workspace import Workspace

log = logging.getLogger("stereotrack.live")
LIVE_FINGERPRINT = "live"
RUN_ADJUST_FILES = (artifacts.POSES, artifacts.POINTS, artifacts.QC, artifacts.SANITY)


def trajectories_of(epochs: list[LiveEpoch], fps: float, point: str) -> list[Trajectory]:
    """The live epochs as one ``Trajectory`` per person (local ENU, frames at ``fps`` of the reference camera);
    for the head point the point-definition σ the batch adds (``coverage.add_point_definition_sigma``)."""
    out = []
    for person in sorted({e.person for e in epochs}):
        mine = sorted((e for e in epochs if e.person == person), key=lambda e: e.t_s)
        t = np.array([e.t_s for e in mine])
        out.append(Trajectory(person, t, np.round(t * fps).astype(np.int64), np.array([e.xyz_m for e in mine]),
                              np.array([e.cov_m2 for e in mine]), np.array([len(e.cameras) for e in mine])))
    return add_point_definition_sigma(out, HEAD_RADIUS_SIGMA_M) if point == "head" else out


def write_live_run(site: LiveSite, out: Path, trajectories: list[Trajectory]) -> Workspace:
    """Write the run's artifacts of ``trajectories`` into the workspace ``out`` (module docstring)."""
    config = replace(site.config, project=replace(site.config.project, output=Path(out)))
    ws = Workspace(out)
    run = Workspace(site.run_dir)
    for stage in ("calibrate", "observe"):
        ws.write_stage(stage, LIVE_FINGERPRINT, lambda tmp, s=stage: _copy_files(run.stage_dir(s), tmp))

    def adjust(tmp: Path) -> dict:
        _copy_files(run.stage_dir("adjust"), tmp, RUN_ADJUST_FILES)
        write_trajectories(tmp / artifacts.TRAJECTORY_LOCAL, trajectories)
        return {"epochs": int(sum(len(t.t_s) for t in trajectories)), "tracks": len(trajectories), "live": True}

    ws.write_stage("adjust", LIVE_FINGERPRINT, adjust)
    ctx = StageContext(config, ws, show_progress=False)
    from photogrammetry.pipeline import stage_georef, stage_report

    for stage, module in (("georef", stage_georef), ("report", stage_report)):
        ws.write_stage(stage, LIVE_FINGERPRINT, lambda tmp, m=module: m.build(ctx, tmp))
    return ws


def _copy_files(src: Path, dst: Path, names: tuple[str, ...] | None = None) -> dict:
    for path in sorted(src.iterdir()):
        if path.is_file() and path.name != "stage.json" and (names is None or path.name in names):
            shutil.copyfile(path, dst / path.name)
    return {"from": str(src)}


def batch_config(config: ProjectConfig, recorded: dict[str, Path], timestamps: Path, out: Path) -> ProjectConfig:
    """``config`` with each camera's video replaced by its recording, the recording's frame times (the common
    clock live mode used: the same times for both, and no clock left to estimate) and the output in ``out``."""
    cameras = {n: replace(c, video=recorded[n], time_offset_s=None) for n, c in config.cameras.items()}
    return replace(config, cameras=cameras, stereo=replace(config.stereo, timestamps=Path(timestamps)),
                   project=replace(config.project, output=Path(out)))


def rerun_batch(site: LiveSite, recorded: dict[str, Path], timestamps: Path, out: Path) -> list[Trajectory]:
    """``stereotrack run`` on the recorded frames into ``out`` (the run's calibration adopted); its trajectories."""
    from photogrammetry.pipeline.stages import run_project
    from photogrammetry.table_io import read_trajectories

    config = batch_config(site.config, recorded, timestamps, out)
    target = Path(out) / "calibrate"
    if not target.exists():  # the same calibration inputs: the run's stage is current for the re-run too
        shutil.copytree(Path(site.run_dir) / "calibrate", target)
    run_project(config, show_progress=False)
    return read_trajectories(Path(out) / "adjust" / artifacts.TRAJECTORY_LOCAL)


def compare(live: list[Trajectory], batch: list[Trajectory], tolerance_s: float = 1e-3) -> dict:
    """Live against batch, epoch by epoch (module docstring): matched epochs, horizontal differences (m), the
    share within the batch's 1σ and within the live σ, and the σ ratio live / batch (medians)."""
    by_time: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for tr in batch:
        for k in range(len(tr.t_s)):
            by_time.setdefault(int(round(tr.t_s[k] / tolerance_s)), []).append((tr.xyz_m[k], tr.cov_m2[k]))
    d, s_batch, s_live = [], [], []
    for tr in live:
        for k in range(len(tr.t_s)):
            cands = by_time.get(int(round(tr.t_s[k] / tolerance_s)))
            if not cands:
                continue
            x, C = min(cands, key=lambda xc: float(np.linalg.norm(xc[0][:2] - tr.xyz_m[k][:2])))
            d.append(float(np.linalg.norm(x[:2] - tr.xyz_m[k][:2])))
            s_batch.append(float(np.sqrt(np.trace(C[:2, :2]))))
            s_live.append(float(np.sqrt(np.trace(tr.cov_m2[k][:2, :2]))))
    n_live = int(sum(len(t.t_s) for t in live))
    n_batch = int(sum(len(t.t_s) for t in batch))
    if not d:
        return {"matched": 0, "live_epochs": n_live, "batch_epochs": n_batch}
    d, sb, sl = np.array(d), np.array(s_batch), np.array(s_live)
    return {"matched": len(d), "live_epochs": n_live, "batch_epochs": n_batch,
            "dh_median_m": float(np.median(d)), "dh_p95_m": float(np.percentile(d, 95)),
            "within_batch_sigma": float(np.mean(d <= sb)), "within_live_sigma": float(np.mean(d <= sl)),
            "sigma_h_batch_median_m": float(np.median(sb)), "sigma_h_live_median_m": float(np.median(sl)),
            "sigma_ratio_live_batch": float(np.median(sl / sb))}


def write_comparison(path: Path, comparison: dict) -> None:
    atomic_write_text(path, json.dumps(comparison, indent=1))
