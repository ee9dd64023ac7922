"""The whole job end to end on the demo preset: ``stereotrack run`` wall time vs real time and vs decode-only.

Run: ``.venv/bin/python -m benchmarks.bench_pipeline [--preset paper-track1] [--seconds 60] [--seed 0]
[--supersample 2] [--cores 2] [--size 1920x1080] [--fps 25] [--people N]`` (``--size`` / ``--fps``: the preset's
cameras at that image size and frame rate; HD at camera rate is ``--size 1920x1080 --fps 25``; ``--people N``: the
preset's first person and N − 1 more walking back and forth across the courtyard, drawn from the seed:
``extra_walkers``). The scene is rendered once into the cache (``cached_render``; its time is not part of the job).
The job is a fresh ``stereotrack run`` process on at most ``--cores`` cores, as a user starts it (interpreter start
and imports included). Baselines measured in the same run: decoding every frame of both videos, one after the other
and in two processes at once (the track stage's layout). The per-stage split is each stage's ``stage.json``
``seconds``; calibration builds in a side process while the cameras are tracked, so it is listed apart and "other"
is the wall time outside the main line's stages.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from photogrammetry.pipeline import STAGE_NAMES
from photogrammetry.pipeline.stages import STAGES
from photogrammetry.scene.cache import cached_render_spec
from photogrammetry.scene.presets import preset_spec
from photogrammetry.scene.spec import Look, PersonSpec
from tracking.video import VideoReader

REAL_TIME_GOAL = 5.0  # the goal: the job runs at least 5x faster than the video lasts


def extra_walkers(first: PersonSpec, n: int, seed: int) -> tuple[PersonSpec, ...]:
    """``first`` and ``n − 1`` walkers drawn from ``seed``: each shuttles along a line across the courtyard (site
    x from −4.5 … −2 to 2 … 4.5 m) at 7–13 m range, 0.9–1.5 m/s, with its own height (1.55–1.90 m), clothing and gait
    phase; they cross and occlude each other as people in a square do."""
    rng = np.random.default_rng(seed)
    people = [first]
    for _ in range(n - 1):
        y0, y1 = rng.uniform(7.0, 13.0, 2)
        look = Look(height_m=float(rng.uniform(1.55, 1.90)), build=float(rng.uniform(0.85, 1.2)),
                    shirt=tuple(float(v) for v in rng.uniform(0.05, 0.7, 3)),
                    trousers=tuple(float(v) for v in rng.uniform(0.05, 0.4, 3)))
        people.append(PersonSpec(waypoints_m=((float(rng.uniform(-4.5, -2.0)), float(y0)),
                                              (float(rng.uniform(2.0, 4.5)), float(y1))),
                                 speed_mps=float(rng.uniform(0.9, 1.5)), look=look,
                                 phase0=float(rng.uniform(0, 2 * np.pi)), start_s=float(rng.uniform(0, 2.0))))
    return tuple(people)


def decode_all(path: str) -> int:
    """Decode every frame of ``path``; returns the frame count."""
    return sum(1 for _ in VideoReader(path))


def decode_seconds(videos: list[str], parallel: bool) -> float:
    started = time.perf_counter()
    if parallel:
        with multiprocessing.Pool(len(videos)) as pool:
            pool.map(decode_all, videos)
    else:
        for v in videos:
            decode_all(v)
    return time.perf_counter() - started


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="paper-track1")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--supersample", type=int, default=2)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--size", help="image size WxH (default: the preset's)")
    ap.add_argument("--fps", type=float, help="frame rate (default: the preset's)")
    ap.add_argument("--people", type=int, help="people in the scene (default: the preset's)")
    args = ap.parse_args()
    cpus = sorted(os.sched_getaffinity(0))[: args.cores]
    os.sched_setaffinity(0, cpus)  # inherited by the job's processes

    started = time.perf_counter()
    size = tuple(int(v) for v in args.size.lower().split("x")) if args.size else None
    spec = preset_spec(args.preset, args.seed, args.seconds, args.supersample, size=size)
    if args.fps:
        spec = replace(spec, video=replace(spec.video, fps=args.fps))
    if args.people:
        spec = replace(spec, people=extra_walkers(spec.people[0], args.people, args.seed),
                       name=f"{spec.name}-{args.people}-people")
    scene = cached_render_spec(spec, progress=lambda msg: print(f"  render: {msg}", flush=True))
    render_s = time.perf_counter() - started
    root = Path(scene.root)
    videos = [str(root / "video" / f"{cam}.avi") for cam in ("left", "right")]
    first = VideoReader(videos[0])
    first.close()
    info = first.info
    frames = [decode_all(v) for v in videos]  # also warms the page cache for both baselines and the job
    sequential_s = decode_seconds(videos, parallel=False)
    parallel_s = decode_seconds(videos, parallel=True)

    started = time.perf_counter()
    warm = "import photogrammetry.cli, photogrammetry.pipeline.stages as s; s.warm_up()"
    subprocess.run([sys.executable, "-c", warm], check=True)
    imports_s = time.perf_counter() - started

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        started = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "photogrammetry", "run", str(root / "project.toml"),
                               "--out", str(out)], capture_output=True, text=True)
        wall_s = time.perf_counter() - started
        if proc.returncode != 0:
            print(proc.stderr[-4000:], file=sys.stderr)
            raise SystemExit(f"stereotrack run failed with exit status {proc.returncode}")
        stages = {s: json.loads((out / s / "stage.json").read_text())["seconds"] for s in STAGE_NAMES}

    video_s = args.seconds
    print(f"pipeline end to end: {spec.name} seed {args.seed}, {video_s:g} s at {info.fps:g} fps "
          f"({frames[0]} + {frames[1]} frames, {info.width_px}x{info.height_px}, {args.supersample}x supersampled "
          f"render), {len(cpus)} cores (cpus {cpus})")
    print(f"  render (cached_render, not part of the job): {render_s:7.1f} s")
    print(f"  decode-only both videos: {sequential_s:6.2f} s one after the other, {parallel_s:6.2f} s in 2 processes")
    print(f"  stereotrack run wall time:  {wall_s:7.1f} s")
    print(f"  ratio real time / wall:     {video_s / wall_s:7.2f} x (goal >= {REAL_TIME_GOAL:g} x)")
    print(f"  ratio wall / decode-only:   {wall_s / parallel_s:7.1f} x (2 processes), "
          f"{wall_s / sequential_s:.1f} x (sequential)")
    side = {s.name for s in STAGES if s.side}
    main_line = [s for s in STAGE_NAMES if s not in side]
    per_video = sum(stages[s] for s in STAGE_NAMES if s != "calibrate")
    print("  per stage (stage.json seconds):")
    for s in STAGE_NAMES:
        note = "  (side process, overlaps the next stages)" if s in side else ""
        print(f"    {s:<10} {stages[s]:7.1f} s  {100 * stages[s] / wall_s:5.1f} %{note}")
    print(f"    {'other':<10} {wall_s - sum(stages[s] for s in main_line):7.1f} s  (interpreter start, imports, input "
          f"fingerprints, waiting for a side stage, summary; start + every stage's imports alone took "
          f"{imports_s:.1f} s, most of them load while the cameras are tracked)")
    print(f"  without calibration (a once-per-rig cost): {per_video:.1f} s = {video_s / per_video:.2f} x real time")

if __name__ == "__main__":
    main()
