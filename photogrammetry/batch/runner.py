"""Many sequences on a Dask cluster (``stereotrack batch``): one calibration per rig, every camera tracked as its
own task, each sequence's later stages as one task, a batch report at the end.

A rig is the set of sequences whose calibrate stage has one fingerprint (the calibration images' content and
the board and calibration settings, ``runner.stage_fingerprints``): it is calibrated once, in a folder of its
own (``rig_folder``), and every sequence adopts that calibrate folder (``tasks.adopt_calibration``). Each
sequence's track stage (which needs no calibration) is a task of its own that runs while the rig is calibrated,
its cameras submitted back to the cluster as tasks (``distributed.worker_client``: the waiting task leaves its
worker's thread free meanwhile); the rest of the sequence is a task that waits for both and finds calibrate and
track current. The cluster is a
``LocalCluster`` of ``workers`` processes (one thread each: the stages run OpenCV on one thread) unless a
scheduler's address is given. A sequence that fails is recorded with its one-line reason and the others go on.

The local workers start without Dask's ``MALLOC_TRIM_THRESHOLD_`` (``local_cluster``): setting it fixes glibc's
mmap threshold at 128 KiB, so every frame-sized array (2.4 MB at 1024×768) is mapped, zero-filled and unmapped
again; measured, one camera of a 20 s 1024×768 sequence tracked in 8.5 s in such a worker against 5.3 s without
it (5.2 s in a plain process). A cluster given by ``scheduler`` keeps its own workers' environment
(docs/scaling.md says what to set).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from photogrammetry.batch import tasks
from photogrammetry.errors import InputError
from photogrammetry.pipeline.runner import stage_fingerprints
from photogrammetry.pipeline.stages import STAGES

log = logging.getLogger("stereotrack.batch")
MALLOC_TRIM = "MALLOC_TRIM_THRESHOLD_"  # glibc's variable; set, it fixes the mmap threshold (module docstring)


def sequence_names(projects: Sequence[Path]) -> list[str]:
    """A name per project: its folder's name, made unique with the project file's stem where folders repeat."""
    names = [Path(p).resolve().parent.name for p in projects]
    return [f"{n}-{Path(p).stem}" if names.count(n) > 1 else n for n, p in zip(names, projects)]


def rigs(configs: Sequence) -> dict[str, list[int]]:
    """Calibrate-stage fingerprint → indices of the sequences that share it."""
    calibrate = [s for s in STAGES if s.name == tasks.CALIBRATE]
    out: dict[str, list[int]] = {}
    for k, config in enumerate(configs):
        out.setdefault(stage_fingerprints(config, calibrate)[tasks.CALIBRATE], []).append(k)
    return out


def rig_folder(config, out_root: Path | None, fingerprint: str) -> str:
    """Where a rig's calibration is made: ``.rigs/<fingerprint>`` in ``out_root``, else beside the output folder
    of its first sequence."""
    base = Path(out_root) if out_root is not None else Path(config.project.output).parent
    return str((base / ".rigs" / fingerprint[:16]).resolve())


def _map_on_cluster(fn: Callable, jobs: list[tuple]) -> list:
    """``StageContext.map_jobs`` inside a task: the jobs as tasks of the same cluster, results in order."""
    from distributed import worker_client

    with worker_client() as client:
        return tasks.results_or_input_error(
            client.gather([client.submit(tasks.track_camera, *job, pure=False) for job in jobs]))


def _track_task(project: str, output: str | None) -> str | None:
    return tasks.track_sequence(project, output, map_jobs=_map_on_cluster)


def _sequence_task(name: str, project: str, output: str | None, calibrate_dir: str | None,
                   tracked: str | None) -> dict:
    """The rest of a sequence once its rig is calibrated and its cameras tracked (``tracked``: only the order)."""
    return tasks.run_sequence(name, project, output, calibrate_dir, map_jobs=_map_on_cluster)


def _rig_task(project: str, rig_output: str) -> str | None:
    try:
        return tasks.calibrate_rig(project, rig_output)
    except Exception:  # noqa: BLE001 (each sequence of the rig then fails on the calibration with its reason)
        return None


def local_cluster(workers: int):
    """A ``LocalCluster`` of ``workers`` one-thread processes whose environment keeps glibc's adaptive mmap
    threshold (module docstring): Dask's pre-spawn environment without ``MALLOC_TRIM_THRESHOLD_``, and the
    variable out of this process's environment while the workers start (a Nanny writes its pre-spawn variables
    into its own process's ``os.environ`` and leaves them there, so an earlier cluster of this process would
    pass it on); restored afterwards."""
    import dask
    from distributed import LocalCluster

    environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ", {}).items()
               if k != MALLOC_TRIM}
    saved = os.environ.pop(MALLOC_TRIM, None)
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    finally:
        if saved is not None:
            os.environ[MALLOC_TRIM] = saved


def run_batch(projects: Sequence[Path], out_root: Path | None = None, scheduler: str | None = None,
              workers: int = 2, on_done: Callable[[dict], None] | None = None) -> dict:
    """Run every project (module docstring); returns the batch record (``sequences``: one record each, in the
    projects' order; ``rigs``; ``seconds``; ``cluster``). ``out_root``: each sequence's output goes to
    ``out_root/<name>`` instead of its project's ``[project] output``. ``on_done``: called with each sequence's
    record as it finishes."""
    from distributed import Client, as_completed

    if not projects:
        raise InputError("batch: give one or more project files")
    logging.getLogger("distributed").setLevel(logging.WARNING)  # the cluster's chatter; its warnings stay
    names = sequence_names(projects)
    outputs = [str((out_root / n).resolve()) if out_root is not None else None for n in names]
    configs, records = [], {}
    for k, project in enumerate(projects):
        try:
            configs.append(tasks.sequence_config(project, outputs[k]))
        except Exception as exc:  # noqa: BLE001 (a project that does not load fails alone)
            configs.append(None)
            records[k] = {"name": names[k], "project": str(project), "output": outputs[k], "status": "failed",
                          "reason": " ".join(str(exc).split()), "seconds": 0.0, "actions": {}}
    valid = [k for k, c in enumerate(configs) if c is not None]
    groups = {fp: [valid[i] for i in idx] for fp, idx in rigs([configs[k] for k in valid]).items()}
    start = time.perf_counter()
    cluster = local_cluster(workers) if scheduler is None else None
    client = Client(scheduler if scheduler is not None else cluster)
    try:
        futures = {}
        for fp, members in groups.items():
            first = members[0]
            rig = client.submit(_rig_task, str(projects[first]), rig_folder(configs[first], out_root, fp),
                                pure=False)
            for k in members:
                tracked = client.submit(_track_task, str(projects[k]), outputs[k], pure=False)
                futures[client.submit(_sequence_task, names[k], str(projects[k]), outputs[k], rig, tracked,
                                      pure=False)] = k
        for future in as_completed(futures):
            k = futures[future]
            try:
                records[k] = future.result()
            except Exception as exc:  # noqa: BLE001 (a worker lost mid-task: that sequence's reason)
                records[k] = {"name": names[k], "project": str(projects[k]), "output": outputs[k],
                              "status": "failed", "reason": " ".join(f"{type(exc).__name__}: {exc}".split()),
                              "seconds": 0.0, "actions": {}}
            if on_done is not None:
                on_done(records[k])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return {"sequences": [records[k] for k in range(len(projects))], "seconds": round(time.perf_counter() - start, 3),
            "rigs": [[names[k] for k in members] for members in groups.values()],
            "cluster": scheduler or f"LocalCluster({workers} workers x 1 thread)"}
