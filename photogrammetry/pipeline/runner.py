"""Run the stages of a job in order through the workspace: skip what is current, resume after interruption.

A stage is a :class:`Stage`: its input files (by role and content) and settings (from the project config),
the upstream stages' fingerprints and the digest of its code make its fingerprint; ``build(ctx, out_dir)``
fills its artifact folder and returns a JSON-able summary. Stages never pass Python objects to each other:
each reads its upstream artifacts from disk, so a resumed run behaves exactly like an uninterrupted one.

A stage marked ``side`` is built in a side process while the stages after it that do not need it run
(calibration while the cameras are tracked); it is waited for before the first stage that needs it, and
its error, being the earlier stage's, wins over a later stage's.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from photogrammetry.code_digest import code_digest
from photogrammetry.config import ProjectConfig
from photogrammetry.errors import InputError
from photogrammetry.workspace import StageRecord, Workspace, fingerprint

log = logging.getLogger("stereotrack.pipeline")
_CAN_FORK = "fork" in multiprocessing.get_all_start_methods()  # side stages need it (else they run in line)
LOG_FILE = "stereotrack.log"


@dataclass(frozen=True)
class StageContext:
    """What a stage may use: the config, the workspace, and where each finished stage lives."""

    config: ProjectConfig
    workspace: Workspace
    show_progress: bool = True
    idle: Callable[[], None] = lambda: None  # a stage waiting on worker processes calls it now and then
    # runs a stage's independent jobs (function, argument tuples) → results in order; None: the stage's own
    # process pool. The batch runner passes its cluster's (``photogrammetry.batch``).
    map_jobs: Callable[[Callable, list[tuple]], list] | None = None

    def artifact(self, stage: str, name: str) -> Path:
        """Path of file ``name`` in the finished ``stage``'s folder (raises InputError when missing)."""
        path = self.workspace.stage_dir(stage) / name
        if not path.exists():
            raise InputError(f"{path}: artifact of stage '{stage}' is missing; rerun with --from {stage}")
        return path


def progress_bar(ctx: StageContext, stage: str, total: int | None, unit: str):
    """A tqdm bar with rate and ETA on the terminal (stderr); nothing when stderr is no terminal (a log file, a
    test capturing the one error line) or when ``ctx.show_progress`` is False."""
    from tqdm import tqdm

    return tqdm(total=total, desc=stage, unit=unit, leave=False, dynamic_ncols=True, mininterval=0.5,
                disable=None if ctx.show_progress else True)


@contextmanager
def timed_progress(ctx: StageContext, stage: str, expected_s: float | None) -> Iterator[None]:
    """A bar of the seconds spent against ``expected_s`` (the stage's duration in its last finished run, from
    its ``stage.json``), so a stage whose work cannot be counted from outside (one adjustment solve) still
    shows an ETA; nothing without a previous run of more than 2 s, or off a terminal."""
    if expected_s is None or expected_s < 2.0:
        yield
        return
    import threading

    bar = progress_bar(ctx, stage, round(expected_s, 1), "s")
    if bar.disable:
        yield
        return
    done = threading.Event()
    start = time.perf_counter()

    def tick() -> None:
        while not done.wait(0.5):
            bar.n = min(round(time.perf_counter() - start, 1), bar.total)
            bar.refresh()

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
        bar.close()


