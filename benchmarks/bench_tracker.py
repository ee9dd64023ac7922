"""Speed and memory of the human tracker on one core, as ratios to decode-only in the same run.

Run: ``.venv/bin/python -m benchmarks.bench_tracker [--frames N] [--long-frames M]``.

1. For 1024x768 and 640x480: a synthetic MJPG clip (textured walker on a noisy textured background) is
   written to a temporary folder; decode-only frames/s (``tracking.video.iter_frames``) and tracker frames/s
   (decode + ``HumanTracker.process``) are measured with OpenCV limited to one thread; the table gives both
   and the tracker-only rate (decode time subtracted). The goal is >= 80 tracker frames/s at 1024x768.
   ``track_video`` frames/s adds what the pipeline also pays: the background bootstrapped from the file.
2. Memory: the tracker runs over ``--long-frames`` generated frames (default 6000 = 10 minutes at 10 fps)
   without a file; the peak traced allocation of each quarter is printed: flat means streaming.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tracemalloc
from pathlib import Path

import cv2
import numpy as np

from tracking.human.tracker import HumanTracker, HumanTrackerSettings, track_video
from tracking.video import Frame, iter_frames


class WalkerClip:
    """Frames of a textured blob walking back and forth over a textured, noisy background (deterministic)."""

    def __init__(self, width: int, height: int, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.w, self.h = width, height
        base = cv2.resize(rng.normal(0, 1, (height // 8, width // 8, 3)).astype(np.float32), (width, height))
        self.bg = np.clip(120 + 30 * base, 0, 255).astype(np.uint8)
        self.tex = np.clip(rng.normal(90, 40, (height, width, 3)), 0, 255).astype(np.uint8)
        self.tex[:, :, 2] = np.clip(self.tex[:, :, 2].astype(int) + 80, 0, 255)
        self.rng = rng

    def frame(self, k: int) -> np.ndarray:
        img = self.bg.copy()
        period = 200
        phase = (k % period) / period
        x = int(self.w * (0.1 + 0.8 * (2 * phase if phase < 0.5 else 2 - 2 * phase)))
        y = int(self.h * 0.55)
        hh, ww = self.h // 7, self.h // 28  # about 250 px tall at 768 rows: the paper's person at 10 m
        mask = np.zeros((self.h, self.w), np.uint8)
        cv2.ellipse(mask, (x, y), (ww, hh), 0, 0, 360, 1, -1)
        cv2.circle(mask, (x, y - hh - ww), ww, 1, -1)
        swing = int(ww * np.sin(k * 0.6))
        cv2.line(mask, (x, y + hh // 2), (x + swing, y + hh + ww * 2), 1, max(2, ww // 2))
        cv2.line(mask, (x, y + hh // 2), (x - swing, y + hh + ww * 2), 1, max(2, ww // 2))
        np.copyto(img, np.roll(self.tex, x, axis=1), where=mask[..., None] > 0)
        noise = self.rng.integers(-3, 4, img.shape, dtype=np.int16)
        return np.clip(img.astype(np.int16) + noise, 0, 255).astype(np.uint8)


def speed(width: int, height: int, n: int, folder: Path) -> tuple[float, float, float, float]:
    clip = WalkerClip(width, height)
    path = folder / f"walk_{width}x{height}.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (width, height))
    for k in range(n):
        writer.write(clip.frame(k))
    writer.release()
    t0 = time.perf_counter()
    for _ in iter_frames(path):
        pass
    decode_s = time.perf_counter() - t0
    tracker = HumanTracker(width, height, HumanTrackerSettings(), background_image=clip.bg)
    t0 = time.perf_counter()
    rows = 0
    for frame in iter_frames(path):
        rows += len(tracker.process(frame).rows)
    total_s = time.perf_counter() - t0
    if rows == 0:
        raise SystemExit(f"bench_tracker: the tracker found nothing at {width}x{height}; the benchmark is invalid")
    t0 = time.perf_counter()
    track_video(path)  # what the pipeline runs: background bootstrapped from the file, then decode + track
    video_s = time.perf_counter() - t0
    return n / decode_s, n / total_s, n / max(total_s - decode_s, 1e-9), n / video_s


def memory(n: int, width: int = 640, height: int = 480) -> list[float]:
    clip = WalkerClip(width, height, seed=1)
    tracker = HumanTracker(width, height, HumanTrackerSettings(), background_image=clip.bg)
    peaks = []
    tracemalloc.start()
    quarter = max(1, n // 4)
    for k in range(n):
        tracker.process(Frame(k, k / 10.0, clip.frame(k)))
        if (k + 1) % quarter == 0:
            peaks.append(tracemalloc.get_traced_memory()[1] / 2**20)
            tracemalloc.reset_peak()
    tracemalloc.stop()
    return peaks


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per speed clip")
    ap.add_argument("--long-frames", type=int, default=6000, help="frames of the memory run (0 skips it)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    print(f"{'size':>9s} {'decode fps':>10s} {'tracker fps':>11s} {'tracker-only fps':>16s} {'ratio':>6s} "
          f"{'track_video fps':>15s} {'ratio':>6s}")
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in ((1024, 768), (640, 480)):
            dec, trk, only, video = speed(w, h, args.frames, Path(tmp))
            print(f"{w:4d}x{h:<4d} {dec:10.0f} {trk:11.0f} {only:16.0f} {trk / dec:6.2f} "
                  f"{video:15.0f} {video / dec:6.2f}", flush=True)
    if args.long_frames:
        peaks = memory(args.long_frames)
        print("peak traced MiB per quarter of a", args.long_frames, "frame run (640x480):",
              " ".join(f"{p:.1f}" for p in peaks), f"(last/first {peaks[-1] / peaks[0]:.2f})")


if __name__ == "__main__":
    main()
