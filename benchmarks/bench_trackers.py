"""Speed of every available tracker (time of ``update`` only) as a ratio to the pattern tracker.

Run: ``.venv/bin/python -m benchmarks.bench_trackers [--frames N] [--width W]``. A textured square moves
over a noisy background at the thesis's 640x480 (default); each tracker follows it and the table lists
ms per update and the ratio to the SQDIFF pattern tracker measured in the same run (the machine is
shared: compare ratios, not absolutes).
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np

from tracking.zoo.evaluation import TrackerSetup, run_trackers
from tracking.zoo.registry import tracker_names

BASELINE = "pattern"


def synthetic_clip(n_frames: int, width: int, height: int, seed: int = 0):
    """Frames (list of (H, W, 3) uint8), the initial box and the background of a moving textured square."""
    rng = np.random.default_rng(seed)
    size = max(32, width // 8)
    bg = np.clip(110 + rng.normal(0, 4, (height, width, 3)), 0, 255).astype(np.uint8)
    shade = cv2.resize(rng.uniform(0.4, 1.0, (6, 6)), (size, size), interpolation=cv2.INTER_NEAREST)
    patch = np.clip(np.array((30.0, 130.0, 240.0)) * shade[:, :, None], 0, 255).astype(np.uint8)
    frames = []
    for k in range(n_frames):
        x = int(width * 0.1 + k * (width * 0.6) / n_frames)
        y = int(height * 0.3 + 0.2 * height * np.sin(k / 15))
        img = bg.copy()
        img[y:y + size, x:x + size] = patch
        frames.append(img)
    x0, y0 = int(width * 0.1), int(height * 0.3)
    return frames, (x0, y0, size, size), bg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--width", type=int, default=640)
    args = parser.parse_args()
    height = args.width * 3 // 4
    frames, box, bg = synthetic_clip(args.frames, args.width, height)
    setups = [TrackerSetup(name, box, options={"background": bg} if name == "simple_background" else {})
              for name in tracker_names() if name != "gmm_human"]
    runs = {r.label: r for r in run_trackers(frames, setups)}
    base = float(np.median(runs[BASELINE].update_s))
    print(f"{args.frames} frames {args.width}x{height}; baseline {BASELINE} {1000 * base:.2f} ms/update")
    print(f"{'tracker':20s} {'ms/update':>10s} {'x baseline':>11s} {'reported':>9s}")
    for name, run in sorted(runs.items(), key=lambda kv: np.median(kv[1].update_s)):
        t = float(np.median(run.update_s))
        print(f"{name:20s} {1000 * t:10.2f} {t / base:11.2f} {run.ok.mean():9.0%}")


if __name__ == "__main__":
    main()
