"""Surveyed control targets of a rendered scene: their true pixels, the user's marks, the GCP files.

Coordinates: targets are given in the site frame (m); GCP files hold them in WGS84 (EPSG:4979), the Greek
Grid (EPSG:2100, 3D: ellipsoidal height on GGRS87) and the local ENU frame anchored at the scene's origin,
all converted through ``georef`` (``LocalFrame`` and its checked CRS transforms).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.camera import CameraModel
from photogrammetry.scene import world
from photogrammetry.scene.files import write_csv
from photogrammetry.scene.spec import TargetSpec

MARK_SIGMA_PX = 0.2
"""σ of the simulated manual marks (px): a careful operator clicking the centre of a plate."""
GCP_SIGMA_XY_M, GCP_SIGMA_Z_M = 0.005, 0.008
"""Survey σ stated in the GCP files (m); the files hold the exact positions."""
BORDER_PX = 3.0
"""A target closer than this to the image border is not marked (its plate is cut)."""
GRID_CRS = "EPSG:2100"


def target_pixels(targets: tuple[TargetSpec, ...], scene: world.StaticWorld, camera: CameraModel,
                  T_cam_site: np.ndarray) -> list[tuple[str, float, float, bool]]:
    """(id, u, v, visible) of each target centre: the exact projection (px, distorted image); visible =
    inside the image (``BORDER_PX`` margin), in front of the camera, facing it and not hidden by a static
    object of ``scene``."""
    out = []
    centre = -T_cam_site[:3, :3].T @ T_cam_site[:3, 3]
    for tg in targets:
        c = np.asarray(tg.centre_m, float)
        pc = T_cam_site[:3, :3] @ c + T_cam_site[:3, 3]
        u, v = camera.project(pc[None, :])[0]
        inside = (BORDER_PX <= u <= camera.width_px - 1 - BORDER_PX and BORDER_PX <= v <= camera.height_px - 1
                  - BORDER_PX and pc[2] > 0)
        facing = float(np.cross(tg.e1, tg.e2) @ (centre - c)) > 0
        dist = float(np.linalg.norm(c - centre))
        t_hit, _, _ = world.intersect_static(scene, centre, ((c - centre) / dist)[None, :])
        unhidden = abs(float(t_hit[0]) - dist) < 1e-3
        out.append((tg.id, float(u), float(v), bool(inside and facing and unhidden)))
    return out


def write_gcp_files(gcp_dir: Path, targets: tuple[TargetSpec, ...], T_world_site: np.ndarray,
                    frame: LocalFrame) -> None:
    """``gcp_wgs84.csv``, ``gcp_egsa87.csv`` and ``gcp_enu.csv``: every target's exact centre with the
    stated survey σ and its role, in the three coordinate systems (see the module docstring)."""
    ids = [t.id for t in targets]
    roles = [t.role for t in targets]
    site = np.array([t.centre_m for t in targets], float).reshape(-1, 3)
    enu = site @ T_world_site[:3, :3].T + T_world_site[:3, 3]
    lonlath = frame.geodetic_from_enu(enu)
    grid = frame.crs_from_enu(GRID_CRS, enu, "scene targets")
    tail = (GCP_SIGMA_XY_M, GCP_SIGMA_Z_M)
    write_csv(gcp_dir / "gcp_wgs84.csv", ("id", "lat", "lon", "h", "sigma_xy", "sigma_z", "role"),
              [(i, f"{q[1]:.11f}", f"{q[0]:.11f}", f"{q[2]:.5f}", *tail, r) for i, q, r in zip(ids, lonlath, roles)],
              ("crs: EPSG:4979 (WGS84 latitude, longitude in degrees, ellipsoidal height in metres)",))
    write_csv(gcp_dir / "gcp_egsa87.csv", ("id", "e", "n", "h", "sigma_xy", "sigma_z", "role"),
              [(i, f"{q[0]:.5f}", f"{q[1]:.5f}", f"{q[2]:.5f}", *tail, r) for i, q, r in zip(ids, grid, roles)],
              ("crs: EPSG:2100 (GGRS87 / Greek Grid, 3D: h is the ellipsoidal height on GRS80/GGRS87)",))
    write_csv(gcp_dir / "gcp_enu.csv", ("id", "e", "n", "u", "sigma_xy", "sigma_z", "role"),
              [(i, f"{q[0]:.5f}", f"{q[1]:.5f}", f"{q[2]:.5f}", *tail, r) for i, q, r in zip(ids, enu, roles)],
              (f"crs: local-enu, origin WGS84 lat {frame.lat_deg} lon {frame.lon_deg} h_ell {frame.h_ell_m}",))


def write_marks(path: Path, truth: list[tuple[str, str, float, float, bool]], rng: np.random.Generator) -> None:
    """``gcp_pixels.csv``: a manual mark (true pixel + N(0, ``MARK_SIGMA_PX``) per axis, frame -1 = every
    frame) of each visible target in each camera; ``truth`` rows are (id, camera, u, v, visible)."""
    rows = []
    for tid, cam, u, v, visible in truth:
        if visible:
            du, dv = rng.normal(0.0, MARK_SIGMA_PX, 2)
            rows.append((tid, cam, f"{u + du:.3f}", f"{v + dv:.3f}", -1, MARK_SIGMA_PX))
    write_csv(path, ("id", "camera", "u", "v", "frame", "sigma_px"), rows)
