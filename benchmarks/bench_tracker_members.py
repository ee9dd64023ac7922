"""The people tracker alone on rendered ensemble members: recall and reference-point / head-point px against the truth.

Run: ``.venv/bin/python -m benchmarks.bench_tracker_members MEMBER_DIR... [--cache DIR]`` (cwd the repository; a
member folder holds ``truth/`` and ``video/{camera}.avi|mp4``, as ``stereotrack scene ensemble`` writes them). Only the
tracker runs (``track_video`` with the pipeline's settings from a default ``[tracking]`` section, one thread), so a
member costs seconds instead of the whole chain's minutes; tables are cached per member and camera in ``--cache``
(delete them after a code change).

Scores, per member and camera and pooled (confirmed rows only, the pipeline's observations):

- recall, median and p95 px of the centroid: ``photogrammetry.pipeline.evaluation.tracker_score`` (the tracker
  columns of ``bench_ensemble``: people wholly in the view, each row assigned inside the true box);
- MOTA / IDF1 of the boxes (``tracking.mot``);
- the head point (``tracking.human.detections.measure_head``) against the renderer's head: the head sphere's
  centre (``head_top`` of the trajectory truth lowered by the head radius, 0.105 m for a 1.75 m person, scaled by
  stature) projected and raised by its image radius f r / z: the image of the top of the head. Rows matched to the
  nearest true centroid within 30 px (Hungarian), signed median and |median| / p95 per axis.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from photogrammetry.config import TrackingSection
from photogrammetry.pipeline.evaluation.coverage import wholly_visible
from photogrammetry.pipeline.evaluation.tracker_score import reference_point_errors, tracker_boxes, truth_boxes
from photogrammetry.pipeline.stage_track import tracker_settings
from photogrammetry.scene.truth import load_truth
from tracking.human.tracker import track_video
from tracking.human.tracks_io import read_tracks_csv, write_tracks_csv
from tracking.mot import mot_metrics

HEAD_RADIUS_M = 0.105  # of a 1.75 m person; scaled by stature
MATCH_PX = 30.0


def head_errors(table, truth, statures: list[float], camera: str) -> np.ndarray:
    """(N, 2) head point minus the true image of the top of the head, px, of confirmed rows of wholly visible people."""
    conf = table.state == "confirmed"
    T, M = truth.trajectory, truth.masks
    model, Tcw = truth.cameras[camera], truth.T_cam_world[camera]
    whole = wholly_visible(M) & (M["camera"] == camera)
    out = []
    for f in np.unique(table.frame[conf]):
        ok = whole & (M["frame"] == f)
        if not ok.any():
            continue
        tids = M["track_id"][ok]
        tc = np.column_stack([M["centroid_u"][ok], M["centroid_v"][ok]])
        rows = np.flatnonzero(conf & (table.frame == f))
        cost = np.linalg.norm(tc[:, None] - table.uv_px[rows][None], axis=2)
        for i, j in zip(*linear_sum_assignment(cost)):
            head = table.head_px[rows[j]]
            if cost[i, j] > MATCH_PX or not np.all(np.isfinite(head)):
                continue
            k = np.flatnonzero((T["camera"] == camera) & (T["frame"] == f) & (T["track_id"] == tids[i]))[0]
            r = HEAD_RADIUS_M * statures[tids[i] - 1] / 1.75
            p = Tcw[:3, :3] @ np.array([T["head_top_e"][k], T["head_top_n"][k], T["head_top_u"][k] - r]) + Tcw[:3, 3]
            uv = model.project(p[None])[0] - np.array([0.0, model.fy * r / p[2]])
            out.append(head - uv)
    return np.array(out).reshape(-1, 2)


def _axes(e: np.ndarray) -> str:
    if not len(e):
        return "-"
    med, amed, p95 = np.median(e, 0), np.median(np.abs(e), 0), np.percentile(np.abs(e), 95, axis=0)
    return f"u {med[0]:+.2f}/{amed[0]:.2f}/{p95[0]:.1f} v {med[1]:+.2f}/{amed[1]:.2f}/{p95[1]:.1f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("members", type=Path, nargs="+", help="ensemble member folders (truth/, video/)")
    ap.add_argument("--cache", type=Path, default=None, help="folder for the tracks tables (default: none kept)")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    settings = tracker_settings(TrackingSection())
    pooled_px, pooled_head, due = [], [], 0
    print("member camera: recall (hit/due) | centroid median/p95 px | MOTA IDF1 | head point: u, v signed median/"
          "|median|/p95 px")
    for member in args.members:
        truth = load_truth(member)
        statures = [p["look"]["height_m"] for p in json.loads((member / "scene.json").read_text())["spec"]["people"]]
        for camera in sorted(set(truth.masks["camera"].tolist())):
            cached = args.cache / member.name / f"tracks_{camera}.csv" if args.cache else None
            if cached is not None and cached.is_file():
                table = read_tracks_csv(cached)
            else:
                video = next(p for p in sorted((member / "video").glob(f"{camera}.*")) if p.suffix != ".csv")
                t0 = time.perf_counter()
                table, _ = track_video(video, settings)
                print(f"  ({member.name} {camera}: tracked in {time.perf_counter() - t0:.1f} s)", flush=True)
                if cached is not None:
                    cached.parent.mkdir(parents=True, exist_ok=True)
                    write_tracks_csv(table, cached)
            rp = reference_point_errors(table, truth.masks, camera)
            mot = mot_metrics(truth_boxes(truth.masks, camera), tracker_boxes(table))
            head = head_errors(table, truth, statures, camera)
            pooled_px.append(rp["errors_px"])
            pooled_head.append(head)
            due += rp["due"]
            print(f"{member.name} {camera}: {rp['hit']}/{rp['due']} | {rp['median_px']:.2f}/{rp['p95_px']:.1f} | "
                  f"{mot.mota:.2f} {mot.idf1:.2f} | {_axes(head)}", flush=True)
    px, head = np.concatenate(pooled_px), np.concatenate(pooled_head)
    med, p95 = (np.median(px), np.percentile(px, 95)) if len(px) else (float("nan"), float("nan"))
    print(f"pooled: recall {len(px)}/{due} = {len(px) / max(due, 1):.3f} | centroid median {med:.2f} p95 {p95:.1f} px"
          f" | head ({len(head)} rows) {_axes(head)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
