"""Calibration figure: per-view RMS residuals and the coverage map of detected corners (matplotlib Agg)."""

from __future__ import annotations

import io
import os

import numpy as np

from photogrammetry.atomic import atomic_write_bytes
from photogrammetry.camera import Calibration


def calibration_figure(calibrations: list[Calibration]) -> bytes:
    """PNG bytes: one row per camera, per-view RMS bars (rejected views listed) and the corner coverage map."""
    import matplotlib  # here, not at module level: the calibration package loads without matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(calibrations), 2, figsize=(11, 3.6 * len(calibrations)), squeeze=False)
    for row, cal in zip(axes, calibrations):
        ax = row[0]
        x = np.arange(len(cal.per_view_rms_px))
        ax.bar(x, cal.per_view_rms_px, color="tab:blue")
        ax.axhline(cal.rms_px, color="tab:red", lw=1, label=f"overall RMS {cal.rms_px:.3f} px")
        ax.set_xticks(x, [os.path.basename(v)[:14] for v in cal.views], rotation=70, fontsize=7)
        ax.set_ylabel("view RMS (px)")
        title = f"{cal.camera.name}: {len(cal.views)} views"
        if cal.rejected_views:
            title += f", {len(cal.rejected_views)} rejected"
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8)
        ax = row[1]
        w, h = cal.camera.size
        for view in cal.provenance.get("views", []):
            pts = np.asarray(view["image_points_px"], dtype=float).reshape(-1, 2)
            ax.plot(pts[:, 0], pts[:, 1], ".", ms=2)
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_aspect("equal")
        cover = cal.provenance.get("coverage", {}).get("fraction")
        ax.set_title(f"corner coverage{'' if cover is None else f' ({cover:.0%} of cells)'}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    return buf.getvalue()


def save_calibration_figure(path: str | os.PathLike, calibrations: list[Calibration]) -> None:
    """Write ``calibration_figure`` atomically as PNG."""
    atomic_write_bytes(path, calibration_figure(calibrations))
