"""Speed and memory of the human tracker on one core, as ratios to decode-only in the same run.

Run: ``.venv/bin/python -m benchmarks.bench_tracker [--frames N] [--long-frames M] [--presets A,B]``.

1. For 1024x768 and 640x480: a synthetic MJPG clip (textured walker on a noisy textured background) is
   written to a temporary folder; decode-only frames/s (``tracking.video.iter_frames``) and tracker frames/s
   (decode + ``HumanTracker.process``) are measured with OpenCV limited to one thread; the table gives both
   and the tracker-only rate (decode time subtracted). The goal is >= 80 tracker frames/s at 1024x768.
   ``track_video`` frames/s adds what the pipeline also pays: the background bootstrapped from the file.
2. Paper presets (``stereotrack`` demo presets, 1024x768, rendered or taken from the scene cache,
   ``photogrammetry.scene.cached_render``, seed 0, 20 s): the left camera's video replayed end to end for
   ``--long-frames`` frames (default 10 000; frame index and time go on across the joins, so every join is a jump
   of the people the tracker must survive). Decode-only frames/s of the same stream, then the tracker the pipeline
   runs (``prepared_tracker`` with the pipeline's settings from a default ``[tracking]`` section: background
   bootstrapped, person size warmed up; not timed) fed that stream, rows kept as ``track_video`` keeps them.
   Frames/s by wall time and by CPU time (``time.process_time``: all threads, i.e. one core's worth), the
   ratio to decode-only, the tracker-only CPU rate (decode CPU time subtracted), and the process's resident memory
   (``VmRSS``) before the first frame, at the middle and at the end: flat means streaming (the tracks table itself
   grows by about 100 bytes per row).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from photogrammetry.config import TrackingSection
from photogrammetry.pipeline.stage_track import tracker_settings
from photogrammetry.scene import cached_render
from tracking.human.tracker import HumanTracker, HumanTrackerSettings, prepared_tracker, track_video
from tracking.human.tracks_io import RowBuffer
from tracking.video import Frame, iter_frames, probe_video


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


def looped(path: Path, n: int) -> Iterator[Frame]:
    """``n`` frames of a video replayed end to end; index and time (s) go on across the joins."""
    fps = probe_video(path).fps
    k = 0
    while k < n:
        for frame in iter_frames(path):
            if k >= n:
                return
            yield Frame(k, k / fps, frame.image)
            k += 1


def rss_mib() -> float:
    """Resident memory of this process (MiB, ``/proc/self/status``)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def preset_run(preset: str, n: int) -> dict:
    """Decode-only and tracker frames/s (wall and CPU) and RSS (MiB) at frame 0, n/2 and n of a paper preset's
    left video replayed for n frames (module docstring, item 2)."""
    video = cached_render(preset, 0, 20.0).root / "video" / "left.avi"
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in looped(video, n):
        pass
    decode = (n / (time.perf_counter() - t0), n / (time.process_time() - c0))
    tracker = prepared_tracker(video, tracker_settings(TrackingSection()))
    buf, rss = RowBuffer(), [rss_mib()]
    t0, c0 = time.perf_counter(), time.process_time()
    for frame in looped(video, n):
        buf.extend(tracker.process(frame).rows)
        if frame.index + 1 in (n // 2, n):
            rss.append(rss_mib())
    track = (n / (time.perf_counter() - t0), n / (time.process_time() - c0))
    if not len(buf.table()):
        raise SystemExit(f"bench_tracker: the tracker found nothing in {preset}; the benchmark is invalid")
    return {"decode": decode, "track": track, "rss": rss, "rows": len(buf.table())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=200, help="frames per speed clip")
    ap.add_argument("--long-frames", type=int, default=10000, help="frames of each preset run (0 skips them)")
    ap.add_argument("--presets", default="paper-track1,paper-track2", help="demo presets of the long runs")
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
        print(f"paper presets, left camera replayed for {args.long_frames} frames: fps wall / CPU; "
              "RSS MiB at start / middle / end")
        for preset in args.presets.split(","):
            r = preset_run(preset, args.long_frames)
            (dw, dc), (tw, tc), rss = r["decode"], r["track"], r["rss"]
            only = 1.0 / max(1.0 / tc - 1.0 / dc, 1e-9)
            print(f"{preset:13s} decode {dw:5.0f} / {dc:5.0f} | tracker {tw:5.0f} / {tc:5.0f} | ratio {tw / dw:.2f} / "
                  f"{tc / dc:.2f} | tracker-only CPU {only:5.0f} | RSS {' / '.join(f'{m:.0f}' for m in rss)} "
                  f"({r['rows']} rows)", flush=True)


if __name__ == "__main__":
    main()
