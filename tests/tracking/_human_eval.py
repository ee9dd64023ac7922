"""Scoring of tracker rows against synthetic truth (shared by the human-tracker tests)."""

from __future__ import annotations

import numpy as np

from tracking.human.background import median_background
from tracking.human.tracker import HumanTracker, HumanTrackerSettings
from tracking.video import Frame


def run_tracker(frames, fps: float = 10.0, settings: HumanTrackerSettings | None = None, background=None):
    h, w = frames[0].shape[:2]
    if background is None:
        background = median_background(frames[:: max(1, len(frames) // 25)][:25])
    tracker = HumanTracker(w, h, settings, background)
    rows = []
    for k, img in enumerate(frames):
        rows.extend(tracker.process(Frame(k, k / fps, img)).rows)
    return rows


def score(rows, truth, *, match_px: float = 15.0, min_visible: float = 0.8, margin_px: float = 2.0,
          size: tuple[int, int] | None = None):
    """Detection rate, reference-point errors, false-target frames and identity switches.

    A truth is 'due' in a frame when >= min_visible of its silhouette is visible; a confirmed row within
    match_px of a truth centroid matches it (nearest first); confirmed rows matching nothing are false targets.
    """
    cen, vis = truth["centroid"], truth["visible"]
    n_people, n_frames = vis.shape
    by_frame: dict[int, list] = {}
    for r in rows:
        if r.state == "confirmed":
            by_frame.setdefault(r.frame, []).append(r)
    due = hit = 0
    errors, false_frames = [], 0
    ids: list[list[int]] = [[] for _ in range(n_people)]
    for k in range(n_frames):
        dets = by_frame.get(k, [])
        used = set()
        for p in range(n_people):
            c = cen[p, k]
            is_due = vis[p, k] >= min_visible
            due += is_due
            if not np.all(np.isfinite(c)):
                continue
            best, bd = None, match_px
            for j, r in enumerate(dets):
                d = float(np.hypot(r.u_px - c[0], r.v_px - c[1]))
                if j not in used and d < bd:
                    best, bd = j, d
            if best is not None:
                used.add(best)
                ids[p].append(dets[best].track_id)
                if is_due:
                    hit += 1
                    errors.append(bd)
            else:
                ids[p].append(-1)
        if len(used) < len(dets):
            false_frames += 1
    errors = np.array(errors) if errors else np.array([np.inf])
    switches = [sum(1 for a, b in zip(s, s[1:]) if a != b and a > 0 and b > 0) for s in ids]
    return {"detection_rate": hit / max(due, 1), "median_px": float(np.median(errors)),
            "p95_px": float(np.percentile(errors, 95)), "false_frames": false_frames, "ids": ids,
            "switches": switches, "n_due": due}
