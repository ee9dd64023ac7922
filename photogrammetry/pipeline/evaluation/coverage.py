"""Coverage: of the moments a person is wholly in at least one view, the share that got a position.

A person is *wholly in a view* at a camera frame when the truth mask has area > 0, is not clipped by the image
border and its visible fraction is ≥ ``WHOLE`` (nothing in front). Moments are the frames of the first camera
of the truth (the reference clock); another camera's frame counts for a moment when its epoch lies within half
a frame period of it, and so does an estimated epoch (of any track, scored against that person). Times in s
(video clock).
"""

from __future__ import annotations

import numpy as np

from photogrammetry.pipeline.evaluation.trajectory_score import EpochErrors

WHOLE = 0.999


def wholly_visible(masks: dict[str, np.ndarray]) -> np.ndarray:
    """(M,) bool: the truth mask rows (``SceneTruth.masks``) where the person is wholly in the view."""
    return (masks["area_px"] > 0) & (masks["clipped"] == 0) & (masks["visible_fraction"] >= WHOLE)


def _near(t_ref: np.ndarray, t: np.ndarray, tol: float) -> np.ndarray:
    """(len(t_ref),) bool: some value of ``t`` lies within ``tol`` of each ``t_ref``."""
    if not len(t):
        return np.zeros(len(t_ref), bool)
    t = np.sort(t)
    i = np.clip(np.searchsorted(t, t_ref), 1, len(t)) - 1
    j = np.clip(i + 1, 0, len(t) - 1)
    return (np.abs(t[i] - t_ref) <= tol) | (np.abs(t[j] - t_ref) <= tol)


def visibility_moments(masks: dict[str, np.ndarray], fps: float) -> dict[int, dict[str, np.ndarray]]:
    """Per person: ``t_s`` of the reference camera's frames, ``views`` (how many cameras hold them wholly)."""
    whole = wholly_visible(masks)
    cams = list(dict.fromkeys(masks["camera"].tolist()))
    tol = 0.5 / fps
    out = {}
    for person in np.unique(masks["track_id"]):
        of = masks["track_id"] == person
        ref = of & (masks["camera"] == cams[0])
        t_ref = np.unique(masks["t_s"][ref])
        views = np.zeros(len(t_ref), np.int64)
        for cam in cams:
            views += _near(t_ref, masks["t_s"][of & (masks["camera"] == cam) & whole], tol)
        out[int(person)] = {"t_s": t_ref, "views": views}
    return out


def coverage(masks: dict[str, np.ndarray], fps: float, e: EpochErrors | None) -> dict:
    """Counts and fractions of moments with a position: ``due`` (wholly in ≥ 1 view), ``covered``,
    ``fraction``, and the same for the moments wholly in every view (``*_all_views``). ``e`` None: the run
    produced no trajectory, so every due moment is uncovered (a failed run counts, it is not left out)."""
    tol = 0.5 / fps
    due = covered = due_all = covered_all = 0
    moments = visibility_moments(masks, fps)
    n_cams = len(set(masks["camera"].tolist()))
    for person, m in moments.items():
        got = _near(m["t_s"], e.t_s[e.person == person], tol) if e is not None else np.zeros(len(m["t_s"]), bool)
        any_view = m["views"] >= 1
        all_views = m["views"] >= n_cams
        due += int(any_view.sum())
        covered += int((any_view & got).sum())
        due_all += int(all_views.sum())
        covered_all += int((all_views & got).sum())
    return {"due": due, "covered": covered, "fraction": covered / due if due else float("nan"),
            "due_all_views": due_all, "covered_all_views": covered_all,
            "fraction_all_views": covered_all / due_all if due_all else float("nan")}
