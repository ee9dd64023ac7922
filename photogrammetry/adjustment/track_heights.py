"""The person's height as a variable of the trajectory graph (``AdjustmentSettings.track_height_prior_m``).

One height per track, above the control points' ground plane (``factors.add_track_heights`` holds every epoch's
point to it): which tracks have one, where a single view's ray starts, the initial values and the solved heights
with σ. The height of one person does not change along a track; it is estimated from all the track's epochs.

Each track's prior is ``settings.track_height_priors_m[track]`` where its height was measured beforehand (one
view's metrology over the ground plane, ``observe.track_height``), else the global ``track_height_prior_m``. A
track with no multi-view epoch has nothing in the graph that observes its height: it is held at its prior's
mean (``HELD_SIGMA_M``) and its prior's σ is added to its epochs afterwards as a track-wide systematic
(``single_view.solve_with_single_views``). Held, not free under its prior: with one camera's rays and the
motion prior, a free height moves the whole track along the rays, and the motion prior's cost falls as the
track shrinks towards the camera (its jitter shrinks with it), so the solve raises the height beyond its prior.
Measured on the train split: a track under a measured prior of σ 0.2 m rose by 3.7 m, tracks under σ 0.05 m by
3-4 σ (``benchmarks/bench_one_camera.py``).
"""

from __future__ import annotations

import gtsam
import numpy as np

from photogrammetry.adjustment import keys
from photogrammetry.adjustment.problem import Problem

HELD_SIGMA_M = 1e-3  # σ (m) holding a one-view-only track's height at the prior mean (module docstring)


def track_heights_on(problem: Problem) -> bool:
    """Whether each track has a height variable (``settings.track_height_prior_m`` and a ground plane)."""
    return problem.settings.track_height_prior_m is not None and problem.ground_plane is not None


def track_index(problem: Problem) -> dict[int, int]:
    """Track id → index of its height variable (``keys.track_height``)."""
    return {int(t): i for i, t in enumerate(np.unique(problem.epochs.track_id).tolist())}


def held_tracks(problem: Problem, included: np.ndarray) -> set[int]:
    """Ids of the tracks with no included multi-view epoch: their height is held (module docstring)."""
    ep = problem.epochs
    multi = set(np.unique(ep.track_id[included & (ep.n_views >= 2)]).tolist())
    return {int(t) for t in np.unique(ep.track_id[included]).tolist() if int(t) not in multi}


def track_prior(settings, track: int) -> tuple[float, float]:
    """(mean, σ) m of ``track``'s height prior (``AdjustmentSettings``): its measured one, else the global one."""
    measured = (settings.track_height_priors_m or {}).get(int(track))
    return measured if measured is not None else tuple(float(v) for v in settings.track_height_prior_m)


def height_prior(problem: Problem, track: int, held: set[int]) -> tuple[float, float]:
    """(mean, σ) m of the prior on ``track``'s height variable: its prior (``track_prior``), σ ``HELD_SIGMA_M``
    if held."""
    mean, sigma = track_prior(problem.settings, track)
    return (mean, HELD_SIGMA_M) if track in held else (mean, sigma)


def initial_heights(problem: Problem, X: np.ndarray) -> np.ndarray | None:
    """(E,) height (m) above the ground plane at which a single view's ray starts: the height prior's, or with
    track heights the median of the track's multi-view epochs (``X``) or else the track's prior mean; None:
    none."""
    s, ep = problem.settings, problem.epochs
    if problem.ground_plane is None:
        return None
    if not track_heights_on(problem):
        return None if s.height_prior_m is None else np.full(len(ep.point_id), s.height_prior_m)
    a, b, c = problem.ground_plane
    h = X[:, 2] - (a * X[:, 0] + b * X[:, 1] + c)
    out = np.full(len(ep.point_id), float(s.track_height_prior_m[0]))
    for tr, (mean, _) in (s.track_height_priors_m or {}).items():
        out[ep.track_id == tr] = mean
    for tr in np.unique(ep.track_id):
        mine = ep.track_id == tr
        ok = mine & np.isfinite(h)
        if ok.any():
            out[mine] = float(np.median(h[ok]))
    return out


def insert_track_heights(problem: Problem, values: gtsam.Values, X0: np.ndarray, included: np.ndarray) -> None:
    """Initial values of the track height variables (the median height of each track's initial points)."""
    if not track_heights_on(problem):
        return
    ep = problem.epochs
    h0 = initial_heights(problem, np.where(included[:, None], X0, np.nan))
    for tr, i in track_index(problem).items():
        mine = np.flatnonzero((ep.track_id == tr) & included)
        if len(mine):
            values.insert(keys.track_height(i), np.array([h0[mine[0]]]))


def track_height_estimates(problem: Problem, values: gtsam.Values | None, marg=None, held: set[int] = frozenset()
                           ) -> dict[int, tuple]:
    """Track id → (height m, σ m or NaN) of the solved track height variables (empty without them); a held
    track's σ is the prior's (what its epochs carry)."""
    if values is None or not track_heights_on(problem):
        return {}
    out = {}
    for tr, i in track_index(problem).items():
        k = keys.track_height(i)
        if values.exists(k):
            sig = float(np.sqrt(marg.marginalCovariance(k)[0, 0])) if marg is not None else float("nan")
            if tr in held:
                sig = track_prior(problem.settings, tr)[1]
            out[tr] = (float(values.atVector(k)[0]), sig)
    return out


def epoch_heights(problem: Problem, heights: dict) -> np.ndarray | None:
    """(E,) the solved height of each epoch's track (NaN where none), or None without track heights."""
    if not heights:
        return None
    return np.array([heights.get(int(t), (np.nan,))[0] for t in problem.epochs.track_id])
