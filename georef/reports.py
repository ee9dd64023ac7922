"""Report files: the GNSS comparison and the control/check accuracy report (JSON + CSV + PNG, atomic)."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from georef.accuracy import PointResiduals, accuracy_report
from georef.exports import write_json
from georef.figures import errors_over_time, plan_view
from georef.rtk_compare import Comparison
from photogrammetry.atomic import atomic_write_text
from photogrammetry.points import Trajectory


def write_comparison(out_dir: str | Path, comparison: Comparison, extra: dict | None = None,
                     title: str = "Position minus reference") -> dict[str, Path]:
    """Write ``rtk_comparison.json`` (summary + ``extra``), ``rtk_errors.csv`` (per epoch) and
    ``rtk_errors.png`` into ``out_dir`` (created). Returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    c = comparison
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t_s", "dE_m", "dN_m", "dU_m", "horizontal_m", "quality"])
    for k in range(len(c.t_s)):
        d = c.d_enu_m[k]
        w.writerow([f"{c.t_s[k]:.3f}", f"{d[0]:.4f}", f"{d[1]:.4f}", f"{d[2]:.4f}", f"{np.hypot(d[0], d[1]):.4f}",
                    c.quality[k]])
    return {"json": write_json(out / "rtk_comparison.json", {**c.summary(), **(extra or {})}),
            "csv": atomic_write_text(out / "rtk_errors.csv", buf.getvalue()),
            "png": errors_over_time(out / "rtk_errors.png", c, title)}


def write_accuracy(out_dir: str | Path, residuals: PointResiduals, surveyed_enu_m: np.ndarray,
                   trajectories: Sequence[Trajectory] = (), extra: dict | None = None) -> dict[str, Path]:
    """Write ``accuracy.json`` (statistics per role + per-point table), ``point_residuals.csv`` and the
    ``plan_view.png`` figure into ``out_dir`` (created). Returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = accuracy_report(residuals)
    buf = io.StringIO()
    rows = report["points"]
    w = csv.DictWriter(buf, fieldnames=list(rows[0]) if rows else ["id"], lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.5f}" if isinstance(v, float) else v) for k, v in r.items()})
    return {"json": write_json(out / "accuracy.json", {**report, **(extra or {})}),
            "csv": atomic_write_text(out / "point_residuals.csv", buf.getvalue()),
            "png": plan_view(out / "plan_view.png", trajectories, surveyed_enu_m, residuals)}
