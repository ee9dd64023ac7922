"""Demo scene render speed: a full ``render_scene`` vs re-casting every pixel of every frame.

Run: ``.venv/bin/python -m benchmarks.bench_scene [--seconds 20] [--supersample 2] [--size 1024x768]``.
The baseline, measured in the same run, is the naive renderer: every frame of both cameras fully re-cast
(static scene + person), timed on a few frames and scaled to the clip. The ratio is baseline / actual;
the absolute wall time (and the cores it ran on) is printed too, for the issue's 90 s goal.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from photogrammetry.scene import get_preset, render_scene
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import PAPER_LEFT, camera_from_paper, rig_poses_site
from photogrammetry.scene.video import CameraRenderer
from photogrammetry.scene.world import courtyard, render_static


def naive_frame_s(size: tuple[int, int], k: int, frames: int = 2) -> float:
    """Seconds to re-cast one whole frame of one camera (static scene + person), averaged."""
    p = get_preset("paper-track1")
    cam = camera_from_paper("left", PAPER_LEFT, size)
    T = rig_poses_site(p.rig)[0]
    r = CameraRenderer(cam, T, k, courtyard(0), Lighting())
    walker = p.walkers[0].build(1, 10.0)
    started = time.perf_counter()
    for f in range(frames):
        render_static(r.world, r.lighting, r.origin, r.dirs.reshape(-1, 3))
        r.render([walker.pose(3.0 + f * 0.1)[0]])
    return (time.perf_counter() - started) / frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--supersample", type=int, default=2)
    ap.add_argument("--size", default="1024x768")
    args = ap.parse_args()
    size = tuple(int(v) for v in args.size.split("x"))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    with tempfile.TemporaryDirectory() as tmp:
        started = time.perf_counter()
        render_scene("paper-track1", 0, args.seconds, Path(tmp) / "scene", args.supersample, "mjpg", size)
        actual = time.perf_counter() - started
    n_frames = int(round(args.seconds * get_preset("paper-track1").fps))
    naive = naive_frame_s(size, args.supersample) * n_frames * 2
    print(f"scene render paper-track1 {args.seconds:g} s at {size[0]}x{size[1]}, {args.supersample}x"
          f"{args.supersample} supersampling, {cores} cores")
    print(f"  actual render_scene: {actual:8.1f} s (goal <= 90 s)")
    print(f"  naive full re-cast:  {naive:8.1f} s (video only, extrapolated from 2 frames)")
    print(f"  ratio naive/actual:  {naive / actual:8.2f}")
    print(f"  frames/s (both cameras): {2 * n_frames / actual:.2f}; numpy {np.__version__}")


if __name__ == "__main__":
    main()
