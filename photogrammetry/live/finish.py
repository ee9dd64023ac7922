"""When live mode stops: the run's artifacts from the live estimates, and the comparison with a batch re-run.

The live output folder is a workspace like a run's: ``calibrate`` and ``observe`` as the finished run had them
(the live estimates rest on them), ``adjust`` with the live trajectories (``trajectory_local.csv``; the network's
``poses.json``, ``points.csv``, ``qc.json`` of the run), then the ``georef`` and ``report`` stages themselves on
it: the same exports (CSV, GeoJSON, KML, GPX, map), accuracy tables and report as ``stereotrack run``. Each stage
folder is published atomically (``Workspace.write_stage``).

The batch re-run is ``stereotrack run`` on the frames live mode received (``recorded/<camera>.avi``, lossless),
into ``batch/``, with the run's calibration. The comparison first matches people: each live track with the batch
tracks that follow the same person (``compare``); it then pairs each live epoch with that person's batch epoch of
the same time and tests the horizontal difference against the batch's horizontal σ (``sqrt(trace Σ_EN)``). A live
epoch of a person the batch has no epoch of at that time is counted, not compared with whoever else is there.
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


SAME_PERSON_CHI2 = 13.8155  # χ²₂ at 0.999: a live track and a batch track whose median squared distance is under it


def compare(live: list[Trajectory], batch: list[Trajectory], tolerance_s: float = 1e-3) -> dict:
    """Live against batch, person by person, then epoch by epoch (module docstring).

    A live track follows a batch track when, over the times both have, the median of their horizontal squared
    Mahalanobis distance (live + batch covariance) is under ``SAME_PERSON_CHI2``: one test per pair of tracks, so
    a stretch where either is off does not cut the pair, and another person passing near does not make one.
    Each live epoch is compared with the batch epoch of the same time on a batch track its track follows (the
    nearest, should two). Live epochs without one (the batch has no epoch of that person then) are counted in
    ``live_without_batch``, not compared. Returns matched epochs, horizontal differences (m), the share within the
    batch's 1σ and within the live σ (of the matched epochs, and ``within_batch_sigma_of_live``: of every live
    epoch), and the σ ratio live / batch (medians)."""
    keys = [np.rint(np.asarray(tr.t_s) / tolerance_s).astype(np.int64) for tr in batch]
    d, s_batch, s_live = [], [], []
    for tr in live:
        t = np.rint(np.asarray(tr.t_s) / tolerance_s).astype(np.int64)
        followed = [b for b, k in enumerate(keys) if _same_person(tr, t, batch[b], k)]
        for i in range(len(t)):
            cands = [(batch[b].xyz_m[j], batch[b].cov_m2[j]) for b in followed
                     for j in np.flatnonzero(keys[b] == t[i])[:1].tolist()]
            if not cands:
                continue
            x, C = min(cands, key=lambda xc: float(np.linalg.norm(xc[0][:2] - tr.xyz_m[i][:2])))
            d.append(float(np.linalg.norm(x[:2] - tr.xyz_m[i][:2])))
            s_batch.append(float(np.sqrt(np.trace(C[:2, :2]))))
            s_live.append(float(np.sqrt(np.trace(tr.cov_m2[i][:2, :2]))))
    n_live = int(sum(len(t.t_s) for t in live))
    n_batch = int(sum(len(t.t_s) for t in batch))
    if not d:
        return {"matched": 0, "live_epochs": n_live, "batch_epochs": n_batch, "live_without_batch": n_live}
    d, sb, sl = np.array(d), np.array(s_batch), np.array(s_live)
    return {"matched": len(d), "live_epochs": n_live, "batch_epochs": n_batch, "live_without_batch": n_live - len(d),
            "dh_median_m": float(np.median(d)), "dh_p95_m": float(np.percentile(d, 95)),
            "within_batch_sigma": float(np.mean(d <= sb)), "within_live_sigma": float(np.mean(d <= sl)),
            "within_batch_sigma_of_live": float(np.sum(d <= sb) / n_live),
            "sigma_h_batch_median_m": float(np.median(sb)), "sigma_h_live_median_m": float(np.median(sl)),
            "sigma_ratio_live_batch": float(np.median(sl / sb))}


def _same_person(live: Trajectory, live_keys: np.ndarray, batch: Trajectory, batch_keys: np.ndarray) -> bool:
    """Whether ``live`` follows ``batch`` (``compare``): the median horizontal squared Mahalanobis distance over
    their common times (``*_keys``: times in units of the tolerance) under ``SAME_PERSON_CHI2``."""
    common, il, ib = np.intersect1d(live_keys, batch_keys, return_indices=True)
    if not len(common):
        return False
    dx = live.xyz_m[il, :2] - batch.xyz_m[ib, :2]
    C = live.cov_m2[il, :2, :2] + batch.cov_m2[ib, :2, :2]
    m2 = np.einsum("ni,nij,nj->n", dx, np.linalg.inv(C), dx)
    return bool(np.median(m2) <= SAME_PERSON_CHI2)


def write_comparison(path: Path, comparison: dict) -> None:
    atomic_write_text(path, json.dumps(comparison, indent=1))
