"""The batch's tasks, as a cluster's workers run them: calibrate a rig once, track a sequence (each camera its own
task), run the rest of a sequence.

Tasks exchange paths and small JSON-able records only: every stage reads and writes its folder on storage all
workers see (the projects' output folders), never arrays through the scheduler. A sequence runs the same stages
as ``stereotrack run`` with the same fingerprints, so a batch resumes where it stopped and a finished sequence
is skipped; its cameras are tracked as separate tasks of the cluster (``run_stages``' ``map_jobs``) and no stage
forks processes of its own inside a worker.
"""

from __future__ import annotations

import shutil
import time
from dataclasses import replace
from pathlib import Path

from photogrammetry.config import ProjectConfig, load_config
from photogrammetry.errors import InputError
from photogrammetry.pipeline.runner import run_stages
from photogrammetry.pipeline.stages import STAGES, run_project

CALIBRATE = "calibrate"
TRACK = "track"


def sequence_config(project: str | Path, output: str | Path | None) -> ProjectConfig:
    """The project's config, its output folder replaced by ``output`` when given."""
    config = load_config(project)
    if output is not None:
        config = replace(config, project=replace(config.project, output=Path(output).resolve()))
    return config


def calibrate_rig(project: str, rig_output: str) -> str:
    """Run (or reuse) the calibrate stage of ``project`` into the rig's own folder ``rig_output`` (no sequence's:
    a runner cleans its folder's unfinished stages when it starts, and the sequence's tracking runs meanwhile);
    the calibrate folder's path."""
    config = sequence_config(project, rig_output)
    run_stages(config, [s for s in STAGES if s.name == CALIBRATE], show_progress=False, side_processes=False)
    return str(Path(rig_output).resolve() / CALIBRATE)


def adopt_calibration(config: ProjectConfig, calibrate_dir: str | None) -> bool:
    """Copy the rig's finished calibrate folder into this sequence's output unless it is there already; the
    runner then finds it current (its fingerprint is of the calibration inputs' content and settings, which the
    rig's sequences share). Returns whether it was copied."""
    if calibrate_dir is None:
        return False
    target = Path(config.project.output) / CALIBRATE
    if target.exists():
        return False
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(target.name + ".adopting")
    shutil.rmtree(partial, ignore_errors=True)
    shutil.copytree(calibrate_dir, partial)
    partial.rename(target)
    return True


def track_camera(*job) -> dict:
    """One camera of one sequence (the track stage's own job, on one OpenCV thread as in its process pool). A
    video the tracker cannot read is an answer, ``{"input_error": message}`` (the sequence's task raises it as
    its reason), not a worker's crash report."""
    import cv2

    from photogrammetry.pipeline.stage_track import _track_one
    from tracking.errors import InputError as TrackingInputError

    cv2.setNumThreads(1)
    try:
        return _track_one(*job)
    except (InputError, TrackingInputError) as exc:
        return {"input_error": str(exc)}


def results_or_input_error(results: list[dict]) -> list[dict]:
    """The cameras' results, or the first camera's input error raised (InputError)."""
    for res in results:
        if "input_error" in res:
            raise InputError(res["input_error"])
    return results


def track_sequence(project: str, output: str | None, map_jobs=None) -> str | None:
    """Run (or reuse) the track stage of one sequence, which needs no calibration, so that it runs while its rig
    is calibrated; None (the reason comes from ``run_sequence``, which runs the stage again) when it fails."""
    try:
        config = sequence_config(project, output)
        run_stages(config, [s for s in STAGES if s.name == TRACK], show_progress=False, map_jobs=map_jobs,
                   side_processes=False)
        return str(Path(config.project.output) / TRACK)
    except Exception:  # noqa: BLE001 (reported by run_sequence)
        return None


def run_sequence(name: str, project: str, output: str | None, calibrate_dir: str | None, map_jobs=None) -> dict:
    """Run one sequence; its record: status ``ok`` with the stages' actions and the report's numbers, or
    ``failed`` with the one-line reason (a bad sequence fails alone)."""
    start = time.perf_counter()
    record = {"name": name, "project": str(project), "output": None, "status": "failed", "reason": "",
              "seconds": 0.0, "actions": {}}
    try:
        config = sequence_config(project, output)
        record["output"] = str(config.project.output)
        record["calibration_shared"] = adopt_calibration(config, calibrate_dir)
        summary = run_project(config, show_progress=False, map_jobs=map_jobs, side_processes=map_jobs is None)
        record.update(status="ok", actions=dict(summary.actions))
    except Exception as exc:  # noqa: BLE001 (any failure of one sequence is its record, the others go on)
        record["reason"] = " ".join(f"{type(exc).__name__}: {exc}".split()) if not str(exc) else " ".join(
            str(exc).split())
    record["seconds"] = round(time.perf_counter() - start, 3)
    return record