@dataclass(frozen=True)
class Stage:
    name: str
    build: Callable[[StageContext, Path], dict | None]
    inputs: Callable[[ProjectConfig], Sequence[Path]] = lambda config: ()
    settings: Callable[[ProjectConfig], object] = lambda config: None
    upstream: tuple[str, ...] = ()
    side: bool = False  # may be built in a side process while later stages that do not need it run
    module: str | None = None  # the module whose import closure is the stage's code (its digest is fingerprinted)
    timed_progress: bool = False  # show a bar against the stage's previous duration (no counted progress inside)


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
    warm_up: Callable[[], None] | None = None,
    map_jobs: Callable[[Callable, list[tuple]], list] | None = None,
    side_processes: bool = True,
) -> RunSummary:
    """Run ``stages`` in order. ``from_stage`` redoes that stage and every later one; ``force`` redoes all.
    ``warm_up`` runs at the first ``StageContext.idle()`` call (a stage waiting on its workers: imports ahead);
    every call raises the error of a side stage that has failed, so a wrong board stops the tracking at once.
    ``map_jobs``: ``StageContext.map_jobs``; ``side_processes`` False builds side stages in line (inside a
    process that may not fork children, e.g. a cluster's worker).

    Raises InputError for an unknown ``from_stage`` or when a stage before it has never finished.
    """
    names = [s.name for s in stages]
    if from_stage is not None and from_stage not in names:
        raise InputError(f"--from {from_stage}: unknown stage; expected one of {names}")
    workspace = Workspace(config.project.output)
    handler = _attach_log_file(workspace.root / LOG_FILE)
    side: dict[str, _SideBuild] = {}
    todo = [warm_up] if warm_up is not None else []

    def idle() -> None:
        while todo:
            todo.pop()()
        for build in side.values():
            build.raise_if_failed()

    ctx = StageContext(config, workspace, show_progress, idle, map_jobs)
    summary = RunSummary()
    start = time.perf_counter()
    fingerprints: dict[str, str] = {}
    redo = force
    try:
        for k, stage in enumerate(stages):
            for name in stage.upstream:
                if name in side:
                    summary.records[name] = side.pop(name).wait()
            redo = redo or stage.name == from_stage
            fp = stage_fingerprint(config, stage, fingerprints)  # inputs are read when the run gets to it
            fingerprints[stage.name] = fp
            if not redo and workspace.is_current(stage.name, fp):
                summary.actions[stage.name] = "skipped"
                summary.records[stage.name] = workspace.record(stage.name)
                log.info("stage %s: current, skipped", stage.name)
                continue
            if from_stage is not None and not redo:
                raise InputError(f"{workspace.root}: stage '{stage.name}' (before --from {from_stage}) is not "
                                 "current in this output folder; run without --from first")
            summary.actions[stage.name] = "ran"
            if stage.side and side_processes and _CAN_FORK and k + 1 < len(stages) and \
                    stage.name not in stages[k + 1].upstream:
                log.info("stage %s: running in a side process", stage.name)
                side[stage.name] = _SideBuild(stage, lambda s=stage, fp=fp: _build(ctx, s, fp))
                continue
            summary.records[stage.name] = _build(ctx, stage, fp)
        for name in list(side):
            summary.records[name] = side.pop(name).wait()
    except BaseException as exc:
        _settle(side, exc)
        raise
    finally:
        logging.getLogger().removeHandler(handler)
        handler.close()
    summary.records = {s.name: summary.records[s.name] for s in stages}
    summary.seconds = time.perf_counter() - start
    return summary


def stage_fingerprint(config: ProjectConfig, stage: Stage, upstream: dict[str, str]) -> str:
    """The fingerprint of ``stage`` under ``config`` given its upstream stages' fingerprints (``upstream``)."""
    return fingerprint(stage.inputs(config), {"stage": stage.name, "settings": stage.settings(config)},
                       [upstream[u] for u in stage.upstream], code_digest(stage.module) if stage.module else "")


def stage_fingerprints(config: ProjectConfig, stages: Sequence[Stage]) -> dict[str, str]:
    """Every stage's fingerprint, in order (what a run compares with each ``stage.json``)."""
    out: dict[str, str] = {}
    for stage in stages:
        out[stage.name] = stage_fingerprint(config, stage, out)
    return out


