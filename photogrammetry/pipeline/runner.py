"""Run the stages of a job in order through the workspace: skip what is current, resume after interruption.

A stage is a :class:`Stage`: its input files and settings (from the project config) plus the upstream
stages' fingerprints make its fingerprint; ``build(ctx, out_dir)`` fills its artifact folder and returns
a JSON-able summary. Stages never pass Python objects to each other: each reads its upstream artifacts
from disk, so a resumed run behaves exactly like an uninterrupted one.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.workspace import StageRecord, Workspace, fingerprint

log = logging.getLogger("stereotrack.pipeline")
LOG_FILE = "stereotrack.log"


@dataclass(frozen=True)
class StageContext:
    """What a stage may use: the config, the workspace, and where each finished stage lives."""

    config: ProjectConfig
    workspace: Workspace
    show_progress: bool = True

    def artifact(self, stage: str, name: str) -> Path:
        """Path of file ``name`` in the finished ``stage``'s folder (raises InputError when missing)."""
        path = self.workspace.stage_dir(stage) / name
        if not path.exists():
            raise InputError(f"{path}: artifact of stage '{stage}' is missing; rerun with --from {stage}")
        return path


@dataclass(frozen=True)
class Stage:
    name: str
    build: Callable[[StageContext, Path], dict | None]
    inputs: Callable[[ProjectConfig], Sequence[Path]] = lambda config: ()
    settings: Callable[[ProjectConfig], object] = lambda config: None
    upstream: tuple[str, ...] = ()


@dataclass
class RunSummary:
    """Per stage: ``"ran"`` or ``"skipped"``, its record, and the total wall time."""

    actions: dict[str, str] = field(default_factory=dict)
    records: dict[str, StageRecord] = field(default_factory=dict)
    seconds: float = 0.0


def run_stages(
    config: ProjectConfig,
    stages: Sequence[Stage],
    *,
    from_stage: str | None = None,
    force: bool = False,
    show_progress: bool = True,
) -> RunSummary:
    """Run ``stages`` in order. ``from_stage`` redoes that stage and every later one; ``force`` redoes all.

    Raises InputError for an unknown ``from_stage`` or when a stage before it has never finished.
    """
    names = [s.name for s in stages]
    if from_stage is not None and from_stage not in names:
        raise InputError(f"--from {from_stage}: unknown stage; expected one of {names}")
    workspace = Workspace(config.project.output)
    handler = _attach_log_file(workspace.root / LOG_FILE)
    ctx = StageContext(config, workspace, show_progress)
    summary = RunSummary()
    fingerprints: dict[str, str] = {}
    start = time.perf_counter()
    redo = force
    try:
        for stage in stages:
            redo = redo or stage.name == from_stage
            fp = fingerprint(
                stage.inputs(config), {"stage": stage.name, "settings": stage.settings(config)},
                [fingerprints[u] for u in stage.upstream],
            )
            fingerprints[stage.name] = fp
            if not redo and workspace.is_current(stage.name, fp):
                summary.actions[stage.name] = "skipped"
                summary.records[stage.name] = workspace.record(stage.name)
                log.info("stage %s: current, skipped", stage.name)
                continue
            if from_stage is not None and not redo:
                raise InputError(f"{workspace.root}: stage '{stage.name}' (before --from {from_stage}) is not "
                                 "current in this output folder; run without --from first")
            log.info("stage %s: running", stage.name)
            record = workspace.write_stage(stage.name, fp, lambda out, s=stage: s.build(ctx, out))
            summary.actions[stage.name] = "ran"
            summary.records[stage.name] = record
            log.info("stage %s: done in %.1f s", stage.name, record.seconds)
    finally:
        logging.getLogger().removeHandler(handler)
        handler.close()
    summary.seconds = time.perf_counter() - start
    return summary


class _LogFile(logging.FileHandler):
    """The run's log file; a full disk or a file-size limit drops log lines instead of printing tracebacks
    (the stage that fails to write its artifact reports the problem as one line)."""

    def handleError(self, record: logging.LogRecord) -> None:
        pass


def _attach_log_file(path: Path) -> logging.Handler:
    try:
        handler = _LogFile(path, encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot write the log file ({exc.strerror}); free disk space or choose "
                         "another output folder") from exc
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    handler.setLevel(logging.DEBUG)
    root = logging.getLogger()
    root.addHandler(handler)
    if root.level > logging.INFO or root.level == logging.NOTSET:
        root.setLevel(logging.INFO)
    return handler
