"""The job's stages, in order, with what each depends on."""

from __future__ import annotations

import importlib
import logging
import signal
import sys
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

from photogrammetry.config import ProjectConfig, load_config
from photogrammetry.pipeline import STAGE_NAMES
from photogrammetry.pipeline.runner import RunSummary, Stage, run_stages

log = logging.getLogger("stereotrack.pipeline")


def _module(stage: str):
    name = f"photogrammetry.pipeline.stage_{stage}"
    if name in sys.modules:
        return sys.modules[name]
    with _interrupt_after():
        return importlib.import_module(name)


@contextmanager
def _interrupt_after():
    """Hold Ctrl-C back until the block ends (a module is being imported mid-run). Inside an extension module's
    initialisation an interrupt becomes an ImportError (gtsam), and inside code that a library builds with
    ``exec`` (dataclasses) CPython marks it unhandled even when caught, so ``python -m`` would end by the signal
    instead of exit status 130."""
    pending: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: pending.append(signum))
    except ValueError:  # not the main thread: nothing to hold back
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pending:
        raise KeyboardInterrupt


def _part(stage: str, attr: str) -> Callable:
    """Function ``attr`` of the stage's module, imported on first call: a run loads a stage's libraries (OpenCV,
    GTSAM, pyproj, matplotlib...) when it gets there, or earlier in ``warm_up``, not at start-up."""

    def call(*args):
        return getattr(_module(stage), attr)(*args)

    return call


def warm_up() -> None:
    """Import every stage's module; the track stage calls it while its worker processes run."""
    for name in STAGE_NAMES:
        _module(name)


def _stage(name: str, *, inputs: bool = True, settings: bool = True, upstream: tuple[str, ...] = (),
           side: bool = False, timed: bool = False) -> Stage:
    return Stage(name, _part(name, "build"), _part(name, "inputs") if inputs else (lambda config: ()),
                 _part(name, "settings") if settings else (lambda config: None), upstream, side,
                 module=f"photogrammetry.pipeline.stage_{name}", timed_progress=timed)


STAGES = (
    _stage("calibrate", side=True),
    _stage("track"),
    _stage("observe", upstream=("calibrate", "track"), timed=True),
    _stage("adjust", inputs=False, upstream=("observe", "calibrate"), timed=True),
    _stage("georef", upstream=("adjust", "observe")),
    _stage("report", inputs=False, settings=False, upstream=("calibrate", "adjust", "georef")),
)
if tuple(s.name for s in STAGES) != STAGE_NAMES:  # pragma: no cover - a programming error, caught by any test
    raise RuntimeError("photogrammetry.pipeline.STAGE_NAMES is out of date")


def run_project(config: ProjectConfig, *, from_stage: str | None = None, force: bool = False,
                output: Path | None = None, show_progress: bool = True,
                map_jobs: Callable[[Callable, list[tuple]], list] | None = None,
                side_processes: bool = True) -> RunSummary:
    """Run every stage of ``config`` (optionally into another ``output`` folder), after reading and validating
    every input file (``preflight``: a wrong CRS is refused in seconds, not after the tracking).
    ``map_jobs``, ``side_processes``: as ``runner.run_stages`` (the batch runner's cluster)."""
    if output is not None:
        config = replace(config, project=replace(config.project, output=Path(output).resolve()))
    from photogrammetry.pipeline.preflight import preflight

    for finding in preflight(config):
        log.warning("%s", finding.message)
    return run_stages(config, STAGES, from_stage=from_stage, force=force, show_progress=show_progress,
                      warm_up=warm_up, map_jobs=map_jobs, side_processes=side_processes)


def run_project_file(path: str | Path, **kwargs) -> RunSummary:
    return run_project(load_config(path), **kwargs)
