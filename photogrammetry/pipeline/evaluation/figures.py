"""The ensemble figure (PNG, matplotlib Agg): horizontal error vs range from the cameras, NEES per epoch class.

Left: every scored epoch's horizontal error (cm) against the horizontal distance of the true point from the
midpoint of the true camera centres (m), one colour per member, the OpenCV baseline's pooled RMSE as a line.
Right: pooled mean NEES/dof (horizontal and 3D) per epoch class, log scale, 1 = honest covariances.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from photogrammetry.pipeline.evaluation.member import MemberScore  # noqa: E402
from photogrammetry.pipeline.evaluation.trajectory_score import CLASSES  # noqa: E402


def ensemble_figure(path: Path | str, names: list[str], scores: list[MemberScore], pool: dict) -> Path:
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.8), gridspec_kw={"width_ratios": [3, 2]})
    for name, s in zip(names, scores):
        if s.errors is None:
            continue
        ok = s.errors.person >= 0
        h = np.maximum(np.hypot(s.errors.error_m[ok, 0], s.errors.error_m[ok, 1]) * 100, 0.01)
        ax.scatter(s.range_m[ok], h, s=6, alpha=0.6, label=name)
    base = pool.get("opencv_baseline", {}).get("rmse_h_m")
    if base is not None and np.isfinite(base):
        ax.axhline(base * 100, color="k", ls="--", lw=1, label="OpenCV baseline RMSE (pooled)")
    ax.set_xlabel("range from the cameras' midpoint (m, horizontal)")
    ax.set_ylabel("horizontal error (cm)")
    ax.set_yscale("log")
    ax.set_title("horizontal error vs range")
    ax.legend(fontsize=7, markerscale=2, ncol=2)
    classes = pool.get("classes", {})
    x = np.arange(len(CLASSES))
    for off, key, label in ((-0.2, "nees_dof_h", "horizontal"), (0.2, "nees_dof_3d", "3D")):
        vals = [classes.get(c, {}).get(key, np.nan) for c in CLASSES]
        bx.bar(x + off, vals, width=0.4, label=label)
    bx.axhline(1.0, color="k", lw=1)
    bx.set_xticks(x, [f"{c}\n(n={classes.get(c, {}).get('n', 0)})" for c in CLASSES], fontsize=8)
    bx.set_yscale("log")
    bx.set_ylabel("mean NEES / dof (pooled)")
    bx.set_title("NEES per epoch class\n(3D includes the reported height's offset from the centroid)", fontsize=9)
    bx.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
