"""Errors of estimated positions against a scene's true reference point, their statistics and NEES.

All positions in the truth ENU frame (m). The truth of a person at time t is the reference point (the point
the run states it tracks in ``georef/trajectory.meta.json``: the head centre or the body centroid) linearly
interpolated in time between the truth rows of every camera's frame epochs. Each estimated epoch is scored
against the person whose true point is horizontally nearest at its time (an estimated track may change
person; a false track is scored against whoever is nearest and shows as a gross error).

NEES (normalised estimation error squared) of an error e with covariance C is eᵀC⁻¹e; divided by the
dimension (3 in 3D, 2 horizontally) its mean is 1 for honest covariances. Epoch classes: ``two_view`` /
``one_view`` (``n_views``), ``track_start`` / ``track_end`` (within ``EDGE_S`` of the first / last epoch of
its estimated track); the last two overlap the first two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from photogrammetry.pipeline.evaluation.estimates import Estimates
from photogrammetry.scene.body import REF_HEIGHT_M

REFERENCE_POINT = "centroid"
RENDER_HEAD_RADIUS_PER_M = 0.105 / REF_HEIGHT_M
"""The renderer's head sphere radius per metre of body height (``photogrammetry.scene.body``: 0.105 m at the
reference height, scaled with height): the true head centre lies this far times the height below the head top."""
EDGE_S = 1.0  # "first / last second of a track"
CLASSES = ("two_view", "one_view", "track_start", "track_end")


@dataclass(frozen=True)
class TruthPaths:
    """Per person: sorted times (s) and true reference-point positions (ENU m)."""

    point: str
    t_s: dict[int, np.ndarray]
    enu_m: dict[int, np.ndarray]

    def at(self, person: int, t_s: np.ndarray) -> np.ndarray:
        """(N, 3) true position of ``person`` at times ``t_s`` (linear interpolation; clamped at the ends)."""
        tt, xyz = self.t_s[person], self.enu_m[person]
        t = np.asarray(t_s, dtype=np.float64)
        return np.stack([np.interp(t, tt, xyz[:, k]) for k in range(3)], axis=-1)

    def covers(self, person: int, t_s: np.ndarray) -> np.ndarray:
        tt = self.t_s[person]
        return (np.asarray(t_s) >= tt[0]) & (np.asarray(t_s) <= tt[-1])


def truth_paths(trajectory: dict[str, np.ndarray], point: str = REFERENCE_POINT) -> TruthPaths:
    """:class:`TruthPaths` of ``point`` from a truth ``trajectory`` table (``SceneTruth.trajectory``)."""
    ts, xyzs = {}, {}
    for person in np.unique(trajectory["track_id"]):
        sel = trajectory["track_id"] == person
        order = np.argsort(trajectory["t_s"][sel], kind="stable")
        ts[int(person)] = trajectory["t_s"][sel][order]
        xyzs[int(person)] = np.stack([trajectory[f"{point}_{a}"][sel][order] for a in "enu"], axis=1)
    return TruthPaths(point, ts, xyzs)


def head_centre_paths(trajectory: dict[str, np.ndarray], heights_m: dict[int, float]) -> TruthPaths:
    """:class:`TruthPaths` of the head centre (the head top less the renderer's head radius), ``heights_m`` the
    body height of each person (track id → m, the scene spec's ``look.height_m``)."""
    top = truth_paths(trajectory, "head_top")
    down = {p: np.array([0.0, 0.0, RENDER_HEAD_RADIUS_PER_M * heights_m[p]]) for p in top.t_s}
    return TruthPaths("head_centre", top.t_s, {p: xyz - down[p] for p, xyz in top.enu_m.items()})


@dataclass(frozen=True)
class EpochErrors:
    """Per estimated epoch (N): the person scored against, the error and what is needed to group it.

    Attributes:
        person: (N,) int true track id (-1: no person's truth covers the epoch's time; error NaN).
        error_m: (N, 3) estimate − truth, ENU m. cov_m2: (N, 3, 3) reported covariance.
        t_s: (N,) s; track_id: (N,) estimated track; n_views: (N,);
        truth_enu_m: (N, 3) the true point scored against (NaN where person is -1);
        track_start, track_end: (N,) bool, within ``EDGE_S`` of its estimated track's first / last epoch.
    """

    person: np.ndarray
    error_m: np.ndarray
    cov_m2: np.ndarray
    t_s: np.ndarray
    track_id: np.ndarray
    n_views: np.ndarray
    truth_enu_m: np.ndarray
    track_start: np.ndarray
    track_end: np.ndarray

    def __len__(self) -> int:
        return len(self.t_s)

    def select(self, keep: np.ndarray) -> EpochErrors:
        return EpochErrors(*(getattr(self, f)[keep] for f in self.__dataclass_fields__))

    @staticmethod
    def concat(parts: list[EpochErrors]) -> EpochErrors:
        if not parts:
            return EpochErrors(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0),
                               np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0, bool),
                               np.zeros(0, bool))
        return EpochErrors(*(np.concatenate([getattr(p, f) for p in parts]) for f in EpochErrors.__dataclass_fields__))


