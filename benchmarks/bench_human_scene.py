"""Acceptance of the human tracker against the demo scene's truth, per preset and camera.

Run: ``.venv/bin/python -m benchmarks.bench_human_scene [--presets a,b] [--seconds S] [--seed N] [--cache DIR]``.
Renders (or reuses from the cache) each preset at 1024x768, runs ``tracking.human.track_video`` on both
cameras and scores the tracks table against ``truth/masks.csv``:

* detection rate over frames where >= 80 % of the silhouette is visible and it is not clipped by the border;
* reference-point error (confirmed row vs the true coverage-weighted mask centroid): median, 95th percentile;
* the mean normalised squared error of the reported covariance (2 for a consistent 2-D covariance);
* frames with a false target (a confirmed row farther than ``--match-px`` from every true silhouette);
* identity switches outside the mutual-occlusion interval (two-people); whether a standing person stays
  confirmed through the stop (stop-and-go);
* tracker frames/s next to decode-only frames/s of the same video (ratio in the same run).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from photogrammetry.scene import cached_render, load_truth
from tracking.human.tracker import HumanTrackerSettings, track_video
from tracking.video import iter_frames

PRESETS = ("paper-track1", "paper-track2", "distractors", "stop-and-go", "two-people")


def _match(rows_uv: np.ndarray, truths: list[tuple[int, np.ndarray]], match_px: float) -> dict[int, int]:
    """Greedy nearest matching of true centroids (track_id, (2,)) to row indices within match_px."""
    out: dict[int, int] = {}
    used: set[int] = set()
    pairs = sorted((float(np.hypot(*(rows_uv[j] - c))), tid, j) for tid, c in truths for j in range(len(rows_uv)))
    for d, tid, j in pairs:
        if d <= match_px and tid not in out and j not in used:
            out[tid] = j
            used.add(j)
    return out


def score_camera(table, truth, camera: str, match_px: float) -> dict:
    m = truth.masks
    sel = m["camera"] == camera
    frames = m["frame"][sel].astype(int)
    tids = m["track_id"][sel].astype(int)
    cu, cv = m["centroid_u"][sel], m["centroid_v"][sel]
    vis, clipped, occl = m["visible_fraction"][sel], m["clipped"][sel].astype(bool), m["occluded"][sel].astype(bool)
    conf = table.select(table.state == "confirmed")
    due = hit = false_frames = 0
    errors, nees = [], []
    ids: dict[int, list[tuple[int, int, bool]]] = {}
    moving: dict[int, list[tuple[int, float, float]]] = {}
    for k in np.unique(frames):
        rows = np.nonzero(conf.frame == k)[0]
        here = np.nonzero(frames == k)[0]
        truths = [(tids[i], np.array([cu[i], cv[i]])) for i in here if np.isfinite(cu[i])]
        got = _match(conf.uv_px[rows], truths, match_px)
        for i in here:
            tid = tids[i]
            is_due = vis[i] >= 0.8 and not clipped[i]
            due += is_due
            if np.isfinite(cu[i]):
                moving.setdefault(tid, []).append((k, cu[i], cv[i]))
            if tid in got:
                j = rows[got[tid]]
                ids.setdefault(tid, []).append((k, int(conf.track_id[j]), bool(occl[i])))
                if is_due:
                    hit += 1
                    d = conf.uv_px[j] - np.array([cu[i], cv[i]])
                    errors.append(float(np.hypot(*d)))
                    nees.append(float(d @ np.linalg.solve(conf.cov_px2[j], d)))
        if len(got) < len(rows):
            false_frames += 1
    errors = np.array(errors) if errors else np.array([np.nan])
    switches = 0
    for seq in ids.values():
        outside = [tid for _, tid, occ in seq if not occ]
        switches += sum(1 for a, b in zip(outside, outside[1:]) if a != b)
    stop_kept = None
    for seq in moving.values():
        a = np.array(seq)
        speed = np.hypot(np.diff(a[:, 1]), np.diff(a[:, 2]))
        standing = a[1:, 0][speed < 0.05].astype(int)
        if len(standing) > 10:
            got = {k for tid_seq in ids.values() for k, _, _ in tid_seq}
            stop_kept = float(np.mean([k in got for k in standing]))
    return {"due": due, "rate": hit / max(due, 1), "median": float(np.median(errors)),
            "p95": float(np.percentile(errors, 95)), "nees": float(np.mean(nees)) if nees else np.nan,
            "false": false_frames, "n_frames": len(np.unique(frames)), "switches": switches, "stop_kept": stop_kept,
            "ids": sorted({t for s in ids.values() for _, t, _ in s})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(PRESETS))
    ap.add_argument("--seconds", type=float, default=16.0)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--cache", default=None, help="scene cache folder (default: stereotrack's cache)")
    ap.add_argument("--match-px", type=float, default=25.0)
    args = ap.parse_args()
    settings = HumanTrackerSettings()
    print(f"{'preset':13s} {'cam':5s} {'due':>4s} {'det%':>6s} {'med px':>7s} {'p95 px':>7s} {'NEES':>5s} "
          f"{'false fr':>8s} {'switch':>6s} {'stop kept':>9s} {'ids':>6s} {'fps':>5s} {'dec fps':>7s} {'ratio':>5s}")
    for preset in args.presets.split(","):
        folder = cached_render(preset, args.seed, args.seconds, supersample=2, codec="mjpg", cache_dir=args.cache)
        truth = load_truth(folder.root)
        for camera in ("left", "right"):
            video = folder.video(camera)
            t0 = time.perf_counter()
            n = sum(1 for _ in iter_frames(video))
            decode_fps = n / (time.perf_counter() - t0)
            t0 = time.perf_counter()
            table, reader = track_video(video, settings)
            fps = reader.frames_read / (time.perf_counter() - t0)
            s = score_camera(table, truth, camera, args.match_px)
            stop = "-" if s["stop_kept"] is None else f"{100 * s['stop_kept']:.0f}%"
            print(f"{preset:13s} {camera:5s} {s['due']:4d} {100 * s['rate']:6.1f} {s['median']:7.2f} {s['p95']:7.2f} "
                  f"{s['nees']:5.1f} {s['false']:4d}/{s['n_frames']:<3d} {s['switches']:6d} {stop:>9s} "
                  f"{len(s['ids']):6d} {fps:5.0f} {decode_fps:7.0f} {fps / decode_fps:5.2f}", flush=True)


if __name__ == "__main__":
    main()
