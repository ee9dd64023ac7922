"""Accuracy statements a surveyor accepts: control/check residuals, RMSE, CE90/LE90, NEES, error ellipses.

Residuals are *estimated − surveyed* in the local ENU frame (metres). CE/LE follow ASPRS (2014/2023)
and NSSDA: RMSE_r = √(RMSE_E² + RMSE_N²), CE90 = 1.5175·RMSE_r, CE95 = 1.7308·RMSE_r,
LE90 = 1.6449·RMSE_U, LE95 = 1.9600·RMSE_U (normal errors, RMSE_E ≈ RMSE_N); empirical 90th
percentiles are reported beside them. Consistency: the normalized estimation error squared
NEES_i = e_iᵀ C_i⁻¹ e_i with C_i = predicted covariance of the estimate + survey covariance; Σ NEES ~ χ²(3N).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gammaincinv

from photogrammetry._validate import as_float_array
from photogrammetry.errors import InputError

CE90_PER_RMSE_R = 1.5175
CE95_PER_RMSE_R = 1.7308
LE90_PER_RMSE_U = 1.6449
LE95_PER_RMSE_U = 1.9600


@dataclass(frozen=True)
class PointResiduals:
    """Residuals at surveyed points.

    Attributes:
        ids: (N,) point ids.
        roles: (N,) ``control`` or ``check``.
        d_enu_m: (N, 3) estimated − surveyed (east, north, up), metres.
        cov_m2: (N, 3, 3) predicted covariance of the difference (estimate + survey), m²; NaN if unknown.
    """

    ids: np.ndarray
    roles: np.ndarray
    d_enu_m: np.ndarray
    cov_m2: np.ndarray

    def select(self, role: str) -> PointResiduals:
        """Rows with the given role."""
        m = self.roles == role
        return PointResiduals(self.ids[m], self.roles[m], self.d_enu_m[m], self.cov_m2[m])


def point_residuals(ids, roles, estimated_enu_m: np.ndarray, surveyed_enu_m: np.ndarray,
                    estimated_cov_m2: np.ndarray | None = None, survey_sigma_m: np.ndarray | None = None,
                    ) -> PointResiduals:
    """Build :class:`PointResiduals` from (N, 3) estimated and surveyed ENU positions.

    ``estimated_cov_m2``: (N, 3, 3) predicted covariance of the estimates; ``survey_sigma_m``: (N, 3) survey
    1-σ (E, N, U). Either may be None (then the NEES test uses what is given, or is skipped).
    """
    est = as_float_array(estimated_enu_m, "estimated_enu_m", (None, 3))
    n = est.shape[0]
    sur = as_float_array(surveyed_enu_m, "surveyed_enu_m", (n, 3))
    cov = np.zeros((n, 3, 3))
    known = False
    if estimated_cov_m2 is not None:
        cov = cov + as_float_array(estimated_cov_m2, "estimated_cov_m2", (n, 3, 3))
        known = True
    if survey_sigma_m is not None:
        s = as_float_array(survey_sigma_m, "survey_sigma_m", (n, 3))
        cov = cov + np.einsum("ni,ij->nij", s**2, np.eye(3))
        known = True
    if not known:
        cov = np.full((n, 3, 3), np.nan)
    ids_arr, roles_arr = np.asarray(ids).astype(str), np.asarray(roles).astype(str)
    if ids_arr.shape != (n,) or roles_arr.shape != (n,):
        raise InputError(f"point_residuals: ids and roles need {n} entries")
    return PointResiduals(ids_arr, roles_arr, est - sur, cov)


@dataclass(frozen=True)
class AccuracyStats:
    """Summary of residuals for one role (all in metres except NEES)."""

    n: int
    mean_enu_m: tuple[float, float, float]
    std_enu_m: tuple[float, float, float]
    rmse_enu_m: tuple[float, float, float]
    rmse_horizontal_m: float
    rmse_3d_m: float
    ce90_m: float
    ce95_m: float
    le90_m: float
    le95_m: float
    p90_horizontal_m: float
    p90_vertical_m: float
    max_horizontal_m: float
    max_vertical_m: float
    nees_mean: float
    nees_interval_95: tuple[float, float]
    consistency: str


def accuracy_stats(res: PointResiduals) -> AccuracyStats:
    """Statistics of a set of residuals (usually the check points). Raises InputError when empty.

    ``consistency``: ``consistent`` when the mean NEES lies inside its two-sided 95 % χ² interval,
    ``optimistic`` (errors larger than predicted) above it, ``pessimistic`` below, ``unknown`` without
    covariances.
    """
    d = res.d_enu_m
    n = d.shape[0]
    if n == 0:
        raise InputError("accuracy_stats: no residuals (no points with this role)")
    rmse = np.sqrt(np.mean(d * d, axis=0))
    rmse_r = float(np.hypot(rmse[0], rmse[1]))
    h = np.hypot(d[:, 0], d[:, 1])
    std = d.std(axis=0, ddof=1) if n > 1 else np.full(3, np.nan)
    nees_mean, lo, hi, verdict = float("nan"), float("nan"), float("nan"), "unknown"
    if np.all(np.isfinite(res.cov_m2)):
        nees = nees_values(d, res.cov_m2)
        nees_mean = float(np.mean(nees))
        lo, hi = float(_chi2_quantile(0.025, 3 * n) / n), float(_chi2_quantile(0.975, 3 * n) / n)
        verdict = "consistent" if lo <= nees_mean <= hi else ("optimistic" if nees_mean > hi else "pessimistic")
    return AccuracyStats(
        n=n, mean_enu_m=tuple(float(v) for v in d.mean(axis=0)), std_enu_m=tuple(float(v) for v in std),
        rmse_enu_m=tuple(float(v) for v in rmse), rmse_horizontal_m=rmse_r,
        rmse_3d_m=float(np.sqrt(np.mean(np.sum(d * d, axis=1)))),
        ce90_m=CE90_PER_RMSE_R * rmse_r, ce95_m=CE95_PER_RMSE_R * rmse_r,
        le90_m=LE90_PER_RMSE_U * float(rmse[2]), le95_m=LE95_PER_RMSE_U * float(rmse[2]),
        p90_horizontal_m=float(np.percentile(h, 90)), p90_vertical_m=float(np.percentile(np.abs(d[:, 2]), 90)),
        max_horizontal_m=float(h.max()), max_vertical_m=float(np.abs(d[:, 2]).max()),
        nees_mean=nees_mean, nees_interval_95=(lo, hi), consistency=verdict,
    )


def nees_values(d_m: np.ndarray, cov_m2: np.ndarray) -> np.ndarray:
    """(N,) e_iᵀ C_i⁻¹ e_i for (N, k) errors and (N, k, k) covariances. Raises InputError if C is singular."""
    try:
        sol = np.linalg.solve(cov_m2, d_m[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise InputError("NEES: a predicted covariance is singular; give survey σ or estimate covariances") from exc
    return np.sum(d_m * sol, axis=-1)


def residual_table(res: PointResiduals) -> list[dict]:
    """One row per point: id, role, dE, dN, dU, horizontal, 3D, predicted σE/σN/σU (m), NEES."""
    rows = []
    for k in range(res.d_enu_m.shape[0]):
        d = res.d_enu_m[k]
        sig = np.sqrt(np.diag(res.cov_m2[k]))
        nees = float(nees_values(d[None], res.cov_m2[k][None])[0]) if np.all(np.isfinite(sig)) else float("nan")
        rows.append({"id": str(res.ids[k]), "role": str(res.roles[k]), "dE_m": float(d[0]), "dN_m": float(d[1]),
                     "dU_m": float(d[2]), "horizontal_m": float(np.hypot(d[0], d[1])),
                     "3d_m": float(np.linalg.norm(d)), "sigma_E_m": float(sig[0]), "sigma_N_m": float(sig[1]),
                     "sigma_U_m": float(sig[2]), "nees": nees})
    return rows


def error_ellipses(cov_m2: np.ndarray, probability: float | None = None) -> np.ndarray:
    """Horizontal error ellipses of (N, ≥2, ≥2) covariances (E, N block).

    Returns (N, 3): semi-major_m, semi-minor_m, azimuth_deg of the major axis (clockwise from north,
    in [0, 180)). 1-σ ellipses by default; with ``probability`` (e.g. 0.95) scaled by √χ²₂(p).
    """
    c = np.asarray(cov_m2, dtype=np.float64)[:, :2, :2]
    vals, vecs = np.linalg.eigh(c)
    vals = np.clip(vals, 0.0, None)
    k = 1.0 if probability is None else float(np.sqrt(_chi2_quantile(probability, 2)))
    major = vecs[:, :, 1]
    azimuth = np.degrees(np.arctan2(major[:, 0], major[:, 1])) % 180.0
    return np.column_stack([k * np.sqrt(vals[:, 1]), k * np.sqrt(vals[:, 0]), azimuth])


def epoch_precision(cov_m2: np.ndarray) -> dict[str, np.ndarray]:
    """Per-epoch precision of (N, 3, 3) covariances: σE, σN, σU, σ_horizontal (√(σE²+σN²)), 1-σ ellipse."""
    c = np.asarray(cov_m2, dtype=np.float64)
    var = np.clip(np.diagonal(c, axis1=1, axis2=2), 0.0, None)
    ell = error_ellipses(c)
    return {"sigma_e_m": np.sqrt(var[:, 0]), "sigma_n_m": np.sqrt(var[:, 1]), "sigma_u_m": np.sqrt(var[:, 2]),
            "sigma_h_m": np.sqrt(var[:, 0] + var[:, 1]), "ellipse_major_m": ell[:, 0],
            "ellipse_minor_m": ell[:, 1], "ellipse_azimuth_deg": ell[:, 2]}


def precision_summary(cov_m2: np.ndarray) -> dict[str, float]:
    """Median and 95th percentile of the per-epoch σ_horizontal and σU (m), and the epoch count."""
    p = epoch_precision(cov_m2)
    if p["sigma_h_m"].size == 0:
        return {"n": 0}
    out: dict[str, float] = {"n": int(p["sigma_h_m"].size)}
    for axis in ("h", "u"):
        sig = p[f"sigma_{axis}_m"]
        out[f"sigma_{axis}_median_m"] = float(np.median(sig))
        out[f"sigma_{axis}_p95_m"] = float(np.percentile(sig, 95))
    return out


def accuracy_report(res: PointResiduals) -> dict:
    """JSON-ready report: per-point table and statistics for control and check points (where present)."""
    out: dict = {"points": residual_table(res), "method": {
        "residual": "estimated - surveyed, local ENU (m)",
        "ce_le": "ASPRS/NSSDA: CE90=1.5175*RMSE_r, CE95=1.7308*RMSE_r, LE90=1.6449*RMSE_U, LE95=1.96*RMSE_U",
        "consistency": "mean NEES vs two-sided 95% chi-square interval with 3N dof"}}
    for role in ("control", "check"):
        sub = res.select(role)
        if sub.d_enu_m.shape[0]:
            out[role] = accuracy_stats(sub).__dict__
    return out


def _chi2_quantile(p: float, dof: int) -> float:
    """χ² quantile (scipy.stats.chi2.ppf, bit-identical) without importing scipy.stats (≈ 0.35 s per run)."""
    return float(2.0 * gammaincinv(dof / 2.0, p))
