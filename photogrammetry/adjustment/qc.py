"""Quality control: a-posteriori σ0, normalised residuals, data snooping (Baarda) and the QC summary.

For a linearised, whitened system ``A δ ≈ b`` the residual cofactor is ``Qvv = I − A (AᵀA)⁻¹ Aᵀ``; the test of
observation i (its rows ``R_i``) is ``T_i = vᵢᵀ Qvv[R_i, R_i]⁺ vᵢ`` ~ χ²(rank) under H0; it is flagged when
``T_i`` exceeds the (1 − α) quantile. σ0² = vᵀv / redundancy.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam
import numpy as np
from scipy.special import gammaincinv  # chi2.ppf(p, k) = 2 gammaincinv(k/2, p); scipy.stats costs 0.3 s to import


@dataclass(frozen=True)
class SnoopingStats:
    """Per-factor tests of a linearised graph (one entry per factor, in graph order).

    Attributes:
        test: (F,) test statistic T_i; dof: (F,) its degrees of freedom (rank of Qvv_ii);
        redundancy: (F,) redundancy number tr(Qvv_ii); whitened_sq: (F,) vᵢᵀvᵢ;
        sigma0: a-posteriori σ0 of the whole system; total_redundancy: rows − unknowns.
    """

    test: np.ndarray
    dof: np.ndarray
    redundancy: np.ndarray
    whitened_sq: np.ndarray
    sigma0: float
    total_redundancy: int


def snooping_stats(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values) -> SnoopingStats:
    """Data-snooping statistics of every factor of a (small, Gaussian) graph at ``values`` (dense algebra)."""
    dims = [graph.at(i).dim() for i in range(graph.size())]
    gfg = graph.linearize(values)
    A, b = gfg.jacobian()
    A, b = np.asarray(A), np.asarray(b).ravel()
    lam, U = np.linalg.eigh(A.T @ A)
    rank = lam > lam.max() * 1e-12
    Ninv = (U[:, rank] / lam[rank]) @ U[:, rank].T
    redund_total = A.shape[0] - int(rank.sum())
    sigma0 = float(np.sqrt(b @ b / redund_total)) if redund_total > 0 else float("nan")
    AN = A @ Ninv
    start = np.concatenate([[0], np.cumsum(dims)]).astype(np.int64)
    dims = np.asarray(dims)
    F = len(dims)
    test, dof, red, wsq = np.zeros(F), np.zeros(F, dtype=np.int64), np.zeros(F), np.zeros(F)
    for d in np.unique(dims).tolist():
        which = np.flatnonzero(dims == d)
        rows = start[which][:, None] + np.arange(d)  # (F_d, d)
        Q = np.eye(d) - AN[rows] @ np.swapaxes(A[rows], 1, 2)
        v = b[rows]
        w, V = np.linalg.eigh(0.5 * (Q + np.swapaxes(Q, 1, 2)))
        keep = w > 0.01  # components with redundancy < 1 % cannot be tested
        proj = np.einsum("fij,fi->fj", V, v)
        test[which] = np.sum(np.where(keep, proj**2 / np.where(keep, w, 1.0), 0.0), axis=1)
        dof[which] = keep.sum(axis=1)
        red[which] = np.trace(Q, axis1=1, axis2=2)
        wsq[which] = np.sum(v**2, axis=1)
    return SnoopingStats(test, dof, red, wsq, sigma0, redund_total)


def critical_value(alpha: float, dof: np.ndarray) -> np.ndarray:
    """(1 − α) χ² quantiles for each dof (inf where dof is 0: nothing can be tested)."""
    dof = np.asarray(dof)
    return np.where(dof > 0, 2.0 * gammaincinv(np.maximum(dof, 1) / 2.0, 1 - alpha), np.inf)


def epoch_tests(whitened_sq: np.ndarray, dof: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Global test per target epoch: (E,) T = Σ whitened residual² and (E,) bool flagged at level α."""
    crit = critical_value(alpha, dof)
    return whitened_sq, whitened_sq > crit


def summary(
    *,
    mode: str,
    frame_label: str,
    network: SnoopingStats | None,
    network_iterations: int,
    n_flagged_network: int,
    trajectory_sigma0: float,
    trajectory_redundancy: int,
    n_epochs: int,
    n_left_out: int,
    n_single_view: int,
    n_flagged_epochs: int,
    check_rmse_m: float | None,
    control_rmse_m: float | None,
    timings_s: dict[str, float],
    warnings: tuple[str, ...],
) -> dict:
    """The QC summary as a JSON-ready dict (plain floats, ints and strings)."""

    def f(x: float | None) -> float | None:
        return None if x is None or not np.isfinite(x) else float(x)

    return {
        "mode": mode,
        "frame": frame_label,
        "georeferenced": frame_label == "local-enu",
        "network": {
            "sigma0": f(network.sigma0) if network is not None else None,
            "redundancy": int(network.total_redundancy) if network is not None else 0,
            "iterations": int(network_iterations),
            "flagged_observations": int(n_flagged_network),
            "control_rmse_m": f(control_rmse_m),
            "check_rmse_m": f(check_rmse_m),
        },
        "trajectory": {
            "sigma0": f(trajectory_sigma0),
            "redundancy": int(trajectory_redundancy),
            "epochs": int(n_epochs),
            "epochs_single_view": int(n_single_view),
            "epochs_left_out": int(n_left_out),
            "flagged_epochs": int(n_flagged_epochs),
        },
        "timings_s": {k: float(v) for k, v in timings_s.items()},
        "warnings": list(warnings),
    }
