"""The plan's files: the grid as CSV, a JSON sidecar (frame, unit, settings) and a map figure (PNG), all atomic.

CSV columns (one row per cell, metres, world frame of the site): ``e_m, n_m, u_m`` (the tracked point at the cell),
``sigma_e_m, sigma_n_m, sigma_u_m, sigma_h_m`` without the motion prior, the same with ``_motion`` after the axis
name, ``sigma_h_lone_motion_m`` (one-camera cells: a lone walker whose height no two cameras measure; the other
columns are for a walker the two-camera cells measure, ``grid.plan_grid``), ``n_cameras`` and ``cameras_wholly``
(the names joined by ``+``, empty where no camera sees the person). σ fields are empty where they do not apply.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from photogrammetry.atomic import atomic_write_bytes, atomic_write_text
from photogrammetry.planning.grid import PlanGrid, ground_point
from photogrammetry.planning.site import Site

COLUMNS = ("e_m", "n_m", "u_m", "sigma_e_m", "sigma_n_m", "sigma_u_m", "sigma_h_m", "sigma_e_motion_m",
           "sigma_n_motion_m", "sigma_u_motion_m", "sigma_h_motion_m", "sigma_h_lone_motion_m", "n_cameras",
           "cameras_wholly")


def sigmas(cov: np.ndarray) -> np.ndarray:
    """(..., 4) σE, σN, σU, σH = √(σE² + σN²) (m) of (..., 3, 3) covariances."""
    d = np.sqrt(np.diagonal(cov, axis1=-2, axis2=-1))
    return np.concatenate([d, np.sqrt(d[..., :1] ** 2 + d[..., 1:2] ** 2)], axis=-1)


def write_csv(path: Path, site: Site, grid: PlanGrid, point_height_m: float) -> Path:
    """The grid as CSV (module docstring)."""
    s0, s1, lone = sigmas(grid.cov), sigmas(grid.cov_motion), sigmas(grid.cov_lone_motion)[..., 3:]
    out = io.StringIO()
    out.write(",".join(COLUMNS) + "\n")
    for i, n in enumerate(grid.n_m):
        for j, e in enumerate(grid.e_m):
            X = ground_point(site, float(e), float(n), point_height_m)
            cams = grid.cameras[i, j]
            vals = [f"{v:.5f}" if np.isfinite(v) else "" for v in np.concatenate([s0[i, j], s1[i, j], lone[i, j]])]
            out.write(",".join([f"{X[0]:.3f}", f"{X[1]:.3f}", f"{X[2]:.3f}", *vals, str(len(cams)), "+".join(cams)])
                      + "\n")
    return atomic_write_text(path, out.getvalue())


def write_sidecar(path: Path, site: Site, facts: dict) -> Path:
    """``path`` (JSON): the frame and unit of the CSV, the cameras and the settings the prediction used."""
    doc = {"frame": site.frame, "unit": site.unit, "columns": list(COLUMNS),
           "ground_plane_u_eq_a_e_plus_b_n_plus_c": list(site.ground_plane), "source": site.source,
           "cameras": {c.name: {"centre_m": (-c.T_cam_world[:3, :3].T @ c.T_cam_world[:3, 3]).tolist(),
                                "size_px": [c.camera.width_px, c.camera.height_px],
                                "pose_covariance": c.name in site.pose_cov,
                                "sigma_px": site.sigma_px.get(c.name)} for c in site.cameras}, **facts}
    return atomic_write_text(path, json.dumps(doc, indent=1))


def write_figure(path: Path, site: Site, grid: PlanGrid) -> Path:
    """A map (PNG) of σH without and with the motion prior, the cells one camera sees hatched, the cameras drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    s0, s1 = sigmas(grid.cov)[..., 3], sigmas(grid.cov_motion)[..., 3]
    n_cams = np.vectorize(len, otypes=[int])(grid.cameras)
    finite = np.concatenate([s0[np.isfinite(s0)], s1[np.isfinite(s1)]])
    lo, hi = (100 * np.percentile(finite, [1, 99])) if finite.size else (1.0, 10.0)
    norm = matplotlib.colors.LogNorm(vmin=max(lo, 1e-3), vmax=max(hi, 2 * max(lo, 1e-3)))
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5), sharex=True, sharey=True, constrained_layout=True)
    step_e = grid.e_m[1] - grid.e_m[0] if len(grid.e_m) > 1 else 1.0
    step_n = grid.n_m[1] - grid.n_m[0] if len(grid.n_m) > 1 else 1.0
    extent = (grid.e_m[0] - step_e / 2, grid.e_m[-1] + step_e / 2, grid.n_m[0] - step_n / 2, grid.n_m[-1] + step_n / 2)
    for ax, s, title in ((axes[0], s0, "without motion prior"), (axes[1], s1, "with motion prior")):
        im = ax.imshow(100 * s, origin="lower", extent=extent, norm=norm, cmap="viridis", aspect="equal")
        if np.any(n_cams == 1):
            ax.contourf(grid.e_m, grid.n_m, (n_cams == 1).astype(float), levels=[0.5, 1.5], hatches=["//"],
                        colors="none")
        for cam in site.cameras:
            R = cam.T_cam_world[:3, :3].T
            c = -R @ cam.T_cam_world[:3, 3]
            d = R[:, 2][:2] / max(np.linalg.norm(R[:, 2][:2]), 1e-9)
            ax.plot(c[0], c[1], "r^")
            ax.annotate(cam.name, (c[0], c[1]), color="r", fontsize=8)
            ax.arrow(c[0], c[1], 2 * d[0], 2 * d[1], color="r", width=0.05)
        ax.set_title(f"sigma_h {title}; hatched: one camera", fontsize=10)
        ax.set_xlabel(f"east ({site.unit}, {site.frame})")
    axes[0].set_ylabel(f"north ({site.unit})")
    bar = fig.colorbar(im, ax=axes, shrink=0.8, label="predicted horizontal sigma (cm, log scale)")
    bar.ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    bar.ax.yaxis.set_minor_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
