"""True object positions for tracker evaluation: a small CSV, one row per object and frame.

Columns (header required, ``#`` comments allowed): ``frame``, optional ``object`` (integer id, default 0),
and either the centre ``u_px,v_px`` or the box ``x_px,y_px,w_px,h_px`` (the centre wins when both are
there). An empty or ``nan`` position means the object is not visible in that frame. The demo scene's
``truth/masks.csv`` is read as is: ``track_id`` is the object, ``centroid_u,centroid_v`` the centre
(the true silhouette centroid), and its ``camera`` column is selected with ``camera=``.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from tracking.errors import InputError

_ALIASES = {"object": ("object", "track_id"), "u_px": ("u_px", "centroid_u"), "v_px": ("v_px", "centroid_v"),
            "x_px": ("x_px", "bbox_x"), "y_px": ("y_px", "bbox_y"), "w_px": ("w_px", "bbox_w"),
            "h_px": ("h_px", "bbox_h")}


def read_truth_csv(path: str | os.PathLike, camera: str | None = None) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Read a truth file: object_id -> (frame (M,) int, centre_px (M, 2) float64, NaN = not visible).

    ``camera`` selects the rows of one camera when the file has a ``camera`` column (required then if
    it names several). Raises InputError naming the file, row and the expected columns.
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as fh:
        lines = [line for line in fh if line.strip() and not line.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    header = {c.strip().lower(): c for c in reader.fieldnames or ()}
    col = {key: next((header[a] for a in names if a in header), None) for key, names in _ALIASES.items()}
    centre = col["u_px"] is not None and col["v_px"] is not None
    box = all(col[k] is not None for k in ("x_px", "y_px", "w_px", "h_px"))
    if "frame" not in header or not (centre or box):
        raise InputError(f"{path}: expected header frame[,object],u_px,v_px or frame[,object],x_px,y_px,w_px,h_px; "
                         f"got {sorted(header)}")
    records = list(reader)
    if "camera" in header:
        names = sorted({r[header["camera"]] for r in records})
        if camera is None and len(names) > 1:
            raise InputError(f"{path}: rows of cameras {names}; choose one (--truth-camera)")
        if camera is not None:
            if camera not in names:
                raise InputError(f"{path}: no rows of camera {camera!r}; it has {names}")
            records = [r for r in records if r[header["camera"]] == camera]
    elif camera is not None:
        raise InputError(f"{path}: has no camera column, so camera {camera!r} cannot be selected")
    rows: dict[int, list[tuple[int, float, float]]] = {}
    for lineno, raw in enumerate(records, start=2):
        try:
            frame = int(raw[header["frame"]])
            obj = int(raw[col["object"]] or 0) if col["object"] else 0
            if centre:
                u, v = _opt(raw[col["u_px"]]), _opt(raw[col["v_px"]])
            else:
                x, y, w, h = (_opt(raw[col[k]]) for k in ("x_px", "y_px", "w_px", "h_px"))
                u, v = x + w / 2.0, y + h / 2.0
        except (ValueError, TypeError) as exc:
            raise InputError(f"{path}: data row {lineno}: {exc}; numbers expected (empty = not visible)") from exc
        if frame < 0:
            raise InputError(f"{path}: data row {lineno}: frame must be >= 0, got {frame}")
        rows.setdefault(obj, []).append((frame, u, v))
    if not rows:
        raise InputError(f"{path}: no truth rows")
    out = {}
    for obj, items in sorted(rows.items()):
        arr = np.array(sorted(items), dtype=np.float64)
        if len(np.unique(arr[:, 0])) != len(arr):
            raise InputError(f"{path}: object {obj} has more than one row for the same frame")
        out[obj] = (arr[:, 0].astype(int), arr[:, 1:3].copy())
    return out


def _opt(text: str | None) -> float:
    text = (text or "").strip()
    value = float(text) if text else math.nan
    if math.isinf(value):
        raise ValueError(f"infinite value {text!r}")
    return value
