"""Many sequences: ``stereotrack batch`` on a local Dask cluster against serial ``stereotrack run``, same machine.

Run: ``.venv/bin/python -m benchmarks.bench_batch [--sequences 8] [--workers 2] [--seconds 10] [--size 640x480]``.

The sequences are one rig's recordings: ``--sequences`` projects over the renders of ``paper-track2`` with seeds
1..4 (cycled; ``photogrammetry.scene.cached_render``), every one calibrated from the first render's board images.
Serial: each project run in turn in this process (``run_project``; its own two-process tracking and side
calibration, as ``stereotrack run`` does). Batch: ``run_batch`` with ``--workers`` worker processes (one
calibration for the rig, each camera a task). Both start from empty output folders; wall time, the ratio, and
the cluster's cost: start-up, and the round trip of an empty task (``--overhead-tasks`` of them). Each stage's
mean time over the serial runs is printed too: the cost model of docs/scaling.md is built from them.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from photogrammetry.batch.runner import run_batch
from photogrammetry.config import load_config
from photogrammetry.pipeline.stages import run_project
from photogrammetry.scene import cached_render

SEEDS = (1, 2, 3, 4)


def sequences(root: Path, n: int, seconds: float, size: tuple[int, int]) -> list[Path]:
    """``n`` project files of one rig over the cached renders (module docstring)."""
    scenes = [cached_render("paper-track2", seed, seconds, supersample=1, size=size).root for seed in SEEDS]
    calib = scenes[0]
    out = []
    for k in range(n):
        scene = scenes[k % len(scenes)]
        text = (scene / "project.toml").read_text()
        for key in ("video/", "gcp/", "rtk/"):
            text = text.replace(f'"{key}', f'"{scene}/{key}')
        text = text.replace('"calib/', f'"{calib}/calib/')
        folder = root / f"seq{k:02d}"
        folder.mkdir(parents=True)
        (folder / "project.toml").write_text(text)
        out.append(folder / "project.toml")
    return out


def task_overhead(workers: int, n: int) -> tuple[float, float]:
    """(cluster start-up s, mean round trip of an empty task s) of a LocalCluster like the batch's."""
    from distributed import Client, LocalCluster

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    start = time.perf_counter() - t0
    try:
        t0 = time.perf_counter()
        for k in range(n):
            client.submit(int, k, pure=False).result()
        trip = (time.perf_counter() - t0) / n
    finally:
        client.close()
        cluster.close()
    return start, trip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sequences", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each sequence (s)")
    ap.add_argument("--size", default="640x480", help="image size WxH")
    ap.add_argument("--overhead-tasks", type=int, default=200)
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        projects = sequences(root / "projects", args.sequences, args.seconds, size)
        stage_s: dict[str, list[float]] = {}
        t0 = time.perf_counter()
        for p in projects:
            summary = run_project(load_config(p), output=root / "serial" / p.parent.name, show_progress=False)
            for name, record in summary.records.items():
                stage_s.setdefault(name, []).append(record.seconds)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        batch = run_batch(projects, root / "batch", None, args.workers)
        parallel = time.perf_counter() - t0
        failed = [r for r in batch["sequences"] if r["status"] != "ok"]
        if failed:
            raise SystemExit(f"bench_batch: {len(failed)} sequences failed: {failed[0]['reason']}")
        start, trip = task_overhead(args.workers, args.overhead_tasks)
        shutil.rmtree(root / "serial", ignore_errors=True)
    print(f"{args.sequences} sequences of {args.seconds:g} s at {args.size}, one rig; {args.workers} workers")
    print(f"serial stereotrack run: {serial:.1f} s ({serial / args.sequences:.1f} s a sequence)")
    print(f"batch: {parallel:.1f} s; speed-up {serial / parallel:.2f}x")
    print(f"cluster start-up {start:.2f} s; empty task round trip {1000 * trip:.1f} ms")
    means = {name: sum(v) / len(v) for name, v in stage_s.items()}
    print("serial mean stage seconds: " + json.dumps({k: round(v, 2) for k, v in means.items()}))


if __name__ == "__main__":
    main()
