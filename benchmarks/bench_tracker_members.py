"""The people tracker alone on rendered ensemble members: recall and reference-point / head-point px against the truth.

Run: ``.venv/bin/python -m benchmarks.bench_tracker_members MEMBER_DIR... [--cache DIR] [--baseline]`` (cwd the
repository; a member folder holds ``truth/`` and ``video/{camera}.avi|mp4``, as ``stereotrack scene ensemble`` writes
them). Only the tracker runs (``track_video`` with the pipeline's settings from a default ``[tracking]`` section, one
thread), so a member costs seconds instead of the whole chain's minutes; tables are cached per member and camera in
``--cache`` (delete them after a code change).

Scores, per member and camera and pooled (confirmed rows only, the pipeline's observations):

- recall, median and p95 px of the centroid: ``photogrammetry.pipeline.evaluation.tracker_score`` (the tracker
  columns of ``bench_ensemble``: people wholly in the view, each row assigned inside the true box);
- MOTA / IDF1 of the boxes (``tracking.mot``);
- the head point (``tracking.human.detections.measure_head``) against the renderer's head: the head sphere's
  centre (``head_top`` of the trajectory truth lowered by the head radius, 0.105 m for a 1.75 m person, scaled by
  stature) projected and raised by its image radius f r / z: the image of the top of the head. Rows matched to the
  nearest true centroid within 30 px (Hungarian), signed median and |median| / p95 per axis.

``--baseline`` (the crowd members' acceptance: share of wholly visible people detected, frames/s on one core) also
runs the plain OpenCV script (``tracking.baseline``) on each video in the same run, and times both (the cache is
then written, never read): per video and pooled, for each side, the share of wholly visible people detected (a
reported box whose centre lies inside the person's true box, one box per person, Hungarian on the centre distance:
the same test for both sides; ours on confirmed rows), MOT recall / MOTA / IDF1 of the boxes at IoU 0.5, and
frames/s of decode + tracking by wall time and by CPU time (``time.process_time``, all threads: one core's worth),
and for ours also the CPU frames/s with the setup ``track_video`` pays once per video (the background bootstrap and
the size warm-up over the first ``size_warmup_s``: on a clip shorter than that, a second pass over all of it).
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
from tracking.baseline import run_plain_mog2
from tracking.human.tracker import prepared_tracker, track_video
from tracking.human.tracks_io import RowBuffer, read_tracks_csv, write_tracks_csv
from tracking.mot import BoxTrack, concat, mot_metrics
from tracking.video import VideoReader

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


def detected(boxes: BoxTrack, masks: dict[str, np.ndarray], camera: str) -> tuple[int, int]:
    """(detected, due): wholly visible people of ``camera`` (``coverage.wholly_visible``) with a box whose centre lies
    inside their true box, one box per person per frame (Hungarian on the distance of the box centre to the true
    mask centroid)."""
    sel = (masks["camera"] == camera) & wholly_visible(masks) & np.isfinite(masks["centroid_u"])
    f = masks["frame"][sel]
    tc = np.column_stack([masks["centroid_u"][sel], masks["centroid_v"][sel]])
    tb = np.column_stack([masks[k][sel] for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")]).astype(float)
    centre = boxes.xywh_px[:, :2] + boxes.xywh_px[:, 2:] / 2
    hit = 0
    for k in np.unique(f):
        rows, est = np.flatnonzero(f == k), centre[boxes.frame == k]
        if not len(est):
            continue
        x, y, w, h = (tb[rows][:, i:i + 1] for i in range(4))
        eu, ev = est[None, :, 0], est[None, :, 1]
        inside = (eu >= x) & (eu <= x + w) & (ev >= y) & (ev <= y + h)
        cost = np.where(inside, np.linalg.norm(tc[rows][:, None] - est[None], axis=2), 1e9)
        hit += int(inside[linear_sum_assignment(cost)].sum())
    return hit, int(sel.sum())


class Side:
    """One tracker's pooled scores over the videos of a ``--baseline`` run."""

    def __init__(self, name: str) -> None:
        self.name, self.hit, self.due, self.frames, self.wall_s, self.cpu_s = name, 0, 0, 0, 0.0, 0.0
        self.setup_cpu_s = 0.0
        self.pairs: list[tuple[BoxTrack, BoxTrack]] = []

    def add(self, boxes: BoxTrack, truth, camera: str, frames: int, wall_s: float, cpu_s: float,
            setup_cpu_s: float | None = None) -> str:
        hit, due = detected(boxes, truth.masks, camera)
        pair = (truth_boxes(truth.masks, camera), boxes)
        self.pairs.append(pair)
        self.hit, self.due, self.frames = self.hit + hit, self.due + due, self.frames + frames
        self.wall_s, self.cpu_s = self.wall_s + wall_s, self.cpu_s + cpu_s
        self.setup_cpu_s += setup_cpu_s or 0.0
        return self._line(hit, due, mot_metrics(*pair), frames, wall_s, cpu_s, setup_cpu_s)

    def pooled(self) -> str:
        return self._line(self.hit, self.due, mot_metrics(*concat(self.pairs)), self.frames, self.wall_s,
                          self.cpu_s, self.setup_cpu_s if self.setup_cpu_s else None)

    def _line(self, hit: int, due: int, mot, frames: int, wall_s: float, cpu_s: float,
              setup_cpu_s: float | None) -> str:
        setup = "" if setup_cpu_s is None else f" (with setup {frames / (cpu_s + setup_cpu_s):.1f})"
        return (f"{self.name:11s} detected {hit}/{due} = {hit / max(due, 1):.3f} | MOT recall {mot.recall:.3f} MOTA "
                f"{mot.mota:.3f} IDF1 {mot.idf1:.3f} | fps wall {frames / wall_s:.1f} CPU {frames / cpu_s:.1f}{setup}")


