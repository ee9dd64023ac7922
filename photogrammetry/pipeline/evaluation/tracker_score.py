"""The track stage's output (``track/tracks_{camera}.csv``) against the truth masks of a scene, per camera.

Only ``confirmed`` rows are scored: they are what the pipeline turns into observations (``tentative`` rows
are unconfirmed candidates or border-clipped pieces of a person, ``coasting``/``lost`` rows predictions
without a measurement; see ``tracking.human.tracks_io``).

- Reference point: in each frame the confirmed reference points are assigned to the true persons (Hungarian on
  the distance to the truth, a point only for a person whose true box holds it). The reference point is the one
  the adjustment used: the silhouette centroid (truth: the true mask's centroid) or the head point (truth:
  ``measure_head`` of the true mask, ``truth/masks.npz``: the same statistic of the exact silhouette).
  Recall = assigned / due over the frames where the person is wholly in the view
  (``coverage.wholly_visible``); median and p95 of the distance there (px, distorted image).
- MOT: CLEAR MOTA, IDF1 and HOTA of the confirmed boxes against the true boxes of every frame where any
  part of the person is visible (area > 0), at IoU 0.5, through ``tracking.mot`` (the library, not here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from photogrammetry.pipeline.evaluation.coverage import wholly_visible
from tracking.human.detections import BlobMask, measure_head
from tracking.human.tracks_io import TracksTable, read_tracks_csv
from tracking.mot import BoxTrack

SCORED_STATE = "confirmed"


def tracks_path(output: Path | str, camera: str) -> Path:
    return Path(output) / "track" / f"tracks_{camera}.csv"


def truth_boxes(masks: dict[str, np.ndarray], camera: str) -> BoxTrack:
    """True boxes (x, y, w, h px) of ``camera`` where any part of a person is visible."""
    sel = (masks["camera"] == camera) & (masks["area_px"] > 0) & (masks["bbox_w"] > 0) & (masks["bbox_h"] > 0)
    xywh = np.stack([masks[k][sel] for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")], axis=1).astype(float)
    return BoxTrack(masks["frame"][sel], masks["track_id"][sel], xywh)


def tracker_boxes(table: TracksTable) -> BoxTrack:
    conf = table.select(table.state == SCORED_STATE)
    return BoxTrack(conf.frame, conf.track_id, conf.bbox_xywh_px)


def true_head_points(masks: dict[str, np.ndarray], sel: np.ndarray, crops) -> np.ndarray:
    """(N, 2) ``measure_head`` of the true mask of every selected row (NaN where its crop is missing)."""
    out = np.full((int(sel.sum()), 2), np.nan)
    for i, (cam, f, tid) in enumerate(zip(masks["camera"][sel], masks["frame"][sel], masks["track_id"][sel])):
        key = f"{cam}_{int(f)}_{int(tid)}"
        if key in crops:
            x0, y0 = (int(v) for v in crops[key + "_xy"])
            out[i] = measure_head(BlobMask(crops[key].astype(np.float32) / 255.0, x0, y0))[0]
    return out


def reference_point_errors(table: TracksTable, masks: dict[str, np.ndarray], camera: str, crops=None) -> dict:
    """Recall and px errors of the confirmed reference points (see the module docstring); ``errors_px`` holds
    the distance of every assigned due row (for pooling). ``crops`` (the truth's masks.npz): score the head
    point instead of the centroid."""
    conf = table.select(table.state == SCORED_STATE)
    sel = (masks["camera"] == camera) & (masks["area_px"] > 0) & np.isfinite(masks["centroid_u"])
    whole = wholly_visible(masks)[sel]
    frames = masks["frame"][sel]
    cuv = np.stack([masks["centroid_u"][sel], masks["centroid_v"][sel]], axis=1)
    box = np.stack([masks[k][sel] for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")], axis=1).astype(float)
    est_uv = conf.uv_px
    if crops is not None:
        cuv = true_head_points(masks, sel, crops)
        whole = whole & np.all(np.isfinite(cuv), axis=1)
        est_uv = np.where(np.isfinite(conf.head_px), conf.head_px, 1e9)  # a row without a head matches no one
        box = box + np.array([0.0, -1.0, 0.0, 1.0])  # the head point's v is the box's top edge (half a px up)
    errors = []
    due = int(whole.sum())
    order = np.argsort(conf.frame, kind="stable")
    cf, cuv_est = conf.frame[order], est_uv[order]
    for k in np.unique(frames[whole]):
        rows = np.flatnonzero(frames == k)
        a, b = np.searchsorted(cf, k, "left"), np.searchsorted(cf, k, "right")
        if a == b:
            continue
        est = cuv_est[a:b]
        d = np.linalg.norm(cuv[rows][:, None, :] - est[None, :, :], axis=2)
        x, y, w, h = (box[rows][:, i:i + 1] for i in range(4))
        eu, ev = est[None, :, 0], est[None, :, 1]
        inside = (eu >= x) & (eu <= x + w) & (ev >= y) & (ev <= y + h)
        cost = np.where(inside, d, 1e9)
        r, c = linear_sum_assignment(cost)
        for i, j in zip(r, c):
            if inside[i, j] and whole[rows[i]]:
                errors.append(float(d[i, j]))
    err = np.array(errors)
    return {"due": due, "hit": len(err), "recall": len(err) / due if due else float("nan"),
            "median_px": float(np.median(err)) if len(err) else float("nan"),
            "p95_px": float(np.percentile(err, 95)) if len(err) else float("nan"), "errors_px": err}


def score_tracks(output: Path | str, masks: dict[str, np.ndarray], cameras: list[str],
                 head_crops: Path | None = None) -> dict:
    """Per camera: reference-point scores and the (truth, tracker) box sequences for ``tracking.mot``;
    ``head_crops`` (the truth's masks.npz) scores the head point."""
    out = {}
    crops = np.load(head_crops) if head_crops is not None else None
    for cam in cameras:
        table = read_tracks_csv(tracks_path(output, cam))
        out[cam] = {**reference_point_errors(table, masks, cam, crops),
                    "boxes": (truth_boxes(masks, cam), tracker_boxes(table))}
    return out
