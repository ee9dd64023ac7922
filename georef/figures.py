"""Figures (matplotlib, Agg): a map-like plan view with control/check error vectors and precision ellipses,
and GNSS comparison errors over time. Each function writes one PNG atomically and returns its path.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from georef.accuracy import PointResiduals, error_ellipses  # noqa: E402
from georef.rtk_compare import Comparison  # noqa: E402
from photogrammetry.atomic import atomic_write_bytes  # noqa: E402
from photogrammetry.points import Trajectory  # noqa: E402


def plan_view(path: str | Path, trajectories: Sequence[Trajectory], surveyed_enu_m: np.ndarray | None = None,
              residuals: PointResiduals | None = None, *, ellipse_every: int = 10, ellipse_probability: float = 0.95,
              title: str = "Plan view (local ENU)") -> Path:
    """Plan view: trajectories, control (triangles) and check points (circles) with their error vectors
    (exaggerated, scale bar in the legend), and ``ellipse_probability`` precision ellipses every
    ``ellipse_every`` epochs (exaggerated by the same factor). ``surveyed_enu_m``: (N, 3) beside ``residuals``.
    """
    fig, ax = plt.subplots(figsize=(8, 7), dpi=120)
    extent = [np.asarray(t.xyz_m[:, :2]) for t in trajectories if len(t)]
    if surveyed_enu_m is not None:
        extent.append(np.asarray(surveyed_enu_m)[:, :2])
    span = float(np.ptp(np.vstack(extent), axis=0).max()) if extent else 1.0
    sizes = [np.linalg.norm(residuals.d_enu_m[:, :2], axis=1)] if residuals is not None else []
    sizes += [np.sqrt(np.diagonal(t.cov_m2, axis1=1, axis2=2)[:, :2].sum(axis=1)) for t in trajectories if len(t)]
    typical = float(np.median(np.concatenate(sizes))) if sizes and np.concatenate(sizes).size else 0.0
    exaggeration = _nice(0.05 * max(span, 1e-6) / typical) if typical > 0 else 1.0
    for t in trajectories:
        if not len(t):
            continue
        (line,) = ax.plot(t.xyz_m[:, 0], t.xyz_m[:, 1], "-", lw=1.2, label=f"track {t.track_id}")
        idx = np.arange(0, len(t), max(ellipse_every, 1))
        for k, (a, b, az) in zip(idx, error_ellipses(t.cov_m2[idx], ellipse_probability)):
            ax.add_patch(Ellipse((t.xyz_m[k, 0], t.xyz_m[k, 1]), 2 * a * exaggeration, 2 * b * exaggeration,
                                 angle=90.0 - az, fill=False, ec=line.get_color(), lw=0.7, alpha=0.8))
    if surveyed_enu_m is not None and residuals is not None:
        s = np.asarray(surveyed_enu_m)
        for role, marker, colour in (("control", "^", "tab:red"), ("check", "o", "tab:green")):
            m = residuals.roles == role
            if not m.any():
                continue
            ax.plot(s[m, 0], s[m, 1], marker, color=colour, ms=7, ls="none", label=f"{role} points")
            ax.quiver(s[m, 0], s[m, 1], residuals.d_enu_m[m, 0] * exaggeration, residuals.d_enu_m[m, 1] * exaggeration,
                      angles="xy", scale_units="xy", scale=1.0, color=colour, width=0.004)
            for k in np.nonzero(m)[0]:
                ax.annotate(str(residuals.ids[k]), (s[k, 0], s[k, 1]), fontsize=7, xytext=(3, 3),
                            textcoords="offset points")
    ax.plot([], [], " ", label=f"vectors and ellipses ×{exaggeration:g} ({int(ellipse_probability * 100)} %)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, path)


def errors_over_time(path: str | Path, comparison: Comparison, title: str = "Position minus reference") -> Path:
    """Horizontal and vertical differences over time, coloured by GNSS fix quality, with median/p95 lines."""
    c = comparison
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), dpi=120, sharex=True)
    t = c.t_s - (c.t_s[0] if len(c.t_s) else 0.0)
    h = np.hypot(c.d_enu_m[:, 0], c.d_enu_m[:, 1])
    for q in np.unique(c.quality):
        m = c.quality == q
        axes[0].plot(t[m], h[m], ".", ms=3, label=str(q))
        axes[1].plot(t[m], c.d_enu_m[m, 2], ".", ms=3, label=str(q))
    for ax, stats, name in ((axes[0], c.horizontal, "horizontal"), (axes[1], c.vertical, "vertical")):
        ax.axhline(stats.median_m, color="k", lw=0.8, ls="--", label=f"median |{name}| {stats.median_m:.3f} m")
        ax.axhline(stats.p95_m, color="k", lw=0.8, ls=":", label=f"p95 |{name}| {stats.p95_m:.3f} m")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc="upper right")
    axes[0].set_ylabel("horizontal (m)")
    axes[1].set_ylabel("dU (m)")
    axes[1].set_xlabel("time since first compared epoch (s)")
    if len(h) and np.median(h) > 0 and h.max() > 100 * np.median(h):
        axes[0].set_yscale("log")  # heavy tails (wrong fixes, float epochs): keep the good epochs readable
    axes[0].set_title(f"{title} (clock offset {c.clock_offset_s:.3f} s, lever arm up {c.lever_arm_up_m:.3f} m)")
    return _save(fig, path)


def _nice(x: float) -> float:
    """1, 2 or 5 × 10^k not above x (at least 1)."""
    if x <= 1:
        return 1.0
    e = 10 ** np.floor(np.log10(x))
    return float(max(m * e for m in (1, 2, 5) if m * e <= x))


def _save(fig, path: str | Path) -> Path:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
