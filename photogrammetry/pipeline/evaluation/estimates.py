"""The pipeline's estimated trajectory of a run, read back in a scene's truth ENU frame.

Source, in order of preference:
1. ``georef/trajectory.csv`` (the exported product): WGS84 ``lon_deg, lat_deg, h_ell_m`` → truth ENU through
   ``georef.LocalFrame`` at the truth's ``geo_origin``; covariance from ``sigma_{e,n,u}_m`` and
   ``cov_{en,eu,nu}_m2``.
2. ``adjust/trajectory_local.csv`` when the georef stage failed (e.g. the RTK comparison stopped the run): the
   adjustment's local ENU (``observe/frame.json`` origin) → WGS84 → truth ENU; full covariance columns.

Covariances stay in the pipeline's ENU axes: its origin is within a few hundred metres of the truth origin,
so the axes differ by < 1e-4 rad, far below what NEES can resolve. Units: metres, m², seconds (video clock).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from georef.local_frame import LocalFrame
from photogrammetry.errors import InputError

GEOREF = "georef/trajectory.csv"
LOCAL = "adjust/trajectory_local.csv"


@dataclass(frozen=True)
class Estimates:
    """N estimated epochs of every track.

    Attributes:
        track_id, frame: (N,) int; t_s: (N,) float video-clock time of the epoch (s);
        enu_m: (N, 3) position in the truth ENU frame (m); cov_m2: (N, 3, 3) its covariance (m²);
        n_views: (N,) int cameras that saw the epoch; source: the file read (relative to the output folder).
    """

    track_id: np.ndarray
    frame: np.ndarray
    t_s: np.ndarray
    enu_m: np.ndarray
    cov_m2: np.ndarray
    n_views: np.ndarray
    source: str

    def __len__(self) -> int:
        return len(self.t_s)


def _rows(path: Path) -> list[dict]:
    with path.open(encoding="utf-8") as handle:
        return list(csv.DictReader(line for line in handle if not line.startswith("#")))


def _georef_covariances(rows: list[dict]) -> np.ndarray:
    cov = np.zeros((len(rows), 3, 3))
    for k, r in enumerate(rows):
        cov[k] = np.diag(np.square([float(r["sigma_e_m"]), float(r["sigma_n_m"]), float(r["sigma_u_m"])]))
        for (i, j), key in (((0, 1), "cov_en_m2"), ((0, 2), "cov_eu_m2"), ((1, 2), "cov_nu_m2")):
            if r.get(key) not in (None, ""):
                cov[k, i, j] = cov[k, j, i] = float(r[key])
    return cov


def _local_covariances(rows: list[dict]) -> np.ndarray:
    cov = np.zeros((len(rows), 3, 3))
    names = {(0, 0): "xx", (0, 1): "xy", (0, 2): "xz", (1, 1): "yy", (1, 2): "yz", (2, 2): "zz"}
    for k, r in enumerate(rows):
        for (i, j), name in names.items():
            cov[k, i, j] = cov[k, j, i] = float(r[f"cov_{name}_m2"])
    return cov


def read_estimates(output: Path | str, truth_origin: LocalFrame) -> Estimates:
    """The run in ``output`` as :class:`Estimates` in ``truth_origin``'s ENU frame; InputError when neither
    trajectory file exists (the run failed before the adjustment)."""
    output = Path(output)
    if (output / GEOREF).is_file():
        rows, source = _rows(output / GEOREF), GEOREF
        llh = np.array([[float(r["lon_deg"]), float(r["lat_deg"]), float(r["h_ell_m"])] for r in rows]).reshape(-1, 3)
        cov = _georef_covariances(rows)
    elif (output / LOCAL).is_file() and (output / "observe" / "frame.json").is_file():
        rows, source = _rows(output / LOCAL), LOCAL
        f = json.loads((output / "observe" / "frame.json").read_text(encoding="utf-8"))
        local = LocalFrame(f["lat_deg"], f["lon_deg"], f["h_ell_m"])
        xyz = np.array([[float(r["x_m"]), float(r["y_m"]), float(r["z_m"])] for r in rows]).reshape(-1, 3)
        llh = local.geodetic_from_enu(xyz) if len(xyz) else xyz
        cov = _local_covariances(rows)
    else:
        raise InputError(f"{output}: neither {GEOREF} nor {LOCAL} exists: no trajectory to score")
    enu = truth_origin.enu_from_geodetic(llh) if len(llh) else np.zeros((0, 3))
    return Estimates(
        track_id=np.array([int(r["track_id"]) for r in rows], dtype=np.int64),
        frame=np.array([int(r["frame"]) for r in rows], dtype=np.int64),
        t_s=np.array([float(r["t_s"]) for r in rows]), enu_m=enu, cov_m2=cov,
        n_views=np.array([int(r["n_views"]) for r in rows], dtype=np.int64), source=source)