def epoch_errors(est: Estimates, paths: TruthPaths, edge_s: float = EDGE_S) -> EpochErrors:
    """Score every estimated epoch against the horizontally nearest person (see the module docstring)."""
    n = len(est)
    best = np.full(n, np.inf)
    person = np.full(n, -1, dtype=np.int64)
    truth = np.full((n, 3), np.nan)
    for p in paths.t_s:
        ok = paths.covers(p, est.t_s)
        ref = paths.at(p, est.t_s)
        d = np.hypot(*(est.enu_m[:, :2] - ref[:, :2]).T)
        closer = ok & (d < best)
        best[closer] = d[closer]
        person[closer] = p
        truth[closer] = ref[closer]
    start = np.zeros(n, bool)
    end = np.zeros(n, bool)
    for tid in np.unique(est.track_id):
        sel = est.track_id == tid
        t = est.t_s[sel]
        start[sel] = t - t.min() < edge_s
        end[sel] = t.max() - t < edge_s
    return EpochErrors(person, est.enu_m - truth, est.cov_m2, est.t_s, est.track_id, est.n_views, truth, start, end)


def epoch_classes(e: EpochErrors) -> dict[str, np.ndarray]:
    """Boolean (N,) masks of the classes in ``CLASSES`` (see the module docstring)."""
    return {"two_view": e.n_views >= 2, "one_view": e.n_views == 1, "track_start": e.track_start,
            "track_end": e.track_end}


def nees(error_m: np.ndarray, cov_m2: np.ndarray) -> np.ndarray:
    """(N,) eᵀC⁻¹e of (N, d) errors with (N, d, d) covariances (NaN where C is singular or e is NaN)."""
    out = np.full(len(error_m), np.nan)
    ok = np.all(np.isfinite(error_m), axis=1) & (np.linalg.det(cov_m2) > 0) if len(error_m) else np.zeros(0, bool)
    if ok.any():
        out[ok] = np.einsum("ni,ni->n", error_m[ok], np.linalg.solve(cov_m2[ok], error_m[ok][..., None])[..., 0])
    return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if len(x) else float("nan")


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if len(x) else float("nan")


def error_stats(e: EpochErrors) -> dict:
    """Statistics of the scored epochs of ``e`` (those with a person): horizontal RMSE / p95 / max, vertical,
    3D, mean ENU error (m), NEES/dof 3D and horizontal (mean, median), the median predicted σ_h (m) and the
    horizontal RMSE the stated covariances predict, √mean(σ_e² + σ_n²) (m: the error the member's geometry and
    the tracker's σ predict, as the adjustment propagates them)."""
    e = e.select(e.person >= 0)
    d = e.error_m
    h = np.hypot(d[:, 0], d[:, 1])
    r3 = np.linalg.norm(d, axis=1)
    n3 = nees(d, e.cov_m2) / 3
    n2 = nees(d[:, :2], e.cov_m2[:, :2, :2]) / 2
    return {
        "n": len(e), "rmse_h_m": _rms(h), "p95_h_m": _pct(h, 95), "max_h_m": float(h.max()) if len(h) else float("nan"),
        "rmse_v_m": _rms(d[:, 2]), "mean_enu_m": d.mean(axis=0).tolist() if len(d) else [float("nan")] * 3,
        "rmse_3d_m": _rms(r3), "p95_3d_m": _pct(r3, 95), "max_3d_m": float(r3.max()) if len(r3) else float("nan"),
        "nees_dof_3d": float(np.nanmean(n3)) if np.isfinite(n3).any() else float("nan"),
        "nees_dof_h": float(np.nanmean(n2)) if np.isfinite(n2).any() else float("nan"),
        "nees_dof_h_median": float(np.nanmedian(n2)) if np.isfinite(n2).any() else float("nan"),
        "sigma_h_median_m":
        float(np.median(np.sqrt(e.cov_m2[:, 0, 0] + e.cov_m2[:, 1, 1]))) if len(e) else float("nan"),
        "predicted_rmse_h_m":
        float(np.sqrt(np.mean(e.cov_m2[:, 0, 0] + e.cov_m2[:, 1, 1]))) if len(e) else float("nan"),
    }


def class_stats(e: EpochErrors) -> dict[str, dict]:
    """:func:`error_stats` of every class of :func:`epoch_classes`."""
    return {name: error_stats(e.select(mask)) for name, mask in epoch_classes(e).items()}