def _build(ctx: StageContext, stage: Stage, fp: str) -> StageRecord:
    log.info("stage %s: running", stage.name)
    previous = ctx.workspace.record(stage.name)
    expected = previous.seconds if previous is not None and stage.timed_progress else None
    with timed_progress(ctx, stage.name, expected):
        record = ctx.workspace.write_stage(stage.name, fp, lambda out: stage.build(ctx, out))
    log.info("stage %s: done in %.1f s", stage.name, record.seconds)
    return record


class _SideBuild:
    """``build()`` in a forked process; ``wait()`` returns its result or raises its exception.

    The child turns the first SIGINT into KeyboardInterrupt (the stage removes its temporary folder) and
    ignores later ones, so a Ctrl-C that reaches it both from the terminal and from the parent is handled once.
    """

    def __init__(self, stage: Stage, build: Callable[[], StageRecord]):
        self.stage = stage
        ctx = multiprocessing.get_context("fork")
        self._conn, child_conn = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_side_main, args=(build, child_conn), name=f"stage-{stage.name}",
                                 daemon=True)
        with opencv_one_thread_for_fork():
            self._proc.start()
        child_conn.close()
        self._result: tuple[str, object] | None = None

    def raise_if_failed(self) -> None:
        """Raise the stage's exception if it has already failed (does not wait)."""
        if self._result is None and self._conn.poll():
            self._receive()
        if self._result is not None and self._result[0] == "error":
            raise self._result[1]

    def _receive(self) -> None:
        try:
            self._result = self._conn.recv()
        except EOFError:
            self._result = "error", RuntimeError(f"stage {self.stage.name}: its process ended without a result "
                                                 f"(exit status {self._proc.exitcode})")

    def wait(self) -> StageRecord:
        """The stage's record; its exception (KeyboardInterrupt when it was interrupted) otherwise. Ctrl-C while
        waiting reaches the child too."""
        try:
            if self._result is None:
                self._receive()
        finally:
            self.interrupt()  # a no-op once the child has answered (it ignores SIGINT from then on)
            self._proc.join()
            self._conn.close()
        kind, value = self._result
        if kind == "ok":
            return value
        if kind == "interrupted":
            raise KeyboardInterrupt
        raise value

    def interrupt(self) -> None:
        if self._result is None and self._proc.is_alive():
            os.kill(self._proc.pid, signal.SIGINT)


def _side_main(build: Callable[[], StageRecord], conn) -> None:
    def once(signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, once)
    try:
        result = ("ok", build())
    except KeyboardInterrupt:
        result = ("interrupted", None)
    except BaseException as exc:  # every failure goes back to the parent
        result = ("error", exc)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        conn.send(result)
    except Exception:  # the exception does not pickle: send its text
        conn.send(("error", RuntimeError("".join(traceback.format_exception(result[1])))))
    conn.close()


def _settle(side: dict[str, _SideBuild], exc: BaseException) -> None:
    """After ``exc`` in a later stage: stop (on Ctrl-C) or finish the side builds; an error of one of them is
    raised instead of ``exc`` (it is an earlier stage's)."""
    interrupted = isinstance(exc, KeyboardInterrupt)
    for build in side.values():
        if interrupted:
            build.interrupt()
    for build in side.values():
        try:
            build.wait()
        except KeyboardInterrupt:
            pass
        except BaseException as side_exc:
            if not interrupted and side_exc is not exc:
                raise side_exc from exc
    side.clear()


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


@contextmanager
def opencv_one_thread_for_fork() -> Iterator[None]:
    """OpenCV (when imported) on one thread within the block; processes forked there inherit that.

    A forked child gets OpenCV's thread pool without its threads: using or resizing it there can wait forever
    on a condition variable a parent thread held at the fork (a track worker hung in ``cv2.setNumThreads``).
    With one thread in the parent the pool's workers are joined before the fork, and the children keep one
    OpenCV thread, which is what they want (the processes already fill the cores).
    """
    cv2 = sys.modules.get("cv2")
    if cv2 is None:  # never imported: there is no pool
        yield
        return
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)