def _timed(fn, *args):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - t0, time.process_time() - c0


def _track_timed(video: Path, settings):
    """``track_video``'s work timed apart: table, frames, wall s and CPU s of decode + tracking, CPU s of the setup."""
    tracker, _, setup_cpu_s = _timed(prepared_tracker, video, settings)
    buf, reader = RowBuffer(), VideoReader(video)
    t0, c0 = time.perf_counter(), time.process_time()
    for frame in reader:
        buf.extend(tracker.process(frame).rows)
    return buf.table(), reader.frames_read, time.perf_counter() - t0, time.process_time() - c0, setup_cpu_s


def _axes(e: np.ndarray) -> str:
    if not len(e):
        return "-"
    med, amed, p95 = np.median(e, 0), np.median(np.abs(e), 0), np.percentile(np.abs(e), 95, axis=0)
    return f"u {med[0]:+.2f}/{amed[0]:.2f}/{p95[0]:.1f} v {med[1]:+.2f}/{amed[1]:.2f}/{p95[1]:.1f}"


def default_members() -> list[Path]:
    """The train split's first two members, reduced (960 px, 8 s), from the scene cache (rendered if absent):
    ``make bench`` runs this benchmark without arguments, and it tunes, so never on the test split."""
    from photogrammetry.scene import cached_render_spec
    from photogrammetry.scene.members import member_specs

    return [Path(cached_render_spec(spec).root) for spec in member_specs("train", 2, 0, "standard", (960, 8.0))]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("members", type=Path, nargs="*",
                    help="ensemble member folders (truth/, video/); none: the train split's first two members, "
                         "reduced to 960 px and 8 s, rendered once into stereotrack's scene cache")
    ap.add_argument("--cache", type=Path, default=None, help="folder for the tracks tables (default: none kept)")
    ap.add_argument("--baseline", action="store_true",
                    help="also run the plain OpenCV baseline in the same run and time both (see the docstring)")
    args = ap.parse_args(argv)
    if not args.members:
        args.members = default_members()
    cv2.setNumThreads(1)
    ours_side, base_side = Side("stereotrack"), Side("plain MOG2")
    settings = tracker_settings(TrackingSection())
    pooled_px, pooled_head, due = [], [], 0
    print("member camera: recall (hit/due) | centroid median/p95 px | MOTA IDF1 | head point: u, v signed median/"
          "|median|/p95 px")
    for member in args.members:
        truth = load_truth(member)
        statures = [p["look"]["height_m"] for p in json.loads((member / "scene.json").read_text())["spec"]["people"]]
        for camera in sorted(set(truth.masks["camera"].tolist())):
            cached = args.cache / member.name / f"tracks_{camera}.csv" if args.cache else None
            video = next(p for p in sorted((member / "video").glob(f"{camera}.*")) if p.suffix != ".csv")
            if cached is not None and cached.is_file() and not args.baseline:
                table = read_tracks_csv(cached)
            else:
                if args.baseline:
                    table, n, wall_s, cpu_s, setup_s = _track_timed(video, settings)
                    print(f"  {member.name} {camera} " + ours_side.add(tracker_boxes(table), truth, camera, n,
                                                                     wall_s, cpu_s, setup_s))
                else:
                    (table, _), wall_s, _ = _timed(track_video, video, settings)
                    print(f"  ({member.name} {camera}: tracked in {wall_s:.1f} s)", flush=True)
                if args.baseline:
                    (boxes, n), wall_s, cpu_s = _timed(run_plain_mog2, video)
                    print(f"  {member.name} {camera} " + base_side.add(boxes, truth, camera, n, wall_s, cpu_s))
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
    if args.baseline:
        print("pooled, same run:\n  " + ours_side.pooled() + "\n  " + base_side.pooled())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
