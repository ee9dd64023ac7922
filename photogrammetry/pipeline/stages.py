"""The job's stages, in order, with what each depends on."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from photogrammetry.config import ProjectConfig, load_config
from photogrammetry.pipeline import (
    STAGE_NAMES,
    stage_adjust,
    stage_calibrate,
    stage_georef,
    stage_observe,
    stage_report,
    stage_track,
)
from photogrammetry.pipeline.runner import RunSummary, Stage, run_stages

STAGES = (
    Stage("calibrate", stage_calibrate.build, stage_calibrate.inputs, stage_calibrate.settings, side=True),
    Stage("track", stage_track.build, stage_track.inputs, stage_track.settings),
    Stage("observe", stage_observe.build, stage_observe.inputs, stage_observe.settings, ("calibrate", "track")),
    Stage("adjust", stage_adjust.build, settings=stage_adjust.settings, upstream=("observe", "calibrate")),
    Stage("georef", stage_georef.build, stage_georef.inputs, stage_georef.settings, ("adjust", "observe")),
    Stage("report", stage_report.build, upstream=("calibrate", "adjust", "georef")),
)
if tuple(s.name for s in STAGES) != STAGE_NAMES:  # pragma: no cover - a programming error, caught by any test
    raise RuntimeError("photogrammetry.pipeline.STAGE_NAMES is out of date")


def run_project(config: ProjectConfig, *, from_stage: str | None = None, force: bool = False,
                output: Path | None = None, show_progress: bool = True) -> RunSummary:
    """Run every stage of ``config`` (optionally into another ``output`` folder)."""
    if output is not None:
        config = replace(config, project=replace(config.project, output=Path(output).resolve()))
    return run_stages(config, STAGES, from_stage=from_stage, force=force, show_progress=show_progress)


def run_project_file(path: str | Path, **kwargs) -> RunSummary:
    return run_project(load_config(path), **kwargs)
