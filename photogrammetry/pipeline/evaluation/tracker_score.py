"""The track stage's output (``track/tracks_{camera}.csv``) against the truth masks of a scene, per camera.

Only ``confirmed`` rows are scored: they are what the pipeline turns into observations (``tentative`` rows
are unconfirmed candidates or border-clipped pieces of a person, ``coasting``/``lost`` rows predictions
without a measurement; see ``tracking.human.tracks_io``).

- Reference point: in each frame the confirmed reference points (u, v) are assigned to the true persons
  (Hungarian on the distance to the true mask centroid, a point only for a person whose true box holds it).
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


def reference_point_errors(table: TracksTable, masks: dict[str, np.ndarray], camera: str) -> dict:
    """Recall and px errors of the confirmed reference points (see the module docstring); ``errors_px`` holds
    the distance of every assigned due row (for pooling)."""
    conf = table.select(table.state == SCORED_STATE)
    sel = (masks["camera"] == camera) & (masks["area_px"] > 0) & np.isfinite(masks["centroid_u"])
    whole = wholly_visible(masks)[sel]
    frames = masks["frame"][sel]
    cuv = np.stack([masks["centroid_u"][sel], masks["centroid_v"][sel]], axis=1)
    box = np.stack([masks[k][sel] for k in ("bbox_x", "bbox_y", "bbox_w", "bbox_h")], axis=1).astype(float)
    errors = []
    due = int(whole.sum())
    order = np.argsort(conf.frame, kind="stable")
    cf, cuv_est = conf.frame[order], conf.uv_px[order]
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


def score_tracks(output: Path | str, masks: dict[str, np.ndarray], cameras: list[str]) -> dict:
    """Per camera: reference-point scores and the (truth, tracker) box sequences for ``tracking.mot``."""
    out = {}
    for cam in cameras:
        table = read_tracks_csv(tracks_path(output, cam))
        out[cam] = {**reference_point_errors(table, masks, cam),
                    "boxes": (truth_boxes(masks, cam), tracker_boxes(table))}
    return out
