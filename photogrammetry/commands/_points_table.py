"""The files of ``stereotrack triangulate``: the image points it reads and the 3D points it writes.

Input ``point_id,camera,u_px,v_px[,sigma_px]`` (distorted px, OpenCV pixel centres; comma, semicolon or tab;
``#`` comment lines). Output ``point_id,x,y,z,sigma_x,sigma_y,sigma_z,n_views,rms_px`` in the cameras' world
frame and unit, stated in a ``#`` header line and in a JSON sidecar (``<out>.json``) that also holds each
point's full covariance and the reason of every unsolved point (their coordinates are left empty).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from georef._text import find_column, read_lines, split_csv, split_header, to_float
from photogrammetry.atomic import atomic_write_text
from photogrammetry.errors import InputError
from photogrammetry.multiview import TriangulatedPoints
from photogrammetry.observations import Observations

COLUMNS = ("point_id", "x", "y", "z", "sigma_x", "sigma_y", "sigma_z", "n_views", "rms_px")
SIDECAR_FORMAT = "stereotrack-triangulate"


def read_points_csv(path: Path, cameras: Sequence[str], sigma_px: float | None) -> Observations:
    """Image points of ``path`` for the named ``cameras``; ``sigma_px`` where the file has no ``sigma_px``.

    Raises InputError naming the file, the line and the fix (unknown camera, missing σ, a point measured twice
    by one camera, a bad number)."""
    lines = read_lines(path, "image points")
    (_, header_text), data = lines[0], lines[1:]
    header, delimiter = split_header(header_text)
    col = {key: find_column(header, names) for key, names in (
        ("id", ("point_id", "id", "point")), ("camera", ("camera", "cam")), ("u", ("u_px", "u")),
        ("v", ("v_px", "v")), ("sigma", ("sigma_px", "sigma")))}
    missing = [k for k in ("id", "camera", "u", "v") if col[k] is None]
    if missing:
        raise InputError(f"{path}: header {header_text!r} lacks {missing}; expected point_id,camera,u_px,v_px"
                         "[,sigma_px]")
    if col["sigma"] is None and sigma_px is None:
        raise InputError(f"{path}: no sigma_px column; add one or give --sigma-px (the pixel σ sets every stated σ)")
    if not data:
        raise InputError(f"{path}: no image points below the header")
    rows, seen = [], {}
    for line_no, text in data:
        f = split_csv(text, delimiter)
        if len(f) < len(header):
            raise InputError(f"{path}, line {line_no}: {len(f)} fields, the header has {len(header)}")
        pid, cam = f[col["id"]], f[col["camera"]]
        if cam not in cameras:
            raise InputError(f"{path}, line {line_no}: camera {cam!r} is not given; --camera names are "
                             f"{', '.join(cameras)}")
        if (pid, cam) in seen:
            raise InputError(f"{path}, line {line_no}: camera {cam!r} measured point {pid!r} already on line "
                             f"{seen[pid, cam]}; keep one")
        seen[pid, cam] = line_no
        u, v = to_float(f[col["u"]], path, line_no, "u_px"), to_float(f[col["v"]], path, line_no, "v_px")
        s = sigma_px if col["sigma"] is None or not f[col["sigma"]] else to_float(f[col["sigma"]], path, line_no,
                                                                                  "sigma_px")
        if not s > 0:
            raise InputError(f"{path}, line {line_no}: sigma_px {s} must be > 0 px")
        rows.append((cam, -1, 0.0, pid, "tie", u, v, s))
    return Observations.from_rows(cameras, rows)


def write_points_csv(path: Path, points: TriangulatedPoints, frame: str, unit: str, sidecar: dict) -> Path:
    """Write the points CSV and ``<path>.json`` (each atomically); returns the sidecar's path."""
    buf = io.StringIO()
    buf.write(f"# stereotrack triangulate: world frame {frame}; unit {unit}; sigma_* 1-sigma from the pixel sigma "
              f"({unit}); rms_px reprojection RMS (px); empty coordinates: unsolved (see {path.name}.json)\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    sig = np.sqrt(np.clip(np.diagonal(points.cov, axis1=1, axis2=2), 0, None))
    for j, pid in enumerate(points.point_id.tolist()):
        if points.solved[j]:
            w.writerow([pid, *(repr(float(v)) for v in points.xyz[j]), *(repr(float(v)) for v in sig[j]),
                        int(points.n_views[j]), repr(float(points.rms_px[j]))])
        else:
            w.writerow([pid, "", "", "", "", "", "", int(points.n_views[j]), ""])
    doc = {"format": SIDECAR_FORMAT, "version": 1, "world_frame": frame, "world_unit": unit, **sidecar,
           "points": {pid: ({"status": str(points.status[j]), "cov": points.cov[j].tolist()} if points.solved[j]
                            else {"status": str(points.status[j])})
                      for j, pid in enumerate(points.point_id.tolist())}}
    side = path.with_name(path.name + ".json")
    atomic_write_text(side, json.dumps(doc, indent=1) + "\n")
    atomic_write_text(path, buf.getvalue())
    return side
